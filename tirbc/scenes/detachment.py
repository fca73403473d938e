"""Detachment: a red cell adhered to a capillary wall is peeled off by a flow that grows until its
bonds break (the seed's Fig. 12 and Table 1); reports u_p,max, the flow velocity at the first
rupture.

Physics. The cell lies on the bottom wall of a 9.3 µm channel (periodic along it) over a contact
patch, its membrane L0 = 10 nm above the wall along the patch (the seed: "initially attached ...
distance between surfaces L0 = 10 nm"). Its rest shape is the adhered one
(:func:`tirbc.cell.network.adhered_rest_positions`): the biconcave network sheared column by column
so that its lower side lies flat from rim to rim, every column keeping its thickness (the area is
unchanged), the links stress-free in that shape. A cell at rest with every bond at its rest length
carries no load, so the attached shape must be a stress-free one. The patch is the 7 membrane
particles from rim to rim (5.45 µm). Each is tied to the wall point below it by a bond: a linear
spring of rest length L0 and stiffness k_b (a physical constant in N/m, the same for every cell)
that breaks for good when longer than L_gr = 20 nm (the seed, after Yoon and You 2016). A uniform
body force is ramped linearly in time so that the mean velocity of the cell-free channel grows at
``--ramp``, slowly enough that the flow is steady at each instant (the ramp takes many of the
model's viscous times). The flow drags the cell downstream, which tilts and stretches every bond
about alike, and its moment about the wall lifts the upstream edge: the upstream bond is stretched
about 2.2 times the mean, and the patch peels from there. u_p,max is the mean flow velocity
reached at the step at whose start the first bond was found broken (the seed's criterion: "the
length of the connection exceeded L_gr"): the flux per unit width of the channel, read every
RAMP_EVERY steps on the fluid column half a channel away from the cell. It is about two thirds
of the ramp's nominal velocity (the cell-free channel's under the same body force,
``u_p_max_nominal_um_s``): the adhered cell's resistance in a periodic channel four diameters
long, and the flow's lag behind the ramp. The last rupture is reported too. A frictionless
contact force keeps the membrane from closing the last 5 nm (half a node once the cell is free). ``--contact-shape biconcave`` keeps the
biconcave rest shape, bonded under its two rims (and ``--bond-reach-um`` adds the lower-side
particles within that height of them).

What a bond is (``--bond-law``): ``spring``, the default, a linear spring of the same k_b for
every cell; ``membrane``, a membrane link to the wall, whose k_b follows the membrane's Ks
(``--bond-stiffness`` is its value for Table 1's row "0"); ``kelvin-voigt``, that link with the
membrane's damper, c_b = k_b Av/Ks. ``--bond-break energy`` breaks a bond at the energy a
``--bond-stiffness`` bond holds at L_gr instead of at L_gr itself. ``--integrator inertial`` gives
the particles the cell's mass (``--cell-mass-pg``). docs/reproduction.md measures each against
the seed's Table 1.

A 10 nm gap is far below a lattice node (0.39 µm): the lattice sees the cell lying on the wall,
sharing boundary links with it; the bonds live in the cell model, which resolves nanometres.

Dimensionless numbers kept (similarity scaling): capillary number, relaxation-time ratio, and the
bond stiffness relative to the links (k_b is scaled with the forces); the Reynolds number is raised
to ``--reynolds`` at the reference velocity ``--velocity-ref``.

Cell model: ``seed`` by default, the paper's pure network. The seed's stiffer cells need a higher
velocity (its "elastic" row 38.5, "stiff" row 47.8 µm/s), and so do tirbc's (40.8 and 44.7
µm/s at the defaults), with about two fifths of the seed's spread. Default: the seed's row "0" cell.
``--bond-stiffness`` is the one free constant: its default, 4.356e-5 N/m, the fit of
``python scripts/reproduce.py --table1`` on row "0" at 60 nodes per diameter, lets it go at
42.29 µm/s (the seed: 42.3); the other rows are predictions (docs/reproduction.md). At 20
nodes the same row let go at 42.25 µm/s with k_b = 4.214e-5 N/m, the default until the
resolution moved. Which bond takes the load, and why the stiffer cell holds longer:
docs/scenes.md.

Numerical defaults: 60 nodes per cell diameter, tau = 1.0, Re = 0.2. The adhered cell stays where
it is put, so where it lies against the nodes stays too: shifted along the wall by a fraction of
a node (``--offset-nodes``) it lets go at 42.1 to 42.8 µm/s at 60 nodes, and at 20 nodes (with
that resolution's k_b) at 42.2 to 46.5. Averaged over four placements u_p,max is 42.51, 42.46
and 42.54 µm/s at 60, 70 and 80 nodes: the default's error is 0.11% (spread), one run's scatter
over the placements 0.84%, where 20 nodes lie 8.6% from the limit (docs/accuracy.md; ``python
scripts/convergence.py detachment --offsets 0,0.25,0.5,0.75 --factors 1,7/6,4/3``).
``--resolution 20 --bond-stiffness 4.214e-5`` runs in seconds, at that error.

Cost of the default run: a 240 x 71 lattice, 3.4e5 steps (413 ms of physical time), 170 s on
2 CPU cores (f64) with 103 frames; ``--resolution 20`` takes 23 s.
"""

