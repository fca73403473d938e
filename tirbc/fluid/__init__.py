"""D2Q9 lattice-Boltzmann plasma: configuration, boundaries, obstacles and the solver."""

from tirbc.fluid.boundaries import (
    Axis,
    InletMethod,
    InletProfile,
    Interpolation,
    MovingWall,
    Obstacle,
    Outlet,
    OutletKind,
    Periodic,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.fluid.shapes import Circle, ImplicitShape, Polygon, Shape, rectangle

__all__ = [
    "Axis",
    "Circle",
    "DivergenceError",
    "FluidConfig",
    "ImplicitShape",
    "InletMethod",
    "InletProfile",
    "Interpolation",
    "MovingWall",
    "Obstacle",
    "Outlet",
    "OutletKind",
    "Periodic",
    "Polygon",
    "PressureOutlet",
    "Shape",
    "Side",
    "VelocityInlet",
    "Wall",
    "rectangle",
]
