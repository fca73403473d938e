"""Checkpoints: the whole state saved and loaded exactly; a resumed scene run repeats the
uninterrupted run to the bit; a run refuses to resume with other parameters."""

import csv
import json

import numpy as np
import pytest
import taichi as ti
from coupled_cases import coupled
from test_scenes import run_scene

from tirbc import checkpoint
from tirbc.scenes import registry
from tirbc.scenes.runner import EXIT_CODES

pytestmark = pytest.mark.slow
"""Compiles coupled simulations or runs scenes, studies or sweeps: the whole suite (CI) runs it,
the everyday tier (``-m "not slow"``) leaves it out."""


def test_a_loaded_checkpoint_restores_every_field_and_counter(tmp_path):
    sim = coupled(48, 24, 10, (24.3, 12.2), channel=True, peak_velocity_lu=0.03)
    sim.run(30)
    path = checkpoint.save(tmp_path / "state.npz", sim, extra={"phase": ("free", 3)})
    saved = checkpoint.state(sim)
    sim.run(20)  # move on, then go back
    assert not np.array_equal(sim.fluid.f.to_numpy(), saved["fluid/f"])
    extra = checkpoint.load(path, sim)
    assert extra == {"phase": ("free", 3)}
    now = checkpoint.state(sim)
    assert sorted(now) == sorted(saved)
    for key in saved:
        if key != "meta":
            assert np.array_equal(now[key], saved[key]), key
    assert sim.steps == 30 and sim.fluid.time == 30 and sim.cells.steps == 30


def test_a_checkpoint_of_another_lattice_is_refused(tmp_path):
    small = coupled(48, 24, 10, (24.3, 12.2), channel=True)
    path = checkpoint.save(tmp_path / "state.npz", small)
    other = coupled(52, 24, 10, (24.3, 12.2), channel=True)
    try:
        checkpoint.load(path, other)
    except ValueError as err:
        assert "shape" in str(err) and "fluid." in str(err)
    else:
        raise AssertionError("a checkpoint of a 48 x 24 lattice loaded into a 52 x 24 one")


def test_a_checkpoint_holds_the_declared_run_state_and_no_switch(tmp_path, monkeypatch):
    """Each part's plain attributes in the file are its RUN_STATE, not the switches its kernels
    compile with (fluid.all_fluid, boundary.quadratic, cells.overdamped); a part whose state
    version changed is refused by name."""
    sim = coupled(48, 24, 10, (24.3, 12.2), channel=True)
    sim.run(5)
    path = checkpoint.save(tmp_path / "state.npz", sim)
    meta = checkpoint._meta(checkpoint.read(path))
    for label, part in checkpoint.parts(sim).items():
        assert set(meta["numbers"][label]) == set(type(part).RUN_STATE), label
        assert meta["versions"][label] == type(part).STATE_VERSION
    assert "all_fluid" not in meta["numbers"]["fluid"]
    assert "quadratic" not in meta["numbers"]["boundary"]
    assert "overdamped" not in meta["numbers"]["cells"]
    version = type(sim.boundary).STATE_VERSION
    monkeypatch.setattr(type(sim.boundary), "STATE_VERSION", version + 1)
    with pytest.raises(ValueError, match=f"boundary state is version {version}"):
        checkpoint.load(path, sim)
    monkeypatch.setattr(type(sim.boundary), "STATE_VERSION", version)
    monkeypatch.setattr(type(sim.fluid), "RUN_STATE", ("cur", "time"))
    with pytest.raises(ValueError, match="fluid holds"):
        checkpoint.load(path, sim)


def _field_names(part) -> set[str]:
    return {name for name, value in vars(part).items() if isinstance(value, ti.Field)}


