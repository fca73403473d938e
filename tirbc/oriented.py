"""``data_oriented``: Taichi's ``ti.data_oriented`` without a Python attribute lookup.

``ti.data_oriented`` replaces a class's ``__getattribute__`` with a Python function that checks
every attribute read for a kernel to bind: each ``self.x`` of the object, each ``isinstance`` on
it (which reads ``__class__``), and, through the class hierarchy, once per decorated base. Taichi
reads its template arguments that way at every launch, and the coupled step reads its counters so:
about 80 such reads a step in the suspension, 50 µs of its 360 (2 cores, f64). Even a lookup that
only tests the name and hands the rest to ``object.__getattribute__`` is a Python call, about
0.4 µs a read, 23 reads a coupled step of the channel (docs/performance.md).

This decorator leaves ``__getattribute__`` as it is and instead puts on the class, under each
kernel's name (methods decorated with ``ti.kernel`` anywhere in the class's hierarchy, or
properties whose getter is one), a descriptor that binds the kernel to the object it is read
from, as Taichi's lookup does. Every other attribute is read by Python's own lookup.
"""

from taichi.lang.kernel_impl import _BoundedDifferentiableMethod


def _kernel_of(value):
    """The kernel function behind a class attribute (a method, or a property's getter), or
    None."""
    fn = value.fget if isinstance(value, property) else value
    return fn if hasattr(fn, "_is_wrapped_kernel") else None


def kernel_names(cls) -> frozenset:
    """Names of the kernels (methods, or properties whose getter is one) in ``cls``'s
    hierarchy."""
    names = set()
    for klass in cls.__mro__:
        for name, value in vars(klass).items():
            if _kernel_of(value) is not None or isinstance(value, BoundKernel):
                names.add(name)
    return frozenset(names)


class BoundKernel:
    """A class attribute holding a kernel method: read from an object, the kernel bound to it
    (what Taichi's lookup returns); read from the class, the kernel function itself. ``call``:
    the attribute was a property, whose value is the kernel's result."""

    def __init__(self, function, call: bool = False):
        function._is_staticmethod = False
        self.function, self.call = function, call
        self.__doc__ = function.__doc__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self.function
        bound = _BoundedDifferentiableMethod(obj, self.function)
        bound.__name__ = self.function.__name__
        return bound() if self.call else bound


def data_oriented(cls):
    """A Taichi data-oriented class whose kernels are bound by descriptors and whose other
    attributes are read without a Python lookup (module docstring)."""
    for name in kernel_names(cls):
        value = next(vars(klass)[name] for klass in cls.__mro__ if name in vars(klass))
        if isinstance(value, BoundKernel):
            continue  # a decorated base's, inherited as it is
        function = _kernel_of(value)
        if function is None or not function._is_classkernel:
            continue  # not bound to an object: Taichi's lookup returns it unchanged
        setattr(cls, name, BoundKernel(function, call=isinstance(value, property)))
    cls._data_oriented = True
    return cls
