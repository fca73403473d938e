"""The stenosis scene with the shared machinery: a resumed run repeats the uninterrupted one, a
sweep runs it, the narrowing is on the lattice and in the frames, and a run past the narrowing
reports its transit. (Its smoke run, VTK included, and its bad input are the registry's, in
tests/test_scenes.py and tests/test_bad_input.py.)"""

import json

import numpy as np
import pytest
from test_checkpoint import _rows
from test_scenes import run_scene

from tirbc import checkpoint
from tirbc.batch import Case, run_sweep
from tirbc.fluid.rasterize import SOLID

TINY = ["--resolution", "10", "--sample-every", "10", "--no-settle", "--quiet", "--threads", "1"]


def test_the_narrowing_is_solid_on_the_lattice_and_drawn(tmp_path):
    out = tmp_path / "run"
    result = run_scene("stenosis", *TINY, "--max-steps", "20", "--every", "20", "--out", str(out))
    assert result.returncode == 3, result.stderr[-2000:]  # 20 steps: not past the narrowing
    assert json.loads((out / "summary.json").read_text())["outputs"]["frames"] == 2
    config = json.loads((out / "config.json").read_text())
    ny, dx = config["derived"]["ny"], config["derived"]["dx_m"]
    state = checkpoint.read(out / "checkpoint.npz")
    solid = state["boundary/static_flag"] == SOLID
    rows = np.flatnonzero(solid.any(axis=0))
    # each block covers (width - throat) / 2 of the channel's width, half a node either way
    block_nodes = 0.5 * (12.0 - 9.0) * 1e-6 / dx
    assert abs(rows[rows < ny // 2].size - block_nodes) <= 1.0
    assert abs(rows[rows > ny // 2].size - block_nodes) <= 1.0


@pytest.mark.slow
def test_a_resumed_stenosis_repeats_the_uninterrupted_run(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    first = run_scene("stenosis", *TINY, "--frames", "0", "--max-steps", "80", "--out", str(whole))
    part = run_scene("stenosis", *TINY, "--frames", "0", "--max-steps", "40", "--out", str(cut))
    rest = run_scene(
        "stenosis", *TINY, "--frames", "0", "--max-steps", "80", "--out", str(cut),
        "--resume", str(cut / "checkpoint.npz"),
    )  # fmt: skip
    assert {first.returncode, part.returncode, rest.returncode} == {3}, rest.stderr[-2000:]
    a, b = checkpoint.read(whole / "checkpoint.npz"), checkpoint.read(cut / "checkpoint.npz")
    assert [k for k in a if k != "meta" and not np.array_equal(a[k], b[k])] == []
    rows_a, rows_b = _rows(whole / "series.csv"), _rows(cut / "series.csv")
    assert all(rows_a[k] == rows_b[k] for k in rows_a)


@pytest.mark.slow
def test_a_sweep_runs_the_stenosis_past_the_narrowing(tmp_path):
    """Two throats at 12 nodes per diameter, run to the end: the narrower holds the cell longer
    in the narrowing and deforms it more."""
    cases = [
        Case("stenosis", {"resolution": 12, "throat_um": t, "threads": 1}) for t in (10.0, 8.0)
    ]
    wide, narrow = run_sweep(cases, tmp_path, workers=2, progress=False)
    for r in (wide, narrow):
        assert r["exit_code"] == 0 and r["status"] == "settled", r.get("message")
    assert narrow["deformation_index_max"] > wide["deformation_index_max"]
    assert narrow["transit_time_ms"] > wide["transit_time_ms"]
