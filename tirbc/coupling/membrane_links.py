"""The membrane's rule in the fluid step, the part of
:class:`~tirbc.coupling.membrane.MembraneBoundary` that streams (a mixin): interpolated
bounce-back on each link-list row at the membrane's velocity, the momentum each link gives its
segment, and the fluid velocity sampled at a point for the drag coupling."""

import taichi as ti

from tirbc import runtime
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
BEFORE_BULK, AFTER_BULK = 0, 1
"""The passes over the link list in a fluid step (:meth:`MembraneLinks.each_row`)."""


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
    def each_row(self, src: ti.template(), dst: ti.template(), stage: ti.template()):
        """Every row of the link list, in one of two passes of a fluid step from the state
        ``src``:

        - BEFORE_BULK: a node the bulk streams (MOVING_FLUID) gets its membrane links'
          populations where its pull reads them (:meth:`_links_across`); in place, a node with
          fixed links gets them and its fixed links' in ``row_in`` (:meth:`_moving_links`);
        - AFTER_BULK: a node with fixed links (MOVING_BOUNDARY) is streamed and collided into
          ``dst`` (:meth:`_moving_node`).

        On the CPU one thread takes each cell's block of rows, so the momentum of the links
        into that cell is added without atomics (:meth:`_pass_on`); on a GPU a thread a row."""
        half = ti.static(self.rows_per_cell // 2)
        if ti.static(not runtime.info().is_gpu):
            parts = ti.static(runtime.parallel_parts(self.n_cells, self.serial))
            ti.loop_config(serialize=self.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, self.n_cells)
                for c in range(lo, hi):
                    for side in range(2):
                        r0 = c * self.rows_per_cell + side * half
                        for r in range(r0, r0 + ti.min(self.cell_rows[c, side], half)):
                            self._row_stage(src, dst, r, stage)
        else:
            for c, k in ti.ndrange(self.n_cells, self.rows_per_cell):
                side = k // half
                if k - side * half < self.cell_rows[c, side]:
                    self._row_stage(src, dst, c * self.rows_per_cell + k, stage)

    @ti.func
    def _row_stage(self, src: ti.template(), dst: ti.template(), r, stage: ti.template()):
        x, y = self.row_xy[r][0], self.row_xy[r][1]
        flag = self.fluid.flag[x, y]
        if ti.static(stage == BEFORE_BULK):
            if flag == MOVING_FLUID:
                self._links_across(src, r, x, y)
            elif ti.static(self.fluid.in_place):
                if flag == MOVING_BOUNDARY:
                    self._moving_links(src, r, x, y)
        else:
            if flag == MOVING_BOUNDARY:
                self._moving_node(src, dst, x, y)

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
        rest = w * self.ref_rho[c]
        fx = (-ex - uw[0]) * (here[o] - rest) - (ex - uw[0]) * (value - rest)
        fy = (-ey - uw[1]) * (here[o] - rest) - (ey - uw[1]) * (value - rest)
        self._pass_on(r, c, ends, self.row_t[r, d], ti.Vector([fx, fy]), here.sum())
        return value

    @ti.func
    def _pass_on(self, r, c, ends, t, force, rho):
        """A link of row r gives ``force`` (lattice units) to cell c's segment ``ends`` at t
        (weights 1 - t and t), and counts the density rho of its node towards c's reference
        density. On the CPU a cell's rows are one thread's (:meth:`each_row`): the links of a
        row in c's own block add plainly (a float atomic is a compare-and-swap loop: with them,
        the pass over the rows took twice as long, 1.25 against 0.60 ms with 128 cells at 512 x
        128, f32, one thread), those of a row in another cell's block add atomically into
        ``cross_force`` and ``cross_ref``, which the cell pass adds in. On a GPU every link adds
        atomically."""
        rho64 = ti.cast(rho, ti.f64)
        if ti.static(not runtime.info().is_gpu):
            if r // self.rows_per_cell == c:
                a, b = ends[0], ends[1]
                self.link_force[a] = self.link_force[a] + (1.0 - t) * force
                self.link_force[b] = self.link_force[b] + t * force
                self.ref_sum[c] = self.ref_sum[c] + rho64
                self.ref_links[c] = self.ref_links[c] + 1.0
            else:
                self._give(self.cross_force, ends[0], ends[1], t, force)
                ti.atomic_add(self.cross_ref[c, 0], rho64)
                ti.atomic_add(self.cross_ref[c, 1], 1.0)
        else:
            self._give(self.link_force, ends[0], ends[1], t, force)
            ti.atomic_add(self.ref_sum[c], rho64)
            ti.atomic_add(self.ref_links[c], 1.0)

    @ti.func
    def take_reference_density(self, c):
        """Cell c's interior reference density takes up the mean density at its membrane links
        in the last fluid step (unchanged if it had none): at once, or, with
        ``reference_relaxation_steps`` n > 0, relaxing towards it as exp(-1/n) a step, so that
        it follows the surroundings' slow pressure but not their sound (docs/coupling.md)."""
        total = self.ref_sum[c] + self.cross_ref[c, 0]
        links = self.ref_links[c] + self.cross_ref[c, 1]
        if links > 0:
            mean = total / links
            keep = ti.cast(self.scales[REF_KEEP], ti.f64)
            if keep > 0.0:
                mean = keep * ti.cast(self.ref_rho[c], ti.f64) + (1.0 - keep) * mean
            self.ref_rho[c] = ti.cast(mean, self.ref_rho.dtype)
        self.ref_sum[c] = 0.0
        self.ref_links[c] = 0.0
        self.cross_ref[c, 0] = 0.0
        self.cross_ref[c, 1] = 0.0

    @ti.func
    def used_force(self, i):
        """The momentum-exchange force particle i takes up this step (lattice units): its
        transfer force plus its link force averaged over this step and the last.

        A film one node thin between a membrane and a wall carries a mode that flips sign every
        step (populations bounce between the two in a two-step round trip); its force on the
        cell is several times the mean force (measured in the impact scene: 2e-11 N against a
        mean of 5e-12 N) and shook the cell by about its own speed. The two-step average removes
        that mode exactly and delays the rest by half a step."""
        return 0.5 * (self._link_force_of(i) + self.prev_link_force[i]) + self.transfer_force[i]

    @ti.func
    def _link_force_of(self, i):
        """Particle i's momentum from the membrane links in the last fluid step."""
        return self.link_force[i] + self.cross_force[i]

    @ti.func
    def take_forces(self, p0, p1):
        """Move the link and transfer forces of particles p0..p1-1 to ``last_*`` (for
        reporting) and clear them for the next step."""
        for i in range(p0, p1):
            self.last_used_force[i] = self.used_force(i)
            link = self._link_force_of(i)
            self.prev_link_force[i] = link
            self.last_link_force[i] = link
            self.last_transfer_force[i] = self.transfer_force[i]
            self.link_force[i] = ti.Vector([0.0, 0.0])
            self.cross_force[i] = ti.Vector([0.0, 0.0])
            self.transfer_force[i] = ti.Vector([0.0, 0.0])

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
