"""Launching a compiled kernel without Taichi's per-call Python work.

A call of a Taichi kernel from Python (1.7) looks the kernel up through the data-oriented
object, maps its template arguments to a compiled instance, checks that the field tree is built,
converts every argument by its annotation and asks the program for the compiled code, each time:
about 25-30 µs of Python on this project's 2-core machine before the kernel's own work starts
(a step of an 8 x 8 lattice took 33 µs, of which the launch into compiled code was about 2),
and 60-100 µs for a ``field.to_numpy()`` of a few numbers. At the scenes' sizes that is most of
a step (docs/performance.md, "Launching without Taichi's Python side").

:class:`DirectLaunch` makes the first call through Taichi as usual (compiling, checking the
arguments, building the fields), keeps what that call resolved (the program, the kernel's
compiled instance and its code) and launches every later call straight from it, setting each
argument by the type the kernel declares. It needs what the first call resolved to stay valid:
the same Taichi program (a :func:`tirbc.runtime.restart` makes a new one, which it notices and
goes through Taichi again) and template arguments that do not change (a method's object, or
none). The arguments it takes are integer and real scalars and numpy arrays of a scalar element
type (C-ordered; each call's must have the first call's element type and rank). A kernel with
other arguments, or one that returns values or prints, is called through Taichi always.
"""

from __future__ import annotations

import numpy as np
from taichi.lang import impl
from taichi.lang.exception import handle_exception_from_cpp
from taichi.types import ndarray_type, primitive_types, template


class DirectLaunch:
    """``launch(*args)`` calls a kernel with arguments ``args`` (in the kernel's order, its
    object left out): through Taichi the first time and after a runtime restart, directly after
    that (module docstring).

    Args:
        owner: the data-oriented object whose class defines the kernel method ``name``; or, with
            ``name`` None, a kernel function (``@ti.kernel`` at module level or in a closure).
        name: the kernel method's name.
    """

    def __init__(self, owner, name: str | None = None):
        if name is None:
            self._call, self._owner = owner, ()  # Taichi's call: the path that checks
            self._kernel = getattr(owner, "_primal", None)
        else:
            self._call, self._owner = getattr(owner, name), (owner,)
            self._kernel = _kernel_of(type(owner), name)
        self._setters = None  # known after the first call (a print shows when it compiles)
        self._bound = None  # (program, compiled instance, its code) once resolved

    @property
    def direct(self) -> bool:
        """Whether calls now bypass Taichi's Python side (never for kernels it cannot take)."""
        return self._bound is not None

    def __call__(self, *args) -> None:
        bound = self._bound
        if bound is None or bound[0] is not impl.get_runtime().prog:
            self._call(*args)
            self._bound = self._resolve(args)
            return
        program, instance, code = bound
        context = instance.make_launch_context()
        for index, (setter, value) in enumerate(zip(self._setters, args, strict=True)):
            setter(context, (index,), value)
        try:
            program.launch_kernel(code, context)
        except Exception as error:  # what Taichi's own call raises for the same failure
            raise handle_exception_from_cpp(error) from None

    def _resolve(self, args):
        """What the first call resolved, or None for a kernel that must go through Taichi."""
        kernel = self._kernel
        self._setters = _argument_setters(kernel, self._owner, args) if kernel else None
        if self._setters is None:
            return None
        key = kernel.ensure_compiled(*self._owner, *args)
        instance = kernel.compiled_kernels[key]
        program = impl.get_runtime().prog
        code = program.compile_kernel(program.config(), program.get_device_caps(), instance)
        return program, instance, code


def launcher(owner, name: str) -> DirectLaunch:
    """The :class:`DirectLaunch` of the kernel method ``name`` of ``owner``, one per object and
    name, kept on ``owner`` (built at the first request)."""
    launches = owner.__dict__.setdefault("_direct_launches", {})
    found = launches.get(name)
    if found is None:
        found = launches[name] = DirectLaunch(owner, name)
    return found


def launch(owner, name: str, *args) -> None:
    """Call the kernel method ``name`` of ``owner`` through its :func:`launcher`."""
    launcher(owner, name)(*args)


def _kernel_of(cls, name: str):
    """The Taichi ``Kernel`` behind the kernel method ``name`` of ``cls``, or None."""
    for klass in cls.__mro__:
        function = vars(klass).get(name)
        if function is not None:
            function = getattr(function, "function", function)  # a tirbc.oriented.BoundKernel
            return getattr(function, "_primal", None)
    return None


def _argument_setters(kernel, owner: tuple, args: tuple):
    """One launch-context setter per argument after the object (module docstring), fitted to
    the first call's ``args``; None where the kernel cannot be launched directly."""
    arguments = kernel.arguments
    if kernel.return_type is not None or kernel.has_print:
        return None  # Taichi's call waits for these to finish; a direct launch would not
    if len(arguments) != len(owner) + len(args):
        return None
    if owner and not isinstance(arguments[0].annotation, template):
        return None
    setters = []
    for argument, value in zip(arguments[len(owner) :], args, strict=True):
        annotation = argument.annotation
        if id(annotation) in primitive_types.real_type_ids:
            setters.append(_set_real)
        elif id(annotation) in _SIGNED_INTEGER_IDS:
            setters.append(_set_int)
        elif _scalar_ndarray(annotation) and isinstance(value, np.ndarray):
            setters.append(_ArraySetter(value.dtype, value.ndim))
        else:
            return None
    return tuple(setters)


_SIGNED_INTEGER_IDS = frozenset(
    id(t)
    for t in (primitive_types.i8, primitive_types.i16, primitive_types.i32, primitive_types.i64)
)


def _scalar_ndarray(annotation) -> bool:
    return isinstance(annotation, ndarray_type.NdarrayType) and (
        annotation.dtype is not None and id(annotation.dtype) in primitive_types.type_ids
    )


def _set_real(context, index, value) -> None:
    context.set_arg_float(index, float(value))


def _set_int(context, index, value) -> None:
    context.set_arg_int(index, int(value))


class _ArraySetter:
    """Passes a numpy array of the first call's element type and rank, C-ordered."""

    def __init__(self, dtype, ndim: int):
        self.dtype, self.ndim = dtype, ndim

    def __call__(self, context, index, value) -> None:
        if not (
            isinstance(value, np.ndarray)
            and value.dtype == self.dtype
            and value.ndim == self.ndim
            and value.flags.c_contiguous
        ):
            raise TypeError(
                f"DirectLaunch: argument {index[0]} must be a C-ordered {self.dtype} array of "
                f"rank {self.ndim}, as at the first call; got {_describe(value)}"
            )
        context.set_arg_external_array_with_shape(
            index, int(value.ctypes.data), value.nbytes, value.shape, 0
        )


def _describe(value) -> str:
    if isinstance(value, np.ndarray):
        order = "C-ordered" if value.flags.c_contiguous else "not C-ordered"
        return f"a {order} {value.dtype} array of rank {value.ndim}"
    return type(value).__name__


__all__ = ["DirectLaunch", "launch", "launcher"]