@pytest.mark.parametrize("name", sorted(registry.SCENES))
def test_every_field_of_every_part_is_declared_and_only_the_state_is_saved(name, monkeypatch):
    """Each part's Taichi fields are its STATE_FIELDS (saved) and REBUILT_FIELDS (scratch and
    constants), nothing else; a checkpoint holds exactly the STATE_FIELDS. A field added to a part
    without a declaration fails here; a declared name that is not a field is refused by name."""
    scene_cls, entry = registry.scene_class(name), registry.SCENES[name]
    options = dict(zip(entry.smoke_options[::2], entry.smoke_options[1::2], strict=True))
    values = {p.name: p.default for p in scene_cls.PARAMS}
    values.update({k[2:].replace("-", "_"): float(v) for k, v in options.items()}, resolution=10.0)
    sim = scene_cls(values, None, None).sim
    arrays = checkpoint.state(sim)
    for label, part in checkpoint.parts(sim).items():
        state, rebuilt = (
            set(type(part).STATE_FIELDS),
            set(getattr(type(part), "REBUILT_FIELDS", ())),
        )
        assert not state & rebuilt and _field_names(part) == state | rebuilt, label
        assert {k.split("/", 1)[1] for k in arrays if k.startswith(label + "/")} == state, label
    monkeypatch.setattr(type(sim.fluid), "STATE_FIELDS", (*type(sim.fluid).STATE_FIELDS, "nx"))
    with pytest.raises(TypeError, match="FluidSolver.nx is declared but not a field"):
        checkpoint.state(sim)


def ended_as_it_says(result, out) -> str:
    """The status of the run in ``out``, after checking that its exit code is that status's (a
    short impact run ends not_developed, exit 3: the cell has not met the wall)."""
    status = json.loads((out / "summary.json").read_text())["status"]
    assert result.returncode == EXIT_CODES[status], (status, result.stderr[-2000:])
    return status


# One thread: the membrane forces are summed with atomics, whose order (and so the last bit of the
# sum) varies between runs on several threads.
IMPACT = ("--threads", "1", "--resolution", "8", "--frames", "4", "--image-width", "160", "--quiet")


def _rows(path):
    with open(path) as fh:
        return {row["step"]: row for row in csv.DictReader(fh)}


