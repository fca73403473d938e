"""Taichi starts once per test session, on the CPU, in f64 (TIRBC_TEST_PRECISION=f32 to change).

The tests hold the schemes to their own error (round-off in the oracle comparisons, measured orders
of convergence), which f64 keeps clear of round-off; tests/test_precision.py checks f32, the default
precision of runs, in a process of its own."""

import os

import pytest

from tirbc import runtime


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    precision = os.environ.get("TIRBC_TEST_PRECISION", "f64")
    # the suite compiles many small set-ups and runs each for few steps: compile time dominates,
    # which Taichi's advanced optimisations raise by about a fifth (the scenes the tests start
    # as subprocesses run with them, as users do)
    return runtime.init(arch="cpu", precision=precision, offline_cache=True, optimize=False)


LONGEST_FILES = (
    "test_calibration.py",
    "test_detachment_order.py",
    "test_checkpoint.py",
    "test_scenes.py",
    "test_stages.py",
    "test_growth.py",
    "test_stenosis.py",
    "test_coupling_bounds.py",
    "test_live_controls.py",
    "test_cadence.py",
)
"""The files that take longest from a fresh clone, longest first (each holds a test of 30-90 s,
several of them scenes run in subprocesses); a stale entry only costs wall time."""


def pytest_collection_modifyitems(config, items):
    """The longest files first, then the other files that hold slow tests, then the rest, each
    file's tests in their own order: the workers (``-n auto --dist loadfile``, one file at a
    time) then start the long files early and end on short ones, instead of one worker running a
    long file alone at the end. A stable sort, the same in every worker, as pytest-xdist
    requires."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow")}

    def rank(item):
        name = item.path.name
        if name in LONGEST_FILES:
            return LONGEST_FILES.index(name)
        return len(LONGEST_FILES) + (item.path not in slow_files)

    items.sort(key=rank)
