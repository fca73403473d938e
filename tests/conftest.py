"""Taichi starts once per test session, on the CPU, in the default precision (f32) unless
TIRBC_TEST_PRECISION says otherwise."""

import os

import pytest

from tirbc import runtime


@pytest.fixture(scope="session", autouse=True)
def taichi_runtime():
    precision = os.environ.get("TIRBC_TEST_PRECISION", "f64")
    return runtime.init(arch="cpu", precision=precision, offline_cache=True)
