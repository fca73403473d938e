"""``data_oriented``: Taichi's ``ti.data_oriented`` with a fast attribute lookup.

``ti.data_oriented`` replaces a class's ``__getattribute__`` with a Python function that checks
every attribute read for a kernel to bind: each ``self.x`` of the object, each ``isinstance`` on
it (which reads ``__class__``), and, through the class hierarchy, once per decorated base. Taichi
reads its template arguments that way at every launch, and the coupled step reads its counters so:
about 80 such reads a step in the suspension, 50 µs of its 360 (2 cores, f64). This decorator
keeps Taichi's lookup for the names that hold kernels (methods or properties decorated with
``ti.kernel`` anywhere in the class's hierarchy, known when the class is made) and sends every
other name to ``object.__getattribute__``, which returns what Taichi's lookup returns for them.
"""

import taichi as ti


def kernel_names(cls) -> frozenset:
    """Names of the kernels (methods, or properties whose getter is one) in ``cls``'s
    hierarchy."""
    names = set()
    for klass in cls.__mro__:
        for name, value in vars(klass).items():
            fn = value.fget if isinstance(value, property) else value
            if hasattr(fn, "_is_wrapped_kernel"):
                names.add(name)
    return frozenset(names)


def data_oriented(cls):
    """``ti.data_oriented(cls)`` whose attribute reads bypass Taichi's lookup for the names that
    are not kernels (module docstring)."""
    cls = ti.data_oriented(cls)
    taichi_lookup = cls.__getattribute__
    kernels = kernel_names(cls)
    plain = object.__getattribute__

    def __getattribute__(self, item):
        if item in kernels:
            return taichi_lookup(self, item)
        return plain(self, item)

    cls.__getattribute__ = __getattribute__
    return cls
