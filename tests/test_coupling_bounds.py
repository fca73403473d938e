"""The coupling's kernels under Taichi's debug mode (every field access bounds-checked), in a
process of its own (Taichi fixes the mode at start-up).

Sixteen touching cells run coupled steps: the fluid nodes between their membranes lie in several
cells' regions, their rows have links into two or more cells, and the link list's blocks, the
stamps of nodes classified once and the links across blocks are all exercised.

A small channel runs coupled steps, then the cell pass alone until the cell has outgrown its region,
crossed a wall line and diverged (a cell that feels no fluid takes up its last forces and drifts).
Before the fix, a cell next to a wall made the classification write marks one row outside the
lattice, and a diverged cell made its integer region overflow; the cell pass alone once
segfaulted this way.

Sixteen pressed cells take the cell-cell repulsion, with its self term and its lists of nearby
segments, between small moves: with the lists' room and with room for two segments only."""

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

CONTACT = r"""
import json
import numpy as np
from tirbc import runtime
runtime.init("cpu", "f64", debug=True)
from tirbc.cell import contact_lists
from tirbc.cell.contact import CellContact
from tirbc.cell.forces import ForceSet
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics

UM = 1e-6
# sixteen cells standing across x in four rows, 0.4 µm apart at their rims and 1 µm between rows
placements = [Placement(center_m=(2.97 * UM * i, 8.2 * UM * j), angle_rad=0.5 * np.pi)
              for j in range(4) for i in range(4)]
out = {}
for capacity in (contact_lists.LIST_CAPACITY, 2):
    contact_lists.LIST_CAPACITY = capacity  # 2: every pressed particle searched through the bins
    cells = CellModel.from_cells(CellParams(), placements, Dynamics(dt_s=1e-7),
                                 check_stability=False)
    contact = CellContact(cells, 0.8 * UM, 1e-3, (-5 * UM, -5 * UM), (12 * UM, 35 * UM),
                          (True, False), self_range_m=0.6 * UM)
    forces = ForceSet(cells, [contact])
    x = cells.positions()
    rng = np.random.default_rng(1)
    for _ in range(6):
        x = x + 0.1 * UM * rng.standard_normal(x.shape)
        cells.set_positions(x)
        forces.apply()
    out[str(capacity)] = {"builds": int(contact.builds[None]), "pairs": int(contact.pair_count[None]),
                          "full": int(contact.full_search[None])}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_the_repulsion_and_its_lists_stay_in_bounds():
    """Sixteen pressed cells, the repulsion with its self term, moved between passes, with the
    lists' default room and with room for two segments (the bins' search for a full list)."""
    out = subprocess.run(
        [sys.executable, "-c", CONTACT], capture_output=True, text=True, timeout=900
    )
    assert out.returncode == 0, out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    for seen in r.values():
        assert seen["builds"] >= 2 and seen["pairs"] > 0, r  # built again; pairs in range
    assert r["2"]["full"] == 1, r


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
