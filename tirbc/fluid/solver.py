"""D2Q9 BGK fluid solver: fields, the fused stream-collide step and a plain reference step.

State: two population buffers of shape (nx, ny) x 9 (ping-pong), each holding *post-collision*
populations; both are one field of shape (2, nx, ny) (:mod:`tirbc.fluid.buffers`), so that a
kernel takes the buffer it reads as a run-time index and compiles once, not once per order. A step pulls f_i(x) = f*_i(x - e_i) from the current buffer (or, for links that cross a
wall, applies the link's rule to values of the current buffer), collides with Guo forcing, and
writes the next buffer; then the prescribed inlet/outlet nodes are set from their inward neighbour.
Because every rule reads only the current buffer and writes only the next, the order in which nodes
are visited does not matter.

``step()`` runs the fused path: one kernel launch whose passes are the bulk fluid nodes (row by row,
the x loop innermost and free of special cases, so that it compiles to SIMD code), the boundary-node
list and the prescribed nodes. ``step_reference()`` runs the same physics as separate stages
(stream, boundary rules, collide, prescribed) that tests compare with the fused path.

The macroscopic fields ``rho`` and ``vel`` are not written by the step (storing them would add a
third of the memory traffic and keep LLVM from vectorising the bulk loop): they are computed from
the current populations when asked for (:meth:`density`, :meth:`velocity`, the health check) and
inside kernels by :meth:`node_moments`. For populations after a collision with Guo forcing, the
momentum is rho u + F/2, so u = (sum f e - F/2)/rho, the velocity of the step that produced them.

Forces and torques on each obstacle (and on each domain side) come from momentum exchange on its
links, in the Galilean-invariant form of Wen et al. (2014).
"""

import dataclasses

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.fieldcopy import write_fields
from tirbc.fluid.buffers import Populations
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.diagnostics import DivergenceError, run_checked
from tirbc.fluid.in_place import InPlaceStep
from tirbc.fluid.kernels import (
    EX,
    EY,
    OP,
    WT,
    bgk_guo,
    bouzidi_linear,
    bouzidi_quadratic,
    density,
    momentum,
    pulled,
)
from tirbc.fluid.measures import FluidMeasures
from tirbc.fluid.prescribed import PrescribedNodes
from tirbc.fluid.rasterize import (
    BOUNCE,
    BOUNDARY,
    EXTRAPOLATE,
    FLUID,
    LINEAR,
    MOVING_FLUID,
    PRESCRIBED,
    PULL,
    QUADRATIC,
    rasterize,
)
from tirbc.fluid.staged import StagedStep
from tirbc.fluid.state import FluidState
from tirbc.launch import launcher
from tirbc.oriented import data_oriented

RHO0 = 1.0
"""Reference density of the moving-wall term 2 w_i rho0 (e_i . u_w)/cs^2 (Ladd 1994). A constant rho0,
not the local density, keeps a closed moving lid exactly mass-neutral (the corner links' terms cancel).
"""


