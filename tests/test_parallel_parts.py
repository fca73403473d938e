"""How a parallel CPU loop over few items is cut so that every thread gets a share
(tirbc.runtime.parallel_parts, part_range; docs/performance.md, "Few rows, one thread")."""

import numpy as np
import pytest
import taichi as ti
from taichi.lang import impl

from tirbc import runtime

MAX_ITEMS = 64
CELL_IN_A_CHANNEL = (48, 20, 10, (14.3, 9.1))
"""nx, ny, nodes per diameter, centre [nodes]: tests/test_in_place.py's cell, whose serial
kernels a run of both files compiles once."""


@pytest.fixture(scope="module")
def visits(taichi_runtime):
    """A kernel that counts how often a loop over ``parts`` parts visits each of ``items``."""
    count = ti.field(ti.i32, shape=MAX_ITEMS)

    @ti.kernel
    def visit(parts: ti.i32, items: ti.i32):
        for part in range(parts):
            lo, hi = runtime.part_range(part, parts, items)
            for i in range(lo, hi):
                ti.atomic_add(count[i], 1)

    def run(parts, items):
        count.fill(0)
        visit(parts, items)
        return count.to_numpy()

    return run


@pytest.mark.parametrize(
    "parts, items", [(1, 1), (5, 5), (3, 7), (7, 3), (64, 13), (1024, 64), (1025, 64)]
)
def test_the_parts_take_every_item_once(visits, parts, items):
    counts = visits(parts, items)
    np.testing.assert_array_equal(counts[:items], 1)
    np.testing.assert_array_equal(counts[items:], 0)


def test_a_loop_over_few_items_gets_a_chunk_per_thread_and_a_serial_one_keeps_its_items(
    taichi_runtime,
):
    threads = impl.current_cfg().cpu_max_num_threads
    for items in (1, 13, 256, runtime.CPU_CHUNK_MIN * threads + 1):
        assert runtime.parallel_parts(items, serial=True) == items
        parts = runtime.parallel_parts(items)
        assert parts >= items
        if threads > 1:  # each thread's chunk of CPU_CHUNK_MIN iterations holds items
            assert parts >= runtime.CPU_CHUNK_MIN * threads


def test_a_cell_moves_the_same_with_its_pass_on_threads_as_serially(monkeypatch):
    """The coupled step's loops on threads (forced here: the lattice is small enough to run them
    serially), the in-place bulk's rows and the loop over the cells cut into more parts than
    items, against the serial step: each node's and each cell's arithmetic is the same, and only
    the order of the atomic sums over the membrane's links differs, so the paths agree to
    round-off."""
    from coupled_cases import coupled

    ROUND_OFF = 1e-12  # f64 round-off over tens of steps on O(1) populations
    serial = coupled(*CELL_IN_A_CHANNEL, channel=True, peak_velocity_lu=0.03, streaming="aa")
    serial.step(1)
    # read when the set-up is built and when its kernels compile, at the first step
    monkeypatch.setattr(runtime, "serial_below", lambda nodes: False)
    monkeypatch.setattr(runtime, "parallel_parts", lambda items, serial=False: 4 * items + 3)
    threads = coupled(*CELL_IN_A_CHANNEL, channel=True, peak_velocity_lu=0.03, streaming="aa")
    assert not threads.fluid.serial and not threads.boundary.serial
    threads.step(1)
    monkeypatch.undo()
    for sim in (serial, threads):
        sim.step(49)
    dx = serial.units.dx_m
    np.testing.assert_allclose(
        threads.cells.positions(), serial.cells.positions(), rtol=0, atol=ROUND_OFF * dx
    )
    assert np.array_equal(threads.fluid.flag.to_numpy(), serial.fluid.flag.to_numpy())
