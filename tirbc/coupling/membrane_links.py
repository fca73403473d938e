"""The membrane's rule in the fluid step, the part of
:class:`~tirbc.coupling.membrane.MembraneBoundary` that streams (a mixin): interpolated
bounce-back on each link-list row at the membrane's velocity, the momentum each link gives its
segment, and the fluid velocity sampled at a point for the drag coupling."""

import taichi as ti

from tirbc.coupling.membrane_nodes import NOT_A_CELL_LINK
from tirbc.fluid.kernels import bouzidi_linear, bouzidi_quadratic
from tirbc.fluid.rasterize import (
    BOUNCE,
    MOVING_BOUNDARY,
    MOVING_FLUID,
    PULL,
    QUADRATIC,
    SOLID,
)
from tirbc.fluid.solver import RHO0
from tirbc.oriented import data_oriented

INV_DX, TO_LATTICE, TO_SI, FORCE_TO_SI, REF_KEEP = 0, 1, 2, 3, 4
"""Entries of ``MembraneBoundary.scales``."""


@data_oriented
class MembraneLinks:
    """The link rules of the moving boundary (module docstring)."""

    # ----------------------------------------------------------------- fluid stage
    @ti.func
    def _moving_node(self, src: ti.template(), dst: ti.template(), x, y):
        """Stream and collide a node next to a membrane that has fixed links too
        (MOVING_BOUNDARY): membrane links by interpolated bounce-back, the node's fixed links by
        their own rule, the rest by pulling (in place, the first two as :meth:`_moving_links`
        found them before the step). The membrane links are a run-time loop over the
        directions: unrolled, with the interpolation inlined eight times, they were two thirds
        of the fluid pass's compile time (4 of 6.4 s), for the few nodes along the membranes."""
        fluid = self.fluid
        r = self.row_of[x, y]
        fixed = fluid.b_index[x, y]
        f = src[x, y]
        for d in range(1, 9):
            e = self.dirs[d]
            code = self.row_code[r, d]
            if code != NOT_A_CELL_LINK:
                if ti.static(fluid.in_place):
                    f[d] = self.row_in[r, d]
                else:
                    f[d] = self._membrane_link(src, r, x, y, d, e, code)
            else:
                sx, sy = fluid.wrap_node(x - e[0], y - e[1])
                f[d] = src[sx, sy][d]
        if ti.static(fluid.n_boundary > 0):
            if fixed >= 0:
                for d in ti.static(range(1, 9)):
                    if self.row_code[r, d] == NOT_A_CELL_LINK:
                        if ti.static(fluid.in_place):
                            if fluid.b_code[fixed, d] != PULL:
                                f[d] = self.row_in[r, d]
                        else:
                            f[d] = fluid.incoming(src, fixed, x, y, d)
        fluid.collide_store(dst, x, y, f)

    @ti.func
    def links_before(self, src: ti.template(), rows):
        """Before the bulk, for each of the ``rows`` rows, from the state ``src``: a node the
        bulk streams (MOVING_FLUID) gets its membrane links' populations where its pull reads
        them (:meth:`_links_across`); in place, a node with fixed links gets them and its fixed
        links' in ``row_in`` (:meth:`_moving_links`)."""
        ti.loop_config(serialize=self.serial)
        for r in range(rows):
            x, y = self.row_xy[r][0], self.row_xy[r][1]
            flag = self.fluid.flag[x, y]
            if flag == MOVING_FLUID:
                self._links_across(src, r, x, y)
            elif ti.static(self.fluid.in_place):
                if flag == MOVING_BOUNDARY:
                    self._moving_links(src, r, x, y)

    @ti.func
    def _links_across(self, src: ti.template(), r, x, y):
        """The populations row r's node (x, y) receives across the membrane, by their rules from
        the state ``src``, each stored as the post-collision population of the node it is pulled
        from, x - e_d, inside the cell (the momentum they give is counted here, once).

        That slot belongs to this link alone (a node and a direction name one slot, and x - e_d
        is the upstream node of no other node in direction d) and nothing else reads it: a cell's
        interior nodes are SOLID, skipped by every rule, sum and sample. So the bulk's pull
        brings the right population, and the node is streamed and collided with the bulk's
        vectorised rows rather than on its own: 100 ns a node on its own against 16 in the bulk
        (the suspension's defaults, f64, one thread; docs/performance.md)."""
        fluid = self.fluid
        for d in range(1, 9):
            code = self.row_code[r, d]
            if code != NOT_A_CELL_LINK:
                e = self.dirs[d]
                value = self._membrane_link(src, r, x, y, d, e, code)
                ux, uy = fluid.wrap_node(x - e[0], y - e[1])
                fluid.put_population(src, ux, uy, d, e[0], e[1], self.opposite[d], value)

    @ti.func
    def _moving_links(self, src: ti.template(), r, x, y):
        """In place, before the step: the populations row r's node (x, y) receives across the
        membrane and over its fixed links, by their rules from the state ``src``, into
        ``row_in`` (the momentum they give is counted here, once)."""
        fluid = self.fluid
        for d in range(1, 9):
            code = self.row_code[r, d]
            if code != NOT_A_CELL_LINK:
                self.row_in[r, d] = self._membrane_link(src, r, x, y, d, self.dirs[d], code)
        if ti.static(fluid.n_boundary > 0):
            fixed = fluid.b_index[x, y]
            if fixed >= 0:
                for d in ti.static(range(1, 9)):
                    if self.row_code[r, d] == NOT_A_CELL_LINK and fluid.b_code[fixed, d] != PULL:
                        self.row_in[r, d] = fluid.incoming(src, fixed, x, y, d)

    @ti.func
    def _membrane_link(self, src: ti.template(), r, x, y, d, e, code):
        """Population d (a run-time index; ``e`` its lattice velocity) arriving at node (x, y)
        across the membrane, by link-list row r, and the momentum it gives the membrane."""
        o = self.opposite[d]
        w = self.weight[d]
        ex, ey = ti.cast(e[0], src.dtype), ti.cast(e[1], src.dtype)
        here = src[x, y]
        uw = self.row_uw[r, d]
        q = self.row_q[r, d]
        wall = 6.0 * w * RHO0 * (ex * uw[0] + ey * uw[1])
        value = here[o] + wall
        if ti.static(not self.halfway):
            if code != BOUNCE:
                x1, y1 = self.fluid.wrap_node(x + e[0], y + e[1])
                behind = src[x1, y1]
                if ti.static(self.quadratic):
                    if code == QUADRATIC:
                        x2, y2 = self.fluid.wrap_node(x + 2 * e[0], y + 2 * e[1])
                        value = bouzidi_quadratic(
                            q, here[o], behind[o], src[x2, y2][o], here[d], behind[d], wall
                        )
                    else:
                        value = bouzidi_linear(q, here[o], behind[o], here[d], wall)
                else:
                    value = bouzidi_linear(q, here[o], behind[o], here[d], wall)
        # momentum given to the membrane (Wen et al. 2014), less that of the fluid at rest at the
        # cell's reference density. The solid interior cannot push back, so a uniform pressure
        # would squeeze or inflate every membrane segment (its sum over a closed membrane is 0);
        # the reference is the mean density at the cell's links, so only the pressure
        # differences around the cell act, whatever the lattice's mean density (docs/coupling.md)
        ends = self.row_ends[r, d]
        c = self.cells.cell_of[ends[0]]
        rho_here = here.sum()
        ti.atomic_add(self.ref_sum[c], ti.cast(rho_here, ti.f64))
        ti.atomic_add(self.ref_links[c], 1.0)
        rest = w * self.ref_rho[c]
        fx = (-ex - uw[0]) * (here[o] - rest) - (ex - uw[0]) * (value - rest)
        fy = (-ey - uw[1]) * (here[o] - rest) - (ey - uw[1]) * (value - rest)
        self._give(self.link_force, ends[0], ends[1], self.row_t[r, d], ti.Vector([fx, fy]))
        return value

    @ti.func
    def take_reference_density(self, c):
        """Cell c's interior reference density takes up the mean density at its membrane links
        in the last fluid step (unchanged if it had none): at once, or, with
        ``reference_relaxation_steps`` n > 0, relaxing towards it as exp(-1/n) a step, so that
        it follows the surroundings' slow pressure but not their sound (docs/coupling.md)."""
        if self.ref_links[c] > 0:
            mean = self.ref_sum[c] / self.ref_links[c]
            keep = ti.cast(self.scales[REF_KEEP], ti.f64)
            if keep > 0.0:
                mean = keep * ti.cast(self.ref_rho[c], ti.f64) + (1.0 - keep) * mean
            self.ref_rho[c] = mean
        self.ref_sum[c] = 0.0
        self.ref_links[c] = 0.0

    # ----------------------------------------------------------------- sampling
    @ti.func
    def sample_velocity(self, src: ti.template(), p):
        """Fluid velocity at lattice point p, from the populations ``src``: bilinear over the
        four nodes around it, leaving out solid nodes (cell or obstacle) and renormalising;
        non-periodic axes are clamped to the domain. Returns (u, found)."""
        x0 = ti.cast(ti.floor(p[0]), ti.i32)
        y0 = ti.cast(ti.floor(p[1]), ti.i32)
        fx = p[0] - x0
        fy = p[1] - y0
        acc = ti.Vector([0.0, 0.0])
        wsum = 0.0
        for a, b in ti.static(ti.ndrange(2, 2)):
            w = (fx if a else 1.0 - fx) * (fy if b else 1.0 - fy)
            x, y = x0 + a, y0 + b
            if ti.static(self.per_x):
                x = x % self.nx  # Taichi's % is Python's: the sign of the divisor
            else:
                x = ti.min(ti.max(x, 0), self.nx - 1)
            if ti.static(self.per_y):
                y = y % self.ny
            else:
                y = ti.min(ti.max(y, 0), self.ny - 1)
            if self.fluid.flag[x, y] != SOLID and w > 0.0:
                _, ux, uy = self.fluid.node_moments(src, x, y)
                acc += w * ti.Vector([ux, uy])
                wsum += w
        u = ti.Vector([0.0, 0.0])
        if wsum > 0.0:
            u = acc / wsum
        return u, wsum > 0.0
