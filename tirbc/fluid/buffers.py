"""The population buffers as one field, and compile-time handles on the state they hold.

A step reads one buffer and writes the other. Passed to a kernel as two fields, the pair is a
template argument: Taichi compiles the kernel once per order, twice in all. Here both buffers
are one field of shape (2, nx, ny) and the kernel takes the index of the buffer it reads as an
``ti.i32`` argument, so a kernel compiles once and each step only passes a number.

Inside a kernel, ``src, dst = ti.static(populations.pair(s))`` gives two :class:`Buffer` handles
that index like the old two-dimensional fields (``src[x, y]``, ``dst[x, y][i] = v``), so the
per-node code is written as before. A handle exists only while the kernel compiles; what runs is
plain indexing of the one field with the run-time buffer index.

In-place streaming (the AA pattern of Bailey et al. 2009) keeps one buffer, and its steps
alternate between two kinds. A *local* step reads a node's 9 populations and writes its
post-collision values back to the same node, each into the slot of the opposite direction. A
*neighbour* step takes each population from the node it streams from (the slot written there by
the local step) and puts each post-collision value into the node it streams to. Either way each
node reads and writes only its own 9 places, so the nodes may be visited in any order. The
post-collision population j of node x then lies at

* parity 0 (after a local step, or at the start): slot opp(j) of node x;
* parity 1 (after a neighbour step): slot j of node x + e_j (wrapped).

A step from parity 0 is a neighbour step, one from parity 1 a local step.

:class:`InPlace` is a handle that reads and writes the state at a run-time parity as if it were a
buffer of post-collision populations (``view[x, y]``), so that every rule written against a
buffer (link rules, moments, measures) works on the one array unchanged.
"""

from __future__ import annotations

import numpy as np
import taichi as ti
from taichi.lang import impl

from tirbc.fluid.kernels import EX, EY, OP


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
        """``buffer[x, y]``: the 9 populations of node (x, y), readable and assignable;
        ``buffer[x, y, j]``: population j alone (j a Python int)."""
        x, y = node[:2]
        # the field's own subscript, with the buffer index put first (what Taichi does for
        # `field[index, x, y]` written in a kernel)
        populations = impl.subscript(None, self.field, self.index, x, y)
        return populations if len(node) == 2 else impl.subscript(None, populations, node[2])


class InPlace:
    """The post-collision state of an in-place (AA) :class:`Populations` at a run-time parity.

    Args:
        field: the (1, nx, ny) vector field.
        parity: 0 or 1 (module docstring): a Taichi i32 expression or an int.

    ``view[x, y]`` reads the 9 post-collision populations of node (x, y), ``view[x, y, j]`` one
    of them (both candidate places are loaded and one is selected, so it has no branch); writes
    go through
    :meth:`~tirbc.fluid.solver.FluidSolver.put`, which branches on the parity.
    """

    def __init__(self, field, parity, nx: int, ny: int):
        self.field, self.parity, self.dtype = field, parity, field.dtype
        self.nx, self.ny = nx, ny

    def place(self, j: int, x, y, parity: int):
        """(component, x, y) where population j of node (x, y) lies at a compile-time parity."""
        if parity == 0:
            return OP[j], x, y
        ex, ey = E_OF[j]
        return j, (x + ex + self.nx) % self.nx, (y + ey + self.ny) % self.ny

    def _slot(self, j: int, x, y, parity: int):
        component, sx, sy = self.place(j, x, y, parity)
        return impl.subscript(None, impl.subscript(None, self.field, 0, sx, sy), component)

    def __getitem__(self, node):
        """``view[x, y]``: the 9 populations of node (x, y); ``view[x, y, j]``: population j
        alone (j a Python int), which loads 2 values where the 9 load 17."""
        x, y = node[:2]
        if len(node) == 3:
            return self._population(node[2], x, y)
        values = [self._population(j, x, y) for j in range(9)]
        # a local vector, so that a run-time index (a loop over directions) can pick from it
        return impl.expr_init(ti.Vector(values))

    def _population(self, j: int, x, y):
        if j == 0:  # the rest population does not move
            return self._slot(0, x, y, 0)
        return ti.select(self.parity == 0, self._slot(j, x, y, 0), self._slot(j, x, y, 1))


E_OF = tuple(zip(EX, EY, strict=True))


