"""Parameters reach the kernels at run time: a new value, or the other buffer order, compiles nothing.

Evidence: the number of compiled variants Taichi holds for a kernel (``compiled_kernels`` of the
kernel's primal, one entry per instance and set of template arguments), read before and after.
"""

import numpy as np
import pytest
from coupled_cases import coupled

from tirbc.coupling.membrane import MembraneBoundary
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.solver import FluidSolver
from tirbc.lattice import W
from tirbc.simulation import Simulation


def variants(kernel) -> int:
    """Compiled variants of a Taichi kernel (a data-oriented method, taken from its class)."""
    return len(kernel._primal.compiled_kernels)


def shear_wave(nx: int, ny: int) -> np.ndarray:
    """Populations of a small random perturbation of rest, shape (nx, ny, 9)."""
    rng = np.random.default_rng(3)
    return W[None, None, :] * (1.0 + 0.01 * rng.standard_normal((nx, ny, 9)))


def test_two_values_of_tau_in_one_process_use_one_compiled_step():
    nx, ny = 16, 8
    solver = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=0.8, body_force=(1e-5, 0.0)))
    solver.set_populations(shear_wave(nx, ny))
    before = variants(FluidSolver._fused_step)
    solver.step(3)  # both buffer orders
    assert variants(FluidSolver._fused_step) == before + 1
    solver.set_tau(1.3)
    state = solver.populations()
    solver.step(4)
    assert variants(FluidSolver._fused_step) == before + 1  # tau changed, nothing compiled

    # the new tau took effect: the same steps by a solver built at tau = 1.3 (its own kernel),
    # from the same state, give the same populations (the same arithmetic)
    fresh = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=1.3, body_force=(1e-5, 0.0)))
    fresh.set_populations(state)
    fresh.step(4)
    np.testing.assert_array_equal(fresh.populations(), solver.populations())
    assert solver.config.tau == 1.3


def test_set_tau_refuses_a_tau_the_scheme_cannot_run():
    solver = FluidSolver(FluidConfig(nx=8, ny=8, tau=0.8))
    with pytest.raises(ValueError, match="tau"):
        solver.set_tau(0.5)
    assert solver.config.tau == 0.8


def test_the_coupled_step_compiles_each_pass_once():
    sim = coupled(40, 24, 10, (20.3, 12.2), channel=True, peak_velocity_lu=0.02)
    passes = (MembraneBoundary.fluid_step, Simulation._advance_cells)
    before = [variants(k) for k in passes]
    sim.run(6)  # three steps from each buffer
    assert [variants(k) for k in passes] == [n + 1 for n in before]
