"""Taichi state and kernels of one or several red cells: Kelvin–Voigt links, Stokes drag and the
two integrators.

Units: SI throughout (m, s, kg, N); the paper-unit (Ks, Av) were converted when the networks were
built (:mod:`tirbc.cell.params`). Use f64 (``tirbc.runtime.init(precision="f64")``) whenever a
step's displacement is below ~1e-7 of the coordinates, or f32 round-off swallows the motion.

Layout (several cells in one model): particles and links are flat arrays; cell c owns particles
``particle_start[c] .. particle_start[c+1]-1`` (its membrane ring first, ``membrane_count[c]`` of
them, counter-clockwise, then its cytosol particles) and links
``link_start[c] .. link_start[c+1]-1``, whose ``link_ends`` are global particle indices.

A cell's particles and links are one thread's (every kernel loops over cells), so the per-cell
functions add to fields by plain loads and stores (``x[i] = x[i] + v``): Taichi compiles ``+=`` on
a field in a parallel loop to an atomic, a compare-and-swap loop for a float, and the cell model
took four times as long with them (0.56–0.61 against 0.14 ms a step for 128 cells at 20 nodes
a diameter, f32, one thread).

Coupling contract: before each :meth:`CellModel.step`, fill ``fluid_velocity`` with the fluid
velocity at ``drag_point`` (membrane particles: ``offset`` along the outward normal; other
particles: their position) and, if needed, ``external_force``. After the step, ``drag_force``
holds the Stokes force the fluid exerted on each particle over the step (apply its opposite to the
fluid), ``velocity`` the particle velocities and ``position`` the new positions.

One step, of length dt:

Shape terms (off in the seed's network): a bending energy Σ ½ k_i (θ_i − θ0_i)² on the ring's
turning angles and an area energy ½ k_A (A − A0)² (:mod:`tirbc.cell.reference`); their forces are
taken at x_n with the springs, "F_spring" below.

overdamped (massless particles)
    1. link spring forces Ks ε ê at x_n;
    2. solve, per cell, (Γ + C(x_n) + R) v = Γ u + F_spring + F_ext for v_n (conjugate
       gradients, Jacobi preconditioned; :mod:`tirbc.cell.velocity_solve`); Γ: drag 3πη d_p of
       membrane particles (cytosol: none); C: the dampers Av/L0 ê êᵀ, so each damper acts at the
       strain rate of the solved velocities; R: the resistances force terms add (a lubrication
       film), none by default;
    3. x_{n+1} = x_n + dt v_n.
inertial (symplectic Euler)
    1. link forces Ks ε + Av dε/dt at (x_n, v_n), the rate exact or by finite difference;
    2. v_{n+1} = (v_n + dt/m (F_link + F_ext + γ u)) / (1 + dt γ/m)  (drag implicit);
    3. x_{n+1} = x_n + dt v_{n+1}.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.cell import laws
from tirbc.cell.laws import kelvin_voigt_force, link_frame
from tirbc.cell.model_host import CellHostSide
from tirbc.cell.network import Network, Placement, cell_network, flatten
from tirbc.cell.params import CellParams, Dynamics, Integrator, StrainRate
from tirbc.cell.stability import check_time_step
from tirbc.cell.velocity_solve import ResistanceSolve
from tirbc.fieldcopy import write_fields
from tirbc.oriented import data_oriented

CG_RELATIVE_TOLERANCE = {"f64": 1e-12, "f32": 1e-6}
"""Stop the velocity solve when the preconditioned residual norm is this fraction of the right-hand
side's (near round-off of each precision)."""


@dataclass(frozen=True)
class CellSlices:
    """Where one cell lies in the flat arrays (numpy slices)."""

    particles: slice
    membrane: slice
    links: slice


