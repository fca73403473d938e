"""The two population buffers as one field, and a compile-time handle on either of them.

A step reads one buffer and writes the other. Passed to a kernel as two fields, the pair is a
template argument: Taichi compiles the kernel once per order, twice in all. Here both buffers
are one field of shape (2, nx, ny) and the kernel takes the index of the buffer it reads as an
``ti.i32`` argument, so a kernel compiles once and each step only passes a number.

Inside a kernel, ``src, dst = ti.static(populations.pair(s))`` gives two :class:`Buffer` handles
that index like the old two-dimensional fields (``src[x, y]``, ``dst[x, y][i] = v``), so the
per-node code is written as before. A handle exists only while the kernel compiles; what runs is
plain indexing of the one field with the run-time buffer index.
"""

from __future__ import annotations

import numpy as np
import taichi as ti
from taichi.lang import impl


class Buffer:
    """One buffer of a :class:`Populations` field, chosen by an index known only at run time.

    Args:
        field: the (2, nx, ny) vector field of both buffers.
        index: the buffer, 0 or 1: a Taichi i32 expression (a kernel argument) or an int.

    Attributes:
        dtype: the field's real type (``ti.f32`` or ``ti.f64``).
    """

    def __init__(self, field, index):
        self.field, self.index, self.dtype = field, index, field.dtype

    def __getitem__(self, node):
        """``buffer[x, y]``: the 9 populations of node (x, y), readable and assignable."""
        x, y = node
        # the field's own subscript, with the buffer index put first (what Taichi does for
        # `field[index, x, y]` written in a kernel)
        return impl.subscript(None, self.field, self.index, x, y)


PAGE_BYTES = 4096
"""The span of addresses that a CPU's first-level cache sets and its load-store forwarding tell
apart (4 KiB on x86-64 and the common ARM cores)."""
BUFFER_OFFSET_BYTES = 2048
"""Where, within that span, a node's population in the second buffer lies from the first."""
COMPONENT_OFFSET_BYTES = 448
"""Where each population direction's array lies from the last (7 cache lines; with the two
buffers' 2048 the 18 streams of a step start at 18 different lines of a page, at least 3 apart)."""


class Populations:
    """Both population buffers of an nx x ny lattice: ``field`` of shape (2, nx, ny), 9 reals per
    node, stored as a structure of arrays with x fastest (then y, then the buffer).

    The 18 arrays (9 directions x 2 buffers) are staggered: a step reads 9 of them and writes the
    other 9 at the same node, and laid end to end at a power-of-two size (256^2, 1024^2) they all
    start at the same offset within a 4 KiB page. Their 18 streams then map to the same sets of
    the first-level cache (8 ways) and every load waits on an earlier store to an address that
    matches in its low 12 bits. Unused padding after each buffer and each direction moves the
    arrays to different offsets (docs/performance.md). The field's shape and indexing are as
    without it.
    """

    def __init__(self, nx: int, ny: int, real):
        self.field = ti.Vector.field(9, real)
        item = 4 if real == ti.f32 else 8
        buffer_bytes = nx * ny * item
        buffer_pad = (BUFFER_OFFSET_BYTES - buffer_bytes) % PAGE_BYTES // item
        component_bytes = 2 * (buffer_bytes + buffer_pad * item)
        component_pad = (COMPONENT_OFFSET_BYTES - component_bytes) % PAGE_BYTES // item
        self.padding = []  # scalar fields that only take up room
        for c in range(9):
            per_buffer = ti.root.dense(ti.i, 2)
            per_buffer.dense(ti.k, ny).dense(ti.j, nx).place(self.field.get_scalar_field(c))
            if buffer_pad:
                self._pad(per_buffer.dense(ti.j, buffer_pad), real)
            if component_pad:
                self._pad(ti.root.dense(ti.i, component_pad), real)

    def array_offsets(self) -> np.ndarray:
        """Byte offsets of the 18 arrays from the start of their SNode tree, as Taichi laid them
        out, shape (9, 2) (direction, buffer); valid once a kernel has run since the field was
        declared."""
        offsets = np.zeros((9, 2), dtype=np.int64)
        for c in range(9):
            place = self.field.get_scalar_field(c).snode.ptr
            per_buffer = place.parent.parent.parent  # place <- x <- y <- buffer
            start = per_buffer.offset_bytes_in_parent_cell
            offsets[c] = start + np.arange(2) * per_buffer.cell_size_bytes
        return offsets

    def _pad(self, snode, real) -> None:
        pad = ti.field(real)
        snode.place(pad)
        self.padding.append(pad)

    def pair(self, s):
        """(source, destination) handles of a step that reads buffer ``s``: call inside a kernel
        as ``src, dst = ti.static(populations.pair(s))`` (``ti.static`` takes a tuple, not a
        handle alone, so a kernel that reads one buffer names the other too)."""
        return Buffer(self.field, s), Buffer(self.field, 1 - s)
