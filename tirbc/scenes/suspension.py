"""Suspension: red cells at a given haematocrit carried by plasma through a 2D channel; reports the
cell-free layer at each wall, the tube over the discharge haematocrit (the Fåhræus effect) and the
apparent viscosity relative to plasma (the Fåhræus–Lindqvist effect).

Physics. ``--cells`` cells between two walls ``--width-um`` apart, in a channel periodic along x
whose length makes the cells' area fraction the tube haematocrit H_T = Σ A_c / (L W)
(``--haematocrit``). A uniform pressure gradient G drives the flow: a body force on the lattice's
fluid nodes and, on each cell, the push G A_c d of the gradient on the fluid it encloses, as the
linear pressure on its ring (:class:`~tirbc.cell.forces.PressureGradient`; ``--pressure-push
false`` leaves it out). G is the gradient that would move plasma
alone at the mean velocity U_0 (``--velocity-um-s``). The cells start at rest in plasma's
Poiseuille profile, lying along the flow in staggered rows, or where those do not fit, standing
across it in columns, tilted at random (``--seed``); where neither fits at rest shape, shrunk
about their centres, to grow to full size in the flow over GROWTH_WIDTHS channel widths before the
start-up (a packed start, ``start_scale`` < 1: :mod:`tirbc.scenes.growth`).
Cells repel each other within a short range (:class:`~tirbc.cell.contact.CellContact`) and are
pushed off the walls (:class:`~tirbc.cell.wall.ChannelWalls`); both ranges are
``--contact-range-um`` (1.14 µm, fixed in metres whatever the resolution, and never under
``CONTACT_RANGE_NODES`` nodes), so that two membranes stay more than
:data:`~tirbc.cell.contact.MIN_GAP_NODES` apart and every lattice link crosses at most one. Each
membrane is also kept from crossing itself, by the same repulsion from its own ring's segments
within ``--self-contact-um`` (0.61 µm, 3/4 of the rest cell's waist; ``crossed_cells`` in the CSV
counts the membranes that cross themselves all the same).

Observables, sampled in time and averaged over the rows after ``--develop`` channel widths of
travel (at U_0):
- the cell-free layer at each wall: in each lattice column that a membrane crosses, the distance from
  the wall to the nearest membrane point, averaged over those columns;
- U, the suspension's mean velocity: the fluid nodes' flux plus, for each cell, the nodes it
  covers times its centroid velocity, over the channel's area (the covered nodes, not the
  polygon's area, are what the fluid's flux leaves out); the relative apparent viscosity is U_0' / U, with
  U_0' the mean velocity of plasma alone on the same lattice at the same G (run before the cells
  start: the half-way walls' slip is in both);
- H_T / H_D = U / V_cells, V_cells the cells' area-weighted mean velocity: the discharge
  haematocrit H_D is the cells' share of the flux;
- the smallest gap between two membranes over every step (``min_membrane_gap_nodes``).
The run stops when the means of the relative viscosity, the two layers and H_T / H_D over the last
``--window`` channel widths of travel agree with those of the window before within
``SETTLE_RELATIVE`` (or at ``--max-time-ms``).

What 2D keeps and neglects: the cells are the seed's membrane ring (``--model membrane``, with
bending and the area penalty) in a plane flow between plates, so a "cell" is an infinitely long
cylinder of the biconcave cross-section, and the haematocrit is an area fraction. Cells cannot
pass each other out of the plane, and a plane channel has no azimuthal direction to spread into:
2D layers and viscosities are comparable with 3D tubes in trend, not in value (docs/scenes.md).

Dimensionless numbers kept: the capillary number, the confinement D / W and H_T exactly; the
Reynolds number is raised to ``--reynolds`` (physical Re 7e-3 at 1 mm/s).

Defaults and cost: 8 cells, H_T = 0.2 in a 20 µm channel (26 µm long), U_0 = 1 mm/s, 12 nodes per
cell diameter (a 40 x 31 lattice), f64: settled after 1.4e5 steps (640 ms), about 31 s on 2 CPU
cores with 61 frames (docs/scenes.md). f32 loses the precision the contact needs as the cells'
coordinates grow along the periodic channel (docs/scenes.md).
"""

import math
from dataclasses import replace

import numpy as np

