"""Sweeps: a local pool, a Dask cluster, and resuming an interrupted sweep without redoing finished
cases. Cases are tiny impact runs (10 nodes per diameter, 40 steps)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tirbc.batch import Case, case_dir, run_sweep

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""

ROOT = Path(__file__).resolve().parents[1]
TINY = {"resolution": 10, "max_steps": 40, "settle": False}
"""40 steps: the impact ends not developed (the cell has not met the wall), which a rerun would
not change."""


def tiny_cases(values):
    return [Case("impact", {**TINY, "ks_membrane": ks}) for ks in values]


def test_a_case_is_named_by_what_it_runs_defaults_included(monkeypatch):
    """A value given equal to the scene's default names the same run as leaving it out; a changed
    default names another, so a sweep folder kept from before it does not answer for it."""
    from tirbc import batch

    default = batch.scene_defaults("impact")["model"]
    assert Case("impact", {"model": default}).key == Case("impact", {}).key
    before = Case("impact", {"resolution": 10}).key
    changed = {
        **batch.scene_defaults("impact"),
        "model": "seed" if default != "seed" else "membrane",
    }
    monkeypatch.setattr(batch, "scene_defaults", lambda scene: changed)
    assert Case("impact", {"resolution": 10}).key != before


def test_a_case_is_named_by_its_scene_and_parameters_whatever_their_order():
    a = Case("impact", {"ks_membrane": 1e6, "resolution": 10})
    b = Case("impact", {"resolution": 10, "ks-membrane": 1e6})
    assert a.key == b.key
    assert a.key != Case("impact", {"ks_membrane": 2e6, "resolution": 10}).key
    assert a.key != Case("channel", {"ks_membrane": 1e6, "resolution": 10}).key
    with pytest.raises(ValueError, match="scene"):
        Case("no_such_scene", {})
    with pytest.raises(ValueError, match="out"):
        Case("impact", {"out": "elsewhere"})


def test_a_local_pool_runs_every_case_and_lists_them(tmp_path):
    cases = tiny_cases((5e5, 1e6))
    results = run_sweep(cases, tmp_path, workers=2, progress=False)
    assert [r["status"] for r in results] == ["not_developed", "not_developed"]
    assert [r["ks_membrane_paper"] for r in results] == [5e5, 1e6]
    index = (tmp_path / "index.csv").read_text().splitlines()
    assert len(index) == 3 and index[0].startswith("key,scene,status")
    for case in cases:
        saved = json.loads((case_dir(tmp_path, case) / "case.json").read_text())
        assert saved["params"]["ks_membrane"] == case.params["ks_membrane"]


def test_a_sweep_run_from_another_folder_with_a_relative_out_finds_every_case(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    cmd = [sys.executable, str(ROOT / "scripts" / "sweep.py"), "impact",
           "--vary", "ks_membrane=5e5,1e6", "--set", "resolution=10", "--set", "max_steps=40",
           "--set", "settle=false", "--workers", "2", "--out", "sweep"]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(cmd, cwd=elsewhere, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 3, proc.stderr[-2000:]  # every case ended without a result
    last = json.loads(proc.stdout.strip().splitlines()[-1])
    assert last == {
        "cases": 2, "done": 0, "no_result": 2, "failed": 0, "index": "sweep/index.csv"
    }  # fmt: skip
    lines = (elsewhere / "sweep" / "index.csv").read_text().splitlines()
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    assert len(rows) == 2
    for row in rows:
        entry = dict(zip(header, row, strict=False))
        assert entry["status"] == "not_developed"
        summary = elsewhere / "sweep" / f"{entry['scene']}_{entry['key']}" / "summary.json"
        assert json.loads(summary.read_text())["status"] == "not_developed"
    assert not (ROOT / "sweep").exists()


def test_a_dask_cluster_runs_the_same_cases(tmp_path):
    distributed = pytest.importorskip("distributed")
    cases = tiny_cases((5e5, 1e6))
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        results = run_sweep(cases, tmp_path, scheduler=client, progress=False)
    assert [r["status"] for r in results] == ["not_developed", "not_developed"]
    assert [r["ks_membrane_paper"] for r in results] == [5e5, 1e6]


def test_an_interrupted_sweep_resumes_without_redoing_finished_cases(tmp_path):
    values = (5e5, 1e6, 2e6)
    cmd = [
        sys.executable, str(ROOT / "scripts" / "sweep.py"), "impact",
        "--vary", "ks_membrane=" + ",".join(str(v) for v in values),
        "--set", "resolution=10", "--set", "max_steps=40", "--set", "settle=false",
        "--workers", "1", "--out", str(tmp_path),
    ]  # fmt: skip
    cases = tiny_cases(values)
    first = case_dir(tmp_path, cases[0]) / "summary.json"
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not first.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and the case it is running
    proc.wait()
    assert first.exists()
    finished_before = [c for c in cases if (case_dir(tmp_path, c) / "summary.json").exists()]
    assert len(finished_before) < len(cases)  # killed midway
    stamps = {
        c.key: (case_dir(tmp_path, c) / "summary.json").stat().st_mtime_ns for c in finished_before
    }

    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 3, again.stderr
    assert f"{len(finished_before)} of 3 cases already done" in again.stderr
    for c in finished_before:  # not recomputed
        assert (case_dir(tmp_path, c) / "summary.json").stat().st_mtime_ns == stamps[c.key]
    last = json.loads(again.stdout.strip().splitlines()[-1])
    assert last == {
        "cases": 3, "done": 0, "no_result": 3, "failed": 0, "index": str(tmp_path / "index.csv")
    }  # fmt: skip
