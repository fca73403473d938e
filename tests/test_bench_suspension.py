"""scripts/bench_suspension.py runs end to end on a small suspension and reports what it says it
reports (the numbers themselves are timings, which tests do not judge)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_suspension.py"


@pytest.mark.slow  # a scene built and its kernels compiled in a process of its own: about 15 s
def test_the_suspension_bench_times_the_step_and_every_stage(tmp_path):
    args = "--cells 2 --width-um 10 --haematocrit 0.1 --warm 5 --steps 2 --repeat 1 --threads 1"
    done = subprocess.run(
        [sys.executable, str(SCRIPT), *args.split()],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["cells"] == 2 and result["threads"] == 1 and result["warm_steps"] == 5
    stages = result["stages"]
    expected = {"fluid_pass", "forces", "fluid_to_cells", "cell_model", "prepare", "classify"}
    assert expected <= set(stages) and stages["cells"] == 2
    assert all(stages[k] > 0 for k in expected) and result["step_us"] > 0
    assert result["link_rows"] > 0


def test_the_suspension_bench_refuses_a_round_of_no_steps(tmp_path):
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--steps", "0"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and "--steps=0: must be at least 1" in done.stderr