@data_oriented
class FluidSolver(FluidState, StagedStep, FluidMeasures, InPlaceStep, PrescribedNodes):
    """A D2Q9 BGK fluid on an nx x ny lattice (lattice units throughout).

    Args:
        config: the :class:`~tirbc.fluid.config.FluidConfig`; checked when it was built.

    Attributes:
        f: the population buffers, ``ti.Vector.field(9)`` stored as a structure of arrays with x
            fastest: with ``streaming="pull"`` of shape (2, nx, ny) (``f[cur, x, y]`` is node
            (x, y) of the current buffer), in place of shape (1, nx, ny), in the order of
            :mod:`tirbc.fluid.buffers` (:meth:`populations` gives them in node order).
        cur: the index (0 or 1) of the current buffer; in place, the parity of the state.
        in_place: one array streamed in place (``config.streaming == "aa"``).
        relaxation: omega = 1/tau, a 0-d field read by the kernels at run time
            (:meth:`set_tau`).
        rho: density, shape (nx, ny), as of step ``moments_time`` (:meth:`density` and
            :meth:`refresh_moments` bring it up to date).
        vel: velocity, ``ti.Vector.field(2)`` of shape (nx, ny), likewise.
        flag: node type (FLUID, BOUNDARY, SOLID, PRESCRIBED of :mod:`tirbc.fluid.rasterize`).
        force_density: per-node force density (nx, ny) x 2, when ``config.force_field``.
        time: steps taken.
        serial: run the step's loops on one thread (small lattices, :func:`tirbc.runtime.serial_below`).
        row_loops: the bulk loop by rows with an inner x loop (CPU), else a thread per node (GPU).
        all_fluid: every node is FLUID, so the bulk loop tests no flag (a moving body clears it).
        These three are read when the kernels compile, at the first step.
    """

    RUN_STATE = ("cur", "time", "moments_time")
    """The plain attributes a checkpoint holds beside the Taichi fields (the run's counters and
    what changes as it runs; never a switch the kernels compile with)."""
    STATE_VERSION = 2
    STATE_FIELDS = tuple(
        "b_code b_index b_owner b_q b_uw b_xy body_force f flag force_density inlet_scale "
        "owner_force owner_ref owner_torque p_kind p_nb p_normal p_rho p_u p_xy relaxation rho "
        "vel".split()
    )
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = ("_health", "_health_speed2", "_sums", "b_in", "p_prev")
    """Fields a checkpoint leaves out: scratch, or constants made again at construction."""

    def __init__(self, config: FluidConfig):
        if not runtime.is_started():
            raise RuntimeError(
                "Taichi is not started: call tirbc.runtime.init(...) before FluidSolver"
            )
        self.config = config
        self.nx, self.ny = config.nx, config.ny
        self.serial = runtime.serial_below(self.nx * self.ny)
        self.row_loops = not runtime.info().is_gpu  # GPUs want a thread per node, not per row
        self.in_place = config.streaming == "aa"
        self.raster = rasterize(config)
        r = self.raster
        # with every node FLUID (and no moving body to change that) the bulk loop skips the flag
        # test: 8% of the step at 2048^2 in f32
        self.all_fluid = bool((self.raster.flag == FLUID).all())
        self.with_force = (
            config.forced or config.force_field or any(v != 0 for v in config.body_force)
        )
        self.has_field = bool(config.force_field)
        # the link rules this raster uses: kernels compile only those
        self.rules = frozenset(int(c) for c in np.unique(r.b_code)) if r.n_boundary else frozenset()
        self.n_boundary, self.n_prescribed = r.n_boundary, r.n_prescribed
        self.n_owners = r.n_owners
        self._allocate()
        self.relaxation[None] = 1.0 / config.tau
        self.body_force[None] = config.body_force
        self.inlet_scale[None] = 1.0
        self._write_raster(r, config)
        self.cur = 0
        self.time = 0
        self.moments_time = 0  # the step at which rho and vel were last brought up to date
        self._launch_step = launcher(self, "_fused_step")
        self.initialize()

    def _allocate(self) -> None:
        """Declare every Taichi field (before any is written)."""
        real = runtime.real()
        shape = (self.nx, self.ny)
        r = self.raster
        # Every field is declared before any is written: a write launches a kernel, and fields
        # declared after it go into a new SNode tree, of which Taichi's LLVM backends allow 512
        # per process.
        # structure of arrays, x fastest: the bulk loop's inner x loop then reads and writes
        # nine contiguous rows, which LLVM turns into SIMD code (docs/performance.md)
        soa = {"order": "ji", "layout": ti.Layout.SOA}
        self.buffers = Populations(self.nx, self.ny, real, buffers=1 if self.in_place else 2)
        self.f = self.buffers.field
        self.relaxation = ti.field(real, shape=())
        self.rho = ti.field(real, shape=shape, order="ji")
        self.vel = ti.Vector.field(2, real, shape=shape, **soa)
        self.flag = ti.field(ti.i32, shape=shape, order="ji")
        self.body_force = ti.Vector.field(2, real, shape=())
        self.force_density = ti.Vector.field(2, real, shape=shape if self.has_field else (1, 1))

        nb, npres = max(r.n_boundary, 1), max(r.n_prescribed, 1)
        self.b_xy = ti.Vector.field(2, ti.i32, shape=nb)
        self.b_code = ti.field(ti.i32, shape=(nb, 9))
        self.b_q = ti.field(real, shape=(nb, 9))
        self.b_uw = ti.Vector.field(2, real, shape=(nb, 9))
        self.b_owner = ti.field(ti.i32, shape=(nb, 9))
        # in place: each wall link's incoming population, found before the step overwrites the
        # values its rule reads
        self.b_in = ti.field(real, shape=(nb, 9) if self.in_place else (1, 1))
        self.b_index = ti.field(ti.i32, shape=shape)  # row of a node in the boundary list, or -1
        self.p_xy = ti.Vector.field(2, ti.i32, shape=npres)
        self.p_nb = ti.Vector.field(2, ti.i32, shape=npres)
        self.p_normal = ti.Vector.field(2, ti.i32, shape=npres)
        self.p_kind = ti.field(ti.i32, shape=npres)
        self.p_u = ti.Vector.field(2, real, shape=npres)
        self.p_rho = ti.field(real, shape=npres)
        # in place: a prescribed node's populations before the step (the convective outlet's
        # own previous values)
        self.p_prev = ti.Vector.field(9, real, shape=npres if self.in_place else 1)
        self.inlet_scale = ti.field(real, shape=())
        self.owner_force = ti.Vector.field(2, real, shape=self.n_owners)
        self.owner_torque = ti.field(real, shape=self.n_owners)
        self.owner_ref = ti.Vector.field(2, real, shape=self.n_owners)
        self._health = ti.field(ti.i32, shape=2)  # count of bad nodes, first bad node (x * ny + y)
        self._health_speed2 = ti.field(ti.f64, shape=())  # largest |u|^2 at the check
        self._sums = ti.field(ti.f64, shape=5)  # mass, momentum x, y, max |u|^2, nodes

    def _write_raster(self, r, config: FluidConfig) -> None:
        """Write the raster ``r`` (flags, boundary and prescribed lists, obstacles' reference
        points) into the fields."""
        reals = runtime.numpy_real()
        shape = (self.nx, self.ny)
        # the raster, written once: one copy kernel per element type (tirbc.fieldcopy)
        index = np.full(shape, -1, dtype=np.int32)
        once = [(self.flag, r.flag.astype(np.int32))]
        if r.n_boundary:
            index[r.b_xy[:, 0], r.b_xy[:, 1]] = np.arange(r.n_boundary, dtype=np.int32)
            once += [
                (self.b_xy, r.b_xy.astype(np.int32)),
                (self.b_code, r.b_code.astype(np.int32)),
                (self.b_q, r.b_q.astype(reals)),
                (self.b_uw, r.b_uw.astype(reals)),
                (self.b_owner, r.b_owner.astype(np.int32)),
            ]
        once.append((self.b_index, index))
        if r.n_prescribed:
            once += [
                (self.p_xy, r.p_xy.astype(np.int32)),
                (self.p_nb, r.p_nb.astype(np.int32)),
                (self.p_normal, r.p_normal.astype(np.int32)),
                (self.p_kind, r.p_kind.astype(np.int32)),
                (self.p_u, r.p_u.astype(reals)),
                (self.p_rho, r.p_rho.astype(reals)),
            ]
        refs = np.zeros((self.n_owners, 2))
        for k, obstacle in enumerate(config.obstacles()):
            refs[k] = obstacle.shape.reference_point()
        once.append((self.owner_ref, refs.astype(reals)))
        write_fields(once)

    def set_tau(self, tau: float) -> None:
        """Change the relaxation time tau (lattice units, > 1/2) from the next step on; the
        kernels read omega = 1/tau at run time, so nothing compiles again. The config is checked
        again at the new tau (its Mach and stability limits, at its own body force). This changes
        the viscosity in lattice units: under a coupled :class:`~tirbc.simulation.Simulation`,
        whose units and cells were scaled for one tau, it is a change of the physics, not of the
        numerics. A checkpoint keeps omega, not ``config.tau``."""
        self.config = dataclasses.replace(self.config, tau=float(tau))
        self.relaxation[None] = 1.0 / self.config.tau

    def set_body_force(self, fx: float, fy: float) -> None:
        if not self.with_force:
            raise ValueError(
                "set_body_force: this solver was built without forcing; give a nonzero "
                "body_force, forced=True or force_field=True in FluidConfig"
            )
        self.body_force[None] = (float(fx), float(fy))

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps with the fused stream-collide path."""
        launch = self._launch_step
        for _ in range(n):
            launch(self.cur)
            self.cur = 1 - self.cur
            self.time += 1

    def swap(self) -> None:
        """Make the next buffer current and count the step (after a step run stage by stage)."""
        self.cur = 1 - self.cur
        self.time += 1

    def run(self, steps: int, check_every: int = 100, callback=None) -> None:
        """Advance ``steps`` steps, checking health every ``check_every`` steps.

        Args:
            callback: called as ``callback(solver)`` after each check (for output, progress).

        Raises:
            DivergenceError: populations became NaN or a density non-positive.
        """
        run_checked(self, steps, check_every, callback)

    # ------------------------------------------------------------------ kernels
    # The step's parts without a leading underscore (wrap_node, clear_owner_forces,
    # collide_store, incoming, bulk_rows, boundary_nodes, prescribed_nodes) are public: the
    # moving boundary (tirbc.coupling.membrane) builds its fused step from them, so each link rule
    # and the bulk update are written once.
    @ti.func
    def wrap_node(self, x, y):
        return (x + self.nx) % self.nx, (y + self.ny) % self.ny

    @ti.func
    def clear_owner_forces(self):
        ti.loop_config(serialize=True)  # a handful of entries: a parallel loop costs more
        for j in range(self.n_owners):
            self.owner_force[j] = ti.Vector([0.0, 0.0])
            self.owner_torque[j] = 0.0

    @ti.func
    def _node_force(self, x, y):
        return self._node_force_with(self._body_force(), x, y)

    @ti.func
    def _node_force_with(self, g, x, y):
        """The force (fx, fy) at node (x, y) given the body force g (read by the caller)."""
        fx, fy = g[0], g[1]
        if ti.static(self.has_field):
            fx += self.force_density[x, y][0]
            fy += self.force_density[x, y][1]
        return fx, fy

    @ti.func
    def collide_store(self, dst: ti.template(), x, y, f):
        fx, fy = self._node_force(x, y)
        out, _, _, _ = bgk_guo(f, fx, fy, self.relaxation[None], self.with_force)
        self.put(dst, x, y, out)

    @ti.func
    def _body_force(self):
        """The uniform body force (fx, fy), zero without forcing."""
        g = ti.Vector([0.0, 0.0])
        if ti.static(self.with_force):
            g = self.body_force[None]
        return g

    @ti.func
    def node_moments(self, src: ti.template(), x, y):
        """Density and velocity (rho, ux, uy) of node (x, y) from its populations in ``src``
        (post-collision: u = (sum f e - F/2)/rho; at a prescribed node, whose populations are
        set rather than collided, u = sum f e / rho)."""
        f = src[x, y]
        rho = density(f)
        m = momentum(f)
        if ti.static(self.with_force):
            if self.flag[x, y] != PRESCRIBED:
                fx, fy = self._node_force(x, y)
                m -= 0.5 * ti.Vector([fx, fy])
        return rho, m[0] / rho, m[1] / rho

    @ti.func
    def incoming(self, src: ti.template(), k, x, y, i: ti.template()):
        """Population i arriving at boundary node k = (x, y), by the link's rule."""
        code = self.b_code[k, i]
        o = ti.static(OP[i])
        value = 0.0
        if code == PULL:
            sx, sy = self.wrap_node(x - EX[i], y - EY[i])
            value = src[sx, sy, i]
        elif ti.static(EXTRAPOLATE in self.rules) and code == EXTRAPOLATE:
            # zero-gradient outlet: take what the next node inward receives in this direction
            sx, sy = x - EX[i], y - EY[i]
            ix = 1 if sx < 0 else (-1 if sx >= self.nx else 0)  # inward normal of the outlet
            iy = 1 if sy < 0 else (-1 if sy >= self.ny else 0)
            sx, sy = self.wrap_node(sx + ix, sy + iy)
            value = src[sx, sy, i]
        else:
            # each population read on its own: in place, a node's 9 cost 17 loads
            out_here = src[x, y, o]
            uw = self.b_uw[k, i]
            q = self.b_q[k, i]
            wall = 6.0 * WT[i] * RHO0 * (EX[i] * uw[0] + EY[i] * uw[1])
            value = out_here + wall  # BOUNCE
            if ti.static(LINEAR in self.rules or QUADRATIC in self.rules):
                if code != BOUNCE:
                    x1, y1 = self.wrap_node(x + EX[i], y + EY[i])
                    out_behind, in_here = src[x1, y1, o], src[x, y, i]
                    if ti.static(LINEAR in self.rules):
                        if code == LINEAR:
                            value = bouzidi_linear(q, out_here, out_behind, in_here, wall)
                    if ti.static(QUADRATIC in self.rules):
                        if code == QUADRATIC:
                            x2, y2 = self.wrap_node(x + 2 * EX[i], y + 2 * EY[i])
                            value = bouzidi_quadratic(
                                q,
                                out_here,
                                out_behind,
                                src[x2, y2, o],
                                in_here,
                                src[x1, y1, i],
                                wall,
                            )
            owner = self.b_owner[k, i]
            if owner >= 0:
                # momentum given to the wall: (e_o - u_w) f_o - (e_i - u_w) f_i, e_o = -e_i
                fxw = (-EX[i] - uw[0]) * out_here - (EX[i] - uw[0]) * value
                fyw = (-EY[i] - uw[1]) * out_here - (EY[i] - uw[1]) * value
                ti.atomic_add(self.owner_force[owner], ti.Vector([fxw, fyw]))
                rx = x - q * EX[i] - self.owner_ref[owner][0]
                ry = y - q * EY[i] - self.owner_ref[owner][1]
                ti.atomic_add(self.owner_torque[owner], rx * fyw - ry * fxw)
        return value

    @ti.func
    def _bulk_node(self, src: ti.template(), dst: ti.template(), x, y, xm, xp, ym, yp, g, omega):
        """Pull, collide and store fluid node (x, y), whose neighbours' columns are xm, xp and
        rows ym, yp (wrapped by the caller); g is the body force and omega the relaxation rate,
        read once by the caller: a field read inside the row loop, which the stores might alias,
        keeps it scalar."""
        f = ti.Vector([0.0] * 9)
        for i in ti.static(range(9)):
            f[i] = pulled(src, i, x, y, xm, xp, ym, yp)
        fx, fy = self._node_force_with(g, x, y)
        out, _, _, _ = bgk_guo(f, fx, fy, omega, self.with_force)
        dst[x, y] = out

    @ti.func
    def _bulk_blend(self, src: ti.template(), dst: ti.template(), x, y, xm, xp, ym, yp, g, omega):
        """:meth:`_bulk_node` for a lattice with other nodes than FLUID ones, without a branch:
        every node of the row is computed and a node that is not FLUID keeps what ``dst`` holds.
        Both buffers are one field, so LLVM cannot tell that the stores to ``dst`` miss the loads
        from ``src``, and a store under a branch kept the row loop scalar. A step of the channel's
        80 x 24 lattice (f32, one thread): 57 µs with two fields and the branch, 108 µs with one
        field and the branch, 65 µs with one field and this (docs/performance.md)."""
        f = ti.Vector([0.0] * 9)
        for i in ti.static(range(9)):
            f[i] = pulled(src, i, x, y, xm, xp, ym, yp)
        fx, fy = self._node_force_with(g, x, y)
        out, _, _, _ = bgk_guo(f, fx, fy, omega, self.with_force)
        keep = dst[x, y]
        dst[x, y] = ti.select(self._is_fluid(x, y), out, keep)

    @ti.func
    def _is_fluid(self, x, y):
        """Whether the bulk streams and collides node (x, y): FLUID, or MOVING_FLUID (next to a
        moving body, whose pass put the populations it brings where the pull reads them)."""
        result = True
        if ti.static(not self.all_fluid):
            flag = self.flag[x, y]
            result = (flag == FLUID) | (flag == MOVING_FLUID)
        return result

    def row_parts(self) -> int:
        """Iterations of the parallel loop over the rows (:func:`tirbc.runtime.parallel_parts`):
        each takes the rows from ``part * ny // parts`` up to the next part's."""
        return runtime.parallel_parts(self.ny, self.serial)

    @ti.func
    def bulk_rows(self, src: ti.template(), dst: ti.template()):
        """Pull, collide and store every FLUID node. On the CPU a row per iteration of the
        parallel loop: the inner loop over the row's interior needs no wrapping (its two end nodes
        wrap) and compiles to SIMD code. On a GPU a thread per node."""
        nx, ny = ti.static(self.nx, self.ny)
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
                    if self._is_fluid(0, y):
                        self._bulk_node(src, dst, 0, y, nx - 1, 1 % nx, ym, yp, g, omega)
                    for x in range(1, nx - 1):
                        if ti.static(self.all_fluid):
                            self._bulk_node(src, dst, x, y, x - 1, x + 1, ym, yp, g, omega)
                        else:
                            self._bulk_blend(src, dst, x, y, x - 1, x + 1, ym, yp, g, omega)
                    if ti.static(nx > 1):
                        if self._is_fluid(nx - 1, y):
                            self._bulk_node(src, dst, nx - 1, y, nx - 2, 0, ym, yp, g, omega)
        else:
            for x, y in ti.ndrange(nx, ny):
                if self._is_fluid(x, y):
                    xm, xp = (x + nx - 1) % nx, (x + 1) % nx
                    ym, yp = (y + ny - 1) % ny, (y + 1) % ny
                    self._bulk_node(
                        src, dst, x, y, xm, xp, ym, yp, self._body_force(), self.relaxation[None]
                    )

    @ti.kernel
    def _fused_step(self, s: ti.i32):
        src, dst = ti.static(self.buffers.pair(s))
        self.clear_owner_forces()
        if ti.static(self.in_place):
            self.before_in_place(src)
            self.in_place_rows(s)
        else:
            self.bulk_rows(src, dst)
        if ti.static(self.n_boundary > 0):
            self.boundary_nodes(src, dst, False)
        if ti.static(self.n_prescribed > 0):
            self.prescribed_nodes(src, dst)

    @ti.func
    def boundary_nodes(self, src: ti.template(), dst: ti.template(), skip_taken: ti.template()):
        """Stream and collide the boundary-node list; with ``skip_taken``, leave out the nodes a
        moving body has taken over this step (their flag is no longer BOUNDARY)."""
        ti.loop_config(serialize=self.serial)
        for k in range(self.n_boundary):
            x, y = self.b_xy[k][0], self.b_xy[k][1]
            if ti.static(skip_taken):
                if self.flag[x, y] != BOUNDARY:
                    continue
            f = ti.Vector([0.0] * 9)
            for i in ti.static(range(9)):
                if ti.static(self.in_place):
                    # the pulled links from the state before; the others found before the bulk
                    if self.b_code[k, i] == PULL:
                        sx, sy = self.wrap_node(x - EX[i], y - EY[i])
                        f[i] = src[sx, sy, i]
                    else:
                        f[i] = self.b_in[k, i]
                else:
                    f[i] = self.incoming(src, k, x, y, i)
            self.collide_store(dst, x, y, f)


__all__ = ["FluidSolver", "DivergenceError"]
