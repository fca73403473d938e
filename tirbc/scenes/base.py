"""What the scenes share: the similarity-scaled lattice, the run's :class:`Plan` (checked before
Taichi starts), and the :class:`Scene` contract the runner drives. The building blocks (the cell
from its parameters, the channel, the coupling) are :mod:`tirbc.scenes.building`'s.

A scene (a subclass) builds a :class:`~tirbc.simulation.Simulation` from its parameter values,
samples its observables into rows, says when they have settled and sums the run up. The runner
(:mod:`tirbc.scenes.runner`) does the rest: command line, output files, frames, progress.
"""

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from tirbc.cell.geometry import EvansFung
from tirbc.cell.network import cell_network
from tirbc.cell.params import (
    CellParams,
    Integrator,
)
from tirbc.cell.stability import stability_limit
from tirbc.scenes.building import cell_dynamics, cell_model, cell_params, link_flags
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.render import FrameState
from tirbc.scenes.spec import Spec, spec_type
from tirbc.units import PLASMA_NU_M2_S, FlowScaling, nu_from_tau, similar_flow

CELL_DIAMETER_M = 2 * EvansFung().radius_m
"""The seed's cell diameter, 7.82 µm [m]."""

CELL_THICKNESS_M = 2 * float(
    EvansFung().half_thickness(np.linspace(0, EvansFung().radius_m, 2001)).max()
)
"""Largest thickness of the rest shape (at the rim), about 2.6 µm [m]."""  # fmt: skip


def flow_scaling(values: dict, velocity_m_s: float, velocity_flag: str = "") -> FlowScaling:
    """Lattice units and similarity factor for a flow of ``velocity_m_s`` past the cell, at the
    scene's resolution (nodes per cell diameter), tau and model Reynolds number
    Re = U D / nu_model (so the lattice velocity is Re nu_lu / N). ``velocity_flag``: the flag
    that set the velocity, named when the physical Re is above the model's."""
    n, tau, re = values["resolution"], values["tau"], values["reynolds"]
    velocity_lu = re * nu_from_tau(tau) / n
    re_physical = velocity_m_s * CELL_DIAMETER_M / PLASMA_NU_M2_S
    if velocity_flag and re_physical > re:
        value = values[velocity_flag[2:].replace("-", "_")]
        highest = value * re / re_physical
        raise SceneInputError(
            f"{velocity_flag}={value:g}: the flow's physical Reynolds number {re_physical:.3g} "
            f"is above the model's --reynolds={re:g}, and similarity scaling can only raise it; "
            f"lower {velocity_flag} to {highest:.3g} or below, or raise --reynolds (at most 10)"
        )
    try:
        return similar_flow(
            length_m=CELL_DIAMETER_M,
            velocity_m_s=velocity_m_s,
            nodes_per_length=n,
            velocity_lu=velocity_lu,
            tau=tau,
        )
    except ValueError as err:
        raise SceneInputError(
            f"--reynolds={re}, --tau={tau}, --resolution={n}: {err} (the physical flow's Re is "
            f"{re_physical:.3g}; the model's must not be lower)"
        ) from None


MIN_NODES = 4
"""A scene lattice has at least this many nodes each way."""
BYTES_PER_NODE = 600
"""Memory a run takes per lattice node, an upper estimate: 521 (f64) and 436 (f32) bytes per node
measured as the resident-set growth of a 1000 x 1023 channel scene built and stepped."""


