"""Impact: a red cell driven at 1000 µm/s onto a flat wall (the seed's section 5, Figs. 6-8).

Physics. A cell lies flat (its diameter parallel to the wall) in plasma at rest, a gap above the
bottom wall of a box that is periodic along the wall and closed by a second wall above. It is first
moved rigidly towards the wall at the impact speed U for a launch time, long enough for the flow
around it to develop; the force the fluid then gives each particle is its share of the drag at U.
From then on the cell is free and driven by the opposite of those forces, particle by particle, so
that in free flight at U it carries no internal load, as if a uniform stream carried it: it keeps
near U until the wall slows it, is pressed against the wall, flattens, and comes
to rest when its links carry the drive. Contact is a frictionless repulsion of membrane particles
within half a node of the wall (the lattice cannot resolve a thinner film);
``--lubrication-nodes`` adds the squeeze film the lattice misses below that many nodes
(:mod:`tirbc.cell.lubrication`; off by default, the seed's model). Reported: the cell's
2D area P over time and E_max = P_max / P0, E_min = P_min / P0 (the seed's measure), with the time
of each and the resting shape.

Dimensionless numbers kept (similarity scaling, :mod:`tirbc.units`): the capillary number
eta U / Ks and the link relaxation time Av/Ks over the flow time D/U, both exactly; the Reynolds
number is raised to ``--reynolds`` (0.2 by default, physical 7e-3 at 1 mm/s; the flow is still
viscous-dominated; its effect on E is a measured number in the accuracy study, not assumed).

The seed's Fig. 6 cell (Ks = 2.5e5, Av = 10 for all links, paper units) is the default; Figs. 7 and
8 sweep Av at Ks = 5e5 and Ks at Av = 100 (``scripts/scene_trends.py``).

Cell model: ``seed`` by default, the paper's pure 20 + 3 network at the seed's force scale, so the
scene reports the seed's own observable: the network's area is free to change, E_min 0.951 and
E_max 1.035 at the defaults (the cell loses 4.9% of its area at rest on the wall, which a cell with
an incompressible interior could not). ``--model network`` adds the membrane's bending and the
enclosed-area penalty (E_min 0.99925, E_max 1.00100: the penalty holds the area, so E says almost
nothing); ``--model red-cell`` is the realistic cell, driven at 200 µm/s, whose impact is read by its
shape instead: H_min/H0 (flattening), L_max/D0 (spreading), the largest perimeter ratio and the
peak link strain. Why not the channel's former ``membrane`` model: the impact drives each particle
with its share of the drag at 1 mm/s (about 1e-11 N), and that ring's links (7e-13 N per unit strain
at Ks = 2.5e5) cannot carry the mismatch between that drive and the fluid's force as the cell nears
the wall: ``--model membrane`` stopped at step 200 (link 13, strain 1.02).

Numerical defaults, from ``python scripts/study.py --quick`` (docs/accuracy.md): 12 nodes per
diameter, tau = 1.5, Re = 0.2. The cheapest settings measured with 1 - E_min within 20% of the
reference (20 nodes, Re = 0.05): 5.4% off (E_min 0.951 against 0.949) in 3.5e6 node updates. The
reference itself is uncertain by about 16% (the next finest run, 16 nodes at Re = 0.1, gave 0.957),
because the film under the cell is a node or two thick at every resolution tried. At tau = 1.0
(the earlier default) E_min was 0.876, 2.4 times the reference's loss of area.

Cost of the default run: a 36 x 26 lattice, 3.7e3 steps (13 ms of physical time), 22 s on 2 CPU
cores (f64) with 117 frames, of which 5 s of stepping, plus 10-20 s of compilation on a first run.
The settle window (the approach time, 2 ms) is what the film under the cell needs to drain.
"""

import math
from dataclasses import replace

import numpy as np

