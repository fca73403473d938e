"""The staged fluid step, the reference the fused one is checked against (a mixin of
:class:`~tirbc.fluid.solver.FluidSolver`): stream, the boundary rules, collide and the prescribed
nodes as four kernels, each over the whole lattice."""

import taichi as ti

from tirbc.fluid.kernels import (
    EX,
    EY,
)
from tirbc.fluid.rasterize import (
    BOUNDARY,
    FLUID,
    PULL,
)
from tirbc.oriented import data_oriented


@data_oriented
class StagedStep:
    """The staged fluid step (module docstring)."""

    def step_reference(self, n: int = 1) -> None:
        """Advance ``n`` steps with separate stream, boundary, collide and prescribed stages
        (two population arrays: a solver built with ``streaming="pull"``)."""
        if self.in_place:
            raise ValueError(
                "step_reference: the staged step reads one array and writes the other; build "
                'the solver with FluidConfig(streaming="pull")'
            )
        for _ in range(n):
            self._stream(self.cur)
            if self.n_boundary:
                self._boundary_rules(self.cur)
            self._collide(self.cur)
            if self.n_prescribed:
                self._apply_prescribed(self.cur)
            self.cur = 1 - self.cur
            self.time += 1

    @ti.kernel
    def _stream(self, s: ti.i32):
        """Plain periodic pull, f_i(x) = f*_i(x - e_i), at every fluid and boundary node."""
        src, dst = ti.static(self.buffers.pair(s))
        self.clear_owner_forces()
        for x, y in self.flag:
            if self.flag[x, y] == FLUID or self.flag[x, y] == BOUNDARY:
                for i in ti.static(range(9)):
                    sx, sy = self.wrap_node(x - EX[i], y - EY[i])
                    dst[x, y][i] = src[sx, sy][i]

    @ti.kernel
    def _boundary_rules(self, s: ti.i32):
        src, dst = ti.static(self.buffers.pair(s))
        for k in range(self.n_boundary):
            x, y = self.b_xy[k][0], self.b_xy[k][1]
            for i in ti.static(range(9)):
                if self.b_code[k, i] != PULL:
                    dst[x, y][i] = self.incoming(src, k, x, y, i)

    @ti.kernel
    def _collide(self, s: ti.i32):
        _src, dst = ti.static(self.buffers.pair(s))
        for x, y in self.flag:
            if self.flag[x, y] == FLUID or self.flag[x, y] == BOUNDARY:
                self.collide_store(dst, x, y, dst[x, y])

    @ti.kernel
    def _apply_prescribed(self, s: ti.i32):
        src, dst = ti.static(self.buffers.pair(s))
        self.prescribed_nodes(src, dst)
