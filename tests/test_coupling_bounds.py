"""The coupling's kernels under Taichi's debug mode (every field access bounds-checked), in a
process of its own (Taichi fixes the mode at start-up).

A small channel runs coupled steps, then the cell pass alone until the cell has outgrown its region,
crossed a wall line and diverged (a cell that feels no fluid takes up its last forces and drifts).
Before the fix, a cell next to a wall made the classification write marks one row outside the
lattice, and a diverged cell made its integer region overflow; the cell pass alone once
segfaulted this way."""

import json
import subprocess
import sys

import pytest

SCRIPT = r"""
import json
from tirbc import runtime
runtime.init("cpu", "f64", debug=True)
from tirbc.coupling.membrane import ERROR_TEXT, LOST
from tirbc.scenes.channel import Channel

v = {p.name: p.default for p in Channel.PARAMS}
v.update(resolution=10.0, width_um=12.0, length=3.0, velocity_um_s=1500.0)
v, _ = Channel.preflight(v, Channel.plan(v))
sim = Channel(v).sim
sim.step(200)
sim.check_health()
alone = 0
while alone < 20000 and not any(t == ERROR_TEXT[LOST] for t, _, _ in sim.boundary.errors()):
    for _ in range(100):
        sim.cell_pass()
    alone += 100
print(json.dumps({"alone": alone, "errors": [t for t, _, _ in sim.boundary.errors()]}))
"""


@pytest.mark.slow
def test_coupled_step_and_cell_pass_alone_stay_in_bounds():
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=900
    )
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    # the run went through every failure the geometry checks for, each reported, none fatal
    assert any("outgrew" in t for t in r["errors"]), r
    assert any("wall line" in t for t in r["errors"]), r
    assert any("not finite" in t for t in r["errors"]), r
    assert r["alone"] < 20000