PAGE_BYTES = 4096
"""The span of addresses that a CPU's first-level cache sets and its load-store forwarding tell
apart (4 KiB on x86-64 and the common ARM cores)."""
BUFFER_OFFSET_BYTES = 2048
"""Where, within that span, a node's population in the second buffer lies from the first."""
COMPONENT_OFFSET_BYTES = 448
"""Where each population direction's array lies from the last (7 cache lines; with the two
buffers' 2048 the 18 streams of a step start at 18 different lines of a page, at least 3 apart)."""


class Populations:
    """The population buffers of an nx x ny lattice: ``field`` of shape (buffers, nx, ny), 9
    reals per node, stored as a structure of arrays with x fastest (then y, then the buffer); two
    buffers for streaming by pulling from one into the other, one for in-place streaming.

    The 18 arrays (9 directions x 2 buffers) are staggered: a step reads 9 of them and writes the
    other 9 at the same node, and laid end to end at a power-of-two size (256^2, 1024^2) they all
    start at the same offset within a 4 KiB page. Their 18 streams then map to the same sets of
    the first-level cache (8 ways) and every load waits on an earlier store to an address that
    matches in its low 12 bits. Unused padding after each buffer and each direction moves the
    arrays to different offsets (docs/performance.md). The field's shape and indexing are as
    without it.
    """

    def __init__(self, nx: int, ny: int, real, buffers: int = 2):
        if buffers not in (1, 2):
            raise ValueError(f"buffers={buffers!r}: must be 1 (in place) or 2")
        self.nx, self.ny, self.count = nx, ny, buffers
        self.field = ti.Vector.field(9, real)
        item = 4 if real == ti.f32 else 8
        buffer_bytes = nx * ny * item
        buffer_pad = (BUFFER_OFFSET_BYTES - buffer_bytes) % PAGE_BYTES // item
        if buffers == 1:
            buffer_pad = 0
        component_bytes = buffers * (buffer_bytes + buffer_pad * item)
        component_pad = (COMPONENT_OFFSET_BYTES - component_bytes) % PAGE_BYTES // item
        self.padding = []  # scalar fields that only take up room
        for c in range(9):
            per_buffer = ti.root.dense(ti.i, buffers)
            per_buffer.dense(ti.k, ny).dense(ti.j, nx).place(self.field.get_scalar_field(c))
            if buffer_pad:
                self._pad(per_buffer.dense(ti.j, buffer_pad), real)
            if component_pad:
                self._pad(ti.root.dense(ti.i, component_pad), real)

    def array_offsets(self) -> np.ndarray:
        """Byte offsets of the population arrays from the start of their SNode tree, as Taichi
        laid them out, shape (9, buffers) (direction, buffer); valid once a kernel has run since
        the field was declared."""
        offsets = np.zeros((9, self.count), dtype=np.int64)
        for c in range(9):
            place = self.field.get_scalar_field(c).snode.ptr
            per_buffer = place.parent.parent.parent  # place <- x <- y <- buffer
            start = per_buffer.offset_bytes_in_parent_cell
            offsets[c] = start + np.arange(self.count) * per_buffer.cell_size_bytes
        return offsets

    def _pad(self, snode, real) -> None:
        pad = ti.field(real)
        snode.place(pad)
        self.padding.append(pad)

    def pair(self, s):
        """(source, destination) handles of a step that reads buffer ``s``: call inside a kernel
        as ``src, dst = ti.static(populations.pair(s))`` (``ti.static`` takes a tuple, not a
        handle alone, so a kernel that reads one buffer names the other too). In place, ``s`` is
        the parity of the state before the step: the handles are :class:`InPlace` views of the
        state before it and after it."""
        if self.count == 1:
            return InPlace(self.field, s, self.nx, self.ny), InPlace(
                self.field, 1 - s, self.nx, self.ny
            )
        return Buffer(self.field, s), Buffer(self.field, 1 - s)

    def to_state(self, memory: np.ndarray, parity: int) -> np.ndarray:
        """The post-collision populations (nx, ny, 9) held in the in-place array ``memory``
        (nx, ny, 9) at ``parity``."""
        return _rearranged(memory, parity, -1)

    def to_memory(self, state: np.ndarray, parity: int) -> np.ndarray:
        """Inverse of :meth:`to_state`."""
        return _rearranged(state, parity, 1)


def _rearranged(values: np.ndarray, parity: int, sign: int) -> np.ndarray:
    """Parity 0: each population swapped with its opposite (its own inverse); parity 1: each
    population j rolled by sign * e_j."""
    if parity == 0:
        return values[..., list(OP)]
    out = np.empty_like(values)
    for j, (ex, ey) in enumerate(E_OF):
        out[..., j] = np.roll(values[..., j], (sign * ex, sign * ey), axis=(0, 1))
    return out
