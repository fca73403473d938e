"""What the benchmarks record of the CPU they ran on.

The machines benchmarks run on may share one name and still differ in what matters here: Taichi
1.7 compiles its CPU kernels with LLVM 15, whose optimiser picks its vector width from the CPU
model it recognises (docs/performance.md, "A CPU newer than Taichi's LLVM"). An AMD Zen 5
(family 26) is newer than LLVM 15, so on it the lattice step is vectorised four floats wide
although the CPU has AVX-512. :func:`cpu_model` names the CPU family, model and widest vector
extension, so that two benchmark results can be told apart.
"""

import platform
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")


def cpu_model(cpuinfo: str | None = None) -> str:
    """The CPU as "<model name>, family F model M, <widest vector extension>" (AVX-512, AVX2,
    AVX or SSE), from the first processor of /proc/cpuinfo (or of the text ``cpuinfo``); the
    platform's processor name where there is no such file (not Linux)."""
    if cpuinfo is None:
        try:
            cpuinfo = CPUINFO.read_text()
        except OSError:
            return platform.processor() or platform.machine()
    fields = {}
    for line in cpuinfo.splitlines():
        if not line.strip():
            if fields:
                break  # the first processor's block only
            continue
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    name = fields.get("model name") or platform.processor() or platform.machine()
    flags = set(fields.get("flags", "").split())
    widest = next(
        (label for flag, label in _VECTOR_FLAGS if flag in flags), "SSE" if flags else None
    )
    parts = [name]
    if "cpu family" in fields:
        parts.append(f"family {fields['cpu family']} model {fields.get('model', '?')}")
    if widest:
        parts.append(widest)
    return ", ".join(parts)


_VECTOR_FLAGS = (("avx512f", "AVX-512"), ("avx2", "AVX2"), ("avx", "AVX"))
