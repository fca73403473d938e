"""How a parallel CPU loop over few items is cut so that every thread gets a share
(tirbc.runtime.parallel_parts, part_range; docs/performance.md, "Few rows, one thread"). A
coupled step with its loops on threads and cut into parts is checked in tests/test_in_place.py."""

import numpy as np
import pytest
import taichi as ti
from taichi.lang import impl

from tirbc import runtime

MAX_ITEMS = 64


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
