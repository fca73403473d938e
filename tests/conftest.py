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
