"""The prescribed nodes of the step (inlets and outlets), a mixin of
:class:`~tirbc.fluid.solver.FluidSolver`: each set, after the bulk and boundary passes, from its
inward neighbour's new populations."""

import taichi as ti

from tirbc.fluid.kernels import feq
from tirbc.fluid.rasterize import INLET_EQ, INLET_NEQ, OUTLET_CONVECTIVE, OUTLET_PRESSURE
from tirbc.oriented import data_oriented


@data_oriented
class PrescribedNodes:
    """The prescribed nodes' rules (module docstring)."""

    @ti.func
    def prescribed_nodes(self, src: ti.template(), dst: ti.template()):
        ti.loop_config(serialize=self.serial)
        for k in range(self.n_prescribed):
            x, y = self.p_xy[k][0], self.p_xy[k][1]
            nx_, ny_ = self.p_nb[k][0], self.p_nb[k][1]
            fn = dst[nx_, ny_]
            rho_n, ux_n, uy_n = self.node_moments(dst, nx_, ny_)
            u_n = ti.Vector([ux_n, uy_n])
            kind = self.p_kind[k]
            out = fn
            if kind == INLET_EQ or kind == INLET_NEQ:
                u = self.p_u[k] * self.inlet_scale[None]
                rho_in = self.p_rho[k] if self.p_rho[k] > 0 else rho_n
                out = feq(rho_in, u[0], u[1])
                if kind == INLET_NEQ:
                    out += fn - feq(rho_n, u_n[0], u_n[1])
            elif kind == OUTLET_PRESSURE:
                out = feq(self.p_rho[k], u_n[0], u_n[1]) + fn - feq(rho_n, u_n[0], u_n[1])
            elif kind == OUTLET_CONVECTIVE:
                normal = ti.cast(self.p_normal[k], dst.dtype)
                speed = ti.max(-(u_n[0] * normal[0] + u_n[1] * normal[1]), 0.0)
                out = (self._previous(src, k, x, y) + speed * fn) / (1.0 + speed)
            self.put(dst, x, y, out)

    @ti.func
    def _previous(self, src: ti.template(), k, x, y):
        """Prescribed node k = (x, y)'s populations before the step."""
        f = ti.Vector([0.0] * 9)
        if ti.static(self.in_place):
            f = self.p_prev[k]
        else:
            f = src[x, y]
        return f
