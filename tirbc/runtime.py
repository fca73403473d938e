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
import time
from dataclasses import dataclass
from pathlib import Path

import taichi as ti
from taichi.lang import impl

from tirbc import pinning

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
        pinned: how many of Taichi's CPU worker threads are pinned, each to a CPU of its own
            (:mod:`tirbc.pinning`; 0 on one thread, on GPUs, or with ``TIRBC_PIN_THREADS=0``).
    """

    arch: str
    requested: str
    precision: str
    threads: int | None
    pinned: int = 0

    @property
    def is_gpu(self) -> bool:
        return self.arch in ("cuda", "vulkan", "metal", "opengl", "gles", "amdgpu", "dx11", "dx12")


_info: RuntimeInfo | None = None
_settings: dict = {}
"""The arguments :func:`init` gave ``ti.init``, for :func:`restart`."""
_pinned: list[int] = []
"""The thread ids of Taichi's CPU workers that the last start pinned."""

OFFLINE_CACHE_BYTES = 1 << 30
"""Size the kernel cache may reach before Taichi removes its least recently used kernels. The
cache is Taichi's offline cache, by default in ``~/.cache/taichi/ticache`` (the environment
variable ``TI_OFFLINE_CACHE_FILE_PATH`` moves it); it survives between runs and is removed with
``rm -rf ~/.cache/taichi/ticache``."""

_TI_ARCH = {
    Arch.CPU: lambda: ti.cpu,
    Arch.CUDA: lambda: ti.cuda,
    Arch.VULKAN: lambda: ti.vulkan,
    Arch.AUTO: lambda: ti.gpu,
}


OPTIMIZE_ENV = "TIRBC_TAICHI_OPTIMIZE"
"""``0``: :func:`init` compiles without Taichi's advanced optimisations unless told otherwise."""
THREADS_ENV = "TIRBC_THREADS"
"""A thread count: what :func:`init` uses where it is given none."""


def settings_from_env(optimize: bool | None, threads: int | None) -> tuple[bool, int | None]:
    """(optimize, threads) with what :func:`init` was not told taken from ``TIRBC_TAICHI_OPTIMIZE``
    and ``TIRBC_THREADS``; a thread count there that is not an integer >= 1 is refused."""
    if optimize is None:
        optimize = os.environ.get(OPTIMIZE_ENV, "1") != "0"
    value = os.environ.get(THREADS_ENV, "")
    if threads is None and value:
        if not value.isdigit() or int(value) < 1:
            raise ValueError(f"{THREADS_ENV}={value!r}: must be an integer >= 1")
        threads = int(value)
    return optimize, threads


def init(
    arch: str | Arch = "cpu",
    precision: str | Precision = "f32",
    threads: int | None = None,
    debug: bool = False,
    offline_cache: bool = True,
    optimize: bool | None = None,
) -> RuntimeInfo:
    """Start Taichi once for this process and report what runs.

    Args:
        arch: "cpu", "cuda", "vulkan" or "auto" (a GPU if one works, else the CPU).
        precision: "f32" or "f64" for every real field.
        threads: CPU worker threads (>= 1); None: the environment variable ``TIRBC_THREADS`` if
            set, else every core.
        debug: Taichi's debug mode (bounds checks in kernels; slow).
        offline_cache: keep compiled kernels on disk between runs.
        optimize: Taichi's advanced IR optimisations. Off, a kernel compiles in about a fifth less
            time and runs slower, with the same arithmetic: for the test suite, whose runs are
            short and whose kernels are many. None: on, unless the environment variable
            ``TIRBC_TAICHI_OPTIMIZE`` is ``0``.
        The two variables let the test suite start scenes as processes of their own that compile
        with its settings.

    Returns:
        The :class:`RuntimeInfo` of the running backend.

    Raises:
        ValueError: an unknown arch or precision, or threads < 1.
        RuntimeError: Taichi was already started with different settings.
    """
    global _info
    optimize, threads = settings_from_env(optimize, threads)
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
        advanced_optimization=optimize,
        offline_cache=offline_cache,
        log_level=ti.WARN,
        # Taichi's control-flow-graph optimisation (store forwarding and dead-store removal
        # across the kernel's control flow) took half of the coupled kernels' compile time and
        # gained nothing at run time: the fluid step's speed at 1024^2 and 2048^2 was the same
        # with it off, as was the coupled step's (docs/performance.md)
        cfg_optimization=False,
        # Taichi's default of 100 MB, cleaned least-recently-used first, is less than the test
        # suite's kernels take: the suite then compiled kernels again that it had cached
        offline_cache_max_size_of_files=OFFLINE_CACHE_BYTES,
    )
    if threads is not None:
        kwargs["cpu_max_num_threads"] = threads
    os.environ.setdefault("TI_ENABLE_TORCH", "0")
    remember_source_positions()
    _start(kwargs)
    running = _running_arch()
    _info = RuntimeInfo(
        arch=running,
        requested=arch.value,
        precision=precision.value,
        threads=threads,
        pinned=len(_pinned),
    )
    if arch not in (Arch.AUTO,) and not _matches(arch, running):
        log.warning("asked for the %s backend, but Taichi runs on %s", arch.value, running)
    log.info("Taichi backend %s, precision %s", running, precision.value)
    return _info