import math

import numpy as np

from tirbc.cell.contact import relaxed_stiffness
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement, adhered_rest_positions
from tirbc.cell.wall import Contact, WallForces
from tirbc.scenes.adhesion import adhesion_patch, bond_constants, breaking_stretch, check_damper
from tirbc.scenes.base import (
    CELL_DIAMETER_M,
    CELL_THICKNESS_M,
    Plan,
    Scene,
    checked_drive_scale,
    flow_scaling,
)
from tirbc.scenes.building import (
    build_simulation,
    cell_dynamics,
    cell_params,
    cell_summary,
    coupling_config,
    lattice_summary,
    poiseuille_body_force,
    pressure_gradient_pa_m,
    pressure_push,
    refuse_drag_next_to_wall,
    walled_channel,
    walled_view,
)
from tirbc.scenes.params import (
    COMMON,
    PRESSURE_PUSH,
    Param,
    SceneInputError,
    positive,
    with_defaults,
)
from tirbc.simulation import relaxation_drag
from tirbc.units import nu_from_tau

UM, NM, PN = 1e-6, 1e-9, 1e-12

RAMP_EVERY = 20
"""Steps between two updates of the ramped body force (and of the scene's look at its bonds)."""
BOND_LAWS = ("spring", "membrane", "kelvin-voigt")
"""--bond-law: what a bond is (module docstring, docs/scenes.md)."""
AFTER_DETACHMENT = 0.5
"""Keep running for this many cell diameters of travel after the last bond broke (frames)."""