from tirbc.cell.contact import relaxed_stiffness
from tirbc.cell.extremes import ShapeExtremes
from tirbc.cell.lubrication import WallLubrication
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import MODELS
from tirbc.cell.wall import Contact, WallForces
from tirbc.scenes.base import (
    CELL_DIAMETER_M,
    CELL_THICKNESS_M,
    Plan,
    Scene,
    checked_drive_scale,
    flow_scaling,
    range_over,
)
from tirbc.scenes.building import (
    build_simulation,
    cell_dynamics,
    cell_params,
    cell_summary,
    coupling_config,
    lattice_summary,
    refuse_drag_next_to_wall,
    walled_channel,
    walled_view,
)
from tirbc.scenes.params import COMMON, Param, SceneInputError, positive, with_defaults
from tirbc.units import CAPILLARY_NUMBER_DEFINITION, capillary_number

UM = 1e-6

SETTLE_AREA_RANGE = 5e-4
"""Settled: E varies by less than this over the last settle window (the approach time gap / U,
over which the film under the cell drains)."""
SETTLE_SPEED_FRACTION = 0.01
"""... and the cell moves slower than this fraction of the impact speed."""
WINDOW_GROWTH = 2.5
"""Room for the flattened cell: its bounding box may grow to this multiple of the rest one."""
CONTACT_RANGE_NODES = 0.5
"""Contact acts within this distance of the wall [nodes]."""
CONTACT_PENETRATION = 0.5
"""The contact stiffness lets the whole drive on one particle push it this fraction of the range
into it, but is no stiffer than :func:`~tirbc.cell.contact.relaxed_stiffness` of the drag."""


PAPER_IMPACT_SPEED_UM_S = 1000.0
"""The seed's impact speed [µm/s], the default of its paper models."""

RED_CELL_IMPACT_SPEED_UM_S = 200.0
"""The red cell's default impact speed [µm/s]. The drive on each particle is its share of the drag
at U (about 2e-12 N at 200 µm/s), against 3.2e-12 N per unit strain of a ring link: at 200 µm/s
the cell comes to rest with E_min 0.9998; at 300 and 400 µm/s a ring link passed the FENE law's
checked strain 0.54 at the wall (docs/scenes.md)."""


def ring_shape(ring) -> tuple[float, float, float]:
    """(height across the wall, extent along it, perimeter) of a membrane ring (n, 2) [m]."""
    ring = np.asarray(ring, dtype=float)
    extent = ring.max(axis=0) - ring.min(axis=0)
    perimeter = float(np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1).sum())
    return float(extent[1]), float(extent[0]), perimeter


def impact_speed_um_s(v) -> float:
    """--velocity-um-s, or the model's default impact speed where it is not given [µm/s]."""
    if v["velocity_um_s"] is not None:
        return v["velocity_um_s"]
    physical = MODELS[v["model"]].physical
    return RED_CELL_IMPACT_SPEED_UM_S if physical else PAPER_IMPACT_SPEED_UM_S


