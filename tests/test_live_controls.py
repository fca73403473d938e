"""The live controls' code path without a window: changes made mid-run through
``LiveControl``, as the window makes them, take effect, compile nothing and are in series.csv."""

import csv

import numpy as np
import pytest
from taichi.lang import kernel_impl

from tirbc import runtime
from tirbc.scenes import runner
from tirbc.scenes.channel import Channel
from tirbc.scenes.controls import Change, ScriptedControls

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""

TINY_CHANNEL = [
    "--resolution", "10", "--width-um", "12", "--max-steps", "120", "--every", "20",
    "--sample-every", "10", "--image-width", "160", "--no-settle", "--quiet",
]  # fmt: skip
"""The channel scene at ten nodes per cell diameter, 120 steps, a frame every 20 steps: too short
for the cell's shape to settle, so each run ends not developed (exit 3)."""
NOT_DEVELOPED = 3
CHANGE_AT = 60
DRIVE, STIFFNESS = 1.5, 2.0


class CountingControls(ScriptedControls):
    """Scripted changes that also count Taichi's compilations at each poll."""

    def __init__(self, script, compiled):
        super().__init__(script)
        self.compiled = compiled
        self.counts: list[tuple[int, int]] = []

    def poll(self, step):
        self.counts.append((step, self.compiled[0]))
        return super().poll(step)


@pytest.fixture
def compilations(monkeypatch):
    """[count] of kernels Taichi compiles (a new entry in a kernel's compiled variants)."""
    count = [0]
    original = kernel_impl.Kernel.materialize

    def materialize(self, key=None, args=None, arg_features=None):
        known = key is not None and key in self.compiled_kernels
        result = original(self, key, args, arg_features)
        count[0] += 0 if known else 1
        return result

    monkeypatch.setattr(kernel_impl.Kernel, "materialize", materialize)
    return count


def rows_of(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_drive_and_stiffness_changed_mid_run_take_effect_and_compile_nothing(
    tmp_path, compilations
):
    script = {CHANGE_AT: [Change("drive_scale", DRIVE), Change("stiffness_scale", STIFFNESS)]}
    controls = CountingControls(script, compilations)
    out = tmp_path / "run"
    code = runner.main(Channel, [*TINY_CHANNEL, "--out", str(out)], controls=controls)
    assert code == NOT_DEVELOPED

    # asked at every frame; no compilation after the first stretch of steps (the second poll)
    steps = [step for step, _ in controls.counts]
    assert steps[:2] == [0, 20] and CHANGE_AT in steps
    after_first_stretch = controls.counts[1][1]
    assert compilations[0] == after_first_stretch, controls.counts

    rows = rows_of(out / "series.csv")
    for row in rows:
        changed = int(row["step"]) >= CHANGE_AT
        assert float(row["drive_scale"]) == (DRIVE if changed else 1.0), row["step"]
        assert float(row["stiffness_scale"]) == (STIFFNESS if changed else 1.0), row["step"]
    assert not controls.script  # every change was made


def test_the_changes_reach_the_physics(tmp_path):
    """The same run without and with the changes: the cell moves faster after the drive is
    raised (the body force sets the flow), and identical before the change."""
    runs = {}
    for label, script in (
        ("plain", {}),
        ("changed", {CHANGE_AT: [Change("drive_scale", DRIVE)]}),
    ):
        runtime.restart()  # the second run's set-up is then the first's, from the kernel cache
        out = tmp_path / label
        code = runner.main(Channel, [*TINY_CHANNEL, "--out", str(out)], ScriptedControls(script))
        assert code == NOT_DEVELOPED
        runs[label] = rows_of(out / "series.csv")
    before = [r for r in runs["plain"] if int(r["step"]) < CHANGE_AT]
    assert before == [r for r in runs["changed"] if int(r["step"]) < CHANGE_AT]
    last_plain = float(runs["plain"][-1]["velocity_x_um_s"])
    last_changed = float(runs["changed"][-1]["velocity_x_um_s"])
    assert last_changed > last_plain


def test_a_stiffness_the_integrator_cannot_run_is_refused_and_nothing_changes(tmp_path):
    out = tmp_path / "run"
    script = {20: [Change("stiffness_scale", 1e9)]}
    code = runner.main(Channel, [*TINY_CHANNEL, "--out", str(out)], ScriptedControls(script))
    assert code == NOT_DEVELOPED
    rows = rows_of(out / "series.csv")
    assert {float(r["stiffness_scale"]) for r in rows} == {1.0}
    assert np.isfinite([float(r["deformation_index"]) for r in rows]).all()