@dataclass(frozen=True)
class Plan:
    """What a run will be, from its parameter values alone (nothing allocated, Taichi not
    started): its lattice, time step and step limit, and the flags that set them (for messages).

    Attributes:
        flow: the similarity-scaled lattice units of the run.
        nx, ny: lattice size [nodes].
        dt_s: the lattice time step [s].
        max_steps: the scene's own step limit.
        size_flags: the flags that set nx and ny, e.g. "--resolution, --width-um".
        too_short: the message, naming the flags that set max_steps, for a run that cannot reach
            its observable within them.
    """

    flow: FlowScaling
    nx: int
    ny: int
    max_steps: int
    size_flags: str
    too_short: str

    @property
    def dt_s(self) -> float:
        return self.flow.units.dt_s

    def check(self, values: dict) -> None:
        """SceneInputError when the run cannot reach its observable (no step to take) or its
        lattice would not fit in this machine's memory."""
        if min(self.nx, self.ny) < MIN_NODES:
            raise SceneInputError(
                f"{self.size_flags}: the lattice would be {self.nx} x {self.ny} nodes; need at "
                f"least {MIN_NODES} each way (raise --resolution={values['resolution']})"
            )
        if self.max_steps < 1:
            raise SceneInputError(self.too_short)
        need = self.nx * self.ny * BYTES_PER_NODE
        have = available_memory_bytes()
        if have is not None and need > have:
            raise SceneInputError(
                f"{self.size_flags}: a {self.nx} x {self.ny} lattice needs about "
                f"{need / 2**30:.3g} GiB, more than the {have / 2**30:.3g} GiB of memory free; "
                "lower them"
            )


def shorter_than_a_step(values: dict, dt_s: float, velocity_flag: str) -> str:
    """The message for a run whose --max-time-ms is below one lattice step: a step lasts
    ``dt_s`` [s] at the velocity ``velocity_flag`` sets (at fixed --reynolds and --resolution the
    similarity-scaled step grows as the velocity falls), so either flag may be the slip."""
    velocity = values[velocity_flag[2:].replace("-", "_")]
    return (
        f"--max-time-ms={values['max_time_ms']:g} at {velocity_flag}={velocity:g}: one lattice "
        f"step lasts {dt_s:.3g} s at this velocity (the similarity-scaled step grows as the "
        "velocity falls), so the run would end before its first step; raise --max-time-ms above "
        f"{dt_s * 1e3:.3g} or {velocity_flag} (check its unit, µm/s)"
    )