def restart() -> RuntimeInfo:
    """Start Taichi again in this process with the settings :func:`init` gave it.

    Every Taichi field and compiled kernel of the process is gone afterwards: nothing built
    before may be used again. What it gains: Taichi numbers the fields' SNodes from 0 again at a
    start, and its offline cache keys a kernel by the SNodes it touches, so a set-up built after
    a restart as an earlier one was built after its start loads that one's kernels from the
    cache instead of compiling them again (a 120-step channel scene at 11 nodes a diameter, the
    same scene run a second time in one process: 20.5 s, then 8.2 s after a restart).

    Raises:
        RuntimeError: Taichi is not started.
    """
    info()
    ti.reset()  # writes the kernels compiled since the start to the offline cache
    _start(dict(_settings))
    return _info


def _start(kwargs: dict) -> None:
    """``ti.init(**kwargs)``, a stale lock on the kernel cache cleared first; the arguments kept
    for :func:`restart`."""
    if kwargs.get("offline_cache"):
        clear_stale_cache_lock()
    before = pinning.thread_ids()
    ti.init(**kwargs)
    _settings.clear()
    _settings.update(kwargs)
    _pinned.clear()
    if _running_arch() in ("x64", "arm64"):
        threads = impl.current_cfg().cpu_max_num_threads
        _pinned.extend(pinning.pin_workers(pinning.thread_ids() - before, threads))


def _running_arch() -> str:
    """The backend Taichi runs on ("x64", "arm64", "cuda", ...)."""
    return str(impl.current_cfg().arch).split(".")[-1]


STALE_LOCK_S = 60.0
"""Age (s) past which the kernel cache's lock file is taken to be left by a process that died
holding it. Taichi holds the lock while it reads the cache's index at start and while it writes
new kernels at exit, well under a second here even with a cache of 1 GiB, and gives up on a lock
after about 0.2 s; a process killed in that window (a sweep's case stopped by its timeout, a
``kill -9``) leaves the file behind, and every later process then neither reads nor writes the
cache, compiling every kernel again, with a warning at start and exit."""


def cache_lock_path() -> Path:
    """The lock file of Taichi's kernel cache: ``ticache.lock`` in the cache folder."""
    folder = os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or (
        ti.lang.impl.default_cfg().offline_cache_file_path
    )
    return Path(folder) / "ticache.lock"


def clear_stale_cache_lock(max_age_s: float = STALE_LOCK_S) -> bool:
    """Remove the kernel cache's lock file when it is older than ``max_age_s`` seconds (see
    :data:`STALE_LOCK_S`); returns whether one was removed. A fresh lock, another process's
    start or exit under way, is left alone."""
    lock = cache_lock_path()
    try:
        age = time.time() - lock.stat().st_mtime
    except FileNotFoundError:
        return False
    if age <= max_age_s:
        return False
    try:
        lock.unlink()
    except FileNotFoundError:  # another process removed it first
        return False
    log.warning(
        "removed the kernel cache's lock %s, left %.0f s ago by a process that died", lock, age
    )
    return True


