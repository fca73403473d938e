"""Launching a compiled step kernel without Taichi's per-call Python work.

A call of a Taichi kernel from Python (1.7) looks the kernel up through the data-oriented
object, maps its template arguments to a compiled instance, checks that the field tree is built,
converts every argument by its annotation and asks the program for the compiled code, each time:
about 25-30 µs of Python on this project's 2-core machine before the kernel's own work starts
(a step of an 8 x 8 lattice took 33 µs, of which the launch into compiled code was about 2).
At the scenes' sizes that is most of a step (docs/performance.md, "Launches").

:class:`DirectLaunch` makes the first call through Taichi as usual (compiling, checking the
arguments, building the fields), keeps what that call resolved (the program, the kernel's
compiled instance and its code) and launches every later call straight from it, setting the
scalar arguments by the types the kernel declares. It needs what the first call resolved to
stay valid: the same Taichi program (a :func:`tirbc.runtime.restart` makes a new one, which it
notices and goes through Taichi again) and template arguments that do not change (the kernel's
only template argument is its object). Kernels with other than integer and real scalar
arguments besides the object, and kernels that return values or print, are called through Taichi
always.
"""

from __future__ import annotations

from taichi.lang import impl
from taichi.lang.exception import handle_exception_from_cpp
from taichi.types import primitive_types, template


class DirectLaunch:
    """``launch(*args)`` calls the kernel method ``name`` of the data-oriented object ``owner``
    with scalar arguments ``args`` (ints or floats, in the kernel's order): through Taichi the
    first time and after a runtime restart, directly after that (module docstring).

    Args:
        owner: the object whose class defines the kernel.
        name: the kernel method's name.
    """

    def __init__(self, owner, name: str):
        self._call = getattr(owner, name)  # Taichi's bound kernel: the path that checks
        self._owner, self._kernel = owner, _kernel_of(type(owner), name)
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
        self._setters = _argument_setters(kernel) if kernel is not None else None
        if self._setters is None:
            return None
        key = kernel.ensure_compiled(self._owner, *args)
        instance = kernel.compiled_kernels[key]
        program = impl.get_runtime().prog
        code = program.compile_kernel(program.config(), program.get_device_caps(), instance)
        return program, instance, code


def _kernel_of(cls, name: str):
    """The Taichi ``Kernel`` behind the kernel method ``name`` of ``cls``, or None."""
    for klass in cls.__mro__:
        function = vars(klass).get(name)
        if function is not None:
            return getattr(function, "_primal", None)
    return None


def _argument_setters(kernel):
    """One launch-context setter per scalar argument after the object, or None where an
    argument is not an integer or real scalar, the object is not the only template argument,
    or the kernel returns a value or prints."""
    arguments = kernel.arguments
    if kernel.return_type is not None or kernel.has_print or not arguments:
        return None  # Taichi's call waits for these to finish; a direct launch would not
    if not isinstance(arguments[0].annotation, template):
        return None
    setters = []
    for argument in arguments[1:]:
        annotation = argument.annotation
        if id(annotation) in primitive_types.real_type_ids:
            setters.append(_set_real)
        elif id(annotation) in _SIGNED_INTEGER_IDS:
            setters.append(_set_int)
        else:
            return None
    return tuple(setters)


_SIGNED_INTEGER_IDS = frozenset(
    id(t)
    for t in (primitive_types.i8, primitive_types.i16, primitive_types.i32, primitive_types.i64)
)


def _set_real(context, index, value) -> None:
    context.set_arg_float(index, float(value))


def _set_int(context, index, value) -> None:
    context.set_arg_int(index, int(value))


__all__ = ["DirectLaunch"]