from tirbc.cell.contact import MIN_GAP_NODES, CellContact, relaxed_stiffness, stiffness_limit
from tirbc.cell.geometry import polygon_area
from tirbc.cell.model import CellModel
from tirbc.cell.network import placed_size, rbc_rest_positions
from tirbc.cell.ring_checks import crossed_rings
from tirbc.cell.wall import ChannelWalls, Contact
from tirbc.coupling.config import CouplingConfig
from tirbc.scenes.base import (
    Plan,
    Scene,
    checked_drive_scale,
    flow_scaling,
    reference_relaxation_steps,
    shorter_than_a_step,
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
    walled_channel,
    walled_view,
)
from tirbc.scenes.films import LUBRICATION, add_films, check_film_range
from tirbc.scenes.growth import Growth, shrunk_too_stiff
from tirbc.scenes.params import (
    COMMON,
    PRESSURE_PUSH,
    Param,
    SceneInputError,
    positive,
    with_defaults,
)
from tirbc.scenes.suspension_contact import (
    CONTACT_RANGE_M,  # noqa: F401  (the suspension's constants, imported from here too)
    CONTACT_RANGE_NODES,  # noqa: F401
    contact_range_m,
    self_contact_range_m,
)
from tirbc.scenes.suspension_geometry import (
    LAYOUTS,
    START_SCALES,
    cell_free_layers,
    packed_start,
    suspension_flow,
)
from tirbc.scenes.suspension_schedule import STOP_WINDOWS, schedule
from tirbc.units import nu_from_tau

UM = 1e-6

REFERENCE_TRAVEL = 1.0
"""Each cell's interior reference density relaxes towards the mean density around it over the
time the cell takes to travel this many of its diameters at U_0 (about 1700 steps at the
defaults; ``CouplingConfig.reference_relaxation_steps``). Taken at once, as the impact and the
detachment do, it let the cells' areas and the lattice's sound drive each other at 18 nodes per
diameter and tau 1 (docs/accuracy.md). The channel does the same at its ``--reference-travel``,
1 by default."""
START_GAP_NODES = 2.0
"""Least gap between two cells, or a cell and a wall, at the start [nodes] (at least the contact's
range)."""
SETTLE_RELATIVE = 0.03
"""Settled: each observable's mean over the last window within this fraction of the window
before's (the cell-free layers: of the channel's half width)."""
PLASMA_STEPS_PER_DIFFUSION = 3.0
"""The plasma-alone run lasts this many diffusion times W² / ν. It starts from the analytic
profile, 1e-4 from the lattice's own; its slowest mode decays as exp(−π² ν t / W²), to 1e-13 of
that in three: at the defaults the mean moved by 5e-14 relative between three and six diffusion
times, round-off's size (6 took 0.9 s of start-up)."""
PLASMA_COLUMNS = 3
"""Columns of the plasma-alone lattice (the fewest a lattice takes; the flow does not vary along
x)."""


def rest_ring_m(params) -> np.ndarray:
    """(n_membrane, 2) the rest cell's membrane polygon in its body frame [m]."""
    return rbc_rest_positions(params)[: params.n_membrane]


def cell_area_m2(values: dict, flow) -> float:
    """The area of the rest cell's membrane polygon [m²]."""
    return abs(polygon_area(rest_ring_m(cell_params(values, flow))))


def channel_length_m(values: dict, area_m2: float) -> float:
    """L from H_T = n A_c / (L W)."""
    return values["cells"] * area_m2 / (values["haematocrit"] * values["width_um"] * UM)