class Impact(Scene):
    """A red cell driven at 1000 µm/s onto a wall; reports E_max and E_min (seed Figs. 6-8)."""

    RUN_STATE = Scene.RUN_STATE + ("released_at", "release_drive_n", "drive_n", "derived")
    NAME = "impact"
    TITLE = "impact"
    OBSERVABLES = ("E_min", "E_max")
    SUMMARY_UNITS = {
        "E_max": "- (largest area ratio A/A0)",
        "E_min": "- (least area ratio A/A0)",
        "t_E_max_s": "s (simulated)",
        "t_E_min_s": "s (simulated)",
        "E_final": "- (area ratio A/A0 at the end)",
        "deformation_index_final": "- (L/D at the end)",
        "impact_speed_um_s": "µm/s",
        "drive_n": "N (per cell, after the release)",
        "launch_drag_coefficient": "- (the launch's drag over eta U d, eta the model's viscosity, d the depth)",
        "contact_time_s": "s (simulated; null: no contact)",
        "H_min_over_H0": "- (least height of the cell over its rest thickness: flattening)",
        "L_max_over_D0": "- (largest extent along the wall over the rest diameter: spreading)",
        "perimeter_ratio_max": "- (largest membrane perimeter over its rest perimeter)",
        "peak_link_strain": "- (largest |strain| of any link over the run)",
    }
    """Summary keys printed on the last line."""
    PARAMS = with_defaults(
        COMMON,
        tau=1.5,
        ks_membrane=2.5e5,
        av_membrane=10.0,
        ks_cytosol=2.5e5,
        av_cytosol=10.0,
        model="seed",
    ) + (
        positive("velocity_um_s", None, "µm/s", "impact speed U the cell is launched and driven at (default: 1000, the seed's, for the paper models; 200 for --model red-cell, whose ring cannot carry the drive at 1000)", kind=float, aliases=("speed_um_s",)),
        positive("gap_um", 2.0, "µm", "initial gap between the cell's lowest point and the wall"),
        positive("launch_time", 0.3, "D²/nu", "launch: the cell is moved at U for this many viscous times of the model"),
        positive("length", 3.0, "cell diameters", "box length along the wall (periodic)", high=50.0, aliases=("width",)),
        positive("headroom", 1.5, "cell diameters", "fluid above the cell up to the top wall", high=50.0),
        positive("max_time_us", 40000.0, "µs", "stop after this physical time if not settled"),
        positive("drive_coefficient", None, "-", "total drive on the free cell over eta U d (eta the model's viscosity, d the cell's depth; default: the drag the launch measures at U on this lattice, 97.9 at the defaults and a third more at 24 nodes)", kind=float),
        positive("contact_range_um", None, "µm", "range of the wall contact (default: half a node, 0.33 µm at 12 nodes per diameter)", kind=float),
        Param("lubrication_nodes", 0.0, "nodes", "add the sub-grid squeeze film between membrane and wall below this gap (0: none, the seed's model; tirbc.cell.lubrication)", low=0.0, high=4.0, kind=float),
    )  # fmt: skip
    COLUMNS = (
        "step",
        "time_s",
        "phase",
        "area_ratio",
        "deformation_index",
        "centroid_y_um",
        "gap_um",
        "velocity_y_um_s",
        "drive_n",
        "contact_force_n",
        "hydro_force_y_n",
        "max_strain",
        "height_ratio",
        "spread_ratio",
        "perimeter_ratio",
    )

    @classmethod
    def check(cls, v):
        refuse_drag_next_to_wall(v, "diverged about 2500 steps after contact at the defaults")
        travel = v["launch_time"] * v["reynolds"] * CELL_DIAMETER_M  # N^2/nu steps at Re nu/N
        if travel > 0.5 * v["gap_um"] * UM:
            raise SceneInputError(
                f"--launch-time={v['launch_time']} at --reynolds={v['reynolds']}: the launch moves "
                f"the cell {travel / UM:.2f} µm, more than half of --gap-um={v['gap_um']}; lower "
                "either or widen the gap"
            )
        reach = v["contact_range_um"]
        if reach is not None and reach >= v["gap_um"]:
            raise SceneInputError(
                f"--contact-range-um={reach:g}: the cell would start inside the wall's contact; "
                f"keep it below --gap-um={v['gap_um']:g}"
            )
        if v["length"] * 1.0 < 1.2:
            raise SceneInputError(f"--length={v['length']}: the box must be >= 1.2 cell diameters")

    @classmethod
    def plan(cls, v) -> Plan:
        speed = impact_speed_um_s(v) * UM
        flow = flow_scaling(v, speed, "--velocity-um-s")
        units = flow.units
        n = v["resolution"]
        height_m = v["gap_um"] * UM + CELL_THICKNESS_M + v["headroom"] * CELL_DIAMETER_M
        launch_s = cls.launch_steps_of(v) * units.dt_s
        # the run must last past the launch and the approach to the wall to see the impact
        reach_s = launch_s + v["gap_um"] * UM / speed
        return Plan(
            flow=flow,
            nx=max(int(math.ceil(v["length"] * n)), 8),
            ny=int(math.ceil(height_m / units.dx_m)),
            max_steps=int(v["max_time_us"] * UM / units.dt_s)
            if v["max_time_us"] * UM > reach_s
            else 0,
            size_flags="--resolution, --length, --headroom, --gap-um",
            too_short=(
                f"--max-time-us={v['max_time_us']}: the cell reaches the wall only after "
                f"{reach_s / UM:.4g} µs (the launch and the approach over --gap-um); raise it"
            ),
        )

    @staticmethod
    def contact_range_m(v, dx_m: float) -> float:
        """The wall contact's range [m]: --contact-range-um, else CONTACT_RANGE_NODES nodes."""
        if v["contact_range_um"] is None:
            return CONTACT_RANGE_NODES * dx_m
        return v["contact_range_um"] * UM

    @staticmethod
    def launch_steps_of(v) -> int:
        """Steps of the launch: --launch-time viscous times D²/nu of the model."""
        nu_lu = (v["tau"] - 0.5) / 3
        return max(1, int(round(v["launch_time"] * v["resolution"] ** 2 / nu_lu)))

    @classmethod
    def placements(cls, v, plan, params) -> list:
        dx = plan.flow.units.dx_m
        center = (0.5 * (plan.nx - 1) * dx, -0.5 * dx + v["gap_um"] * UM + 0.5 * CELL_THICKNESS_M)
        return [Placement(center_m=center)]

    def __init__(self, v, plan=None, networks=None):
        v, plan, networks = self.prepared(v, plan, networks)
        self.spec = v
        self.drive_scale = 1.0
        self.release_drive_n = None  # (n, 2) drive per particle from the release on [N]
        speed = impact_speed_um_s(v) * UM
        flow = plan.flow
        units = flow.units
        dx = units.dx_m
        params = cell_params(v, flow)
        nx, ny = plan.nx, plan.ny
        wall_y = -0.5 * dx
        fluid = walled_channel(v, nx, ny)
        cells = CellModel(networks, cell_dynamics(v, units.dt_s))
        lowest = cells.positions()[cells.slices[0].membrane][:, 1].min()
        cells.set_positions(cells.positions() + np.array([0.0, wall_y + v["gap_um"] * UM - lowest]))
        # drive and contact stiffness are set when the launch ends
        self.wall = WallForces(cells, wall_y, Contact(self.contact_range_m(v, dx), 1.0))
        self.wall.set_contact_stiffness(0.0)
        coupling = replace(coupling_config(v), window_growth=WINDOW_GROWTH)
        self.sim = build_simulation(v, fluid, cells, units, coupling)
        self.sim.add_force(self.wall)
        if v["lubrication_nodes"] > 0:
            self.sim.add_force(
                WallLubrication(
                    cells, [(wall_y, 1)], params.viscosity_pa_s, self.sim.depth_m,
                    range_m=v["lubrication_nodes"] * dx,
                )
            )  # fmt: skip
        self.flow, self.params, self.wall_y, self.speed = flow, params, wall_y, speed
        self.launch_steps = self.launch_steps_of(v)
        self.max_steps = max(self.launch_steps + 1, plan.max_steps)
        tau_cell = max(params.tau_membrane_s, params.tau_cytosol_s)
        approach = v["gap_um"] * UM / speed
        self.settle_window_s = max(approach, tau_cell, 20 * units.dt_s)
        # the film under the cell slows its approach: contact after about 1.5 approach times at
        # the defaults (3.07 ms of 2 ms), settled one settle window later (6.3 ms in all)
        self.expected_steps = min(
            self.max_steps,
            self.launch_steps + int((3 * approach + 4 * tau_cell) / units.dt_s),
        )
        # the CSV: 400 rows over about twice the expected run (the extremes in the summary are
        # taken at every step, whatever this cadence)
        long_run = self.launch_steps + int((6 * approach + 4 * tau_cell) / units.dt_s)
        self.sample_every = max(1, min(self.max_steps, long_run) // 400)
        self.view = walled_view(v, nx, ny, dx, "impact")
        self.released_at = None
        self.drive_n = 0.0
        self.rest_area = cells.observe(0).area_m2
        self.rest_shape = ring_shape(cells.positions()[cells.slices[0].membrane])
        self.extremes = ShapeExtremes(cells, 0)
        self.sim.add_observer(self.extremes)
        cells.hold(0, (0.0, -speed))
        self.average_steps = max(1, self.launch_steps // 4)
        self.derived = {
            **lattice_summary(flow, nx, ny),
            "launch_steps": self.launch_steps,
            "max_steps": self.max_steps,
            "settle_window_s": self.settle_window_s,
            "cell_relaxation_time_s": tau_cell,
            "capillary_number": capillary_number(
                params.viscosity_pa_s, speed, params.ks_membrane_n, params.particle_diameter_m
            ),
            "capillary_number_definition": CAPILLARY_NUMBER_DEFINITION,
            "ring_link_stiffness_n": params.ks_membrane_n * flow.similarity.factor,
            "wall_y_m": wall_y,
        }

    # ------------------------------------------------------------------ phases
    def next_event_step(self):
        return self.launch_steps - self.average_steps if self.released_at is None else None

    def set_drive_scale(self, scale: float) -> None:
        """The impact's drive is the force on each particle that keeps the free cell at the
        launch speed (minus the launch's mean hydrodynamic force); scaled from the release on (a
        scale set during the launch takes effect at the release). The contact stiffness stays
        the one set at the release."""
        scale = checked_drive_scale(scale)
        self.drive_scale = scale
        if self.release_drive_n is not None:
            self.wall.set_drive(np.asarray(self.release_drive_n) * scale)

    def before_chunk(self):
        sim = self.sim
        if self.released_at is None and sim.steps >= self.launch_steps - self.average_steps:
            forces = []
            while sim.steps < self.launch_steps or not forces:
                sim.step(1)
                forces.append(sim.hydrodynamic_forces())
            sim.check_health()
            self._release(np.mean(forces, axis=0))

    def _release(self, launch_force):
        """End of the launch: the drive is minus the mean hydrodynamic force on each particle
        over the launch's last quarter, and the cell is set free with drive and wall contact."""
        sim = self.sim
        cells = sim.cells
        per = -launch_force
        viscous_n = self.params.viscosity_pa_s * self.speed * sim.depth_m  # eta U d
        if self.spec["drive_coefficient"] is not None:  # the launch's distribution, rescaled
            per *= self.spec["drive_coefficient"] * viscous_n / float(-per[:, 1].sum())
        drive = float(-per[:, 1].sum())
        self.drive_n = drive  # at drive scale 1; the force in force is drive_n * drive_scale
        dx = sim.units.dx_m
        contact_range = self.contact_range_m(self.spec, dx)
        k = drive / (CONTACT_PENETRATION * contact_range)
        gamma = cells.least_membrane_drag()  # the coupling's drag, as set
        k = min(k, relaxed_stiffness(gamma, sim.units.dt_s))
        self.release_drive_n = per.tolist()  # plain data, for the checkpoint's scene state
        self.wall.set_drive(per * self.drive_scale)
        self.wall.set_contact_stiffness(k)
        cells.release(0)
        self.released_at = sim.steps
        self.derived["drive_n"] = drive
        self.derived["launch_drag_coefficient"] = float(launch_force[:, 1].sum()) / viscous_n
        self.derived["contact_stiffness_n_m"] = k

    # ------------------------------------------------------------------ observables
    def sample(self) -> dict:
        sim = self.sim
        cells = sim.cells
        obs = cells.observe(0)
        ring = cells.positions()[cells.slices[0].membrane]
        gap = float(ring[:, 1].min() - self.wall_y)
        hydro = sim.hydrodynamic_force(0)
        contact = self.wall.total_contact_force_n()
        return {
            "step": sim.steps,
            "time_s": sim.time_s,
            "phase": "launch" if self.released_at is None else "free",
            "area_ratio": obs.area_m2 / self.rest_area,
            "deformation_index": obs.deformation_index,
            "centroid_y_um": (obs.centroid_m[1] - self.wall_y) / UM,
            "gap_um": gap / UM,
            "velocity_y_um_s": obs.velocity_m_s[1] / UM,
            "drive_n": self.drive_n * self.drive_scale,
            "contact_force_n": contact,
            "hydro_force_y_n": float(hydro[1]),
            "max_strain": obs.max_abs_strain,
            **{
                f"{name}_ratio": value / rest
                for name, value, rest in zip(
                    ("height", "spread", "perimeter"),
                    ring_shape(ring),
                    self.rest_shape,
                    strict=True,
                )
            },
        }

    def settled(self, log) -> bool:
        if self.contact_at is None:
            return False
        t = log.rows[-1]["time_s"]
        if t - self.contact_at < self.settle_window_s:
            return False
        slow = abs(log.rows[-1]["velocity_y_um_s"]) < SETTLE_SPEED_FRACTION * impact_speed_um_s(
            self.spec
        )
        return slow and range_over(log, "area_ratio", t - self.settle_window_s) < SETTLE_AREA_RANGE

    def undeveloped(self, log) -> str | None:
        if self.contact_at is None:
            return "the cell had not reached the wall, so its area had not met the impact"
        since = log.rows[-1]["time_s"] - self.contact_at
        if since < self.settle_window_s:
            return (
                f"the cell had been at the wall for {since * 1e6:.3g} µs, less than the "
                f"{self.settle_window_s * 1e6:.3g} µs its deformation needs to pass its extremes"
            )
        return None

    def label(self, row) -> str:
        return f"E = {row['area_ratio']:.4f}  gap = {row['gap_um']:5.2f} µm"

    @property
    def contact_at(self) -> float | None:
        """Time at the end of the first step in which the wall pushed on the cell [s], or None
        before it has (dated at every step by the wall's contact term, whatever the rows'
        cadence)."""
        apply = self.wall.first_contact_apply()
        return None if apply is None else (apply + 1) * self.sim.units.dt_s

    def summary(self, log) -> dict:
        ext = self.extremes.extremes()
        area_lo, area_lo_at, area_hi, area_hi_at = ext["area_m2"]
        dt = self.sim.units.dt_s
        rest_h, rest_l, rest_p = self.rest_shape
        last = log.rows[-1]
        return {
            "E_max": area_hi / self.rest_area,
            "E_min": area_lo / self.rest_area,
            "t_E_max_s": area_hi_at * dt,
            "t_E_min_s": area_lo_at * dt,
            "E_final": last["area_ratio"],
            "max_area_change": max(area_hi / self.rest_area - 1, 1 - area_lo / self.rest_area),
            "deformation_index_final": last["deformation_index"],
            "impact_speed_um_s": impact_speed_um_s(self.spec),
            "drive_n": self.drive_n,
            "launch_drag_coefficient": self.derived.get("launch_drag_coefficient"),
            "contact_time_s": self.contact_at,
            "H_min_over_H0": ext["height_m"][0] / rest_h,
            "L_max_over_D0": ext["spread_m"][2] / rest_l,
            "perimeter_ratio_max": ext["perimeter_m"][2] / rest_p,
            "peak_link_strain": ext["max_abs_strain"][2],
            **cell_summary(self.spec),
        }


def main(argv=None) -> int:
    from tirbc.scenes.runner import main as run

    return run(Impact, argv)