def test_a_resumed_run_repeats_the_uninterrupted_run_exactly(tmp_path):
    """The impact at 8 nodes per diameter is released from its launch at step 58; the run is cut
    at step 40 and resumed to 120, across the release. The cut run's frames are deleted before it
    resumes: it finishes with the frames left, and says so."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    first = run_scene("impact", *IMPACT, "--max-steps", "120", "--out", str(whole))
    ended_as_it_says(first, whole)
    part = run_scene("impact", *IMPACT, "--max-steps", "40", "--out", str(cut))
    assert ended_as_it_says(part, cut) == "not_developed"
    assert json.loads((cut / "summary.json").read_text())["outputs"]["checkpoint"]
    for png in (cut / "frames").glob("*.png"):
        png.unlink()
    rest = run_scene(
        "impact", *IMPACT, "--max-steps", "120", "--out", str(cut),
        "--resume", str(cut / "checkpoint.npz"),
    )  # fmt: skip
    assert ended_as_it_says(rest, cut) == ended_as_it_says(first, whole)

    a = checkpoint.read(whole / "checkpoint.npz")
    b = checkpoint.read(cut / "checkpoint.npz")
    assert sorted(a) == sorted(b)
    differ = [k for k in a if k != "meta" and not np.array_equal(a[k], b[k])]
    assert differ == [], differ
    assert 40 < checkpoint.extra_of(a)["scene"]["released_at"] < 120
    assert checkpoint.extra_of(b)["scene"] == checkpoint.extra_of(a)["scene"]
    # the cut run has one more row (at step 40, where it stopped); every other row is the same
    rows_a, rows_b = _rows(whole / "series.csv"), _rows(cut / "series.csv")
    assert set(rows_a) <= set(rows_b) and set(rows_b) - set(rows_a) <= {"40"}
    assert all(rows_a[k] == rows_b[k] for k in rows_a)
    summary_a = json.loads((whole / "summary.json").read_text())
    summary_b = json.loads((cut / "summary.json").read_text())
    assert summary_a["E_min"] == summary_b["E_min"] and summary_a["steps"] == summary_b["steps"]
    assert "frames drawn before the checkpoint were missing" in summary_b["message"]
    frames = sorted((cut / "frames").glob("frame_*.png"))
    assert 0 < len(frames) == summary_b["outputs"]["frames"] < summary_a["outputs"]["frames"]
    assert summary_b["outputs"]["gif"] == "impact.gif" and (cut / "impact.gif").stat().st_size > 0


def test_resuming_with_other_physical_parameters_exits_2(tmp_path):
    out = tmp_path / "run"
    first = run_scene("impact", *IMPACT, "--max-steps", "20", "--out", str(out))
    ended_as_it_says(first, out)
    again = run_scene(
        "impact", *IMPACT, "--max-steps", "40", "--out", str(out), "--ks-membrane", "3e5",
        "--resume", str(out / "checkpoint.npz"),
    )  # fmt: skip
    assert again.returncode == 2
    assert "--ks-membrane=300000.0 differs from the checkpoint's 250000.0" in again.stderr
    assert "Traceback" not in again.stderr


def test_ctrl_c_writes_a_checkpoint_and_resuming_it_gives_the_uninterrupted_summary(tmp_path):
    """Ctrl-C once the run has started (its config.json is written): the run stops after the
    stretch it is in, writes checkpoint.npz, exits 130; --resume (into the same folder by
    default) then finishes the run as if it had not been stopped."""
    import os
    import shlex
    import signal
    import subprocess
    import sys
    import time

    from test_scenes import ROOT

    args = [*IMPACT, "--max-steps", "400", "--no-settle"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    first = run_scene("impact", *args, "--out", str(whole))
    ended_as_it_says(first, whole)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    script = str(ROOT / "scenes" / "impact.py")
    proc = subprocess.Popen(
        [sys.executable, script, *args, "--out", str(cut)],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while not (cut / "config.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.005)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr[-2000:]
    stopped = json.loads((cut / "summary.json").read_text())
    assert stopped["status"] == "interrupted" and 0 < stopped["steps"] < 400, stopped
    assert stopped["outputs"]["checkpoint"] == "checkpoint.npz"
    # the console's last line gives no number as a result, and the command that continues
    last = stdout.strip().splitlines()[-1]
    assert "no result" in last and "E_min" not in last, last
    command = shlex.split(last.split("resume with: ", 1)[1])
    assert command == shlex.split(stopped["resume_command"]) and command[0] == "python", command
    assert command[-2:] == ["--resume", str(cut / "checkpoint.npz")], command
    rest = subprocess.run(
        [sys.executable, *command[1:]], capture_output=True, text=True, env=env, timeout=300
    )
    ended_as_it_says(rest, cut)
    a = json.loads((whole / "summary.json").read_text())
    b = json.loads((cut / "summary.json").read_text())
    for key in ("status", "steps", "E_min", "E_max", "t_E_min_s", "E_final"):
        assert a[key] == b[key], key
    assert b["outputs"]["frames"] == a["outputs"]["frames"]  # the animation covers the whole run


def test_ctrl_c_at_the_terminal_still_leaves_the_animations(tmp_path):
    """Ctrl-C typed at a terminal reaches the whole process group, the frame worker included:
    the worker must outlive it, so that the stopped run still writes its GIF and MP4."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from test_scenes import ROOT

    out = tmp_path / "cut"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = ["--resolution", "8", "--every", "40", "--image-width", "160", "--quiet"]
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "scenes" / "impact.py"), *args, "--out", str(out)],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
        start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while not (out / "frames" / "frame_00002.png").exists():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr, stderr[-2000:]  # the worker was not stopped by it
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "not drawn" not in summary["message"]
    assert summary["outputs"]["gif"] == "impact.gif" and summary["outputs"]["mp4"] == "impact.mp4"
    assert summary["outputs"]["frames"] == len(list((out / "frames").glob("frame_*.png")))
    assert not list(out.glob(".*.tmp.*"))