def available_memory_bytes() -> int | None:
    """Physical memory not in use now [bytes] (None where the system does not say)."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def range_over(log, column: str, since_time_s: float) -> float:
    """max - min of ``column`` over the rows at or after ``since_time_s`` (inf if fewer than 3)."""
    t = log.column("time_s")
    x = log.column(column)[t >= since_time_s]
    if len(x) < 3:
        return math.inf
    return float(x.max() - x.min())


def _plain(value) -> bool:
    if isinstance(value, bool | int | float | str | type(None) | np.ndarray | np.generic):
        return True
    if isinstance(value, list | tuple):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    return False


MAX_DRIVE_SCALE = 10.0
"""The largest drive scale accepted. A run is checked for its Mach number and stability at the
drive its parameters give; a larger drive is caught, if it breaks them, by the checks during the
run (a stop with a message, as any divergence)."""


def reference_relaxation_steps(travel: float, speed_m_s: float, dt_s: float) -> float:
    """``CouplingConfig.reference_relaxation_steps`` for cells whose interior reference density
    follows the mean density around them over ``travel`` cell diameters at ``speed_m_s``, on a
    lattice of ``dt_s`` a step (0: at once). Slower than the lattice's sound, which a reference
    taken at once follows and feeds (docs/coupling.md, docs/accuracy.md)."""
    return travel * CELL_DIAMETER_M / speed_m_s / dt_s


def checked_drive_scale(scale: float) -> float:
    """``scale`` as a float in [0, MAX_DRIVE_SCALE], else ValueError naming it."""
    scale = float(scale)
    if not (np.isfinite(scale) and 0.0 <= scale <= MAX_DRIVE_SCALE):
        raise ValueError(f"drive scale={scale!r}: must lie in [0, {MAX_DRIVE_SCALE:g}]")
    return scale


class Scene:
    """One runnable scene. Subclasses set the class attributes and fill, in ``__init__``:
    ``sim``, ``view`` (a :class:`~tirbc.scenes.render.Scene2D`), ``derived`` (dict for
    config.json), ``expected_steps`` (the default run's length, for frame spacing and the progress
    bar), ``max_steps`` and ``sample_every``; ``wall`` (WallForces) if bonds are drawn."""

    NAME = "scene"
    TITLE = "scene"
    PARAMS: tuple = ()
    COLUMNS: tuple[str, ...] = ("step", "time_s")
    OBSERVABLES: tuple[str, ...] = ()
    SUMMARY_UNITS: dict[str, str] = {}
    """The unit of each key the scene's :meth:`summary` writes ("-": dimensionless or text)."""
    wall = None
    Spec: type[Spec] = spec_type("Scene", ())
    """The scene's typed, frozen parameter set (:mod:`tirbc.scenes.spec`), made from
    :attr:`PARAMS` for each subclass."""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.Spec = spec_type(cls.__name__, cls.PARAMS)

    @classmethod
    def check(cls, values: dict) -> None:
        """Checks on the values alone, before Taichi starts; raise SceneInputError."""

    @classmethod
    def plan(cls, values: dict) -> Plan:
        """The run's lattice, time step and step limit from the values alone (see :class:`Plan`);
        the runner checks it before Taichi starts."""
        raise NotImplementedError

    @classmethod
    def placements(cls, values: dict, plan: Plan, params: CellParams) -> list:
        """Where each cell starts on the plan's lattice: one
        :class:`~tirbc.cell.network.Placement` per cell (SceneInputError when they do not fit)."""
        raise NotImplementedError

    @classmethod
    def rest_positions(cls, values: dict, params: CellParams):
        """The cell's stress-free shape if not the biconcave one ((n, 2) [m], body frame)."""
        return None

    @classmethod
    def start_networks(cls, values: dict, plan: Plan, params: CellParams) -> tuple:
        """The networks the cells start as: one per :meth:`placements`, of the
        :meth:`rest_positions` shape, at each placement's size."""
        rest = cls.rest_positions(values, params)
        return tuple(
            cell_network(params, p.center_m, p.angle_rad, p.velocity_m_s, rest, p.size)
            for p in cls.placements(values, plan, params)
        )

    @classmethod
    def preflight(cls, values: dict, plan: Plan) -> tuple[dict, tuple]:
        """Build the cells' networks, one per placement and only here, and check what needs
        their numbers (pure numpy, before Taichi starts): the links' stability at the cell's time
        step, then the scene's own :meth:`check_cell`. Raise SceneInputError naming the flags.
        Returns the scene's :attr:`Spec` of ``values`` with --cell-substeps chosen where it was
        not given (``values`` is left as it was), and the networks, for the scene's constructor
        (:meth:`prepared`)."""
        values = cls.Spec.of(values)
        params = cell_params(values, plan.flow)
        networks = cls.start_networks(values, plan, params)
        net = networks[0]  # the cells are of one kind: the checks hold for all
        limit = stability_limit(net, Integrator(values["integrator"]))  # independent of dt
        if values["cell_substeps"] is None:  # the fewest stable substeps, when not given
            need = max(1, math.ceil(plan.dt_s / limit)) if limit > 0 else 65
            values = values.replace(cell_substeps=need if need <= 64 else 1)  # > 64: refused below
        dynamics = cell_dynamics(values, plan.dt_s)
        if dynamics.dt_s > limit:
            need = math.ceil(values["cell_substeps"] * dynamics.dt_s / limit)
            fix = f"raise --cell-substeps to {need}" if need <= 64 else "lower them"
            links_alone = replace(
                net, bending_stiffness_j=np.zeros(net.n_membrane), area_stiffness_n_m3=0.0
            )
            shape_terms = net.has_shape_terms and dynamics.dt_s <= stability_limit(
                links_alone, dynamics.integrator
            )
            if shape_terms:
                model = cell_model(values)
                culprit = (
                    f"--area-modulus={model['area_modulus_pa']:g}, --bending-modulus="
                    f"{model['bending_modulus_j']:g} (--model={model['model']}): the shape terms are"
                )
            else:
                culprit = f"{link_flags(values)}: the links are"
            raise SceneInputError(
                f"{culprit} too stiff for the cell's time step "
                f"({dynamics.dt_s:.3g} s; the {dynamics.integrator.value} integrator is stable "
                f"below {limit:.3g} s); {fix}"
            )
        cls.check_cell(values, plan, params, net)
        return values, networks

    def prepared(self, values: dict, plan: Plan | None, networks) -> tuple:
        """(values, plan, networks) for the constructor: those the runner made once and handed
        over, or made now for a scene built directly (its values with --cell-substeps chosen);
        the values as the scene's :attr:`Spec`."""
        values = self.Spec.of(values)
        plan = self.plan(values) if plan is None else plan
        if networks is None:
            values, networks = self.preflight(values, plan)
        return values, plan, tuple(networks)

    @classmethod
    def check_cell(cls, values: dict, plan: Plan, params: CellParams, net) -> None:
        """A scene's own checks on its cell (``params``, and ``net``, its
        :class:`~tirbc.cell.network.Network` at rest) before Taichi starts; raise
        SceneInputError."""

    def before_chunk(self) -> None:
        """Called before each stretch of steps between samples (ramps, phase changes)."""

    def next_event_step(self) -> int | None:
        """The next step at which the scene must get control (before_chunk), or None; the
        runner never steps past it, so the physics does not depend on the output cadence."""
        return None

    def sample(self) -> dict:
        raise NotImplementedError

    def settled(self, log) -> bool:
        return False

    def label(self, row: dict) -> str:
        return ""

    def summary(self, log) -> dict:
        return {}

    def undeveloped(self, log) -> str | None:
        """Why the observables of a run that stopped at its step limit are not results yet (the
        flow or the cell had not got as far as the observable needs), or None when they are."""
        return None

    drive_scale = 1.0
    """The scene's drive (flow or force) over the one its parameters give; see set_drive_scale."""

    def set_drive_scale(self, scale: float) -> None:
        """Multiply the scene's drive by ``scale`` (>= 0) against the one its parameters give,
        from the next step on (the live window's control; runs at run time, compiles nothing).
        Each scene says what its drive is."""
        raise NotImplementedError(f"{type(self).__name__} has no drive to scale")

    RUN_STATE: tuple[str, ...] = ("drive_scale",)
    """The attributes a scene changes as it runs (phases, event times, what a live control set),
    which its checkpoints hold; a subclass adds its own. Everything else is built again from the
    parameters."""

    def checkpoint_state(self) -> dict:
        """The scene's own state for a checkpoint: its :attr:`RUN_STATE` attributes, plain data
        (numbers, strings, None, numpy arrays, and tuples, lists or dicts of them)."""
        state = {k: getattr(self, k) for k in self.RUN_STATE}
        bad = sorted(k for k, v in state.items() if not _plain(v))
        if bad:
            raise TypeError(f"{type(self).__name__}.RUN_STATE: {bad} are not plain data")
        return state

    def restore_state(self, state: dict) -> None:
        """Set the attributes :meth:`checkpoint_state` returned (the simulation is loaded apart).

        Raises:
            ValueError: ``state`` does not hold exactly this scene's :attr:`RUN_STATE`.
        """
        if set(state) != set(self.RUN_STATE) or not _plain(state):
            raise ValueError(
                f"the saved scene state holds {sorted(state)}, this scene's run state is "
                f"{sorted(self.RUN_STATE)}"
            )
        for key, value in state.items():
            setattr(self, key, value)

    def frame_state(self, label: str = "") -> FrameState:
        sim = self.sim
        cells = sim.cells
        pos = cells.positions()
        lay = cells.layout
        parts = []
        for s in cells.slices:
            p0 = s.particles.start
            links = lay.links[s.links] - p0
            parts.append(
                {
                    "membrane_m": pos[s.membrane],
                    "particles_m": pos[s.particles],
                    "links": links,
                }
            )
        u = sim.velocity() * (sim.units.dx_m / sim.units.dt_s)
        state = FrameState(
            time_s=sim.time_s, velocity_m_s=u, covered=sim.covered_mask(), cells=parts, label=label
        )
        if self.wall is not None and self.wall.n_bonds:
            state.bond_anchors_m = self.wall.anchors_m()
            state.bond_intact = self.wall.intact()
        return state
