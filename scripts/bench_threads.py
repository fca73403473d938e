"""The lattice step with its rows cut into parts for every thread, against one part per row.

    python scripts/bench_threads.py [--sizes 256x256 512x512 512x128 2048x256] [--threads 2]
                                    [--streaming aa pull] [--repeat 9] [--precision f32]

Taichi's CPU code gives each thread one contiguous chunk of a parallel loop, at least
``tirbc.runtime.CPU_CHUNK_MIN`` (512) iterations long, so a loop over 512 rows or fewer runs on
one thread. ``FluidSolver`` cuts its rows into ``tirbc.runtime.parallel_parts`` parts instead
(docs/performance.md, "Few rows, one thread"). For each lattice (nx x ny, fully periodic, at rest
with a small perturbation, tau 0.8) and streaming pattern, two solvers are built in one process:
one as it is, one with one part per row (the loop as it was). They are timed in turn, ``--repeat``
rounds of about 3 million node updates each, and each one's median is kept, so that both see the
same state of the machine. The last line printed is one JSON object: per lattice and pattern, the
MLUPS of each and their ratio.
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

UPDATES_PER_ROUND = 3e6


def solver(nx: int, ny: int, streaming: str, parts: bool):
    import numpy as np

    from tirbc.fluid import FluidConfig
    from tirbc.fluid.solver import FluidSolver
    from tirbc.lattice import W

    fluid = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=0.8, streaming=streaming))
    if not parts:
        fluid.row_parts = lambda: ny  # read when the kernel compiles, at the first step
    rng = np.random.default_rng(0)
    fluid.set_populations(W[None, None, :] * (1.0 + 1e-3 * rng.standard_normal((nx, ny, 9))))
    return fluid


def lattice(text: str) -> tuple[int, int]:
    try:
        nx, ny = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give a lattice as NXxNY, e.g. 256x256"
        ) from None
    if nx < 3 or ny < 3:
        raise argparse.ArgumentTypeError(f"{text!r}: both sides must be >= 3 nodes")
    return nx, ny


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=lattice, nargs="+", default=["256x256", "512x512", "512x128", "2048x256"])  # fmt: skip
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")  # fmt: skip
    parser.add_argument("--streaming", nargs="+", choices=("aa", "pull"), default=["aa", "pull"])
    parser.add_argument("--repeat", type=int, default=9, help="timed rounds of each (median)")
    parser.add_argument("--precision", choices=("f32", "f64"), default="f32")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat={args.repeat}: must be >= 1")
    sizes = [lattice(s) if isinstance(s, str) else s for s in args.sizes]

    import taichi as ti

    from tirbc import runtime

    info = runtime.init("cpu", args.precision, threads=args.threads)
    from taichi.lang import impl

    threads = impl.current_cfg().cpu_max_num_threads
    result = {"threads": threads, "precision": args.precision, "arch": info.arch}
    print(f"{threads} threads, {args.precision}; MLUPS, medians of {args.repeat} rounds")
    for nx, ny in sizes:
        for streaming in args.streaming:
            solvers = {"parts": solver(nx, ny, streaming, True), "rows": solver(nx, ny, streaming, False)}  # fmt: skip
            steps = max(10, int(UPDATES_PER_ROUND // (nx * ny)))
            rounds = {name: [] for name in solvers}
            for fluid in solvers.values():
                fluid.step(4)  # compiles
            for _ in range(args.repeat):
                for name, fluid in solvers.items():
                    ti.sync()
                    start = time.perf_counter()
                    fluid.step(steps)
                    ti.sync()
                    rounds[name].append(nx * ny * steps / (time.perf_counter() - start) / 1e6)
            mlups = {name: statistics.median(r) for name, r in rounds.items()}
            key = f"{nx}x{ny}_{streaming}"
            result[key] = {
                "parts": solvers["parts"].row_parts(),
                "mlups_parts": mlups["parts"],
                "mlups_rows": mlups["rows"],
                "ratio": mlups["parts"] / mlups["rows"],
            }
            print(
                f"{nx:>5} x {ny:<5} {streaming:>4}: {mlups['parts']:7.1f} cut into "
                f"{solvers['parts'].row_parts()} parts, {mlups['rows']:7.1f} a part per row, "
                f"ratio {mlups['parts'] / mlups['rows']:.2f}",
                flush=True,
            )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
