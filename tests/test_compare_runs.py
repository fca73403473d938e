"""scripts/compare_runs.py: which results two runs share."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("compare_runs", ROOT / "scripts" / "compare_runs.py")
compare_runs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_runs)


def _run(folder: Path, **summary) -> str:
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(summary))
    return str(folder)


def test_only_results_count_and_the_tolerance_is_relative(tmp_path, capsys):
    a = _run(tmp_path / "a", status="settled", E_min=0.95, steps=10, wall_time_s=3.0, model="seed")
    b = _run(tmp_path / "b", status="settled", E_min=0.95 * (1 + 1e-12), steps=10, wall_time_s=9.0,
             model="seed")  # fmt: skip
    assert compare_runs.main([a, b]) == 0  # 1e-12 is within 1e-10; wall time is not a result
    assert compare_runs.main([a, b, "--rel", "1e-13"]) == 1
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["differs"] == ["E_min"] and out["same_status"]


def test_a_changed_text_or_status_differs(tmp_path):
    a = _run(tmp_path / "a", status="settled", model="seed")
    b = _run(tmp_path / "b", status="max_steps", model="seed")
    c = _run(tmp_path / "c", status="settled", model="red-cell")
    assert compare_runs.main([a, b]) == 1
    assert compare_runs.main([a, c]) == 1
