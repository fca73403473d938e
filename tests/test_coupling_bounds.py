"""The coupling's kernels under Taichi's debug mode (every field access bounds-checked), in a
process of its own (Taichi fixes the mode at start-up).

Sixteen touching cells run coupled steps: the fluid nodes between their membranes lie in several
cells' regions, their rows have links into two or more cells, and the link list's blocks, the
stamps of nodes classified once and the links across blocks are all exercised.

A small channel runs coupled steps, then the cell pass alone until the cell has outgrown its region,
crossed a wall line and diverged (a cell that feels no fluid takes up its last forces and drifts).
Before the fix, a cell next to a wall made the classification write marks one row outside the
lattice, and a diverged cell made its integer region overflow; the cell pass alone once
segfaulted this way."""

import json
import subprocess
import sys
from pathlib import Path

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


TOUCHING = r"""
import json
import sys
from tirbc import runtime
runtime.init("cpu", "f64", debug=True)
sys.path.insert(0, TESTS)
from coupled_cases import coupled

# four rows of four cells, 10 nodes long and about 3 thick, end to end about 1.3 nodes apart,
# the rows 4 nodes apart: every cell's membrane within two nodes of three to four others
centers = [(5.7 + 11.3 * i + 0.3 * (j % 2), 2.2 + 4.0 * j) for j in range(4) for i in range(4)]
sim = coupled(46, 16, 10, centers[0], stream_lu=0.02, streaming="pull",
              more_centers_lu=tuple(centers[1:]))
sim.step(40)
sim.check_health()
b = sim.boundary
rows = b.used_rows()
code, ends = b.row_code.to_numpy()[rows], b.row_ends.to_numpy()[rows]
cell_of = sim.cells.cell_of.to_numpy()
cells_of_row = [
    len({int(cell_of[ends[r, d, 0]]) for d in range(1, 9) if code[r, d] != -1})
    for r in range(len(rows))
]
print(json.dumps({"rows": len(cells_of_row), "shared": sum(n > 1 for n in cells_of_row),
                  "errors": [t for t, _, _ in b.errors()]}))
"""


@pytest.mark.slow
def test_sixteen_touching_cells_stay_in_bounds():
    tests = str(Path(__file__).resolve().parent)
    out = subprocess.run(
        [sys.executable, "-c", f"TESTS = {tests!r}\n" + TOUCHING],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["errors"] == [], r
    assert r["shared"] >= 16, r  # nodes between two membranes, with links into both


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
