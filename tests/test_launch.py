"""tirbc.launch.DirectLaunch: after its first call a step kernel is launched without Taichi's
Python side, with the same arguments reaching the same compiled code, and kernels it cannot take
still run through Taichi."""

import subprocess
import sys

import numpy as np
import pytest
import taichi as ti
from taichi.lang import kernel_impl

from tirbc.launch import DirectLaunch
from tirbc.oriented import data_oriented


@data_oriented
class _Ledger:
    def __init__(self, n):
        self.x = ti.field(ti.f64, shape=n)
        self.other = ti.field(ti.f64, shape=n)

    @ti.kernel
    def add(self, i: ti.i32, amount: ti.f64, times: ti.i32):
        for _ in range(1):  # a parallel loop, as a step has
            self.x[i] += amount * times

    @ti.kernel
    def total(self) -> ti.f64:
        s = 0.0
        for i in self.x:
            s += self.x[i]
        return s

    @ti.kernel
    def copy_into(self, dst: ti.template()):
        for i in self.x:
            dst[i] = self.x[i]


def _taichi_calls(during) -> int:
    """How many times Taichi's kernel call ran during ``during()``."""
    count, original = 0, kernel_impl.Kernel.__call__

    def counted(self, *args, **kwargs):
        nonlocal count
        count += 1
        return original(self, *args, **kwargs)

    kernel_impl.Kernel.__call__ = counted
    try:
        during()
    finally:
        kernel_impl.Kernel.__call__ = original
    return count


CALLS = [(0, 1.5, 1), (3, -0.25, 2), (0, 2.0, 3), (5, 1e-3, 7), (3, 4, 1), (np.int64(2), 0.5, 2)]


def test_direct_launches_give_what_taichis_calls_give_and_skip_its_python_side():
    direct, plain = _Ledger(6), _Ledger(6)
    launch = DirectLaunch(direct, "add")
    assert not launch.direct
    assert _taichi_calls(lambda: launch(*CALLS[0])) == 1  # the first call goes through Taichi
    assert launch.direct
    assert _taichi_calls(lambda: [launch(*c) for c in CALLS[1:]]) == 0
    for c in CALLS:
        plain.add(*c)
    np.testing.assert_array_equal(direct.x.to_numpy(), plain.x.to_numpy())
    assert direct.x.to_numpy()[3] == -0.25 * 2 + 4  # each argument in its place, ints and reals


def test_kernels_that_return_or_take_other_templates_run_through_taichi():
    ledger = _Ledger(3)
    ledger.add(1, 2.5, 1)
    total = DirectLaunch(ledger, "total")
    total()
    assert not total.direct
    copy = DirectLaunch(ledger, "copy_into")
    copy(ledger.other)
    copy(ledger.other)
    assert not copy.direct
    np.testing.assert_array_equal(ledger.other.to_numpy(), [0.0, 2.5, 0.0])


def _scaled_copy():
    """A kernel function (not a method) writing a field's values times a factor into an array."""
    values = ti.field(ti.f64, shape=5)
    values.from_numpy(np.arange(5.0))

    @ti.kernel
    def scaled_into(out: ti.types.ndarray(dtype=ti.f64, ndim=1), factor: ti.f64):
        for i in range(5):
            out[i] = factor * values[i]

    return scaled_into


def test_a_kernel_function_fills_numpy_arrays_directly_and_refuses_another_type():
    launch = DirectLaunch(_scaled_copy())
    first, second = np.zeros(5), np.zeros(5)
    launch(first, 2.0)
    assert launch.direct
    assert _taichi_calls(lambda: launch(second, -0.5)) == 0
    np.testing.assert_array_equal(first, 2.0 * np.arange(5.0))
    np.testing.assert_array_equal(second, -0.5 * np.arange(5.0))
    for wrong in (np.zeros(5, dtype=np.float32), np.zeros((5, 1)), np.zeros(10)[::2]):
        with pytest.raises(TypeError, match="must be a C-ordered float64 array of rank 1"):
            launch(wrong, 1.0)


BOUNDS = r"""
import taichi as ti
from tirbc import runtime
runtime.init("cpu", "f64", debug=True)
from tirbc.launch import DirectLaunch
from tirbc.oriented import data_oriented

@data_oriented
class Row:
    def __init__(self):
        self.x = ti.field(ti.f64, shape=4)

    @ti.kernel
    def put(self, i: ti.i32):
        for _ in range(1):
            self.x[i] = 1.0

row = Row()
launch = DirectLaunch(row, "put")
launch(0)
launch(3)
assert launch.direct
try:
    launch(4)
    ti.sync()
except Exception as error:
    print("raised", type(error).__name__)
"""


def test_a_direct_launch_out_of_bounds_fails_in_debug_mode(tmp_path):
    script = tmp_path / "bounds.py"  # a file: Taichi reads a class's kernels from their source
    script.write_text(BOUNDS)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "raised" in out.stdout, out.stdout + out.stderr[-2000:]
