"""How a run ends and what it says: a crash in the summary is a failed run with its traceback kept,
a backend Taichi cannot give is refused, a checkpoint of another scene is named as such, former
flag names still work, and a file given as --out is called a file."""

import json
import os
import subprocess
import sys
import textwrap

import pytest
from console import last_line
from test_scenes import ROOT, run_scene

from tirbc import runtime
from tirbc.io_utils import ensure_writable_dir
from tirbc.scenes import params as scene_params

TINY_IMPACT = ["--resolution", "8", "--max-steps", "10", "--frames", "0", "--quiet"]


def test_former_flag_names_still_work_and_warn_once(tmp_path, capsys, monkeypatch):
    from tirbc.scenes.impact import Impact

    monkeypatch.setattr(scene_params, "_warned_aliases", set())
    parser = scene_params.build_parser("impact", "", Impact.PARAMS)
    args = parser.parse_args(["--speed-um-s", "500", "--width", "4", "--speed-um-s", "600"])
    values = scene_params.resolve(Impact.PARAMS, args)
    assert values["velocity_um_s"] == 600.0 and values["length"] == 4.0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "warning: --speed-um-s is a former name of --velocity-um-s; use --velocity-um-s",
        "warning: --width is a former name of --length; use --length",
    ]
    toml = tmp_path / "old.toml"
    toml.write_text("speed-um-s = 700.0\n")
    values = scene_params.resolve(Impact.PARAMS, parser.parse_args(["--config", str(toml)]))
    assert values["velocity_um_s"] == 700.0
    assert "former name" in capsys.readouterr().err


def test_a_file_given_as_the_output_folder_is_called_a_file(tmp_path):
    plain = tmp_path / "results.txt"
    plain.write_text("not a folder")
    with pytest.raises(ValueError, match="is a file, not a folder"):
        ensure_writable_dir(plain)
    with pytest.raises(ValueError, match="is a file, so no folder can be made inside it"):
        ensure_writable_dir(plain / "run")


@pytest.mark.skipif(runtime.backend_available("cuda"), reason="this machine has a CUDA device")
def test_a_backend_taichi_cannot_start_is_refused_in_one_line(tmp_path):
    result = run_scene("impact", "--arch", "cuda", "--out", str(tmp_path / "run"), timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    assert result.stderr.strip().splitlines() == [
        "scenes/impact.py: error: --arch=cuda: Taichi finds no usable cuda device on this machine;"
        " use --arch cpu, or --arch auto to take a GPU where there is one"
    ]
    assert "Starting on arch" not in result.stdout  # refused before Taichi started


CRASHING_SUMMARY = textwrap.dedent(
    """
    import sys
    from tirbc.scenes.impact import Impact
    from tirbc.scenes.runner import main

    class Crashing(Impact):
        def summary(self, log):
            raise ZeroDivisionError("injected into the summary")

    sys.exit(main(Crashing, sys.argv[1:]))
    """
)


def test_a_crash_in_the_summary_fails_the_run_and_keeps_its_traceback(tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    result = subprocess.run(
        [sys.executable, "-c", CRASHING_SUMMARY, *TINY_IMPACT, "--out", str(out)],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=600,
    )  # fmt: skip
    assert result.returncode == 1, result.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert "ZeroDivisionError: injected into the summary" in summary["message"]
    log = (out / "run.log").read_text()
    assert "Traceback" in log and "injected into the summary" in log
    assert "Traceback" in result.stderr  # on the console too
    last = last_line(result.stderr)
    assert last.startswith("impact: error: failed after 10 steps") and "no result" in last


@pytest.fixture(scope="module")
def impact_checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("impact_run")
    result = run_scene("impact", *TINY_IMPACT, "--out", str(out))
    assert result.returncode == 3, result.stderr[-2000:]  # 10 steps: not developed
    return out / "checkpoint.npz"


def test_a_checkpoint_of_another_scene_is_refused_naming_that_scene(impact_checkpoint, tmp_path):
    result = run_scene(
        "channel", "--resume", str(impact_checkpoint), "--out", str(tmp_path), timeout=120
    )
    assert result.returncode == 2, result.stderr[-2000:]
    assert "a checkpoint of scenes/impact.py, not of scenes/channel.py" in result.stderr
    assert "--resolution" not in result.stderr


def test_the_failed_cases_of_a_sweep_run_again_and_the_ended_ones_do_not(tmp_path):
    from tirbc.batch import Case, case_dir, is_done

    for k, (status, again) in enumerate([
        ("failed", True), ("diverged", True), ("interrupted", True),
        ("not_developed", False), ("no_observable", False), ("settled", False),
    ]):  # fmt: skip
        case = Case("impact", {"resolution": 10, "max_steps": 40 + k})
        folder = case_dir(tmp_path, case)
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps({"status": status}))
        assert is_done(tmp_path, case) is not again, status
