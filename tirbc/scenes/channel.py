"""Channel: a red cell carried by plasma through a 9.3 µm channel (the seed's Figs. 9-11, after
Tsukada et al. 2001); reports the deformation index DI = L / D when the shape has settled.

Physics. Plane Poiseuille flow between two walls 9.3 µm apart, periodic along the channel and
driven by a uniform body force (a pressure gradient) whose cell-free mean velocity is ``--velocity``.
A periodic channel a few cells long stands for the seed's long channel with a plug inlet and an
open outlet: far from both, the flow is the same fully developed profile, and the cell never meets
an inlet. The cell starts at its rest shape on the mid-line, its diameter across the channel (a cell
entering a capillary narrower than itself turns so), in the undisturbed profile. It is carried
along, bends into a parachute and settles to a steady shape in the frame moving with it.
DI = L / D: its length along the flow over its width across it (the seed's Fig. 9), sampled in
time; the run stops when DI has varied by less than 1% (``SETTLE_DI_RANGE``) over the last window
(the time the cell takes to travel its diameter). Reported: the settled DI, the cell's length
along the flow (µm), its speed, its largest area change, the DI history (series.csv).

Dimensionless numbers kept (similarity scaling): the capillary number eta U d_p / Ks, the link relaxation
time over the flow time (Av/Ks)/(D/U), all exactly, and the confinement D / W = 0.84 to the
nearest node (the lattice's width is a whole number of nodes: 9.38 µm, D / W = 0.833, at 20, 30,
40, 60 and 80 nodes per diameter; 9.23 µm at 50); the Reynolds number is raised to ``--reynolds``
(physical Re 6e-4 at 0.1 mm/s).

Defaults: the ``red-cell`` model at 0.1 mm/s (Fig. 10): the seed's 20-particle membrane ring, no
cytosol particles, with a FENE tension law whose modulus and viscosity (3.30e-6 N/m, 1.10e-10 N s/m)
are fitted to Hochmuth et al.'s (1970) cell lengths, bending (1.8e-19 J), the enclosed-area
penalty (1000 Pa) and the driving pressure's push (docs/cell_model.md section 5a). Why this model,
measured with ``python scripts/reproduce.py --fig11`` (docs/scenes.md): the seed's network
(``--model seed``) keeps its rest shape up to 0.7 mm/s (DI 0.328), where real cells are strongly
deformed; at a softer force scale without the area penalty it lost 33% of its area at 0.4 mm/s;
with the cytosol links kept, a cytosol link tore (strain 1) at 1.5 mm/s. The red cell becomes a
parachute 3.9-6.6 µm long over 0.1-1.5 mm/s, losing at most 0.12% of its area.

Numerical defaults: 40 nodes per cell diameter (dx = 0.195 µm, 3.8 nodes between the cell's rim
and each wall), tau = 1.0, Re = 0.2, ``--reference-travel 1``. Measured with ``python
scripts/convergence.py channel --workers 2`` (docs/accuracy.md): the settled DI at 0.1 mm/s is
0.6030 / 0.6111 / 0.6107 at 40 / 60 / 80 nodes, so the default is within 1.3% of the finer runs
(the spread of the three: their convergence is not monotone, so no order is claimed); tau 1.5
moves it by -1.0% and a quarter of the Reynolds number by -0.9%. At 20 nodes (``--resolution 20
--reference-travel 0``, the default until the study above) DI was 5.2% off. At 40 nodes and 700
µm/s or more the lattice's sound tears the cell unless its interior reference density follows its
surroundings slowly, over a diameter of travel (``--reference-travel``; docs/accuracy.md, "A soft
cell against the lattice's sound"); at 20 nodes and 0.1 mm/s that moves DI by 6e-5. The red
cell's force scale, fitted at 20 nodes, fits the same at 40 (docs/cell_model.md).

Cost of the default run: a 160 x 48 lattice, 1.8e5 steps (0.30 s simulated, four diameters of
travel), 48 s on 2 CPU cores (f64) with 104 frames, of which 43 s of stepping.
"""

import math
from dataclasses import replace

import numpy as np

