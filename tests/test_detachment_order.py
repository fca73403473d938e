"""The detachment's physics order (the seed's Table 1): a stiffer cell holds on to its wall up to a
faster flow. The seed's u_p,max: 38.5 µm/s for its "elastic" cell, 42.3 for row "0", 47.8 for its
"stiff" cell (Ks, Av of membrane and cytosol all raised together).

The three runs are the scene's own (scenes/detachment.py through the sweep runner, two at a time,
the seed's pure network, its default) at coarse, fast settings. 12 nodes per cell diameter: at 10
(default ramp) the membrane crossed the wall line right after the first rupture. The flow ramped
4 times faster than the default (1 µm/s per ms, 1.4 of the channel's viscous times to 50 µm/s, so
the flow lags the ramp more) and stopped at a nominal 57 µm/s, past the stiff cell's first
rupture, instead of after the whole detachment; the bonds at 2.5e-5 N/m, softer than the default,
so that the three let go within that ramp. The order is the cells' own: all three share the lag.

Measured (f64, 2 cores): u_p,max 29.22, 30.32 and 31.88 µm/s (the flow reached): margins of 1.10
and 1.56 µm/s. A u_p,max is known to about one step of the ramp's staircase (the body force is
updated every RAMP_EVERY steps, 0.60 µm/s apart in the nominal velocity, less in the flow
reached), so each margin must exceed one nominal step. Run time: 26 s with the 2 cores free.
"""

import importlib.util
import json
from pathlib import Path

import pytest

from tirbc.batch import Case, case_dir, run_sweep
from tirbc.scenes.detachment import RAMP_EVERY

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("reproduce", ROOT / "scripts" / "reproduce.py")
reproduce = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reproduce)

FAST = {"resolution": 12, "ramp": 1.0, "max_velocity": 57.0, "bond_stiffness": 2.5e-5, "threads": 1}
"""Coarse and fast settings (module docstring); one thread a run, two runs at a time."""
ORDER = ("elastic", "0", "stiff")
"""Table 1's rows, softest first."""


@pytest.mark.slow
def test_a_stiffer_cell_lets_go_at_a_faster_flow(tmp_path):
    rows = {row[0]: row for row in reproduce.TABLE1}
    cases = [Case("detachment", {**reproduce.cell(*rows[name][1:5]), **FAST}) for name in ORDER]
    results = run_sweep(cases, tmp_path, workers=2, progress=False)
    for name, r in zip(ORDER, results, strict=True):
        assert r["exit_code"] == 0 and r.get("u_p_max_um_s") is not None, (name, r.get("message"))
    u = [r["u_p_max_um_s"] for r in results]
    dt = json.loads((case_dir(tmp_path, cases[0]) / "config.json").read_text())["derived"]["dt_s"]
    staircase_um_s = (
        FAST["ramp"] * 1e3 * RAMP_EVERY * dt
    )  # µm/s per ms -> µm/s per s, times a tread
    assert u[1] - u[0] > staircase_um_s and u[2] - u[1] > staircase_um_s, (u, staircase_um_s)