class Detachment(Scene):
    """A red cell bound to a capillary wall, torn off by a growing flow; reports u_p,max (seed
    Table 1)."""

    RUN_STATE = Scene.RUN_STATE + ("detached_at_s", "flow_samples")
    NAME = "detachment"
    TITLE = "detachment"
    OBSERVABLES = ("u_p_max_um_s", "u_last_break_um_s")
    SUMMARY_UNITS = {
        "u_p_max_um_s": "µm/s (mean flow velocity reached at the first bond's break, far from the cell)",
        "u_p_max_nominal_um_s": "µm/s (the ramp's nominal velocity at the first break)",
        "detached": "- (true: every bond broke)",
        "first_rupture_step": "lattice steps",
        "u_last_break_um_s": "µm/s (mean flow velocity reached at the last bond's break)",
        "last_rupture_step": "lattice steps",
        "bonds": "- (count)",
        "patch_length_um": "µm",
        "patch_particles": "- (count)",
        "contact_shape": "- (name)",
        "bond_stiffness_n_m": "N/m",
        "bond_law": "- (name)",
        "bond_break": "- (name)",
        "integrator": "- (name)",
        "ramp_um_s_per_ms": "µm/s per ms",
    }
    """Summary keys printed on the last line."""
    PARAMS = with_defaults(COMMON, resolution=60.0, model="seed") + (
        PRESSURE_PUSH,
        Param("contact_shape", "adhered", "-", "rest shape on the wall: adhered (lower side flat along a contact patch, a bond on each patch particle) or biconcave (bonds under the two rims)", choices=("adhered", "biconcave")),
        positive("gap_nm", 10.0, "nm", "L0: gap between the contact and the wall, the bonds' rest length"),
        positive("break_nm", 20.0, "nm", "L_gr: a bond longer than this breaks"),
        positive("bond_stiffness", 4.356e-5, "N/m", "k_b of each bond (physical, before similarity scaling; under --bond-law membrane or kelvin-voigt, k_b of the reference membrane, Table 1's row 0 or the red cell's fit)"),
        Param("bond_break", "length", "-", "when a bond breaks: length (longer than --break-nm, the seed's criterion) or energy (its spring's energy above that of a bond of --bond-stiffness at --break-nm: the breaking stretch scales as sqrt(k_ref / k_b); the same as length under --bond-law spring)", choices=("length", "energy")),
        Param("bond_law", "spring", "-", "the bonds: spring (k_b the same for every cell), membrane (a membrane link to the wall: k_b scales with the membrane's Ks) or kelvin-voigt (the membrane law and a damper of the membrane's relaxation time, c_b = k_b Av/Ks)", choices=BOND_LAWS),
        Param("bond_reach_um", 0.0, "µm", "also bond every membrane particle this close in height to the lowest one", low=0.0, high=2.0),
        positive("ramp", 0.25, "µm/s per ms", "growth rate of the mean flow velocity"),
        positive("velocity_ref", 60.0, "µm/s", "velocity that sets the lattice time step (the end of the expected ramp)"),
        positive("width_um", 9.3, "µm", "channel width (wall to wall)"),
        positive("length", 4.0, "cell diameters", "channel length (periodic)", high=50.0),
        positive("max_velocity", 200.0, "µm/s", "stop the ramp here if the cell still holds"),
        Param("offset_nodes", 0.0, "nodes", "shift of the cell and its bonds along the wall, a fraction of a node: where the cell lies relative to the lattice (a study over it: scripts/convergence.py detachment --offsets)", low=0.0, high=1.0, high_open=True),
    )  # fmt: skip
    COLUMNS = (
        "step",
        "time_s",
        "mean_velocity_um_s",
        "flow_velocity_um_s",
        "bonds_intact",
        "bond_stretch_max_nm",
        "bond_upstream_nm",
        "bond_downstream_nm",
        "centroid_x_um",
        "centroid_y_um",
        "velocity_x_um_s",
        "deformation_index",
        "area_ratio",
        "hydro_force_x_n",
    )

    @classmethod
    def check(cls, v):
        refuse_drag_next_to_wall(v, "the fluid diverged within 400 steps at the defaults")
        if v["break_nm"] <= v["gap_nm"]:
            raise SceneInputError(
                f"--break-nm={v['break_nm']}: must exceed --gap-nm={v['gap_nm']} (a bond must "
                "stretch before it breaks)"
            )
        top = v["gap_nm"] * NM + CELL_THICKNESS_M
        if top > 0.75 * v["width_um"] * UM:
            raise SceneInputError(
                f"--gap-nm={v['gap_nm']}: the cell would reach {top / UM:.3g} µm above the wall, "
                f"more than three quarters of --width-um={v['width_um']}; the gap is the bonds' "
                "rest length, tens of nanometres"
            )
        if v["width_um"] * UM < 1.5 * CELL_DIAMETER_M / 2:
            raise SceneInputError(
                f"--width-um={v['width_um']}: too narrow for a cell lying on the wall"
            )

    @classmethod
    def plan(cls, v) -> Plan:
        flow = flow_scaling(v, v["velocity_ref"] * UM, "--velocity-ref")
        units = flow.units
        ramp_m_s2 = v["ramp"] * UM / 1e-3
        return Plan(
            flow=flow,
            nx=max(int(math.ceil(v["length"] * v["resolution"])), 8),
            ny=int(round(v["width_um"] * UM / units.dx_m)),
            max_steps=int(v["max_velocity"] * UM / ramp_m_s2 / units.dt_s),
            size_flags="--resolution, --width-um, --length",
            too_short=(
                f"--max-velocity={v['max_velocity']}: reached by --ramp={v['ramp']} within the "
                f"first step ({units.dt_s:.3g} s); the run would end before it starts (raise "
                "--max-velocity or lower --ramp)"
            ),
        )

    @classmethod
    def rest_positions(cls, v, params):
        return adhered_rest_positions(params)[0] if v["contact_shape"] == "adhered" else None

    @classmethod
    def check_cell(cls, v, plan, params, net) -> None:
        if v["coupling"] != "momentum_exchange":
            return
        ring = net.rest_length_m[: params.n_membrane]
        membrane = np.arange(net.n_particles) < params.n_membrane
        drag = relaxation_drag(net.drag_n_s_m, membrane, float(ring.mean()), plan.flow.units,
                               coupling_config(v).depth_m or float(ring.mean()))  # fmt: skip
        limit = relaxed_stiffness(float(drag[membrane].min()), plan.dt_s)
        k_b = bond_constants(v, plan.flow, params)[0]
        if k_b > limit:
            raise SceneInputError(_too_stiff(v, k_b, limit, plan.dt_s))

    @classmethod
    def placements(cls, v, plan, params) -> list:
        dx = plan.flow.units.dx_m
        return [Placement(center_m=((0.35 * plan.nx + v["offset_nodes"]) * dx, 0.5 * plan.ny * dx))]

    def __init__(self, v, plan=None, networks=None):
        v, plan, networks = self.prepared(v, plan, networks)
        self.spec = v
        ref = v["velocity_ref"] * UM
        flow = plan.flow
        units = flow.units
        dx, dt = units.dx_m, units.dt_s
        params = cell_params(v, flow)
        nx, ny = plan.nx, plan.ny
        self.drive_scale = 1.0
        self.nu_lu = nu_from_tau(v["tau"])
        self.ny = ny
        fluid = walled_channel(v, nx, ny, forced=True)  # the body force ramped before each chunk
        wall_y = -0.5 * dx
        cells = CellModel(networks, cell_dynamics(v, dt))
        gap = v["gap_nm"] * NM
        k_b, c_b = bond_constants(v, flow, params)
        stretch = breaking_stretch(v, flow, k_b)
        bonds = adhesion_patch(v, cells, wall_y, k_b, c_b, stretch)
        bonded = [b.particle for b in bonds]
        pos = cells.positions()
        # the drag a membrane particle has in the coupling (set by Simulation) bounds the
        # stiffness an explicit step can take: the wall forces come after the simulation
        self.sim = build_simulation(v, fluid, cells, units, coupling_config(v))
        gamma = cells.least_membrane_drag()
        limit = relaxed_stiffness(gamma, dt)
        if k_b > limit:
            raise SceneInputError(_too_stiff(v, k_b, limit, dt))
        check_damper(v, c_b, gamma)
        contact = Contact(range_m=0.5 * gap, stiffness_n_m=limit)
        self.wall = WallForces(cells, wall_y, contact, bonds)
        self.sim.add_force(self.wall)
        self.pressure = pressure_push(v, self.sim, 0.0)  # ramped with the body force
        self.units, self.flow, self.params = units, flow, params
        self.rest_area = cells.observe(0).area_m2
        self.COLUMNS = type(self).COLUMNS + tuple(f"bond{k}_force_pn" for k in range(len(bonds)))
        self.ramp_m_s2 = v["ramp"] * UM / 1e-3
        self.max_steps = plan.max_steps
        self.expected_steps = min(self.max_steps, int(ref / self.ramp_m_s2 / dt))
        self.sample_every = max(1, self.expected_steps // 500)
        self.after_s = AFTER_DETACHMENT * CELL_DIAMETER_M / ref
        self.detached_at_s = None
        self.flow_samples = []  # (step, mean velocity far from the cell [m/s]), each RAMP_EVERY
        patch = pos[bonded, 0]
        self.patch_length_m = float(patch.max() - patch.min())
        self.view = walled_view(v, nx, ny, dx, "detachment")
        self.derived = {
            **lattice_summary(flow, nx, ny),
            "bonds": len(bonds),
            "bond_particles": [int(i) for i in bonded],
            "patch_length_um": self.patch_length_m / UM,
            "bond_stiffness_model_n_m": k_b,
            "bond_damping_model_n_s_m": c_b,
            "bond_breaking_stretch_nm": stretch / NM,
            "bond_stiffness_limit_model_n_m": limit,
            "ramp_m_s2": self.ramp_m_s2,
            "viscous_time_model_s": (ny**2 / self.nu_lu) * dt,
            "ramp_time_to_ref_s": ref / self.ramp_m_s2,
            "max_steps": self.max_steps,
        }

    def mean_velocity(self, step: int | None = None) -> float:
        """Mean velocity of the cell-free channel under the body force of ``step`` (default:
        the current one) [m/s]: the ramp at the last multiple of RAMP_EVERY steps (the force is
        a staircase of that step)."""
        step = self.sim.steps if step is None else step
        return self.ramp_m_s2 * (step // RAMP_EVERY) * RAMP_EVERY * self.units.dt_s

    def next_event_step(self):
        return (self.sim.steps // RAMP_EVERY + 1) * RAMP_EVERY

    def flow_velocity(self) -> float:
        """Mean x-velocity of the fluid column half a channel length from the cell's centroid
        [m/s]: the flux per unit width the ramp has reached (in a steady periodic channel the
        same through every column), lower than the cell-free channel's under the same body force
        by the cell's resistance and the flow's lag behind the ramp."""
        u = self.sim.fluid.velocity()
        nx = u.shape[0]
        x = self.sim.cells.observe(0).centroid_m[0] / self.units.dx_m
        column = int(round(x + 0.5 * nx)) % nx
        return self.units.velocity_to_si(float(u[column, :, 0].mean()))

    def reached_velocity(self, step: int) -> float:
        """The flow velocity reached at ``step`` [m/s], interpolated between the samples taken
        every RAMP_EVERY steps (the last one held after them)."""
        steps, u = zip(*self.flow_samples, strict=True) if self.flow_samples else ((0,), (0.0,))
        return float(np.interp(step, steps, u))

    def before_chunk(self):
        if self.sim.steps % RAMP_EVERY == 0:
            if not self.flow_samples or self.flow_samples[-1][0] < self.sim.steps:
                self.flow_samples.append((self.sim.steps, self.flow_velocity()))
            if self.detached_at_s is None and not self.wall.intact().any():
                # free now: keep the membrane half a node off the wall, as in the impact scene
                self.detached_at_s = self.sim.time_s
                self.wall.set_contact_range(0.5 * self.units.dx_m)
        self._drive()

    def _drive(self) -> None:
        mean_lu = self.units.velocity_to_lattice(self.mean_velocity()) * self.drive_scale
        g = poiseuille_body_force(self.nu_lu, mean_lu, self.ny)
        self.sim.fluid.set_body_force(g, 0.0)
        if self.pressure is not None:
            self.pressure.set(pressure_gradient_pa_m(self.units, g))

    def set_drive_scale(self, scale: float) -> None:
        """The detachment's drive is the body force of its ramped mean velocity; the scale
        multiplies the ramp's velocity at every step from now on."""
        self.drive_scale = checked_drive_scale(scale)
        self._drive()

    def bond_tensions_pn(self) -> np.ndarray:
        """(n_bonds,) tension of each bond at the last step, upstream first [pN, physical]."""
        return self.flow.similarity.force_to_physical(self.wall.tensions_n()) / PN

    def sample(self) -> dict:
        sim = self.sim
        obs = sim.cells.observe(0)
        wall = self.wall
        intact = wall.intact()
        stretch = wall.stretches_m() / NM
        row = {
            "step": sim.steps,
            "time_s": sim.time_s,
            "mean_velocity_um_s": self.mean_velocity() / UM,
            "flow_velocity_um_s": self.flow_velocity() / UM,
            "bonds_intact": int(intact.sum()),
            "bond_stretch_max_nm": float(stretch[intact].max()) if intact.any() else math.nan,
            "bond_upstream_nm": float(stretch[0]),
            "bond_downstream_nm": float(stretch[-1]),
            "centroid_x_um": obs.centroid_m[0] / UM,
            "centroid_y_um": obs.centroid_m[1] / UM,
            "velocity_x_um_s": obs.velocity_m_s[0] / UM,
            "deformation_index": obs.deformation_index,
            "area_ratio": obs.area_m2 / self.rest_area,
            "hydro_force_x_n": float(sim.hydrodynamic_force(0)[0]),
        }
        for k, f in enumerate(self.bond_tensions_pn()):
            row[f"bond{k}_force_pn"] = float(f)
        return row

    def breaks(self) -> dict:
        """The first and the last rupture: the step at whose start it was found, the mean flow
        velocity reached then (:meth:`reached_velocity`) and the ramp's nominal one [µm/s] (None
        while no bond, or not every bond, has broken)."""
        at = self.wall.broken_at()
        broken = at[at >= 0]
        out = {}
        for name, step in (
            ("first", int(broken.min()) if len(broken) else None),
            ("last", int(at.max()) if len(broken) == len(at) else None),
        ):
            out[f"{name}_step"] = step
            out[f"{name}_um_s"] = None if step is None else self.reached_velocity(step) / UM
            out[f"{name}_nominal_um_s"] = None if step is None else self.mean_velocity(step) / UM
        return out

    def frame_state(self, label: str = ""):
        state = super().frame_state(label)
        bond = self.wall.bonds[0]
        state.bond_stretch = self.wall.stretches_m() / (bond.break_length_m - bond.rest_length_m)
        # drawn for intact bonds only, which hold their particles within nanometres of the anchors
        state.bond_points_m = self.sim.cells.positions()[self.wall.particles()]
        return state

    def settled(self, log) -> bool:
        return (
            self.detached_at_s is not None and self.sim.time_s - self.detached_at_s > self.after_s
        )

    def label(self, row) -> str:
        return (
            f"u = {row['flow_velocity_um_s']:5.1f} µm/s (ramp {row['mean_velocity_um_s']:5.1f})"
            f"  bonds {row['bonds_intact']}"
        )

    def summary(self, log) -> dict:
        b = self.breaks()
        return {
            "u_p_max_um_s": b["first_um_s"],
            "u_p_max_nominal_um_s": b["first_nominal_um_s"],
            "detached": b["last_step"] is not None,
            "first_rupture_step": b["first_step"],
            "u_last_break_um_s": b["last_um_s"],
            "last_rupture_step": b["last_step"],
            "bonds": self.wall.n_bonds,
            "patch_length_um": self.patch_length_m / UM,
            "patch_particles": self.wall.n_bonds,
            "contact_shape": self.spec["contact_shape"],
            "bond_stiffness_n_m": self.spec["bond_stiffness"],
            "bond_law": self.spec["bond_law"],
            "bond_break": self.spec["bond_break"],
            "integrator": self.spec["integrator"],
            "ramp_um_s_per_ms": self.spec["ramp"],
            **cell_summary(self.spec),
        }


def _too_stiff(v, k_b: float, limit: float, dt: float) -> str:
    return (
        f"--bond-stiffness={v['bond_stiffness']}: {k_b:.3g} N/m in the scaled model, above the "
        f"{limit:.3g} N/m an explicit cell step takes at dt = {dt:.3g} s; lower it, or raise "
        "--resolution (which lowers dt)"
    )


def main(argv=None) -> int:
    from tirbc.scenes.runner import main as run

    return run(Detachment, argv)
