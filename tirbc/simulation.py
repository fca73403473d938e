"""Fluid, cells and their coupling, advanced together: ``Simulation.step()``. No I/O here.

One step of the lattice time dt (cell time: ``cell_substeps`` steps of dt / cell_substeps):

1. fluid: stream and collide the bulk; then the fixed boundary nodes, the moving-boundary nodes
   (interpolated bounce-back on the membrane at its velocity, momentum exchanged with each
   membrane segment) and the prescribed inlet/outlet nodes;
2. fluid -> cell: the force on every membrane particle, either the seed's Stokes drag with the
   fluid velocity interpolated at its drag point, or the momentum exchanged with its segments
   (:class:`~tirbc.coupling.config.CellForce`);
3. cell: the cell model's step (links, integrator) moves the particles;
4. cell -> fluid: the nodes are classified against the new membrane polygons, the link list is
   rebuilt and uncovered nodes are refilled, ready for the next step.

Step 1 is one kernel launch and steps 2-4 another. One kernel holding both saves a launch (121 to
89 µs a step in the channel scene) but takes Taichi 56 s to compile instead of 32 s for the two
(f32, empty cache; docs/performance.md).

The momentum-exchange force F (lattice force per unit depth, times the depth) enters the overdamped
cell model as a drag towards a shifted velocity, u = U + F / gamma: the model's force balance
gamma (u - U') + F_links = 0 then holds F + F_links = gamma (U' - U), which vanishes as the cell
settles. gamma is here a relaxation coefficient, not the Stokes drag: it is raised to
RELAXATION_FACTOR times the lattice's immediate response to a moving membrane, so the take-up is
stable and takes a few steps.

Lattice node (i, j) sits at (i dx, j dx) in the cells' SI coordinates.
"""

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.cell.forces import ForceSet
from tirbc.cell.laws import LINEAR_CHECKED_STRAIN
from tirbc.coupling.config import CellForce, CouplingConfig
from tirbc.coupling.membrane import MembraneBoundary
from tirbc.coupling.membrane_links import FORCE_TO_SI, INV_DX, TO_SI
from tirbc.fluid.boundaries import Outlet, PressureOutlet, VelocityInlet
from tirbc.fluid.diagnostics import run_checked
from tirbc.fluid.solver import FluidSolver
from tirbc.fluid.sound import SoundWatch
from tirbc.fluid.stability import ALWAYS_STABLE_SPEED, max_stable_speed
from tirbc.launch import launch, launcher
from tirbc.oriented import data_oriented
from tirbc.units import LatticeUnits

RELAXATION_FACTOR = 2.0
"""Momentum-exchange coupling: the drag through which membrane particles take up the lattice force,
as a multiple of the lattice's immediate response to a moving membrane (stable above 1/2)."""


def relaxation_drag(drag_n_s_m, membrane, ring_mean_m: float, units, depth_m: float) -> np.ndarray:
    """The drag [N s/m] of each particle under momentum-exchange coupling: on the membrane, the
    larger of its own drag and RELAXATION_FACTOR times the lattice's immediate response to a
    membrane moving at U (about rho U per unit length of membrane: the moving-wall term of the
    normal and diagonal links); 0 off it. Pure numpy, for checks made before Taichi starts."""
    length_lu = ring_mean_m / units.dx_m
    response = length_lu * units.rho_kg_m3 * units.dx_m**2 * depth_m / units.dt_s
    return np.where(membrane, np.maximum(drag_n_s_m, RELAXATION_FACTOR * response), 0.0)


RESTORE_MASS_EVERY = 100
"""Steps between two restorations of the fluid's mass (closed domains, see restore_mass)."""

MAX_LINK_STRAIN = LINEAR_CHECKED_STRAIN
"""A link stretched to twice its rest length, or shrunk to nothing, stops the run; beyond it the
network has folded or torn. A hardening ring law stops it earlier, at its checked strain
(:func:`tirbc.cell.laws.checked_strain`)."""

