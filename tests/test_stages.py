"""The cell pass stage by stage (tirbc.stages, for the benchmark's stage table) computes what the
fused pass does: the same state after the same steps, to the bit on one thread."""

import numpy as np
import pytest
from coupled_cases import coupled

from tirbc import checkpoint, runtime
from tirbc.stages import STAGES, StagedCellPass

pytestmark = pytest.mark.slow
"""Compiles a coupled simulation and the stages' kernels."""


def test_the_staged_cell_pass_repeats_the_fused_one_and_times_every_stage():
    fused = coupled(48, 24, 10, (24.3, 12.2), channel=True, peak_velocity_lu=0.03)
    fused.run(35)
    a = checkpoint.state(fused)
    # Taichi started again: the staged run's set-up is then the fused one's, loaded from the
    # kernel cache instead of compiled again
    runtime.restart()
    staged = coupled(48, 24, 10, (24.3, 12.2), channel=True, peak_velocity_lu=0.03)
    staged.run(5)
    timer = StagedCellPass(staged)
    seconds = {}
    for _ in range(30):
        timer.step(seconds)
    assert set(seconds) == {*STAGES, "fluid_pass"} and all(t > 0 for t in seconds.values())
    assert timer.launch_s(calls=50) > 0
    b = checkpoint.state(staged)
    assert sorted(a) == sorted(b)
    for key in a:
        if key != "meta":
            assert np.array_equal(a[key], b[key]), key
    assert staged.steps == 35
