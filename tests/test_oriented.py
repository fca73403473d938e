"""tirbc.oriented.data_oriented: Taichi's data-oriented classes with the fast attribute lookup
bind their kernels as Taichi's do, through a hierarchy of decorated classes, and read every other
attribute without Taichi's lookup."""

import numpy as np
import taichi as ti

from tirbc.oriented import BoundKernel, data_oriented, kernel_names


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


def test_attributes_are_read_by_pythons_own_lookup_and_kernels_by_descriptors():
    # Taichi's decorator would give the classes a Python __getattribute__ (its lookup)
    for cls in (_Counter, _Scaled):
        assert cls.__getattribute__ is object.__getattribute__
        assert cls._data_oriented
    c = _Scaled(2)
    assert c.step == 0.5 and isinstance(c, _Counter)
    assert isinstance(vars(_Counter)["add"], BoundKernel)
    assert _Scaled.add is vars(_Counter)["add"].function  # from the class: the kernel itself
    c.add(1.0)  # inherited, bound to c
    assert c.x.to_numpy().tolist() == [1.0, 1.0]


@data_oriented
class _Override(_Counter):
    @ti.kernel
    def add(self, amount: ti.f64):
        for i in self.x:
            self.x[i] -= amount


def test_a_kernel_overridden_in_a_subclass_is_the_subclasss():
    c, d = _Counter(1), _Override(1)
    c.add(2.0)
    d.add(2.0)
    assert c.x[0] == 2.0 and d.x[0] == -2.0
    assert kernel_names(_Override) == {"add"}


def test_a_kernel_made_per_instance_is_returned_as_it_is():
    c = _Counter(1)

    @ti.kernel
    def set_one():
        c.x[0] = 1.0

    c.own = set_one
    c.own()
    assert c.x[0] == 1.0 and c.own is set_one
