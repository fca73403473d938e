"""The runtime entry point: one start per process, the backend reported, nothing at import."""

import subprocess
import sys

import pytest

from tirbc import runtime


def test_session_runtime_reports_cpu(taichi_runtime):
    info = runtime.info()
    assert info is taichi_runtime
    assert info.arch in ("x64", "arm64")
    assert not info.is_gpu


def test_restart_with_other_settings_is_refused(taichi_runtime):
    other = "f32" if taichi_runtime.precision == "f64" else "f64"
    with pytest.raises(RuntimeError, match="already runs"):
        runtime.init("cpu", other)
    assert runtime.init("cpu", taichi_runtime.precision) is taichi_runtime


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(arch="tpu"), "arch='tpu'"),
        (dict(precision="f16"), "precision"),
        (dict(threads=0), "threads"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        runtime.init(**kwargs)


def test_import_does_not_start_taichi():
    code = (
        "import tirbc, tirbc.fluid, tirbc.fluid.solver, tirbc.units, tirbc.runtime as r\n"
        "import taichi.lang.impl as impl\n"
        "assert not r.is_started()\n"
        "assert impl.get_runtime().prog is None, 'taichi was started at import'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