from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.scenes.base import (
    CELL_DIAMETER_M,
    Plan,
    Scene,
    checked_drive_scale,
    flow_scaling,
    range_over,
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
from tirbc.scenes.params import (
    COMMON,
    PRESSURE_PUSH,
    Param,
    SceneInputError,
    positive,
    with_defaults,
)
from tirbc.units import CAPILLARY_NUMBER_DEFINITION, capillary_number, nu_from_tau

UM = 1e-6

SETTLE_DI_RANGE = 0.01
"""Settled: DI varies by less than this fraction of itself over the last settle window."""
MIN_GAP_NODES = 2.0
"""Nodes needed between the cell and each wall at the start."""


class Channel(Scene):
    """A red cell carried through a 9.3 µm channel; reports the deformation index DI (seed Figs.
    9-11)."""

    NAME = "channel"
    TITLE = "channel"
    OBSERVABLES = ("deformation_index",)
    SUMMARY_UNITS = {
        "deformation_index": "- (DI = L / D at the end)",
        "deformation_index_window_range": "- (max - min of DI over the last settle window)",
        "length_um": "µm (cell length along the flow, mean over the last settle window)",
        "cell_velocity_um_s": "µm/s (mean over the last settle window)",
        "mean_flow_velocity_um_s": "µm/s (mean velocity of the flow without the cell)",
        "area_ratio": "- (A/A0 at the end)",
        "max_strain": "- (largest |strain| of a link at the end)",
    }
    """Summary keys printed on the last line."""
    PARAMS = with_defaults(COMMON, resolution=40.0, model="red-cell") + (
        PRESSURE_PUSH,
        positive("velocity_um_s", 100.0, "µm/s", "mean flow velocity of the cell-free channel"),
        positive("width_um", 9.3, "µm", "channel width (wall to wall)"),
        positive("length", 4.0, "cell diameters", "channel length (periodic)", high=50.0),
        positive("max_time_ms", 400.0, "ms", "stop after this physical time if not settled"),
        positive("settle_window", 1.0, "cell diameters of travel", "DI must hold still over this travel"),
        Param("reference_travel", 1.0, "cell diameters of travel", "the cell's interior reference density follows the mean density around it over this travel at --velocity-um-s (0: at once, each step); 1 keeps the lattice's sound from tearing a fast cell at 40 nodes per diameter (docs/accuracy.md)", low=0.0, high=100.0),
    )  # fmt: skip
    COLUMNS = (
        "step",
        "time_s",
        "deformation_index",
        "length_um",
        "width_um",
        "area_ratio",
        "centroid_x_um",
        "centroid_y_um",
        "velocity_x_um_s",
        "max_strain",
    )

    @classmethod
    def check(cls, v):
        n = v["resolution"]
        dx = CELL_DIAMETER_M / n
        ny = int(round(v["width_um"] * UM / dx))
        gap = 0.5 * (ny - n)
        if gap < MIN_GAP_NODES:
            raise SceneInputError(
                f"--width-um={v['width_um']}: the cell (7.82 µm across) leaves {gap:.1f} nodes to "
                f"each wall at --resolution={n}; need >= {MIN_GAP_NODES} (widen the channel or "
                "raise the resolution)"
            )

    @classmethod
    def plan(cls, v) -> Plan:
        flow = flow_scaling(v, v["velocity_um_s"] * UM, "--velocity-um-s")
        units = flow.units
        n = v["resolution"]
        return Plan(
            flow=flow,
            nx=max(int(math.ceil(v["length"] * n)), 8),
            ny=int(round(v["width_um"] * UM / units.dx_m)),
            max_steps=int(v["max_time_ms"] * 1e-3 / units.dt_s),
            size_flags="--resolution, --width-um, --length",
            too_short=shorter_than_a_step(v, units.dt_s, "--velocity-um-s"),
        )

    @classmethod
    def placements(cls, v, plan, params) -> list:
        dx = plan.flow.units.dx_m
        center = (0.3 * plan.nx * dx, (0.5 * plan.ny - 0.5) * dx)
        return [Placement(center_m=center, angle_rad=0.5 * math.pi)]

    def obstacles(self, v, plan) -> tuple:
        """:class:`~tirbc.fluid.boundaries.Obstacle` s inside the channel (none here; a scene that
        narrows it adds them)."""
        return ()

    def __init__(self, v, plan=None, networks=None):
        v, plan, networks = self.prepared(v, plan, networks)
        self.spec = v
        speed = v["velocity_um_s"] * UM
        flow = plan.flow
        units = flow.units
        dx = units.dx_m
        params = cell_params(v, flow)
        n = v["resolution"]
        nx, ny = plan.nx, plan.ny
        nu = nu_from_tau(v["tau"])
        mean_lu = units.velocity_to_lattice(speed)
        g = poiseuille_body_force(nu, mean_lu, ny)
        self.drive_scale = 1.0
        self.body_force_lu = g
        fluid = walled_channel(v, nx, ny, body_force=(g, 0.0), obstacles=self.obstacles(v, plan))
        u = np.zeros((nx, ny, 2))
        y = np.arange(ny) + 0.5
        u[:, :, 0] = 6.0 * mean_lu * y * (ny - y) / ny**2
        fluid.initialize(u=u)
        cells = CellModel(networks, cell_dynamics(v, units.dt_s))
        relax = reference_relaxation_steps(v["reference_travel"], speed, units.dt_s)
        coupling = replace(coupling_config(v), reference_relaxation_steps=relax)
        self.sim = build_simulation(v, fluid, cells, units, coupling)
        self.pressure = pressure_push(v, self.sim, g)
        self.rest_area = cells.observe(0).area_m2
        self.speed = speed
        self.max_steps = plan.max_steps
        self.settle_window_s = v["settle_window"] * CELL_DIAMETER_M / speed
        development = 1.0 * n**2 / nu  # the cell's disturbance spreads over D in ~ D^2 / nu
        self.expected_steps = min(
            self.max_steps, int(development + 2 * self.settle_window_s / units.dt_s)
        )
        self.sample_every = max(1, self.expected_steps // 400)
        self.view = walled_view(v, nx, ny, dx, self.NAME, fluid)
        self.derived = {
            **lattice_summary(flow, nx, ny),
            "body_force_lu": g,
            "mean_velocity_lu": mean_lu,
            "max_steps": self.max_steps,
            "settle_window_s": self.settle_window_s,
            "capillary_number": capillary_number(
                params.viscosity_pa_s, speed, params.ks_membrane_n, params.particle_diameter_m
            ),
            "capillary_number_definition": CAPILLARY_NUMBER_DEFINITION,
            "ring_link_stiffness_n": params.ks_membrane_n * flow.similarity.factor,
        }

    def set_drive_scale(self, scale: float) -> None:
        """The channel's drive is its body force (the pressure gradient), which sets the mean
        velocity of the flow without the cell: scaled, the flow's speed follows it."""
        scale = checked_drive_scale(scale)
        self.drive_scale = scale
        self.sim.fluid.set_body_force(self.body_force_lu * scale, 0.0)
        if self.pressure is not None:
            self.pressure.set(pressure_gradient_pa_m(self.sim.units, self.body_force_lu * scale))

    def sample(self) -> dict:
        sim = self.sim
        cells = sim.cells
        obs = cells.observe(0)
        ring = cells.positions()[cells.slices[0].membrane]
        length = float(np.ptp(ring[:, 0]))
        width = float(np.ptp(ring[:, 1]))
        return {
            "step": sim.steps,
            "time_s": sim.time_s,
            "deformation_index": obs.deformation_index,
            "length_um": length / UM,
            "width_um": width / UM,
            "area_ratio": obs.area_m2 / self.rest_area,
            "centroid_x_um": obs.centroid_m[0] / UM,
            "centroid_y_um": obs.centroid_m[1] / UM,
            "velocity_x_um_s": obs.velocity_m_s[0] / UM,
            "max_strain": obs.max_abs_strain,
        }

    def settled(self, log) -> bool:
        t = log.rows[-1]["time_s"]
        if t < 2 * self.settle_window_s:
            return False
        spread = range_over(log, "deformation_index", t - self.settle_window_s)
        return spread < SETTLE_DI_RANGE * log.rows[-1]["deformation_index"]

    def undeveloped(self, log) -> str | None:
        if self.settled(log):
            return None
        window_us = self.settle_window_s * 1e6
        t_us = log.rows[-1]["time_s"] * 1e6
        if t_us < 2 * window_us:
            return (
                f"the run lasted {t_us:.3g} µs, less than the {2 * window_us:.3g} µs (two settle "
                "windows) the deformation index needs to be judged steady"
            )
        return (
            f"the deformation index still moved by more than {SETTLE_DI_RANGE:.0%} over the last "
            f"{window_us:.3g} µs"
        )

    def label(self, row) -> str:
        return f"DI = {row['deformation_index']:.3f}  v = {row['velocity_x_um_s']:6.1f} µm/s"

    def summary(self, log) -> dict:
        last = log.rows[-1]
        t = log.column("time_s")
        window = t >= t[-1] - self.settle_window_s
        return {
            "deformation_index": last["deformation_index"],
            "deformation_index_window_range": float(
                np.ptp(log.column("deformation_index")[window])
            ),
            "length_um": float(np.mean(log.column("length_um")[window])),
            "cell_velocity_um_s": float(np.mean(log.column("velocity_x_um_s")[window])),
            "mean_flow_velocity_um_s": self.spec["velocity_um_s"],
            "area_ratio": last["area_ratio"],
            "max_strain": last["max_strain"],
            **cell_summary(self.spec),
        }


def main(argv=None) -> int:
    from tirbc.scenes.runner import main as run

    return run(Channel, argv)
