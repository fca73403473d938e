"""scripts/check_sizes.py: the limits on function and module length that CI holds the package to."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("check_sizes", ROOT / "scripts" / "check_sizes.py")
check_sizes = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check_sizes)


def _package(tmp_path, function_lines: int, module_lines: int) -> Path:
    """A package with one module of ``module_lines`` lines holding one function of
    ``function_lines`` lines (its def line included)."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    body = ["def f():"] + ["    x = 1"] * (function_lines - 1)
    body += ["# filler"] * (module_lines - len(body))
    (pkg / "mod.py").write_text("\n".join(body) + "\n")
    return pkg


def _run(pkg, capsys):
    code = check_sizes.main(["--package", str(pkg)])
    return code, json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("function_lines", "module_lines", "code"),
    [(80, 500, 0), (81, 500, 1), (80, 501, 1)],
)
def test_the_limits_are_held_to_the_line(tmp_path, capsys, function_lines, module_lines, code):
    got, result = _run(_package(tmp_path, function_lines, module_lines), capsys)
    assert got == code
    assert result["longest_function"]["lines"] == function_lines
    assert result["longest_module"]["lines"] == module_lines


def test_nested_functions_count_in_the_outer_one(tmp_path, capsys):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    inner = ["    def g():"] + ["        y = 2"] * 60
    lines = ["def f():", *inner, *["    z = 3"] * 30]
    (pkg / "mod.py").write_text("\n".join(lines) + "\n")
    code, result = _run(pkg, capsys)
    assert code == 1 and result["longest_function"]["lines"] == 92


def test_the_package_itself_is_within_the_limits(capsys):
    code, result = _run(ROOT / "tirbc", capsys)
    assert code == 0, result
