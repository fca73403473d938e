"""The stability bounds hold where they are predicted: a point inside runs stably, a point well
beyond is refused before any step and, forced to run, diverges. (The cell integrators' bounds are
held to the same test in test_cell_dynamics.py.)"""

import pytest
from coupled_cases import coupled

from tirbc import probes, runtime
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.fluid.solver import FluidSolver
from tirbc.fluid.stability import is_linearly_stable, max_stable_speed
from tirbc.simulation import membrane_speed_limit

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""


def test_bgk_bound_matches_the_known_limits():
    # tau >= 0.8 along an axis: the rest population's equilibrium 4/9 (1 - 1.5 u^2) stays positive,
    # but the first moving population turns negative at u = 1 - 1/sqrt(3) = 0.4226
    assert max_stable_speed(1.0, 0.0) == pytest.approx(0.4226, abs=2e-4)
    # towards tau = 1/2 the bound falls (0.0966 at 0.501 on the 64-mode grid)
    assert max_stable_speed(0.501) < 0.1 < max_stable_speed(0.51)


def test_a_flow_the_bgk_bound_calls_stable_runs_stably():
    assert is_linearly_stable(0.51, 0.1)
    FluidConfig(nx=64, ny=64, tau=0.51, initial_velocity=(0.1, 0.0))  # accepted
    run = probes.uniform_flow(0.51, (0.1, 0.0), nodes=64, steps=2000)
    assert run["stable"] and run["growth"] < 1


def test_a_flow_well_beyond_the_bgk_bound_is_refused_and_forced_diverges():
    tau, u = 0.55, 0.45  # bound 0.334 along x
    with pytest.raises(ValueError, match=r"initial_velocity=0.45 .*linear stability bound"):
        FluidConfig(nx=64, ny=64, tau=tau, initial_velocity=(u, 0.0), max_mach=1.0)
    run = probes.uniform_flow(tau, (u, 0.0), nodes=64, steps=2000)
    assert not run["stable"]


def test_a_flow_that_outgrows_the_bgk_bound_stops_naming_the_speed():
    # a periodic box accelerated uniformly, u = g (t + 1/2) with Guo forcing: the run stops at the
    # first check (every 50 steps) after u passed the guard's bound (smallest over directions)
    g, bound = 2e-3, max_stable_speed(0.55)
    solver = FluidSolver(FluidConfig(nx=16, ny=16, tau=0.55, body_force=(g, 0.0), max_mach=1.0))
    with pytest.raises(DivergenceError, match="beyond the BGK linear stability bound") as info:
        solver.run(400, check_every=50)
    step = info.value.step
    assert g * (step - 50 + 0.5) <= bound < g * (step + 0.5)


def test_a_membrane_within_the_moving_boundary_bound_runs_stably():
    limit = membrane_speed_limit(1.0)
    assert limit == pytest.approx(0.4226 / 1.1, rel=1e-3)
    run = probes.translated_cell(1.0, 0.5 * limit, resolution=10, steps=300)
    assert run["stable"], run["error"]


def test_a_membrane_well_beyond_the_bound_is_refused_and_forced_diverges():
    limit = membrane_speed_limit(1.0)
    sim = coupled(40, 20, 10, (20.3, 10.2), tau=1.0)
    sim.cells.hold(0, (2 * limit * sim.units.dx_m / sim.units.dt_s, 0.0))
    with pytest.raises(ValueError, match="moving-boundary limit"):
        sim.run(10)
    assert sim.steps == 0
    # Taichi started again: the probe's box is then the set-up the test above built first, loaded
    # from the kernel cache instead of compiled again
    runtime.restart()
    run = probes.translated_cell(1.0, 2 * limit, resolution=10, steps=300)
    assert not run["stable"] and "diverged" in run["error"]
