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


class Populations:
    """Both population buffers of an nx x ny lattice: ``field`` of shape (2, nx, ny), 9 reals per
    node, stored as a structure of arrays with x fastest (then y, then the buffer)."""

    def __init__(self, nx: int, ny: int, real):
        soa = {"order": "ikj", "layout": ti.Layout.SOA}
        self.field = ti.Vector.field(9, real, shape=(2, nx, ny), **soa)

    def pair(self, s):
        """(source, destination) handles of a step that reads buffer ``s``: call inside a kernel
        as ``src, dst = ti.static(populations.pair(s))`` (``ti.static`` takes a tuple, not a
        handle alone, so a kernel that reads one buffer names the other too)."""
        return Buffer(self.field, s), Buffer(self.field, 1 - s)
