"""Benchmark the fused D2Q9 step against numpy and this machine's memory bandwidth.

    python scripts/bench_lbm.py [--sizes 256 1024 2048] [--threads N] [--repeats 5]

Prints a table of MLUPS (million lattice-node updates per second) for tirbc's fused stream-collide
step in f32 and f64 (each precision in its own process, since Taichi fixes it at start-up), the MLUPS
of a plain vectorised numpy step, and a STREAM-like copy bandwidth measured with a Taichi kernel on the
same threads. A node update moves 9 populations in and 9 out: 72 bytes in f32, 144 in f64, so the
bandwidth bound is bandwidth / bytes. Timings are medians of ``--repeats`` runs after a warm-up, on a
fully periodic lattice (the bulk kernel). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

BYTES_PER_UPDATE = {"f32": 72, "f64": 144}
COPY_BYTES = 512 * 2**20  # each of the two arrays of the copy test


def _median_seconds(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def worker(precision: str, sizes: list[int], threads: int | None, repeats: int) -> dict:
    """Runs in a child process: fused-step MLUPS per size and copy bandwidth, for one precision."""
    import taichi as ti

    from tirbc import runtime
    from tirbc.fluid import FluidConfig
    from tirbc.fluid.solver import FluidSolver

    info = runtime.init("cpu", precision, threads=threads)
    result = {"arch": info.arch, "mlups": {}}
    for n in sizes:
        solver = FluidSolver(FluidConfig(nx=n, ny=n, tau=0.8))
        steps = max(2, int(4e7 // (n * n)))
        solver.step(2)  # compile and warm caches
        ti.sync()

        def run(solver=solver, steps=steps):
            solver.step(steps)
            ti.sync()

        seconds = _median_seconds(run, repeats)
        result["mlups"][str(n)] = n * n * steps / seconds / 1e6
        del solver

    count = COPY_BYTES // (4 if precision == "f32" else 8)
    a = ti.field(runtime.real(), shape=count)
    b = ti.field(runtime.real(), shape=count)

    @ti.kernel
    def copy():
        for i in a:
            b[i] = a[i]

    a.fill(1.0)
    copy()
    ti.sync()

    def run_copy():
        copy()
        ti.sync()

    seconds = _median_seconds(run_copy, repeats)
    result["copy_gb_s"] = 2 * COPY_BYTES / seconds / 1e9
    return result


def numpy_mlups(n: int, repeats: int) -> float:
    from tirbc.fluid import numpy_reference as npref
    from tirbc.lattice import W

    f = np.broadcast_to(W[:, None, None], (9, n, n)).astype(np.float32).copy()
    npref.step(f, 0.8)

    def run():
        npref.step(f, 0.8)

    return n * n / _median_seconds(run, repeats) / 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[256, 1024, 2048],
        help="lattice edge n (n x n nodes)",
    )
    parser.add_argument(
        "--threads", type=int, default=None, help="CPU threads (default: all cores)"
    )
    parser.add_argument(
        "--repeats", type=int, default=5, help="timed repeats per measurement (median)"
    )
    parser.add_argument("--worker", choices=["f32", "f64"], help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if any(n < 8 for n in args.sizes):
        parser.error(f"--sizes {args.sizes}: every size must be >= 8")

    if args.worker:
        print(json.dumps(worker(args.worker, args.sizes, args.threads, args.repeats)))
        return 0

    results = {}
    for precision in ("f32", "f64"):
        cmd = [
            sys.executable,
            __file__,
            "--worker",
            precision,
            "--repeats",
            str(args.repeats),
            "--sizes",
        ]
        cmd += [str(n) for n in args.sizes]
        if args.threads:
            cmd += ["--threads", str(args.threads)]
        print(f"measuring the fused step in {precision} ...", file=sys.stderr, flush=True)
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        results[precision] = json.loads(out.strip().splitlines()[-1])
    numpy_sizes = [n for n in args.sizes if n <= 1024] or args.sizes[:1]
    print("measuring numpy ...", file=sys.stderr, flush=True)
    np_mlups = {str(n): numpy_mlups(n, max(3, args.repeats // 2)) for n in numpy_sizes}

    bandwidth = results["f32"]["copy_gb_s"]
    bound = {p: bandwidth * 1e9 / BYTES_PER_UPDATE[p] / 1e6 for p in BYTES_PER_UPDATE}
    threads = args.threads or os.cpu_count()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"{threads} threads, backend {results['f32']['arch']}"
    )
    print(
        f"copy bandwidth (Taichi kernel, {COPY_BYTES >> 20} MiB arrays, read + write): {bandwidth:.1f} GB/s"
    )
    print(
        f"bound: {bound['f32']:.0f} MLUPS f32 ({BYTES_PER_UPDATE['f32']} B/update), "
        f"{bound['f64']:.0f} MLUPS f64 ({BYTES_PER_UPDATE['f64']} B/update)"
    )
    print(
        f"{'size':>8} {'tirbc f32':>10} {'% bound':>8} {'tirbc f64':>10} {'% bound':>8} {'numpy f32':>10}"
    )
    for n in args.sizes:
        k = str(n)
        m32, m64 = results["f32"]["mlups"][k], results["f64"]["mlups"][k]
        npm = f"{np_mlups[k]:10.1f}" if k in np_mlups else f"{'-':>10}"
        print(
            f"{n:>6}^2 {m32:10.1f} {100 * m32 / bound['f32']:7.0f}% {m64:10.1f} "
            f"{100 * m64 / bound['f64']:7.0f}% {npm}"
        )
    summary = {
        "bound_mlups_f32": bound["f32"],
        "bound_mlups_f64": bound["f64"],
        "copy_gb_s": bandwidth,
        "threads": threads,
    }
    for p in ("f32", "f64"):
        for k, v in results[p]["mlups"].items():
            summary[f"mlups_{p}_{k}"] = v
    for k, v in np_mlups.items():
        summary[f"mlups_numpy_{k}"] = v
    if "1024" in results["f32"]["mlups"]:
        summary["fraction_of_bound_f32_1024"] = results["f32"]["mlups"]["1024"] / bound["f32"]
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
