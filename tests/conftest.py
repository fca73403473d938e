"""Taichi starts once per test session, on the CPU, in f64 (TIRBC_TEST_PRECISION=f32 to change).

The tests hold the schemes to their own error (round-off in the oracle comparisons, measured orders
of convergence), which f64 keeps clear of round-off; tests/test_precision.py checks f32, the default
precision of runs, in a process of its own."""

import os

import file_order
import pytest

from tirbc import runtime


def pytest_addoption(parser):
    parser.addoption(
        "--record-file-seconds",
        metavar="PATH",
        default=None,
        help="write each test file's seconds to PATH (JSON): the times tests/file_order.py "
        "orders the files by",
    )


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):
        # the files reach pytest-xdist in the order they should run (tests/file_order.py)
        config.option.loadscopereorder = False
    path = config.getoption("--record-file-seconds")
    if path and not hasattr(config, "workerinput"):  # the controller sees every report
        config.pluginmanager.register(file_order.Recorder(path), "file-seconds-recorder")


def pytest_collection_modifyitems(config, items):
    items[:] = file_order.longest_first(items, file_order.load_times())


# the scenes the tests start as processes of their own compile as the session does (one thread,
# no advanced optimisations) unless a test says otherwise (tests/test_scenes.py from an empty
# cache: 242 s instead of 268 s, one run each)
os.environ[runtime.OPTIMIZE_ENV] = "0"
os.environ[runtime.THREADS_ENV] = "1"


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    precision = os.environ.get("TIRBC_TEST_PRECISION", "f64")
    # the suite compiles many small set-ups and runs each for few steps: compile time dominates,
    # which Taichi's advanced optimisations raise by about a fifth
    # one thread: pytest-xdist already runs a worker per core, and more threads than cores spend
    # the time they would save waiting on one another
    return runtime.init(
        arch="cpu", precision=precision, offline_cache=True, optimize=False, threads=1
    )


@pytest.fixture(autouse=True)
def fresh_taichi(request, taichi_runtime):
    """Taichi starts again before each slow test. Those tests build their own coupled set-ups or
    scenes, often the ones an earlier test built; after a restart a set-up built as an earlier one
    was finds its kernels in the offline cache instead of compiling them again
    (:func:`tirbc.runtime.restart`): test_coupling.py and test_checkpoint.py from an empty cache,
    one process, 441 s without the restarts, 357 s with them. A restart ends every Taichi field
    made before, so a module with slow tests shares no Taichi set-up between its tests (a
    module-scoped fixture holding one fails there, loudly)."""
    if request.node.get_closest_marker("slow") is not None:
        runtime.restart()
