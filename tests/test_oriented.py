"""tirbc.oriented.data_oriented: Taichi's data-oriented classes with the fast attribute lookup
bind their kernels as Taichi's do, through a hierarchy of decorated classes, and read every other
attribute without Taichi's lookup."""

import numpy as np
import taichi as ti

from tirbc.oriented import data_oriented, kernel_names


@data_oriented
class _Counter:
    def __init__(self, n):
        self.x = ti.field(ti.f64, shape=n)
        self.step = 0.5

    @ti.kernel
    def add(self, amount: ti.f64):
        for i in self.x:
            self.x[i] += amount

    @ti.func
    def doubled(self, i):
        return 2.0 * self.x[i]


@data_oriented
class _Scaled(_Counter):
    @ti.kernel
    def scale(self):
        for i in self.x:
            self.x[i] = self.doubled(i) + self.step


def test_kernels_of_the_class_and_its_bases_are_bound_and_run():
    c = _Scaled(4)
    c.add(1.5)
    c.scale()
    np.testing.assert_array_equal(c.x.to_numpy(), np.full(4, 2 * 1.5 + 0.5))
    assert kernel_names(_Scaled) == {"add", "scale"}
    assert kernel_names(_Counter) == {"add"}


def test_only_kernel_names_reach_taichis_lookup():
    c = _Counter(2)
    fast = _Counter.__getattribute__
    cell = dict(zip(fast.__code__.co_freevars, fast.__closure__, strict=True))["taichi_lookup"]
    taichi_lookup, seen = cell.cell_contents, []

    def spy(self, item):
        seen.append(item)
        return taichi_lookup(self, item)

    cell.cell_contents = spy
    try:
        assert c.step == 0.5 and isinstance(c, _Counter)
        c.add(1.0)
    finally:
        cell.cell_contents = taichi_lookup
    assert c.x.to_numpy().tolist() == [1.0, 1.0]
    assert seen == ["add"]


def test_a_kernel_made_per_instance_is_returned_as_it_is():
    c = _Counter(1)

    @ti.kernel
    def set_one():
        c.x[0] = 1.0

    c.own = set_one
    c.own()
    assert c.x[0] == 1.0 and c.own is set_one
