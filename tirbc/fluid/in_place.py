"""The in-place (AA) step's own parts, a mixin of :class:`~tirbc.fluid.solver.FluidSolver`:
the store that puts a node's populations where the state's parity keeps them, what a step must
read before its bulk pass overwrites it, and the bulk's two kinds of step (docs/fluid.md, "In
place"; the layout in :mod:`tirbc.fluid.buffers`)."""

import taichi as ti

from tirbc import runtime
from tirbc.fluid.kernels import EX, EY, OP, bgk_guo, upstream
from tirbc.fluid.rasterize import BOUNDARY, PULL
from tirbc.oriented import data_oriented


@data_oriented
class InPlaceStep:
    """The in-place step's parts (module docstring)."""

    @ti.func
    def put(self, dst: ti.template(), x, y, f):
        """Store the post-collision 9-vector f of node (x, y) in ``dst`` (a buffer, or in place
        the state after the step)."""
        if ti.static(self.in_place):
            # the places of tirbc.fluid.buffers.InPlace.place, written out in Taichi scope
            if dst.parity == 0:
                for j in ti.static(range(9)):
                    self.f[0, x, y][OP[j]] = f[j]
            else:
                for j in ti.static(range(9)):
                    tx, ty = self.wrap_node(x + EX[j], y + EY[j])
                    self.f[0, tx, ty][j] = f[j]
        else:
            dst[x, y] = f

    @ti.func
    def put_population(self, view: ti.template(), x, y, d, ex, ey, o, value):
        """Store ``value`` as the post-collision population d of node (x, y) in the state
        ``view`` (a buffer, or in place the state at its parity): d a run-time direction, (ex,
        ey) its lattice velocity and o its opposite. In place, where
        :meth:`tirbc.fluid.buffers.InPlace.place` puts it."""
        if ti.static(self.in_place):
            if view.parity == 0:
                self.f[0, x, y][o] = value
            else:
                tx, ty = self.wrap_node(x + ex, y + ey)
                self.f[0, tx, ty][d] = value
        else:
            view[x, y][d] = value

    @ti.func
    def before_in_place(self, src: ti.template()):
        """What an in-place step must read before its bulk pass overwrites it: each wall link's
        incoming population by its rule (and the momentum it gives the wall), and the
        prescribed nodes' own populations."""
        if ti.static(self.n_boundary > 0):
            ti.loop_config(serialize=self.serial)
            for k in range(self.n_boundary):
                x, y = self.b_xy[k][0], self.b_xy[k][1]
                if self.flag[x, y] != BOUNDARY:
                    continue  # taken by a moving body, whose pass finds its links
                for i in ti.static(range(9)):
                    if self.b_code[k, i] != PULL:
                        self.b_in[k, i] = self.incoming(src, k, x, y, i)
        if ti.static(self.n_prescribed > 0):
            ti.loop_config(serialize=self.serial)
            for k in range(self.n_prescribed):
                self.p_prev[k] = src[self.p_xy[k][0], self.p_xy[k][1]]

    @ti.func
    def _local_node(self, x, y, g, omega, blend: ti.template()):
        """The local step at node (x, y): its own 9 slots in, collided, back out reversed; with
        ``blend`` a node that is not FLUID keeps its values (no branch, as :meth:`_bulk_blend`)."""
        f = ti.Vector([0.0] * 9)
        for i in ti.static(range(9)):
            f[i] = self.f[0, x, y][i]
        out = self._collide_in_place(f, x, y, g, omega, blend)
        for i in ti.static(range(9)):
            self.f[0, x, y][OP[i]] = out[i]

    @ti.func
    def _collide_in_place(self, f, x, y, g, omega, blend: ti.template()):
        """Node (x, y)'s post-collision 9-vector from its incoming ``f``; with ``blend``, a node
        that is not FLUID gets back what lies where each result goes (f of the opposite
        direction, in either kind of step), so that it keeps its values."""
        fx, fy = self._node_force_with(g, x, y)
        out, _, _, _ = bgk_guo(f, fx, fy, omega, self.with_force)
        if ti.static(blend):
            keep = ti.Vector([0.0] * 9)
            for i in ti.static(range(9)):
                keep[i] = f[OP[i]]
            out = ti.select(self._is_fluid(x, y), out, keep)
        return out

    @ti.func
    def _neighbour_node(self, x, y, xm, xp, ym, yp, g, omega, blend: ti.template()):
        """The neighbour step at node (x, y) (neighbour columns xm, xp and rows ym, yp wrapped by
        the caller): population i from slot opp(i) of node x - e_i, collided, into slot i of node
        x + e_i; ``blend`` as :meth:`_local_node`."""
        f = ti.Vector([0.0] * 9)
        for i in ti.static(range(9)):
            sx, sy = upstream(i, x, y, xm, xp, ym, yp)
            f[i] = self.f[0, sx, sy][OP[i]]
        out = self._collide_in_place(f, x, y, g, omega, blend)
        for i in ti.static(range(9)):
            tx, ty = upstream(OP[i], x, y, xm, xp, ym, yp)  # x + e_i
            self.f[0, tx, ty][i] = out[i]

    @ti.func
    def in_place_rows(self, s):
        """Collide every FLUID node in place: a neighbour step from parity s = 0, a local step
        from s = 1. Rows and SIMD as :meth:`bulk_rows`. The first node of a row is done before
        the row's loop, outside it: without an access to the field ahead of the loop, LLVM loads
        the field's address again in every iteration (a store might have changed it) and leaves
        the loop scalar, 5x slower (docs/performance.md)."""
        nx, ny = ti.static(self.nx, self.ny)
        blend = ti.static(not self.all_fluid)
        if ti.static(self.row_loops):
            parts = ti.static(self.row_parts())
            ti.loop_config(serialize=self.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, ny)
                for y in range(lo, hi):
                    ym = (y + ny - 1) % ny
                    yp = (y + 1) % ny
                    g = self._body_force()
                    omega = self.relaxation[None]
                    if s == 1:
                        if self._is_fluid(0, y):
                            self._local_node(0, y, g, omega, False)
                        for x in range(1, nx):
                            self._local_node(x, y, g, omega, blend)
                    else:
                        if self._is_fluid(0, y):
                            self._neighbour_node(0, y, nx - 1, 1 % nx, ym, yp, g, omega, False)
                        for x in range(1, nx - 1):
                            self._neighbour_node(x, y, x - 1, x + 1, ym, yp, g, omega, blend)
                        if ti.static(nx > 1):
                            if self._is_fluid(nx - 1, y):
                                self._neighbour_node(nx - 1, y, nx - 2, 0, ym, yp, g, omega, False)
        else:
            for x, y in ti.ndrange(nx, ny):
                if self._is_fluid(x, y):
                    g = self._body_force()
                    omega = self.relaxation[None]
                    if s == 1:
                        self._local_node(x, y, g, omega, False)
                    else:
                        xm, xp = (x + nx - 1) % nx, (x + 1) % nx
                        ym, yp = (y + ny - 1) % ny, (y + 1) % ny
                        self._neighbour_node(x, y, xm, xp, ym, yp, g, omega, False)
