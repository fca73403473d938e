"""The one place that starts Taichi.

Importing :mod:`tirbc` never starts Taichi; a scene's ``main()``, a script or the test session calls
:func:`init` once, before any solver is built. Precision is chosen here, for the whole process:
``"f32"`` (default) or ``"f64"``; every real-valued field and kernel of tirbc uses it.

Taichi falls back to the CPU quietly when an accelerator backend is not available; :func:`init`
finds out which backend really runs and reports it (``RuntimeInfo.arch``), and logs a warning when
it differs from the one asked for.
"""

from __future__ import annotations

import enum
import logging
import os
from dataclasses import dataclass

import taichi as ti

log = logging.getLogger(__name__)


class Arch(enum.Enum):
    """Taichi backends tirbc supports."""

    CPU = "cpu"
    CUDA = "cuda"
    VULKAN = "vulkan"
    AUTO = "auto"


class Precision(enum.Enum):
    """Floating-point precision of all real fields."""

    F32 = "f32"
    F64 = "f64"


@dataclass(frozen=True)
class RuntimeInfo:
    """What :func:`init` started.

    Attributes:
        arch: the backend that really runs ("x64", "arm64", "cuda", "vulkan", ...).
        requested: the backend asked for.
        precision: "f32" or "f64".
        threads: CPU threads Taichi uses (None: Taichi's default, all cores); ignored on GPUs.
    """

    arch: str
    requested: str
    precision: str
    threads: int | None

    @property
    def is_gpu(self) -> bool:
        return self.arch in ("cuda", "vulkan", "metal", "opengl", "gles", "amdgpu", "dx11", "dx12")


_info: RuntimeInfo | None = None

_TI_ARCH = {
    Arch.CPU: lambda: ti.cpu,
    Arch.CUDA: lambda: ti.cuda,
    Arch.VULKAN: lambda: ti.vulkan,
    Arch.AUTO: lambda: ti.gpu,
}


def init(
    arch: str | Arch = "cpu",
    precision: str | Precision = "f32",
    threads: int | None = None,
    debug: bool = False,
    offline_cache: bool = True,
) -> RuntimeInfo:
    """Start Taichi once for this process and report what runs.

    Args:
        arch: "cpu", "cuda", "vulkan" or "auto" (a GPU if one works, else the CPU).
        precision: "f32" or "f64" for every real field.
        threads: CPU worker threads (>= 1); None lets Taichi use every core.
        debug: Taichi's debug mode (bounds checks in kernels; slow).
        offline_cache: keep compiled kernels on disk between runs.

    Returns:
        The :class:`RuntimeInfo` of the running backend.

    Raises:
        ValueError: an unknown arch or precision, or threads < 1.
        RuntimeError: Taichi was already started with different settings.
    """
    global _info
    arch = _parse(Arch, arch, "arch")
    precision = _parse(Precision, precision, "precision")
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads={threads!r}: must be an integer >= 1 or None")
    if _info is not None:
        if _info.requested == arch.value and _info.precision == precision.value:
            return _info
        raise RuntimeError(
            f"Taichi already runs with arch={_info.requested}, precision={_info.precision}; "
            f"cannot restart it with arch={arch.value}, precision={precision.value} in one process"
        )
    kwargs = dict(
        arch=_TI_ARCH[arch](),
        default_fp=ti.f32 if precision is Precision.F32 else ti.f64,
        default_ip=ti.i32,
        debug=debug,
        offline_cache=offline_cache,
        log_level=ti.WARN,
    )
    if threads is not None:
        kwargs["cpu_max_num_threads"] = threads
    os.environ.setdefault("TI_ENABLE_TORCH", "0")
    ti.init(**kwargs)
    running = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    _info = RuntimeInfo(
        arch=running, requested=arch.value, precision=precision.value, threads=threads
    )
    if arch not in (Arch.AUTO,) and not _matches(arch, running):
        log.warning("asked for the %s backend, but Taichi runs on %s", arch.value, running)
    log.info("Taichi backend %s, precision %s", running, precision.value)
    return _info


def info() -> RuntimeInfo:
    """The running backend; raises RuntimeError if :func:`init` has not been called."""
    if _info is None:
        raise RuntimeError("Taichi is not started: call tirbc.runtime.init(...) first")
    return _info


def is_started() -> bool:
    return _info is not None


def real():
    """The Taichi real type of this process (ti.f32 or ti.f64)."""
    return ti.f64 if info().precision == "f64" else ti.f32


def numpy_real():
    """The numpy dtype matching :func:`real`."""
    import numpy as np

    return np.float64 if info().precision == "f64" else np.float32


def _matches(arch: Arch, running: str) -> bool:
    if arch is Arch.CPU:
        return running in ("x64", "arm64")
    return running == arch.value


def _parse(kind, value, name):
    if isinstance(value, kind):
        return value
    try:
        return kind(str(value).lower())
    except ValueError:
        allowed = ", ".join(k.value for k in kind)
        raise ValueError(f"{name}={value!r}: must be one of {allowed}") from None


SERIAL_BELOW_NODES = 16384
"""Lattices with fewer nodes run their per-node loops on one CPU thread. Each parallel loop costs
about 13 µs of thread dispatch per launch (measured on a 2-core machine), which two threads win
back only from about 13000 nodes at 250 MLUPS per core (docs/performance.md)."""


def serial_below(nodes: int) -> bool:
    """Whether a lattice of ``nodes`` nodes should run its per-node loops serially."""
    return not info().is_gpu and nodes < SERIAL_BELOW_NODES
