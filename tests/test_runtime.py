"""The runtime entry point: one start per process, the backend reported, nothing at import."""

import os
import subprocess
import sys
import time

import pytest
import taichi as ti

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


@ti.kernel
def _double(a: ti.template()):
    for i in a:
        a[i] = 2.0 * a[i] + 1.0


def _cached_kernels(path) -> int:
    return sum(1 for p in path.rglob("*") if p.is_file() and p.suffix != ".lock")


def _run_double(fields: int) -> float:
    """Make ``fields`` fields of 8 reals, run the kernel on the last one: its value at 0."""
    made = [ti.field(ti.f64, shape=8) for _ in range(fields)]
    made[-1].fill(1.0)
    _double(made[-1])
    return float(made[-1][0])


def test_a_restart_keeps_the_settings_and_a_set_up_built_again_loads_its_kernel_from_the_cache(
    taichi_runtime, tmp_path, monkeypatch
):
    """The offline cache keys a kernel by the SNodes it touches: after a restart the same field
    built again has the SNode id it had after the last start, so its kernel is not compiled
    again (nothing new in the cache); the same kernel on a field made second is a new entry."""
    cache = tmp_path / "cache"
    monkeypatch.setitem(runtime._settings, "offline_cache_file_path", str(cache))
    threads = ti.lang.impl.current_cfg().cpu_max_num_threads
    try:
        assert runtime.restart() is taichi_runtime
        assert ti.lang.impl.current_cfg().cpu_max_num_threads == threads
        assert _run_double(1) == 3.0
        runtime.restart()  # writes the kernels compiled since the last start
        cached = _cached_kernels(cache)
        assert cached > 0
        first_id = ti.field(ti.f64, shape=8).snode._id
        runtime.restart()
        assert ti.field(ti.f64, shape=8).snode._id == first_id
        runtime.restart()
        assert _run_double(1) == 3.0
        runtime.restart()
        assert _cached_kernels(cache) == cached  # loaded, not compiled
        assert _run_double(2) == 3.0
        runtime.restart()
        assert _cached_kernels(cache) > cached  # another field: compiled and written
        dead = ti.field(ti.f64, shape=8)
        runtime.restart()
        with pytest.raises(IndexError):  # a field made before a restart is gone
            dead[0] = 1.0
    finally:
        monkeypatch.undo()
        runtime.restart()  # back to the session's cache
