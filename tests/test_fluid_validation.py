"""Analytic flows: the solver must reach the accuracy the method allows (f64).

Tolerances: BGK half-way bounce-back is exact for the linear Couette profile and for Poiseuille at
tau = 1/2 + sqrt(3/16) (He et al. 1997), so those cases are held to the steady-state residual;
everywhere else the test measures the order of convergence (second order expected) rather than
fixing an error.
"""

import math

import numpy as np
import pytest

from tirbc.fluid import (
    FluidConfig,
    InletMethod,
    InletProfile,
    Interpolation,
    Outlet,
    OutletKind,
    Periodic,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
    cases,
)
from tirbc.fluid.solver import FluidSolver

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""

SIZES = (8, 16, 32)
MIN_ORDER = 1.8


def test_couette_is_exact():
    r = cases.couette(ny=16, wall_velocity=0.05, tau=0.8)
    assert r["max_rel_err"] < 1e-8  # steady-state residual; the scheme itself is exact here


@pytest.mark.parametrize("tau", [0.6, 0.8, 1.0])
def test_taylor_green_viscosity_within_one_percent(tau):
    r = cases.taylor_green(n=32, tau=tau)
    assert r["nu_rel_err"] < 0.01


def test_poiseuille_halfway_is_exact_at_the_magic_tau():
    r = cases.poiseuille_halfway(16, tau=0.5 + math.sqrt(3 / 16))
    assert r["l2_rel_err"] < 1e-8


def test_poiseuille_halfway_converges_at_second_order():
    errors = [cases.poiseuille_halfway(n, tau=0.8)["l2_rel_err"] for n in SIZES]
    assert cases.observed_order(SIZES, errors) >= MIN_ORDER


def test_wall_friction_balances_body_force():
    r = cases.poiseuille_halfway(12, tau=0.7)
    assert r["wall_force"] == pytest.approx(r["body_force_total"], rel=1e-6)


@pytest.mark.parametrize("interpolation", [Interpolation.LINEAR, Interpolation.QUADRATIC])
@pytest.mark.parametrize("q", [0.2, 0.5, 0.8])
def test_bouzidi_walls_converge_at_second_order(q, interpolation):
    errors = [cases.poiseuille_bouzidi(n, q, interpolation)["l2_rel_err"] for n in SIZES]
    assert errors[-1] < errors[0]
    assert cases.observed_order(SIZES, errors) >= MIN_ORDER


def test_halfway_obstacle_walls_are_first_order_off_the_midpoint():
    """Without interpolation a wall at q = 0.2 is placed at q = 0.5: an O(1) shift of the wall, so
    the error falls only at first order. This is what the interpolated rules are for."""
    errors = [cases.poiseuille_bouzidi(n, 0.2, Interpolation.HALFWAY)["l2_rel_err"] for n in SIZES]
    assert cases.observed_order(SIZES, errors) < 1.3


def test_velocity_inlet_and_pressure_outlet_give_poiseuille_flow():
    ny, u_mean = 16, 0.02
    config = FluidConfig(
        nx=60,
        ny=ny,
        tau=0.8,
        boundaries=(
            VelocityInlet(Side.LEFT, u_mean, InletProfile.PARABOLIC, InletMethod.NON_EQUILIBRIUM),
            PressureOutlet(Side.RIGHT, 1.0),
            Wall(Side.BOTTOM),
            Wall(Side.TOP),
        ),
    )
    solver = FluidSolver(config)
    cases.run_to_steady(solver, rtol=1e-10)
    rho, u = solver.density(), solver.velocity()
    flux = (rho * u[..., 0]).sum(axis=1)
    # steady: the mass flux is the same through every column (round-off and residual only)
    np.testing.assert_allclose(flux[1:-1], flux[30], rtol=1e-7)
    s = (np.arange(ny) + 0.5) / ny
    exact = 6 * u_mean * s * (1 - s)
    # the pressure drop 12 nu U L / H^2 lowers the density ~1.5% along the channel, and the
    # velocity rises by the same fraction (rho u is conserved): 1% at mid-channel; the half-way
    # wall slip at this width and tau adds 0.3%.
    assert np.abs(u[30, :, 0] - exact).max() / exact.max() < 0.013


@pytest.mark.parametrize("kind", [OutletKind.ZERO_GRADIENT, OutletKind.CONVECTIVE])
@pytest.mark.parametrize("method", [InletMethod.EQUILIBRIUM, InletMethod.NON_EQUILIBRIUM])
def test_open_outlets_pass_a_uniform_stream_unchanged(kind, method):
    u0 = 0.03
    config = FluidConfig(
        nx=20,
        ny=6,
        tau=0.7,
        boundaries=(
            VelocityInlet(Side.LEFT, u0, method=method, density=1.0),
            Outlet(Side.RIGHT, kind),
            Periodic("y"),
        ),
        initial_velocity=(u0, 0.0),
    )
    solver = FluidSolver(config)
    solver.step(300)
    np.testing.assert_allclose(solver.velocity()[..., 0], u0, atol=1e-12)
    np.testing.assert_allclose(solver.density(), 1.0, atol=1e-12)


def test_floating_inlet_density_needs_a_pressure_outlet():
    with pytest.raises(ValueError, match="nothing fixes the pressure level"):
        FluidConfig(
            nx=20,
            ny=8,
            tau=0.8,
            boundaries=(
                VelocityInlet(Side.LEFT, 0.02),
                Outlet(Side.RIGHT),
                Wall(Side.BOTTOM),
                Wall(Side.TOP),
            ),
        )
