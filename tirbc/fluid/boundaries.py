"""Boundary conditions, declared as values and handed to the solver as a tuple.

Geometry, in lattice units: the domain holds nodes (i, j), 0 <= i < nx, 0 <= j < ny, node (i, j) at
the point (i, j). Each axis is either periodic or closed by one condition on each of its two sides.

* :class:`Periodic` -- populations leaving one side enter the other.
* :class:`Wall` -- half-way bounce-back; the wall lies half a node outside the outermost nodes
  (at y = -1/2 for the bottom), so a channel of ny nodes is ny wide. Incoming populations:
  f_i(x, t+1) = f*_opp(i)(x, t).
* :class:`MovingWall` -- half-way bounce-back with the wall moving tangentially at ``velocity``
  (Ladd's term): f_i(x, t+1) = f*_opp(i)(x, t) + 2 w_i rho (e_i . u_w) / cs^2.
* :class:`VelocityInlet` -- the outermost node column holds a prescribed velocity (mean
  ``velocity`` into the domain; plug or parabolic profile). ``EQUILIBRIUM`` sets the nodes to
  f_eq(rho_in, u_in) (the seed's choice); ``NON_EQUILIBRIUM`` adds the non-equilibrium part of the
  next node inward (Guo, Zheng & Shi 2002), which is second-order accurate. rho_in is ``density``
  when given, else the density of the next node inward. A floating inlet density needs a
  :class:`PressureOutlet` to fix the pressure level: with an open outlet and nothing else, mass
  accumulates without bound (measured: density x3.8 in 20000 steps), so the config refuses it.
* :class:`Outlet` -- open outlet on the outermost column: ``ZERO_GRADIENT`` gives each population
  entering the outermost node from outside the value the next node inward receives in the same
  direction (then the node collides as usual); ``CONVECTIVE`` sets the outermost column by
  d f/dt + U d f/dn = 0 with U the local outflow speed. Both pass a uniform stream unchanged, and
  neither fixes the pressure level: in a walled channel fed by a :class:`VelocityInlet` they leave
  the density free to drift (see docs/fluid.md for the measurements); a :class:`PressureOutlet` is
  the well-posed partner of a velocity inlet.
* :class:`PressureOutlet` -- prescribed density ``density`` (pressure cs^2 rho) with the velocity and
  non-equilibrium part of the next node inward.
* :class:`Obstacle` -- a static solid of any :class:`~tirbc.fluid.shapes.Shape`; nodes inside are
  solid, links that cross its outline use interpolated bounce-back (Bouzidi, Firdaouss & Lallemand
  2001) with the fraction q of each link that lies in the fluid.

Velocities are in lattice units. Tangential wall velocity is positive along +x for the bottom and
top walls and along +y for the left and right walls.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from tirbc.fluid.shapes import Shape


class Side(enum.Enum):
    LEFT = "left"  # x = 0 column
    RIGHT = "right"  # x = nx - 1 column
    BOTTOM = "bottom"  # y = 0 row
    TOP = "top"  # y = ny - 1 row

    @property
    def axis(self) -> int:
        return 0 if self in (Side.LEFT, Side.RIGHT) else 1

    @property
    def inward(self) -> tuple[int, int]:
        """Unit normal pointing into the domain."""
        return {
            Side.LEFT: (1, 0),
            Side.RIGHT: (-1, 0),
            Side.BOTTOM: (0, 1),
            Side.TOP: (0, -1),
        }[self]


class Axis(enum.Enum):
    X = "x"
    Y = "y"

    @property
    def index(self) -> int:
        return 0 if self is Axis.X else 1


class InletProfile(enum.Enum):
    UNIFORM = "uniform"  # plug flow
    PARABOLIC = "parabolic"  # Poiseuille profile between the walls of the other axis


class InletMethod(enum.Enum):
    EQUILIBRIUM = "equilibrium"
    NON_EQUILIBRIUM = "non_equilibrium"


class OutletKind(enum.Enum):
    ZERO_GRADIENT = "zero_gradient"
    CONVECTIVE = "convective"


class Interpolation(enum.Enum):
    """Bounce-back on curved walls."""

    HALFWAY = "halfway"  # wall taken half-way along every link: first order for curved walls
    LINEAR = "linear"  # Bouzidi linear interpolation: second order
    QUADRATIC = "quadratic"  # Bouzidi quadratic interpolation: second order, smaller error


def _side(value) -> Side:
    return value if isinstance(value, Side) else Side(value)


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r}: must be finite")
    return value


@dataclass(frozen=True)
class Periodic:
    axis: Axis

    def __post_init__(self):
        object.__setattr__(
            self, "axis", self.axis if isinstance(self.axis, Axis) else Axis(self.axis)
        )


@dataclass(frozen=True)
class Wall:
    side: Side

    def __post_init__(self):
        object.__setattr__(self, "side", _side(self.side))


@dataclass(frozen=True)
class MovingWall:
    side: Side
    velocity: float

    def __post_init__(self):
        object.__setattr__(self, "side", _side(self.side))
        object.__setattr__(self, "velocity", _finite("velocity", self.velocity))


@dataclass(frozen=True)
class VelocityInlet:
    side: Side
    velocity: float
    profile: InletProfile = InletProfile.UNIFORM
    method: InletMethod = InletMethod.EQUILIBRIUM
    density: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "side", _side(self.side))
        object.__setattr__(self, "velocity", _finite("velocity", self.velocity))
        if self.density is not None:
            density = _finite("density", self.density)
            if density <= 0:
                raise ValueError(f"density={density!r}: must be > 0")
            object.__setattr__(self, "density", density)
        object.__setattr__(self, "profile", InletProfile(self.profile))
        object.__setattr__(self, "method", InletMethod(self.method))


@dataclass(frozen=True)
class Outlet:
    side: Side
    kind: OutletKind = OutletKind.ZERO_GRADIENT

    def __post_init__(self):
        object.__setattr__(self, "side", _side(self.side))
        object.__setattr__(self, "kind", OutletKind(self.kind))


@dataclass(frozen=True)
class PressureOutlet:
    side: Side
    density: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "side", _side(self.side))
        density = _finite("density", self.density)
        if density <= 0:
            raise ValueError(f"density={density!r}: must be > 0")
        object.__setattr__(self, "density", density)


@dataclass(frozen=True)
class Obstacle:
    shape: Shape
    interpolation: Interpolation = Interpolation.LINEAR
    name: str = ""

    def __post_init__(self):
        if not isinstance(self.shape, Shape):
            raise ValueError(f"shape={self.shape!r}: must be a tirbc.fluid.shapes.Shape")
        object.__setattr__(self, "interpolation", Interpolation(self.interpolation))


SideBoundary = Wall | MovingWall | VelocityInlet | Outlet | PressureOutlet
Boundary = Periodic | SideBoundary | Obstacle