class Suspension(Scene):
    """Red cells at a given haematocrit through a 2D channel; reports the cell-free layer, H_T/H_D
    and the relative apparent viscosity."""

    NAME = "suspension"
    TITLE = "suspension"
    OBSERVABLES = ("relative_apparent_viscosity", "cell_free_layer_um")
    SUMMARY_UNITS = {
        "relative_apparent_viscosity": "- (plasma's mean velocity over the suspension's, same gradient)",
        "tube_over_discharge_haematocrit": "- (H_T / H_D)",
        "cell_free_layer_um": "µm (mean of the two walls')",
        "cell_free_layer_bottom_um": "µm",
        "cell_free_layer_top_um": "µm",
        "developed": "- (true: averaged after the start-up)",
        "averaged_from_s": "s (simulated)",
        "averaged_rows": "- (count of CSV rows)",
        "min_membrane_gap_nodes": "lattice spacings",
        "min_gap_allowed_nodes": "lattice spacings",
        "max_crossed_cells": "- (the most membranes crossing themselves at once, over the rows)",
        "tube_haematocrit": "- (cells' area fraction H_T)",
        "cells": "- (count)",
        "start_layout": "- (rows or columns)",
        "start_scale": "- (the cells' size at the start over the rest cell's: below 1, a packed start grown in the flow)",
        "width_um": "µm",
    }
    PARAMS = with_defaults(COMMON, resolution=12.0, reynolds=0.5, model="red-cell") + (
        PRESSURE_PUSH,
        positive("haematocrit", 0.2, "-", "tube haematocrit: the cells' area over the channel's", high=0.45),
        Param("cells", 8, "-", "number of cells", low=2, high=1024),
        positive("width_um", 20.0, "µm", "channel width (wall to wall)"),
        positive("velocity_um_s", 1000.0, "µm/s", "mean velocity of plasma alone at the imposed pressure gradient"),
        positive("develop", None, "channel widths of travel", "start-up left out of the averages, after a packed start's growth (default: 10 from rows along the flow, 30 from columns across it)", kind=float),
        positive("window", 10.0, "channel widths of travel", "settled when the means over the last two such windows agree"),
        positive("max_time_ms", None, "ms", f"stop after this physical time if not settled (default: the start-up and {STOP_WINDOWS:g} windows)", kind=float),
        Param("seed", 1, "-", "seed of the cells' random tilts at the start", low=0),
        positive("contact_range_um", None, "µm", "range of the cell–cell and cell–wall repulsion (default: 1.14, or 1.75 nodes where the lattice is coarser than 12 nodes per diameter)", kind=float),
        Param("self_contact_um", None, "µm", "range of each membrane's repulsion from its own ring, which keeps it from crossing itself (default: 3/4 of the rest cell's waist, 0.61; 0: none)", low=0.0, kind=float),
        LUBRICATION,
    )  # fmt: skip
    COLUMNS = ("step", "time_s", "cell_free_layer_bottom_um", "cell_free_layer_top_um",
               "mean_velocity_um_s", "cell_velocity_um_s", "relative_apparent_viscosity",
               "tube_over_discharge_haematocrit", "min_gap_nodes", "area_ratio",
               "crossed_cells")  # fmt: skip
    """``min_gap_nodes``: the least gap between two membranes since the last row, over every step;
    ``area_ratio``: A / A_0 of the cell farthest from its rest area; ``crossed_cells``: how many
    membranes cross themselves (:func:`~tirbc.cell.ring_checks.crossed_rings`)."""

    @classmethod
    def plan(cls, v) -> Plan:
        flow = flow_scaling(v, v["velocity_um_s"] * UM, "--velocity-um-s")
        dx = flow.units.dx_m
        length = channel_length_m(v, cell_area_m2(v, flow))
        # the longest any start can take; the scene stops its own start sooner
        max_time_ms = schedule(v, None, True).stop_s * 1e3
        reach = contact_range_m(v, dx)  # both ranges checked before Taichi starts
        self_contact_range_m(v, rest_ring_m(cell_params(v, flow)), reach)
        if v["lubrication_nodes"] > 0:
            check_film_range(v, dx, reach)
        return Plan(
            flow=flow,
            nx=max(int(round(length / dx)), 8),
            ny=int(round(v["width_um"] * UM / dx)),
            max_steps=int(max_time_ms * 1e-3 / flow.units.dt_s),
            size_flags="--resolution, --width-um, --cells, --haematocrit",
            too_short=shorter_than_a_step(
                {**v, "max_time_ms": max_time_ms}, flow.units.dt_s, "--velocity-um-s"
            ),
        )

    @classmethod
    def placements(cls, v, plan, params) -> list:
        """Where the cells start, each at its size (below 1: a packed start; in rows only where a
        cell lying along the channel has room in the moving boundary), or SceneInputError naming
        the flags when they do not fit even at the smallest size."""
        dx, ring = plan.flow.units.dx_m, rest_ring_m(params)
        gap = max(START_GAP_NODES * dx, contact_range_m(v, dx))
        lying = CouplingConfig().window_nodes(np.ptp(ring[:, 0]) / dx) <= plan.nx
        placements = packed_start(v["cells"], plan.nx * dx, plan.ny * dx, ring - ring.mean(axis=0),
                                  gap, np.random.default_rng(v["seed"]),
                                  layouts=LAYOUTS if lying else ("columns",))  # fmt: skip
        if placements is None:
            raise SceneInputError(
                f"--haematocrit={v['haematocrit']:g}, --cells={v['cells']}, --width-um="
                f"{v['width_um']:g}: the cells do not fit in rows or columns in the "
                f"{plan.nx * dx / UM:.3g} x {plan.ny * dx / UM:.3g} µm channel with "
                f"{START_GAP_NODES:g} nodes between them at --resolution={v['resolution']:g}, "
                f"even shrunk to {min(START_SCALES):g} of their size; lower the haematocrit or "
                "widen the channel"
            )
        return placements

    @classmethod
    def check_cell(cls, values, plan, params, net) -> None:
        problem = shrunk_too_stiff(net, cell_dynamics(values, plan.dt_s), values["cell_substeps"])
        if problem:
            raise SceneInputError(
                f"--haematocrit={values['haematocrit']:g}, --cells={values['cells']}: {problem}"
            )

    def __init__(self, v, plan=None, networks=None):
        v, plan, networks = self.prepared(v, plan, networks)
        self.values = v
        flow = plan.flow
        units = flow.units
        dx = units.dx_m
        nx, ny = plan.nx, plan.ny
        nu = nu_from_tau(v["tau"])
        self.u0_target_lu = units.velocity_to_lattice(v["velocity_um_s"] * UM)
        g = poiseuille_body_force(nu, self.u0_target_lu, ny)
        self.body_force_lu = g
        self.drive_scale = 1.0
        # plasma alone at this gradient on this lattice: the reference of the viscosity
        self.plasma_mean_lu = self._plasma_mean_velocity(v, nx, ny, g, nu)
        fluid = walled_channel(v, nx, ny, body_force=(g, 0.0))
        u = np.zeros((nx, ny, 2))
        y = np.arange(ny) + 0.5
        u[:, :, 0] = 6.0 * self.u0_target_lu * y * (ny - y) / ny**2
        fluid.initialize(u=u)
        cells = CellModel(networks, cell_dynamics(v, units.dt_s))
        start_scale = placed_size(networks[0])  # a packed start's cells grow in the flow
        areas = np.array([cells.observe(c).area_m2 for c in range(cells.n_cells)])
        self.areas_m2 = areas / start_scale**2  # at full size
        cells.set_size_scale(start_scale)
        # the cells' interior pressure follows their surroundings over the time a cell takes to
        # move its own length, not the lattice's sound (REFERENCE_TRAVEL)
        relax = reference_relaxation_steps(REFERENCE_TRAVEL, v["velocity_um_s"] * UM, units.dt_s)
        coupling = replace(coupling_config(v), reference_relaxation_steps=relax)
        self.sim = sim = build_simulation(v, fluid, cells, units, coupling)
        gamma = cells.least_membrane_drag()  # the coupling's drag, as set
        k = relaxed_stiffness(gamma, units.dt_s)
        reach = contact_range_m(v, dx)
        wall_bottom, wall_top = -0.5 * dx, (ny - 0.5) * dx  # the half-way walls
        self.self_reach_m = self_contact_range_m(v, rest_ring_m(cell_params(v, flow)), reach)
        self.contact = CellContact(
            cells, reach, k, (-0.5 * dx, wall_bottom), (nx * dx, ny * dx), (True, False),
            self.self_reach_m,
        )  # fmt: skip
        self.walls = ChannelWalls(cells, wall_bottom, wall_top, Contact(reach, k))
        for term in (self.contact, self.walls):
            sim.add_force(term)
        add_films(v, sim, self.contact, ((wall_bottom, 1), (wall_top, -1)), flow)
        self.pressure = pressure_push(v, sim, g)
        self.rest_area = self.areas_m2.copy()  # full size
        self.units, self.nx, self.ny = units, nx, ny
        # lying along the flow (rows) or standing across it (columns), tilted by at most TILT_RAD
        ring = networks[0].positions_m[: networks[0].n_membrane]
        self.start_layout = "rows" if np.ptp(ring[:, 0]) > np.ptp(ring[:, 1]) else "columns"
        phases = schedule(v, self.start_layout, start_scale < 1.0)
        self.growth = Growth(start_scale, int(math.ceil(phases.growth_s / units.dt_s)))
        self.develop_s, self.window_s = phases.develop_s, phases.window_s
        self.max_steps = min(plan.max_steps, int(math.ceil(phases.stop_s / units.dt_s)))
        self.expected_steps = min(
            self.max_steps, int((self.develop_s + 2 * self.window_s) / units.dt_s)
        )
        self.sample_every = max(1, self.expected_steps // 600)
        self.view = walled_view(v, nx, ny, dx, "suspension")
        self.derived = {
            **lattice_summary(flow, nx, ny),
            "length_um": nx * dx / UM,
            "tube_haematocrit": float(self.areas_m2.sum() / (nx * ny * dx * dx)),
            "body_force_lu": g,
            "plasma_mean_velocity_lu": self.plasma_mean_lu,
            "plasma_mean_velocity_target_lu": self.u0_target_lu,
            "contact_range_nodes": reach / dx,
            "contact_range_um": reach / UM,
            "self_contact_range_um": self.self_reach_m / UM,
            "contact_stiffness_n_m": k,
            "contact_stiffness_limit_n_m": stiffness_limit(gamma, units.dt_s),
            "min_gap_allowed_nodes": MIN_GAP_NODES,
            "start_layout": self.start_layout,
            "start_scale": start_scale,
            "growth_s": phases.growth_s,
            "develop_s": self.develop_s,
            "window_s": self.window_s,
            "max_steps": self.max_steps,
        }

    @staticmethod
    def _plasma_mean_velocity(v, nx, ny, g, nu) -> float:
        """Mean velocity of plasma alone at body force ``g`` on this lattice [lattice units],
        run from the analytic profile for PLASMA_STEPS_PER_DIFFUSION diffusion times."""
        fluid = walled_channel(v, PLASMA_COLUMNS, ny, body_force=(g, 0.0))
        y = np.arange(ny) + 0.5
        u = np.zeros((PLASMA_COLUMNS, ny, 2))
        u[:, :, 0] = g / (2 * nu) * y * (ny - y)
        fluid.initialize(u=u)
        fluid.step(int(PLASMA_STEPS_PER_DIFFUSION * ny**2 / nu) + 1)
        return float(fluid.velocity()[..., 0].mean())

    def set_drive_scale(self, scale: float) -> None:
        """The suspension's drive is its pressure gradient: the body force on the fluid and its
        push on the cells' interiors, scaled together."""
        scale = checked_drive_scale(scale)
        self.drive_scale = scale
        self.sim.fluid.set_body_force(self.body_force_lu * scale, 0.0)
        if self.pressure is not None:
            self.pressure.set(pressure_gradient_pa_m(self.units, self.body_force_lu * scale))

    def next_event_step(self) -> int | None:
        """The next change of a packed start's size (None once grown)."""
        return self.growth.next_step_after(self.sim.steps)

    def before_chunk(self) -> None:
        """Give the cells the size the growth has reached (a packed start)."""
        size = self.growth.size_at(self.sim.steps)
        if size != self.sim.cells.size_scale:
            self.sim.cells.set_size_scale(size)

    # ------------------------------------------------------------------ observables
    def sample(self) -> dict:
        sim = self.sim
        cells = sim.cells
        dx, to_si = self.units.dx_m, self.units.dx_m / self.units.dt_s
        pos = cells.positions()
        vel = cells.velocities()
        rings = [pos[s.membrane] for s in cells.slices]
        area_now = np.array([abs(polygon_area(ring)) for ring in rings])
        centroid_u = np.array([float(vel[s.membrane, 0].mean()) for s in cells.slices])
        bottom, top = cell_free_layers(rings, self.nx, self.ny, dx)
        covered = sim.covered_cells()
        fluid_u = sim.fluid.velocity()[..., 0]  # lattice units
        fluid_u[covered >= 0] = 0.0
        covered_m2 = np.bincount(covered[covered >= 0], minlength=cells.n_cells) * dx * dx
        plasma_u = self.plasma_mean_lu * to_si * self.drive_scale
        flow = suspension_flow(fluid_u, to_si, dx, area_now, centroid_u, plasma_u, covered_m2)
        # against the rest area the cells have now (a packed start's grows)
        ratio = area_now / (self.rest_area * self.growth.size_at(sim.steps) ** 2)
        gap = self.contact.min_gap_since_m() / dx
        self.contact.reset_min_gap()
        return {
            "step": sim.steps,
            "time_s": sim.time_s,
            "cell_free_layer_bottom_um": bottom / UM,
            "cell_free_layer_top_um": top / UM,
            "mean_velocity_um_s": flow["mean_velocity_m_s"] / UM,
            "cell_velocity_um_s": flow["cell_velocity_m_s"] / UM,
            "relative_apparent_viscosity": flow["relative_apparent_viscosity"],
            "tube_over_discharge_haematocrit": flow["tube_over_discharge_haematocrit"],
            "min_gap_nodes": min(gap, self.contact.reach_m / dx),
            "area_ratio": float(ratio[np.argmax(np.abs(ratio - 1.0))]),
            "crossed_cells": int(crossed_rings(rings).sum()),
        }

    def _means(self, log, since_s, until_s) -> dict | None:
        t = log.column("time_s")
        rows = (t >= since_s) & (t < until_s)
        if rows.sum() < 3:
            return None
        return {
            key: float(np.nanmean(log.column(key)[rows]))
            for key in (
                "relative_apparent_viscosity",
                "tube_over_discharge_haematocrit",
                "cell_free_layer_bottom_um",
                "cell_free_layer_top_um",
            )
        }

    def settled(self, log) -> bool:
        t = log.rows[-1]["time_s"]
        if t < self.develop_s + 2 * self.window_s:
            return False
        last = self._means(log, t - self.window_s, math.inf)
        before = self._means(log, t - 2 * self.window_s, t - self.window_s)
        if last is None or before is None:
            return False
        half_width_um = 0.5 * self.values["width_um"]
        for key, value in last.items():
            scale = half_width_um if key.startswith("cell_free") else abs(before[key])
            if not abs(value - before[key]) <= SETTLE_RELATIVE * scale:
                return False
        return True

    def undeveloped(self, log) -> str | None:
        t, need = log.rows[-1]["time_s"], self.develop_s + self.window_s
        if t >= need:
            return None
        return (
            f"the suspension ran {t * 1e3:.3g} ms of the {need * 1e3:.3g} ms its statistics need "
            "(start-up and one averaging window: --develop, --window)"
        )

    def label(self, row) -> str:
        def shown(key, digits):
            value = row[key]
            return f"{value:.{digits}f}" if math.isfinite(value) else "–"

        return (
            f"cell-free layer {shown('cell_free_layer_bottom_um', 2)} / "
            f"{shown('cell_free_layer_top_um', 2)} µm"
            f"  rel. viscosity {shown('relative_apparent_viscosity', 3)}"
            f"  H_T/H_D {shown('tube_over_discharge_haematocrit', 3)}"
        )

    def summary(self, log) -> dict:
        t = log.column("time_s")
        developed = float(t[-1]) >= self.develop_s + self.window_s
        # a run stopped before the start-up was over is averaged over its second half, and says so
        since = self.develop_s if developed else 0.5 * float(t[-1])
        means = self._means(log, since, math.inf) or {}
        bottom = means.get("cell_free_layer_bottom_um")
        top = means.get("cell_free_layer_top_um")
        layer = None if bottom is None or top is None else 0.5 * (bottom + top)
        return {
            "relative_apparent_viscosity": means.get("relative_apparent_viscosity"),
            "tube_over_discharge_haematocrit": means.get("tube_over_discharge_haematocrit"),
            "cell_free_layer_um": layer,
            "cell_free_layer_bottom_um": bottom,
            "cell_free_layer_top_um": top,
            "developed": developed,
            "averaged_from_s": since,
            "averaged_rows": int((t >= since).sum()),
            "min_membrane_gap_nodes": float(np.min(log.column("min_gap_nodes"))),
            "min_gap_allowed_nodes": MIN_GAP_NODES,
            "max_crossed_cells": int(np.max(log.column("crossed_cells"))),
            "tube_haematocrit": self.derived["tube_haematocrit"],
            "cells": self.values["cells"],
            "start_layout": self.start_layout,
            "start_scale": self.growth.start_scale,
            "width_um": self.values["width_um"],
            **cell_summary(self.values),
        }


def main(argv=None) -> int:
    from tirbc.scenes.runner import main as run

    return run(Suspension, argv)