MEMBRANE_PEAK_FACTOR = 1.1
"""Peak fluid speed next to a moving membrane over the membrane's speed (1.05-1.09 measured for a
rigidly translated cell, scripts/stability_maps.py): the membrane's speed limit is the BGK linear
bound at tau divided by this."""

DT_RELATIVE_TOLERANCE = 1e-9
"""How closely the cell time step must equal the lattice time step / cell_substeps."""


def membrane_speed_limit(tau: float) -> float:
    """Fastest stable membrane speed [nodes per step]: the BGK linear bound at ``tau`` over
    MEMBRANE_PEAK_FACTOR, and never more than one node per step (the moving boundary's own
    limit: a node may change sides at most once a step)."""
    return min(1.0, max_stable_speed(float(tau)) / MEMBRANE_PEAK_FACTOR)


class CouplingError(RuntimeError):
    """The cells and the lattice no longer fit together (see :data:`membrane.ERROR_TEXT`).

    Attributes: step, cell, location (x, y) of one offending node, reason, count.
    """

    def __init__(self, step, cell, location, reason, count):
        self.step, self.cell, self.location, self.reason, self.count = (
            step,
            cell,
            location,
            reason,
            count,
        )
        super().__init__(
            f"coupling failed at step {step}: {reason} (cell {cell}, node {location}, "
            f"{count} time(s))"
        )


