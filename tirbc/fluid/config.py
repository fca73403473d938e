"""Fluid configuration: a frozen dataclass, checked when it is built.

All quantities in lattice units (see :mod:`tirbc.units` for conversions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tirbc.fluid.boundaries import (
    Axis,
    Boundary,
    InletProfile,
    MovingWall,
    Obstacle,
    Periodic,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.stability import check_flow_speed
from tirbc.units import CS2, MAX_MACH, check_mach, check_tau, nu_from_tau

STREAMING = ("auto", "aa", "pull")
"""The streaming patterns of :class:`FluidConfig` (``streaming``)."""

IN_PLACE_FROM_NODES = 65536
"""``streaming="auto"`` streams in place from this many nodes (256^2) on. Below it the lattice
sits in cache, in place gains nothing and its kernels take twice as long to compile
(docs/performance.md, "In-place streaming (AA)")."""

MIN_NODES = 3
"""Fewest nodes along an axis (inlet, one fluid node, outlet)."""


@dataclass(frozen=True)
class FluidConfig:
    """A D2Q9 BGK fluid.

    Attributes:
        nx, ny: nodes along x and y.
        tau: BGK relaxation time (> 1/2); viscosity cs^2 (tau - 1/2).
        boundaries: every axis periodic or closed on both sides, plus any obstacles.
        body_force: uniform force density (fx, fy) [lattice units: mass / (lu ts^2) per lu^2], added
            with Guo's forcing; rho g for a gravity-like acceleration g.
        initial_density: rho everywhere at start.
        initial_velocity: (ux, uy) everywhere at start.
        force_field: allocate a per-node force density field (for coupling to cells).
        forced: compile Guo's forcing in even with a zero ``body_force``, for a force set at run
            time (``FluidSolver.set_body_force``, e.g. a ramp from zero).
        max_mach: refusal limit on |u|/cs for prescribed and estimated velocities.
        check_stability: also refuse prescribed velocities beyond the BGK linear stability bound
            at this tau (:mod:`tirbc.fluid.stability`); switch off only to demonstrate the bound.
        streaming: ``"aa"``, one population array streamed in place (the AA pattern: the same
            bytes moved in half the memory), ``"pull"``, two arrays, each step pulling from one
            into the other (the reference), or ``"auto"`` (the default): in place from
            :data:`IN_PLACE_FROM_NODES` nodes on, else two arrays. Both give the same flow to
            round-off (:mod:`tirbc.fluid.buffers`). The config holds the choice made, never
            ``"auto"``.
    """

    nx: int
    ny: int
    tau: float
    boundaries: tuple[Boundary, ...] = (Periodic(Axis.X), Periodic(Axis.Y))
    body_force: tuple[float, float] = (0.0, 0.0)
    initial_density: float = 1.0
    initial_velocity: tuple[float, float] = (0.0, 0.0)
    force_field: bool = False
    forced: bool = False
    max_mach: float = MAX_MACH
    check_stability: bool = True
    streaming: str = "auto"

    def __post_init__(self):
        if self.streaming not in STREAMING:
            raise ValueError(f"streaming={self.streaming!r}: must be one of {', '.join(STREAMING)}")
        for name in ("nx", "ny"):
            n = getattr(self, name)
            if not isinstance(n, int) or isinstance(n, bool) or n < MIN_NODES:
                raise ValueError(f"{name}={n!r}: must be an integer >= {MIN_NODES}")
        if self.streaming == "auto":
            large = self.nx * self.ny >= IN_PLACE_FROM_NODES
            object.__setattr__(self, "streaming", "aa" if large else "pull")
        check_tau(self.tau)
        if not (0 < self.max_mach <= 1):
            raise ValueError(f"max_mach={self.max_mach!r}: must lie in (0, 1]")
        object.__setattr__(self, "boundaries", tuple(self.boundaries))
        object.__setattr__(self, "body_force", _pair("body_force", self.body_force))
        object.__setattr__(
            self, "initial_velocity", _pair("initial_velocity", self.initial_velocity)
        )
        if not (self.initial_density > 0 and math.isfinite(self.initial_density)):
            raise ValueError(f"initial_density={self.initial_density!r}: must be finite and > 0")
        speed = math.hypot(*self.initial_velocity)
        self._check_speed(speed, "initial_velocity")
        self._check_boundaries()
        self._check_body_force()

    @property
    def viscosity(self) -> float:
        """Kinematic viscosity nu = cs^2 (tau - 1/2) [lu^2/ts]."""
        return nu_from_tau(self.tau)

    def side_boundaries(self) -> dict[Side, Boundary]:
        return {b.side: b for b in self.boundaries if hasattr(b, "side")}

    def periodic_axes(self) -> tuple[bool, bool]:
        axes = {b.axis for b in self.boundaries if isinstance(b, Periodic)}
        return Axis.X in axes, Axis.Y in axes

    def obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(b for b in self.boundaries if isinstance(b, Obstacle))

    def _check_speed(self, speed: float, name: str) -> None:
        check_mach(speed, name, self.max_mach)
        if self.check_stability:
            check_flow_speed(self.tau, speed, name)

    def _check_boundaries(self):
        sides: dict[Side, Boundary] = {}
        periodic = set()
        for b in self.boundaries:
            if isinstance(b, Periodic):
                if b.axis in periodic:
                    raise ValueError(f"boundaries: {b} given twice")
                periodic.add(b.axis)
            elif isinstance(b, Obstacle):
                continue
            elif hasattr(b, "side"):
                if b.side in sides:
                    raise ValueError(
                        f"boundaries: side {b.side.value} has two conditions, {sides[b.side]} and {b}"
                    )
                sides[b.side] = b
            else:
                raise ValueError(f"boundaries: {b!r} is not a tirbc boundary condition")
        for axis, (lo, hi) in (
            (Axis.X, (Side.LEFT, Side.RIGHT)),
            (Axis.Y, (Side.BOTTOM, Side.TOP)),
        ):
            given = [s for s in (lo, hi) if s in sides]
            if axis in periodic and given:
                raise ValueError(
                    f"boundaries: axis {axis.value} is periodic but side "
                    f"{given[0].value} also has {sides[given[0]]}"
                )
            if axis not in periodic and len(given) != 2:
                missing = ", ".join(s.value for s in (lo, hi) if s not in sides)
                raise ValueError(
                    f"boundaries: axis {axis.value} is neither periodic nor closed; "
                    f"side {missing} needs a condition"
                )
        for side, b in sides.items():
            if isinstance(b, MovingWall):
                self._check_speed(b.velocity, f"MovingWall({side.value}).velocity")
            if isinstance(b, VelocityInlet):
                peak = (
                    1.5 * abs(b.velocity)
                    if b.profile is InletProfile.PARABOLIC
                    else abs(b.velocity)
                )
                self._check_speed(peak, f"VelocityInlet({side.value}) peak velocity")
                if b.profile is InletProfile.PARABOLIC:
                    other = (Side.BOTTOM, Side.TOP) if side.axis == 0 else (Side.LEFT, Side.RIGHT)
                    if not all(isinstance(sides.get(s), Wall | MovingWall) for s in other):
                        raise ValueError(
                            f"VelocityInlet({side.value}): a parabolic profile needs walls on "
                            f"sides {other[0].value} and {other[1].value}"
                        )
        floating = [
            s for s, b in sides.items() if isinstance(b, VelocityInlet) and b.density is None
        ]
        if floating and not any(isinstance(b, PressureOutlet) for b in sides.values()):
            raise ValueError(
                f"VelocityInlet({floating[0].value}): density=None takes the inlet density from the "
                "flow, and with no PressureOutlet nothing fixes the pressure level (mass grows without "
                "bound); give VelocityInlet(..., density=1.0) or use a PressureOutlet"
            )
        n_along = {Side.LEFT: self.nx, Side.RIGHT: self.nx, Side.BOTTOM: self.ny, Side.TOP: self.ny}
        prescribed = [s for s, b in sides.items() if not isinstance(b, Wall | MovingWall)]
        for s in prescribed:
            opposite = {
                Side.LEFT: Side.RIGHT,
                Side.RIGHT: Side.LEFT,
                Side.BOTTOM: Side.TOP,
                Side.TOP: Side.BOTTOM,
            }[s]
            if opposite in prescribed and n_along[s] < MIN_NODES + 1:
                raise ValueError(
                    f"{'nx' if s.axis == 0 else 'ny'}={n_along[s]}: open boundaries on both sides "
                    f"need at least {MIN_NODES + 1} nodes between them"
                )

    def _check_body_force(self):
        """Refuse a body force whose steady channel flow would exceed the Mach limit.

        Between walls a distance H apart, a force density F along the walls drives Poiseuille flow
        with peak velocity F H^2 / (8 rho nu)."""
        sides = self.side_boundaries()
        for along, (lo, hi), height in (
            (0, (Side.BOTTOM, Side.TOP), self.ny),
            (1, (Side.LEFT, Side.RIGHT), self.nx),
        ):
            force = self.body_force[along]
            walls = all(isinstance(sides.get(s), Wall | MovingWall) for s in (lo, hi))
            if force != 0 and walls:
                peak = abs(force) * height**2 / (8 * self.initial_density * self.viscosity)
                if peak / math.sqrt(CS2) > self.max_mach:
                    raise ValueError(
                        f"body_force={self.body_force}: the steady channel flow it drives peaks at "
                        f"{peak:.3g} (Mach {peak / math.sqrt(CS2):.3g}), above max_mach={self.max_mach}; "
                        f"use a force below {self.max_mach * math.sqrt(CS2) * 8 * self.viscosity / height**2:.3g}"
                    )
                if self.check_stability:
                    check_flow_speed(self.tau, peak, f"body_force={self.body_force}: channel peak")


def _pair(name: str, value) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a pair of numbers") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{name}={value!r}: must be finite")
    return a, b