@data_oriented
class CellModel(CellHostSide, ResistanceSolve):
    """Particles and links of one or more bodies (usually red cells), stepped together.

    Args:
        networks: the bodies, e.g. from :func:`tirbc.cell.network.cell_network`.
        dynamics: time step, integrator, strain-rate kind.
        check_stability: refuse (ValueError) a time step beyond the integrator's stability limit
            (:mod:`tirbc.cell.stability`) before any step is taken. Switch off only to demonstrate
            the limit.

    Taichi fields (all ``runtime.real()``; vectors have 2 components; n particles, m links):
        position, velocity, link_force, external_force, fluid_velocity, drag_point, drag_force: (n,)
        drag, mass: (n,); is_membrane: (n,) i32; cell_of: (n,) i32
        link_ends: (m,) i32 pairs; rest_length, ks, av, strain, strain_prev: (m,)
        particle_start, link_start: (n_cells + 1,) i32; membrane_count: (n_cells,) i32
        cg_iterations: (n_cells,) i32, cg_residual: (n_cells,) (last overdamped solve)
        resistance: (n,) 2x2 [N s/m], force terms' implicit resistances (``has_resistance``)
        bend_k, rest_angle: (n,) bending stiffness [J/rad²] and rest turning angle (0 off the
            ring); area_k [N/m³], rest_area [m²]: (n_cells,) (shape terms; only when a network
            has them, ``has_shape_terms``)
    """

    RUN_STATE = ("steps", "time_s", "stiffness_scale", "size_scale")
    """The plain attributes a checkpoint holds beside the Taichi fields (the run's counters and
    what changes as it runs; never a switch the kernels compile with)."""
    STATE_VERSION = 2
    STATE_FIELDS = tuple(
        "area_k av bend_k cell_of cg_ap cg_iterations cg_p cg_r cg_residual drag drag_force "
        "drag_point external_force fluid_velocity held held_velocity is_membrane ks "
        "link_direction link_ends link_force link_start mass max_strain membrane_count "
        "particle_start position precond rest_angle rest_area rest_length ring_link ring_next "
        "ring_prev sample_offset strain strain_prev time_step velocity".split()
    )
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = ("resistance",)
    """Fields made again before each solve (the force terms' resistances), not saved."""

    def __init__(
        self,
        networks: Sequence[Network],
        dynamics: Dynamics,
        check_stability: bool = True,
    ):
        if not runtime.is_started():
            raise RuntimeError(
                "Taichi is not started: call tirbc.runtime.init(...) before CellModel"
            )
        networks = tuple(networks)
        if not networks:
            raise ValueError("networks is empty: a model needs at least one body")
        if check_stability:
            check_time_step(networks, dynamics)
        self.networks = networks
        self.dynamics = dynamics
        self.overdamped = dynamics.integrator is Integrator.OVERDAMPED
        self.exact_rate = dynamics.strain_rate is StrainRate.EXACT
        self.has_shape_terms = any(net.has_shape_terms for net in networks)
        self.has_resistance = False  # force terms' implicit resistances (use_resistance)
        self.time_s = 0.0
        self.steps = 0
        self.stiffness_scale = (
            1.0  # of every link's Ks, against the networks' (set_stiffness_scale)
        )
        self.size_scale = 1.0  # of every rest shape, against the networks' (set_size_scale)

        lay = flatten(networks)
        self.layout = lay
        self.ring_law = lay.ring_law
        self._law_code = lay.ring_law.code
        self.n_cells, self.n_particles, self.n_links = lay.n_cells, lay.n_particles, lay.n_links
        self.slices = tuple(
            CellSlices(
                slice(int(lay.particle_start[c]), int(lay.particle_start[c + 1])),
                slice(
                    int(lay.particle_start[c]),
                    int(lay.particle_start[c] + lay.membrane_count[c]),
                ),
                slice(int(lay.link_start[c]), int(lay.link_start[c + 1])),
            )
            for c in range(lay.n_cells)
        )
        diag = self._preconditioner(lay)
        self._np_real = runtime.numpy_real()
        self._tolerance = CG_RELATIVE_TOLERANCE[runtime.info().precision]
        self._cg_max_iter = int(8 * np.diff(lay.particle_start).max() + 50)
        self._allocate(lay)
        self._write_layout(lay, diag)
        self.drag_n_s_m = lay.drag_n_s_m.astype(float)  # (n,) the drag now in ``drag`` [N s/m]
        self.record_strains()
        self.locate_drag_points()

    def _allocate(self, lay) -> None:
        """Declare every Taichi field (the class docstring lists them)."""
        real = runtime.real()
        n, m, cells = self.n_particles, self.n_links, self.n_cells

        def vec(size, dtype=real):
            return ti.Vector.field(2, dtype, shape=size)

        # particles
        self.position = vec(n)
        self.velocity = vec(n)
        self.link_force = vec(n)
        self.external_force = vec(n)
        self.fluid_velocity = vec(n)
        self.drag_point = vec(n)
        self.drag_force = vec(n)
        self.drag = ti.field(real, shape=n)
        self.mass = ti.field(real, shape=n)
        self.sample_offset = ti.field(real, shape=n)
        self.precond = ti.field(real, shape=n)
        self.is_membrane = ti.field(ti.i32, shape=n)
        self.cell_of = ti.field(ti.i32, shape=n)
        self.ring_prev = ti.field(ti.i32, shape=n)
        self.ring_next = ti.field(ti.i32, shape=n)
        self.cg_r, self.cg_p, self.cg_ap = vec(n), vec(n), vec(n)
        self.resistance = ti.Matrix.field(2, 2, real, shape=n)
        # links
        self.link_ends = vec(m, ti.i32)
        self.rest_length = ti.field(real, shape=m)
        self.ks = ti.field(real, shape=m)
        self.av = ti.field(real, shape=m)
        self.strain = ti.field(real, shape=m)
        self.strain_prev = ti.field(real, shape=m)
        self.link_direction = vec(m)
        self.ring_link = ti.field(ti.i32, shape=m)
        self.max_strain = ti.field(real, shape=())
        self.max_strain[None] = lay.max_strain if math.isfinite(lay.max_strain) else 0.0
        # cells
        self.particle_start = ti.field(ti.i32, shape=cells + 1)
        self.link_start = ti.field(ti.i32, shape=cells + 1)
        self.membrane_count = ti.field(ti.i32, shape=cells)
        self.cg_iterations = ti.field(ti.i32, shape=cells)
        self.held = ti.field(ti.i32, shape=cells)
        self.held_velocity = vec(cells)
        self.cg_residual = ti.field(real, shape=cells)
        self.time_step = ti.field(real, shape=())
        self.time_step[None] = self.dynamics.dt_s
        shape_size = (n, cells) if self.has_shape_terms else (1, 1)
        self.bend_k = ti.field(real, shape=shape_size[0])
        self.rest_angle = ti.field(real, shape=shape_size[0])
        self.area_k = ti.field(real, shape=shape_size[1])
        self.rest_area = ti.field(real, shape=shape_size[1])

    def _write_layout(self, lay, diag: np.ndarray) -> None:
        """Fill the fields from the flattened networks ``lay`` and the preconditioner ``diag``."""
        # what only the set-up writes goes in with one kernel per element type
        # (tirbc.fieldcopy); the fields written again later (positions, velocities, Ks, the
        # drag and its preconditioner) with Taichi's own per-field copy, compiled here
        real_np = self._np_real
        once = [
            (self.mass, lay.mass_kg.astype(real_np)),
            (self.sample_offset, lay.sample_offset_m.astype(real_np)),
            (self.rest_length, lay.rest_length_m.astype(real_np)),
            (self.av, lay.av_n_s.astype(real_np)),
        ]
        if self.has_shape_terms:
            once += [
                (self.bend_k, lay.bending_stiffness_j.astype(real_np)),
                (self.rest_angle, lay.rest_angle_rad.astype(real_np)),
                (self.area_k, lay.area_stiffness_n_m3.astype(real_np)),
                (self.rest_area, lay.rest_area_m2.astype(real_np)),
            ]
        for field, values in (
            (self.is_membrane, lay.is_membrane),
            (self.cell_of, lay.cell_of),
            (self.ring_prev, lay.ring_prev),
            (self.ring_next, lay.ring_next),
            (self.link_ends, lay.links),
            (self.ring_link, lay.ring_link),
            (self.particle_start, lay.particle_start),
            (self.link_start, lay.link_start),
            (self.membrane_count, lay.membrane_count),
        ):
            once.append((field, values.astype(np.int32)))
        write_fields(once)
        for field, values in (
            (self.position, lay.positions_m),
            (self.velocity, lay.velocities_m_s),
            (self.drag, lay.drag_n_s_m),
            (self.precond, diag),
            (self.ks, lay.ks_n),
        ):
            field.from_numpy(values.astype(real_np))

    @classmethod
    def from_cells(
        cls,
        params: CellParams,
        placements: Sequence[Placement],
        dynamics: Dynamics,
        check_stability: bool = True,
        rest_positions_m=None,
    ) -> "CellModel":
        """Red cells of one kind (``params``), one per :class:`~tirbc.cell.network.Placement`;
        ``rest_positions_m``: another stress-free shape for all of them (see
        :func:`~tirbc.cell.network.cell_network`)."""
        networks = [
            cell_network(params, p.center_m, p.angle_rad, p.velocity_m_s, rest_positions_m, p.size)
            for p in placements
        ]
        return cls(networks, dynamics, check_stability=check_stability)

    # --- kernels -----------------------------------------------------------------------------
    @ti.func
    def _clear_link_forces(self, p0, p1):
        for i in range(p0, p1):
            self.link_force[i] = ti.Vector([0.0, 0.0])

    @ti.func
    def _link_forces(
        self, l0, l1, spring: ti.template(), damper: ti.template(), exact_rate: ti.template()
    ):
        """Add the Kelvin–Voigt forces of links l0..l1-1 (the spring term, the damper term or
        both) to ``link_force``; store each link's strain and direction."""
        for l in range(l0, l1):
            i, j = self.link_ends[l][0], self.link_ends[l][1]
            e, eps = link_frame(self.position[i], self.position[j], self.rest_length[l])
            self.strain[l] = eps
            self.link_direction[l] = e
            rate = 0.0
            if ti.static(damper):
                if ti.static(exact_rate):
                    rate = e.dot(self.velocity[j] - self.velocity[i]) / self.rest_length[l]
                else:
                    rate = (eps - self.strain_prev[l]) / self.time_step[None]
            ks = self.ks[l] if ti.static(spring) else 0.0
            av = self.av[l] if ti.static(damper) else 0.0
            spring_strain = eps
            if ti.static(spring and self._law_code != 0):
                if self.ring_link[l]:
                    spring_strain = laws.law_tension(self._law_code, eps, self.max_strain[None])
            f = kelvin_voigt_force(ks, av, spring_strain, rate) * e
            self.link_force[i] = self.link_force[i] + f
            self.link_force[j] = self.link_force[j] - f

    @ti.func
    def _shape_forces(self, c, p0):
        """Add the area and bending forces of cell c's ring (serial within the cell) to
        ``link_force``: −k_A (A − A0) ∂A/∂x and −k_i (θ_i − θ0_i) ∂θ_i/∂x."""
        nm = self.membrane_count[c]
        if self.area_k[c] > 0.0:
            area = 0.0
            for k in range(nm):
                i = p0 + k
                area += self.position[i].cross(self.position[self.ring_next[i]])
            pressure = -self.area_k[c] * (0.5 * area - self.rest_area[c])
            for k in range(nm):
                i = p0 + k
                d = self.position[self.ring_next[i]] - self.position[self.ring_prev[i]]
                self.link_force[i] = self.link_force[i] + 0.5 * pressure * ti.Vector([d[1], -d[0]])
        for k in range(nm):
            i = p0 + k
            kb = self.bend_k[i]
            if kb > 0.0:
                h, j = self.ring_prev[i], self.ring_next[i]
                a = self.position[i] - self.position[h]
                b = self.position[j] - self.position[i]
                theta = ti.atan2(a.cross(b), a.dot(b))
                d = theta - self.rest_angle[i]
                d -= 2.0 * ti.math.pi * ti.floor((d + ti.math.pi) / (2.0 * ti.math.pi))
                g = -kb * d
                pa = ti.Vector([-a[1], a[0]]) / a.dot(a)
                pb = ti.Vector([-b[1], b[0]]) / b.dot(b)
                self.link_force[h] = self.link_force[h] + g * pa
                self.link_force[i] = self.link_force[i] - g * (pa + pb)
                self.link_force[j] = self.link_force[j] + g * pb

    @ti.func
    def _advance_particles(self, c, p0, p1, l0, l1, overdamped: ti.template()):
        """Move the particles of cell c one step; record the drag force and the strains."""
        dt = self.time_step[None]
        for i in range(p0, p1):
            g = self.drag[i]
            if ti.static(not overdamped):
                m = self.mass[i]
                force = self.link_force[i] + self.external_force[i] + g * self.fluid_velocity[i]
                self.velocity[i] = (self.velocity[i] + dt / m * force) / (1.0 + dt * g / m)
            if self.held[c]:
                self.velocity[i] = self.held_velocity[c]
            self.drag_force[i] = g * (self.fluid_velocity[i] - self.velocity[i])
            self.position[i] = self.position[i] + dt * self.velocity[i]
        for l in range(l0, l1):
            self.strain_prev[l] = self.strain[l]

    @ti.func
    def _locate_drag_points(self, p0, p1):
        """drag_point = position + offset · outward normal for membrane particles (normal from the
        ring neighbours), the position itself for the others."""
        for i in range(p0, p1):
            p = self.position[i]
            a = self.ring_prev[i]
            if a >= 0:
                t = self.position[self.ring_next[i]] - self.position[a]
                p += self.sample_offset[i] * ti.Vector([t[1], -t[0]]) / t.norm()
            self.drag_point[i] = p

    @ti.func
    def _record_strains(self):
        """strain and strain_prev = the strains of the current positions (no finite-difference rate
        at the next step)."""
        for l in range(self.n_links):
            i, j = self.link_ends[l][0], self.link_ends[l][1]
            e, eps = link_frame(self.position[i], self.position[j], self.rest_length[l])
            self.strain[l] = eps
            self.strain_prev[l] = eps
            self.link_direction[l] = e

    @ti.func
    def advance_cell(self, c):
        """One step of dt of cell c, serial over its particles and links (a Taichi function for
        kernels that run it per cell, fused with other stages). A held cell (:meth:`hold`) moves
        at its prescribed velocity."""
        p0, p1 = self.particle_start[c], self.particle_start[c + 1]
        l0, l1 = self.link_start[c], self.link_start[c + 1]
        self._clear_link_forces(p0, p1)
        if ti.static(self.has_shape_terms):
            self._shape_forces(c, p0)
        if ti.static(self.overdamped):
            self._link_forces(l0, l1, True, False, True)
            if self.held[c]:
                self.cg_iterations[c] = 0
                self.cg_residual[c] = 0.0
            else:
                self._solve_velocities(c, p0, p1, l0, l1)
            self._link_forces(l0, l1, False, True, True)
        else:
            self._link_forces(l0, l1, True, True, self.exact_rate)
        self._advance_particles(c, p0, p1, l0, l1, self.overdamped)
        self._locate_drag_points(p0, p1)

    @ti.func
    def advance(self):
        """One step of dt of every cell, in parallel over cells."""
        for c in range(self.n_cells):
            self.advance_cell(c)

    @ti.kernel
    def _step_kernel(self):
        self.advance()

    @ti.kernel
    def clear_link_forces(self):
        self._clear_link_forces(0, self.n_particles)

    @ti.kernel
    def shape_forces(self):
        """Add the bending and area forces of every cell to ``link_force``."""
        if ti.static(self.has_shape_terms):
            for c in range(self.n_cells):
                self._shape_forces(c, self.particle_start[c])

    @ti.kernel
    def link_forces(self, spring: ti.template(), damper: ti.template(), exact_rate: ti.template()):
        """Add the spring term, the damper term or both of every link to ``link_force``."""
        self._link_forces(0, self.n_links, spring, damper, exact_rate)

    @ti.kernel
    def locate_drag_points(self):
        self._locate_drag_points(0, self.n_particles)

    @ti.kernel
    def record_strains(self):
        self._record_strains()

    # --- stepping ----------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps of dt with the current fluid_velocity and external_force."""
        for _ in range(n):
            self._step_kernel()
            self.count_step()

    def count_step(self) -> None:
        """Advance the step counter and the clock by one step (after :meth:`advance` ran in a
        fused kernel)."""
        self.steps += 1
        self.time_s += self.dynamics.dt_s