def backend_available(arch: str | Arch) -> bool:
    """Whether Taichi can start ``arch`` on this machine, asked before it starts (Taichi's own
    notes on the libraries it looked for are kept quiet). "cpu" and "auto" always can: "auto"
    falls back to the CPU."""
    arch = _parse(Arch, arch, "arch")
    if arch in (Arch.CPU, Arch.AUTO):
        return True
    from taichi.lang import misc

    ti.set_logging_level(ti.ERROR)
    try:
        return bool(misc.is_arch_supported(_TI_ARCH[arch]()))
    finally:
        ti.set_logging_level(ti.WARN)


def remember_source_positions() -> bool:
    """Make Taichi format each source position of a kernel once per process, not once per visit.

    Taichi 1.7 turns the Python source of every kernel and ``ti.func`` into its IR each time a
    kernel is prepared, cached on disk or not, and at every AST node it formats the node's
    position (file, line and a caret line, wrapped with ``textwrap``) for error messages. A
    ``ti.func`` called from several places is visited once per call, so the same text is made
    many times: in the impact scene this was half of the time spent turning source into IR
    (docs/performance.md). The messages are the same text as Taichi's own: the result is
    remembered, keyed by everything the text is made from.

    Returns whether the formatter was replaced (False on a Taichi without it: nothing changes).
    """
    try:
        from taichi.lang.ast import ast_transformer_utils as utils

        context = utils.ASTTransformerContext
        original = context.get_pos_info
    except (ImportError, AttributeError):
        return False
    if getattr(original, "remembers", False):
        return True
    memo: dict = {}

    def get_pos_info(self, node):
        try:
            body = getattr(node, "body", None)
            key = (
                self.file,
                self.lineno_offset,
                self.indent,
                len(self.src),
                self.func.func.__name__,
                type(node).__name__,
                node.lineno,
                node.col_offset,
                node.end_lineno,
                node.end_col_offset,
                body[0].lineno if isinstance(body, list) and body else None,
            )
        except (AttributeError, TypeError):
            return original(self, node)
        text = memo.get(key)
        if text is None:
            text = memo[key] = original(self, node)
        return text

    get_pos_info.remembers = True
    context.get_pos_info = get_pos_info
    return True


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


CELL_SERIAL_BELOW_NODES = 6000
"""The cell pass (and the membrane's link list) runs on one CPU thread while the cells' regions
hold fewer nodes than this. Each node of a region costs several times a lattice node's update
(its neighbours' marks, its links' crossings), so threads pay from fewer nodes than the
lattice's ``SERIAL_BELOW_NODES``: in the channel of ``scripts/bench_coupled.py`` at 20 nodes a
diameter (about 210 nodes a region as placed), on two threads, one thread took 9.5-12 µs a cell
a step at 16 cells against 12-21 µs for two, the same at 32 cells (9.4-10.5 against 9.4-11.2),
and 11.5-13.2 against 9.3-9.9 at 64 (docs/performance.md)."""


def serial_below(nodes: int, limit: int = SERIAL_BELOW_NODES) -> bool:
    """Whether loops over ``nodes`` nodes should run serially: a lattice's per-node loops below
    ``SERIAL_BELOW_NODES``, the cell pass's below ``CELL_SERIAL_BELOW_NODES`` of its regions."""
    return not info().is_gpu and nodes < limit


CPU_CHUNK_MIN = 512
"""Taichi's CPU back end (1.7) cuts a parallel loop's iterations into one contiguous chunk per
thread, and makes each chunk at least this many iterations long (its ``cpu_block_dim_adaptive``,
on by default; ``ti.loop_config(block_dim=...)`` does not change it). A parallel loop over fewer
iterations than this runs on one thread: a lattice's 256 rows did (docs/performance.md)."""


def parallel_parts(items: int, serial: bool = False) -> int:
    """How many iterations a parallel CPU loop over ``items`` items (rows, say) should have so
    that every thread gets a share of them: ``items`` where that is enough, else
    ``CPU_CHUNK_MIN`` per thread, each iteration then taking the items from ``part * items //
    parts`` up to the next part's (none, one or more). ``serial`` loops, and GPUs, keep
    ``items``."""
    if serial or info().is_gpu:
        return items
    threads = impl.current_cfg().cpu_max_num_threads
    return max(items, CPU_CHUNK_MIN * threads) if threads > 1 else items


@ti.func
def part_range(part, parts, items):
    """The items [lo, hi) that iteration ``part`` of a loop over ``parts`` parts takes, of
    ``items`` in all (:func:`parallel_parts`)."""
    return part * items // parts, (part + 1) * items // parts
