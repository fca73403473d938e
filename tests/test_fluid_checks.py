"""Impossible inputs are refused before any work, naming the parameter, its value and the limit."""

import pytest

from tirbc.fluid import (
    Circle,
    FluidConfig,
    InletProfile,
    MovingWall,
    Obstacle,
    Outlet,
    Periodic,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.solver import FluidSolver

CHANNEL = (
    VelocityInlet(Side.LEFT, 0.05, density=1.0),
    Outlet(Side.RIGHT),
    Wall(Side.BOTTOM),
    Wall(Side.TOP),
)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tau=0.5), r"tau=0\.5.*> 0\.5"),
        (dict(tau=0.3), "tau=0.3"),
        (dict(nx=2), "nx=2"),
        (dict(ny=10.5), "ny=10.5"),
        (dict(initial_velocity=(0.3, 0.0)), "Mach 0.52.*limit 0.3"),
        (dict(boundaries=(Periodic("x"),)), "axis y is neither periodic nor closed"),
        (dict(boundaries=(Periodic("x"), Periodic("x"), Periodic("y"))), "given twice"),
        (
            dict(boundaries=(Periodic("x"), Wall(Side.LEFT), Periodic("y"))),
            "periodic but side left",
        ),
        (
            dict(boundaries=(Periodic("x"), Wall(Side.BOTTOM), MovingWall(Side.TOP, 0.4))),
            r"MovingWall\(top\).velocity",
        ),
        (
            dict(
                boundaries=(
                    VelocityInlet(Side.LEFT, 0.2, density=1.0),
                    Outlet(Side.RIGHT),
                    Wall(Side.BOTTOM),
                    Wall(Side.TOP),
                )
            ),
            "Mach",
        ),
        (
            dict(
                boundaries=(
                    VelocityInlet(Side.LEFT, 0.05, InletProfile.PARABOLIC, density=1.0),
                    Outlet(Side.RIGHT),
                    Periodic("y"),
                )
            ),
            "parabolic profile needs walls",
        ),
        (
            dict(
                boundaries=(Periodic("x"), Wall(Side.BOTTOM), Wall(Side.TOP)),
                body_force=(3e-3, 0.0),
            ),
            "body_force",
        ),
        (dict(body_force=(float("inf"), 0.0)), "body_force"),
        (dict(max_mach=2.0), "max_mach"),
    ],
)
def test_config_refuses(kwargs, match):
    args = dict(nx=20, ny=10, tau=0.8)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        FluidConfig(**args)


@pytest.mark.parametrize(
    "obstacle, match",
    [
        (
            Obstacle(Circle((50.0, 5.0), 2.0)),
            r"spans x in \[48, 52\], outside the domain \[0, 19\]",
        ),
        (Obstacle(Circle((10.3, 5.3), 0.2)), "covers no lattice node"),
        (Obstacle(Circle((1.0, 5.0), 2.5)), "inside an obstacle"),
    ],
)
def test_solver_refuses_bad_obstacles(obstacle, match):
    config = FluidConfig(nx=20, ny=10, tau=0.8, boundaries=CHANNEL + (obstacle,))
    with pytest.raises(ValueError, match=match):
        FluidSolver(config)


def test_obstacle_requires_a_shape():
    with pytest.raises(ValueError, match="shape="):
        Obstacle("circle")


def test_initialize_checks_shapes():
    solver = FluidSolver(FluidConfig(nx=5, ny=4, tau=1.0))
    import numpy as np

    with pytest.raises(ValueError, match="expected"):
        solver.initialize(rho=np.ones((4, 5)))
    with pytest.raises(ValueError, match="rho must be finite and > 0"):
        solver.initialize(rho=-np.ones((5, 4)))
