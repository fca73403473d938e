"""The runtime entry point: one start per process, the backend reported, nothing at import."""

import os
import subprocess
import sys
import time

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


def _lock_aged(folder, age_s):
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / "ticache.lock"
    lock.touch()
    then = time.time() - age_s
    os.utime(lock, (then, then))
    return lock


def test_a_lock_left_by_a_dead_process_is_removed_and_a_fresh_one_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path / "cache"))
    assert runtime.cache_lock_path() == tmp_path / "cache" / "ticache.lock"
    assert not runtime.clear_stale_cache_lock()  # none there
    lock = _lock_aged(tmp_path / "cache", runtime.STALE_LOCK_S / 2)
    assert not runtime.clear_stale_cache_lock() and lock.exists()  # a start or exit under way
    lock = _lock_aged(tmp_path / "cache", runtime.STALE_LOCK_S * 2)
    assert runtime.clear_stale_cache_lock() and not lock.exists()


def test_a_stale_lock_does_not_keep_a_run_from_caching_its_kernels(tmp_path):
    """Taichi gives up on a held lock and then neither reads nor writes its cache: a run started
    through tirbc after a ``kill -9`` must still leave its kernels in the cache."""
    cache = tmp_path / "cache"
    _lock_aged(cache, runtime.STALE_LOCK_S * 2)
    code = (
        "from tirbc import runtime\n"
        "runtime.init('cpu', 'f32', optimize=False)\n"
        "import taichi as ti\n"
        "x = ti.field(ti.f32, 4)\n"
        "@ti.kernel\n"
        "def fill():\n"
        "    for i in x:\n"
        "        x[i] = i\n"
        "fill()\n"
    )
    script = tmp_path / "fill.py"  # Taichi reads a kernel's source from its file
    script.write_text(code)
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    run = subprocess.run(
        [sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    assert "Lock" not in run.stderr, run.stderr
    assert list(cache.glob("*.tic")), sorted(p.name for p in cache.iterdir())
    assert not (cache / "ticache.lock").exists()


def test_what_init_is_not_told_comes_from_the_environment(monkeypatch):
    monkeypatch.delenv(runtime.OPTIMIZE_ENV, raising=False)
    monkeypatch.delenv(runtime.THREADS_ENV, raising=False)
    assert runtime.settings_from_env(None, None) == (True, None)  # a user's default
    monkeypatch.setenv(runtime.OPTIMIZE_ENV, "0")
    monkeypatch.setenv(runtime.THREADS_ENV, "1")
    assert runtime.settings_from_env(None, None) == (False, 1)
    assert runtime.settings_from_env(True, 2) == (True, 2)  # what init is told wins
    monkeypatch.setenv(runtime.THREADS_ENV, "two")
    with pytest.raises(ValueError, match="TIRBC_THREADS='two'"):
        runtime.settings_from_env(None, None)