@data_oriented
class Simulation:
    """A fluid with immersed cells, advanced by :meth:`step`. Force terms
    (:mod:`tirbc.cell.forces`: walls, bonds, drives, other cells), summed into the cells' external
    force before every cell step, are attached with :meth:`add_force` before the first step.

    Args:
        fluid: the lattice (its viscosity, in SI through ``units``, should be the viscosity in the
            cells' drag, ``CellParams.viscosity_pa_s``).
        cells: the cells; their time step must be ``units.dt_s / coupling.cell_substeps``.
        units: lattice <-> SI conversion of the fluid.
        coupling: :class:`~tirbc.coupling.config.CouplingConfig`.
        check_stability: refuse to run (ValueError) while a membrane moves faster than
            :func:`membrane_speed_limit`, and stop a run when one does; switch off only to
            demonstrate the limit.

    Raises:
        ValueError: mismatched time steps, a cell that does not fit the lattice (outside it,
            across a wall line, on an inlet or outlet, in an obstacle, overlapping another cell),
            or momentum-exchange coupling of membrane particles without drag.
    """

    RUN_STATE = ("steps", "mass_target", "mass_restored")
    """The plain attributes a checkpoint holds beside the Taichi fields (the run's counters and
    what changes as it runs; never a switch the kernels compile with)."""
    STATE_VERSION = 1
    STATE_FIELDS = ()
    """The Taichi fields a checkpoint holds."""

    def __init__(
        self,
        fluid: FluidSolver,
        cells,
        units: LatticeUnits,
        coupling: CouplingConfig | None = None,
        check_stability: bool = True,
    ):
        if not runtime.is_started():
            raise RuntimeError("Taichi is not started: call tirbc.runtime.init(...) first")
        coupling = CouplingConfig() if coupling is None else coupling
        self.fluid, self.cells, self.units, self.coupling = fluid, cells, units, coupling
        self.forces, self.steps = ForceSet(cells), 0
        self.observers = []
        self.check_stability = check_stability
        cell_dt = cells.dynamics.dt_s
        want = units.dt_s / coupling.cell_substeps
        if abs(cell_dt - want) > DT_RELATIVE_TOLERANCE * want:
            raise ValueError(
                f"cells.dynamics.dt_s={cell_dt!r}: must be units.dt_s / cell_substeps = "
                f"{units.dt_s!r} / {coupling.cell_substeps} = {want!r}"
            )
        lay = cells.layout
        membrane = lay.is_membrane.astype(bool)
        if coupling.force is CellForce.MOMENTUM_EXCHANGE and np.any(lay.drag_n_s_m[membrane] <= 0):
            i = int(np.flatnonzero(membrane & (lay.drag_n_s_m <= 0))[0])
            raise ValueError(
                f"particle {i}: drag_n_s_m = {lay.drag_n_s_m[i]!r}; momentum-exchange coupling "
                "needs a drag > 0 on every membrane particle (it sets how fast the force is taken "
                "up)"
            )
        ring = lay.rest_length_m[lay.segment_links]
        self.depth_m = (
            float(coupling.depth_m) if coupling.depth_m is not None else float(ring.mean())
        )
        self.force_scale = units.force_per_depth_to_si(1.0) * self.depth_m
        self.momentum_exchange = coupling.force is CellForce.MOMENTUM_EXCHANGE
        if self.momentum_exchange:
            # The lattice answers a membrane moving at U at once with about rho U per unit length
            # of membrane (the moving-wall term of the normal and diagonal links); the relaxation
            # drag must exceed half of that or the force take-up oscillates and grows.
            relax = relaxation_drag(
                lay.drag_n_s_m, membrane, float(ring.mean()), units, self.depth_m
            )
            cells.set_drag(relax)
            self.relaxation_drag_n_s_m = float(relax[membrane].max())
        self.boundary = MembraneBoundary(fluid, cells, units.dx_m, units.dt_s, coupling)
        self.boundary.scales[FORCE_TO_SI] = self.force_scale
        self.boundary.update()
        errors = self.boundary.errors()
        if errors:
            text, count, (cell, x, y) = errors[0]
            raise ValueError(
                f"the cells do not fit the lattice: {text} (cell {cell}, node ({x}, {y}); "
                f"{units.dx_m:.3g} m per node, domain {fluid.nx} x {fluid.ny} nodes)"
            )
        closed = not any(
            isinstance(b, VelocityInlet | Outlet | PressureOutlet) for b in fluid.config.boundaries
        )
        if coupling.conserve_mass and not closed:
            raise ValueError(
                "conserve_mass=True: the domain has an inlet or outlet, through which the "
                "fluid's mass changes by itself; leave conserve_mass None or False"
            )
        self.conserve_mass = closed if coupling.conserve_mass is None else coupling.conserve_mass
        self.mass_target = fluid.total_mass()
        self.mass_restored = 0.0
        self.sound = SoundWatch()
        if self.conserve_mass:
            # a restoration now adds nothing but the round-off of the mass sum (exactly nothing
            # on one thread) and compiles its kernels here rather than in the middle of the run
            self.restore_mass()
            self.mass_restored = 0.0
        self.steps = 0
        self._launch_fluid = launcher(self.boundary, "fluid_step")
        self._launch_cells = launcher(self, "_advance_cells")

    def add_force(self, term) -> None:
        """Add a force term (:mod:`tirbc.cell.forces`), e.g. after construction when its
        stiffness depends on the coupling's drag; only before the first step. A term with a
        ``check_time_step(dt_s)`` is checked against the lattice step (ValueError)."""
        if self.steps > 0:
            raise RuntimeError("add_force: only before the first step")
        check = getattr(term, "check_time_step", None)
        if check is not None and self.check_stability:
            check(self.units.dt_s)
        self.forces.add(term)

    def add_observer(self, observer) -> None:
        """Run ``observer.observe_func()`` (a ``ti.func``) at the end of every step's cell pass,
        e.g. a :class:`~tirbc.cell.extremes.ShapeExtremes`; only before the first step (the pass
        compiles it in). Its Taichi fields are part of the checkpoints, under its ``NAME``, as a
        force term's are."""
        if self.steps > 0:
            raise RuntimeError("add_observer: only before the first step")
        if any(o.NAME == observer.NAME for o in self.observers):
            raise ValueError(f"observer {observer.NAME!r}: added twice")
        self.observers.append(observer)

    # ------------------------------------------------------------------ stepping
    @ti.func
    def take_fluid(self, src: ti.template(), c):
        """Stage 2 for cell c: the velocity each of its particles is driven towards (the
        momentum exchanged with its segments, or the fluid's velocity at its drag point), the
        forces the moving boundary passes on, the reference density of its refills."""
        cells, boundary = self.cells, self.boundary
        p0, p1 = cells.particle_start[c], cells.particle_start[c + 1]
        for i in range(p0, p1):
            g = cells.drag[i]
            u = cells.velocity[i]
            if g > 0.0:
                if ti.static(self.momentum_exchange):
                    force = boundary.used_force(i)
                    u += force * boundary.scales[FORCE_TO_SI] / g
                else:
                    point = cells.drag_point[i] * boundary.scales[INV_DX]
                    sampled, found = boundary.sample_velocity(src, point)
                    if found:
                        u = sampled * boundary.scales[TO_SI]
            cells.fluid_velocity[i] = u
        boundary.take_forces(p0, p1)
        boundary.take_reference_density(c)

    @ti.kernel
    def _advance_cells(self, s: ti.i32, p: ti.i32, update: ti.i32):
        """Steps 2-4, reading the fluid's new state in its buffer ``s``; the stages are those
        :class:`~tirbc.stages.StagedCellPass` times one by one."""
        cells, boundary = self.cells, self.boundary
        src, _next = ti.static(self.fluid.buffers.pair(s))
        if ti.static(len(self.forces) > 0):
            self.forces.apply_func()
        parts = ti.static(runtime.parallel_parts(cells.n_cells, boundary.serial))
        ti.loop_config(serialize=boundary.serial)
        for part in range(parts):
            lo, hi = runtime.part_range(part, parts, cells.n_cells)
            for c in range(lo, hi):
                self.take_fluid(src, c)
                for _ in ti.static(range(self.coupling.cell_substeps)):
                    cells.advance_cell(c)
                boundary.prepare_cell(c, p, update, False)
        boundary.classify(src, p, update, False)
        for observer in ti.static(self.observers):
            observer.observe_func()

    def step(self, n: int = 1) -> None:
        """Advance ``n`` coupled steps."""
        # the launchers and counters are fetched once per call, not once per step
        fluid, boundary, cells = self.fluid, self.boundary, self.cells
        fluid_pass, cell_pass = self._launch_fluid, self._launch_cells
        count_step = cells.count_step
        substeps, conserve_mass = self.coupling.cell_substeps, self.conserve_mass
        for _ in range(n):
            cur = fluid.cur
            fluid_pass(cur)
            boundary.update_count += 1
            cell_pass(1 - cur, boundary.parity, boundary.update_count)
            fluid.swap()
            boundary.flip()
            for _ in range(substeps):
                count_step()
            self.steps += 1
            if conserve_mass and self.steps % RESTORE_MASS_EVERY == 0:
                self.restore_mass()

    def cell_pass(self) -> None:
        """The cell pass of :meth:`step` alone (steps 2-4, the fluid left as it is): for
        benchmarks and checks of the coupling's kernels. The cell takes up the forces of the last
        fluid step once and then feels none, so a long run of these leaves any state a coupled
        run reaches."""
        boundary = self.boundary
        boundary.update_count += 1
        self._launch_cells(self.fluid.cur, boundary.parity, boundary.update_count)
        boundary.flip()

    def run(self, steps: int, check_every: int = 100, callback=None) -> None:
        """Advance ``steps`` steps, checking the fluid and the coupling every ``check_every``.

        Args:
            callback: called as ``callback(simulation)`` after each check.

        Raises:
            DivergenceError, CouplingError.
        """
        if self.check_stability:
            fast = self._fast_membrane()
            if fast is not None:
                raise ValueError(f"Simulation.run: {fast[1]}; or pass check_stability=False")
        run_checked(self, steps, check_every, callback)

    def restore_mass(self) -> float:
        """Give the fluid back the mass it had when the simulation was built, spread evenly over
        its nodes as a density change at rest; returns the mass added (lattice units). With mass
        conservation on, :meth:`step` calls it every RESTORE_MASS_EVERY steps.

        Covering a node removes its mass and refilling one creates mass by extrapolation; the
        two do not cancel (in the channel scene the mean density fell by 1e-4 in 5e4 steps).
        The cells' interior reference densities are shifted with the fluid's, so the correction
        itself does not push on a membrane.
        """
        totals = self.fluid.totals()
        added = self.mass_target - totals["mass"]
        self.fluid.add_mass(added, totals["nodes"])
        if totals["nodes"]:
            # the cells' reference densities move with the fluid's, or the shift would push on
            # every membrane for one step
            launch(self.boundary, "shift_reference_density", added / totals["nodes"])
        self.mass_restored += added
        return added

    def check_health(self) -> None:
        """Raise DivergenceError (fluid: NaN, density <= 0, speed beyond the BGK bound) or
        CouplingError (cells and lattice no longer fit, a link strain beyond MAX_LINK_STRAIN, a
        membrane faster than :func:`membrane_speed_limit`) if the state is broken; a
        CouplingError names sound waves where the fluid's density spread grew far past its first
        value (:mod:`tirbc.fluid.sound`)."""
        try:
            self._check_state()
        except CouplingError as err:
            note = self.sound.note(self.fluid)
            if note:
                err.reason = f"{err.reason}; {note}"
                err.args = (f"{err.args[0]}; {note}", *err.args[1:])
            raise
        self.sound.healthy(self.fluid)

    def _check_state(self) -> None:
        self.fluid.check_health()
        errors = self.boundary.errors()
        if errors:
            text, count, (cell, x, y) = errors[0]
            raise CouplingError(self.steps, cell, (x, y), text, count)
        for term in self.forces:
            for problem in getattr(term, "problems", list)():
                raise CouplingError(self.steps, -1, (-1, -1), problem, 1)
        self._check_cells()

    def _check_cells(self) -> None:
        cells = self.cells
        strain = cells.link_strains()
        # in extension MAX_LINK_STRAIN or a hardening law's checked strain; every law is linear
        # in compression, where MAX_LINK_STRAIN holds
        limit = np.where(strain > 0, cells.checked_strains(), MAX_LINK_STRAIN)
        bad = ~(np.abs(strain) < limit)  # NaN counts as bad
        if bad.any():
            link = int(
                np.flatnonzero(bad)[np.argmax(np.nan_to_num(np.abs(strain[bad]), nan=np.inf))]
            )
            fix = "lower the driving, raise the link stiffness or the resolution"
            if limit[link] < MAX_LINK_STRAIN:
                why = (
                    f"the {cells.ring_law.value} law's checked strain {limit[link]:.3g} (the "
                    "cell's time step is not known to be stable beyond it"
                )
                # a link driven there by a growing oscillation of the cell's step: more cell
                # steps a lattice step mended the one case measured (docs/accuracy.md)
                fix += ", or raise --cell-substeps (more cell steps a lattice step)"
            else:
                why = f"+-{MAX_LINK_STRAIN} (the cell folded or tore"
            self._cell_failure(
                int(cells.layout.links[link][0]),
                f"link {link} has strain {strain[link]:.3g}, beyond {why}: {fix})",
                int(bad.sum()),
            )
        fast = self._fast_membrane() if self.check_stability else None
        if fast is not None:
            particle, reason, count = fast
            self._cell_failure(particle, reason, count)

    def _fast_membrane(self):
        """(particle, reason, count) when a membrane particle moves faster than
        :func:`membrane_speed_limit`, else None."""
        cells = self.cells
        membrane = cells.layout.is_membrane.astype(bool)
        speed = np.linalg.norm(cells.velocities(), axis=1) * self.units.dt_s / self.units.dx_m
        speed = np.where(membrane, np.nan_to_num(speed, nan=np.inf), 0.0)
        i = int(np.argmax(speed))
        if speed[i] <= ALWAYS_STABLE_SPEED / MEMBRANE_PEAK_FACTOR:
            return None
        tau = self.fluid.config.tau
        limit = membrane_speed_limit(tau)
        if speed[i] <= limit:
            return None
        reason = (
            f"membrane particle {i} moves {speed[i]:.3g} nodes per step, beyond the "
            f"moving-boundary limit {limit:.3g} at tau={tau} (docs/accuracy.md); lower the "
            "lattice velocity"
        )
        return i, reason, int((speed > limit).sum())

    def _cell_failure(self, particle: int, reason: str, count: int):
        """Raise CouplingError at the node nearest ``particle``, naming its cell."""
        position = np.nan_to_num(self.cells.positions()[particle])
        x, y = (int(round(c / self.units.dx_m)) for c in position)
        cell = int(self.cells.layout.cell_of[particle])
        raise CouplingError(self.steps, cell, (x, y), reason, count)

    # ------------------------------------------------------------------ observables
    @property
    def time_s(self) -> float:
        return self.steps * self.units.dt_s

    def _cell_sum(self, per_particle: np.ndarray, cell: int) -> np.ndarray:
        self.cells._check_cell(cell)
        return per_particle[self.cells.slices[cell].particles].sum(axis=0)

    def link_force(self, cell: int = 0) -> np.ndarray:
        """Force (fx, fy) the fluid gave the cell's boundary links in the last step [N]."""
        return self._cell_sum(self.boundary.last_link_force.to_numpy(), cell) * self.force_scale

    def transfer_force(self, cell: int = 0) -> np.ndarray:
        """Momentum of the nodes the cell covered (+) and refilled (-) in one update, per step
        [N] (the update before the last step, the one the cell took up in it)."""
        return self._cell_sum(self.boundary.last_transfer_force.to_numpy(), cell) * self.force_scale

    def momentum_exchange_force(self, cell: int = 0) -> np.ndarray:
        """Total momentum-exchange force on the cell: links plus covered and refilled nodes [N]."""
        return self.link_force(cell) + self.transfer_force(cell)

    def drag_force(self, cell: int = 0) -> np.ndarray:
        """Sum of the Stokes drag the cell model applied to the cell's particles in the last step
        [N]."""
        return self._cell_sum(self.cells.drag_force.to_numpy(), cell)

    def hydrodynamic_forces(self) -> np.ndarray:
        """(n_particles, 2) the fluid force each particle took up in the last step [N]: the
        drag, or the momentum exchange as the cell used it (link force averaged over two steps,
        see ``MembraneBoundary.used_force``)."""
        if self.momentum_exchange:
            f = self.boundary.last_used_force.to_numpy()
            return f.astype(float) * self.force_scale
        return self.cells.drag_force.to_numpy().astype(float)

    def hydrodynamic_force(self, cell: int = 0) -> np.ndarray:
        """The fluid force the cell took up in the last step [N] (sum of
        :meth:`hydrodynamic_forces` over its particles)."""
        return self._cell_sum(self.hydrodynamic_forces(), cell)

    def covered_mask(self) -> np.ndarray:
        """(nx, ny) bool: lattice nodes inside a cell now."""
        return self.boundary.covered_mask()

    def covered_cells(self) -> np.ndarray:
        """(nx, ny) int: the cell each lattice node is inside now, -1 outside every cell."""
        return self.boundary.covered_cells()

    def velocity(self) -> np.ndarray:
        """Fluid velocity (nx, ny, 2) [lattice units]; 0 inside cells."""
        u = self.fluid.velocity()
        u[self.covered_mask()] = 0.0
        return u

    def mass(self) -> float:
        """Lattice mass of the fluid (nodes outside cells and obstacles)."""
        return self.fluid.total_mass()

    def coupling_stats(self) -> dict:
        """Moving-boundary nodes now; nodes covered and refilled (and their mass) since start."""
        return {"boundary_nodes": self.boundary.link_rows(), **self.boundary.tallies()}
