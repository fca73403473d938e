"""Time the coupled channel step (fluid + one red cell) against the fluid alone on the same grid.

    python scripts/bench_coupled.py [--steps 2000] [--repeat 3] [--threads 1 2] [--precision f32]

The grid and the cell are the channel scene's defaults (``scenes/channel.py``: 20 nodes per cell
diameter, a 9.3 µm channel, four diameters long, periodic, driven by a body force). Timed per
step, each the best of ``--repeat`` rounds of ``--steps`` steps after a warm-up:

* fluid only: ``FluidSolver.step()`` of a solver built from the scene's fluid configuration;
* coupled: ``Simulation.step()``, one kernel launch (fluid, cell forces, cell model, geometry);
* fluid pass: the coupled fluid pass alone (bulk, moving-boundary, wall and prescribed nodes);
* cell pass: the coupled cell pass alone (forces on the particles, the cell model, the
  classification of the nodes around the cell, the link list and the refill);
* each again with the per-node loops' other setting (serial where the default is parallel, and
  the other way round: ``tirbc.runtime.SERIAL_BELOW_NODES``), to check the thread count that is
  fastest at this size.

Launches per step are counted by wrapping Taichi's kernel call during a separate run of steps.
Each thread count runs in a process of its own (Taichi fixes it at start-up). The last line
printed is one JSON object; its ``steps_per_s`` and ``launches_per_step`` are the coupled step's
on the default thread count (all cores).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from tirbc.simulation import RESTORE_MASS_EVERY


def build(serial: bool | None):
    """The channel scene at its defaults, and a fluid-only solver of the same configuration."""
    from tirbc.fluid.solver import FluidSolver
    from tirbc.scenes.channel import Channel

    values = {p.name: p.default for p in Channel.PARAMS}
    Channel.preflight(values, Channel.plan(values))  # chooses the cell substeps
    scene = Channel(values)
    sim = scene.sim
    plain = FluidSolver(sim.fluid.config)
    if serial is not None:  # read when the kernels compile, at the first step
        sim.fluid.serial = plain.serial = serial
    return sim, plain


def per_step_ms(fn, steps: int, repeat: int, reset) -> float:
    """Best over ``repeat`` rounds of the mean wall time of fn() over ``steps`` calls [ms]; each
    round starts from the same state (``reset()``): a stage run alone, the cell pass without the
    fluid's, would otherwise carry the next round into states no run reaches."""
    import taichi as ti

    best = float("inf")
    for _ in range(repeat):
        reset()
        fn()
        ti.sync()
        start = time.perf_counter()
        for _ in range(steps):
            fn()
        ti.sync()
        best = min(best, (time.perf_counter() - start) / steps * 1e3)
    reset()
    return best


def launches_per_step(step, steps: int = 2 * RESTORE_MASS_EVERY) -> float:
    """Taichi kernel launches per call of ``step``, counted by wrapping the kernel call (over
    whole periods of the mass restoration, whose two launches come every RESTORE_MASS_EVERY)."""
    from taichi.lang import kernel_impl

    count = 0
    original = kernel_impl.Kernel.__call__

    def counted(self, *args, **kwargs):
        nonlocal count
        count += 1
        return original(self, *args, **kwargs)

    kernel_impl.Kernel.__call__ = counted
    try:
        for _ in range(steps):
            step()
    finally:
        kernel_impl.Kernel.__call__ = original
    return count / steps


def stages(sim, plain) -> dict:
    fluid, boundary = sim.fluid, sim.boundary

    def fluid_pass():
        src, dst = fluid.buffers()
        boundary.fluid_step(src, dst)

    def cell_pass():
        boundary.update_count += 1
        sim._advance_cells(fluid.f[fluid.cur], boundary.parity, boundary.update_count)
        boundary.flip()

    return {
        "fluid_only": lambda: plain.step(),
        "coupled": lambda: sim.step(),
        "fluid_pass": fluid_pass,
        "cell_pass": cell_pass,
    }


def worker(args) -> dict:
    import tempfile

    from tirbc import checkpoint, runtime

    info = runtime.init(arch=args.arch, precision=args.precision, threads=args.threads)
    folder = Path(tempfile.mkdtemp(prefix="tirbc-bench-"))
    result = {"arch": info.arch, "threads": args.threads or os.cpu_count()}
    other_serial = None
    for mode in ("default", "other"):
        sim, plain = build(None if mode == "default" else not other_serial)
        sim.step(10)
        plain.step(10)
        snapshot = checkpoint.save(folder / f"{mode}.npz", sim)

        def reset(sim=sim, snapshot=snapshot):
            checkpoint.load(snapshot, sim)

        timed = {
            f"{name}_ms": per_step_ms(fn, args.steps, args.repeat, reset)
            for name, fn in stages(sim, plain).items()
        }
        sim.step(args.steps)
        sim.check_health()  # the coupled run timed is a healthy one
        timed["launches_per_step"] = launches_per_step(sim.step)
        timed["fluid_launches_per_step"] = launches_per_step(plain.step)
        timed["serial"] = bool(sim.fluid.serial)
        other_serial = timed["serial"]
        result[mode] = timed
    result["grid"] = [sim.fluid.nx, sim.fluid.ny]
    result["moving_boundary_nodes"] = int(sim.boundary.link_rows())
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=2000, help="steps per timing round")
    parser.add_argument("--repeat", type=int, default=3, help="timing rounds; the best is kept")
    parser.add_argument(
        "--threads",
        type=int,
        nargs="+",
        default=None,
        help="CPU thread counts to compare (default: 1 and all cores)",
    )
    parser.add_argument("--precision", choices=("f32", "f64"), default="f32")
    parser.add_argument("--arch", choices=("cpu", "cuda"), default="cpu")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1:
        parser.error(f"--steps={args.steps}, --repeat={args.repeat}: both must be >= 1")

    if args.worker:
        args.threads = args.threads[0] if args.threads else None
        print(json.dumps(worker(args)))
        return 0

    cores = os.cpu_count() or 1
    counts = sorted(set(args.threads or [1, cores]))
    if any(n < 1 for n in counts):
        parser.error(f"--threads {counts}: each must be >= 1")
    runs = {}
    for n in counts if args.arch == "cpu" else [cores]:
        cmd = [sys.executable, __file__, "--worker", "--threads", str(n)]
        cmd += ["--steps", str(args.steps), "--repeat", str(args.repeat)]
        cmd += ["--precision", args.precision, "--arch", args.arch]
        print(f"timing with {n} thread(s) ...", file=sys.stderr, flush=True)
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        runs[n] = json.loads(out.strip().splitlines()[-1])

    first = next(iter(runs.values()))
    nx, ny = first["grid"]
    print(
        f"channel scene defaults: grid {nx} x {ny} ({nx * ny} nodes), one cell, "
        f"{first['moving_boundary_nodes']} moving-boundary nodes, {args.precision}, "
        f"backend {first['arch']}, {platform.processor() or platform.machine()}, {cores} cores"
    )
    print(f"{'threads':>7} {'loops':>8} {'fluid':>8} {'coupled':>8} {'ratio':>6} "
          f"{'fluid pass':>10} {'cell pass':>9} {'launches':>8}  [µs per step]")  # fmt: skip
    for n, run in runs.items():
        for mode in ("default", "other"):
            t = run[mode]
            label = "serial" if t["serial"] else "parallel"
            print(
                f"{n:>7} {label:>8} {t['fluid_only_ms'] * 1e3:8.1f} {t['coupled_ms'] * 1e3:8.1f} "
                f"{t['coupled_ms'] / t['fluid_only_ms']:6.2f} {t['fluid_pass_ms'] * 1e3:10.1f} "
                f"{t['cell_pass_ms'] * 1e3:9.1f} {t['launches_per_step']:8.0f}"
            )
    default = runs[max(runs)]["default"]
    fastest = min(
        ((n, mode) for n in runs for mode in ("default", "other")),
        key=lambda k: runs[k[0]][k[1]]["coupled_ms"],
    )
    best = runs[fastest[0]][fastest[1]]
    summary = {
        "grid": [nx, ny],
        "precision": args.precision,
        "arch": first["arch"],
        "threads": max(runs),
        "steps_per_s": 1e3 / default["coupled_ms"],
        "launches_per_step": default["launches_per_step"],
        "fluid_launches_per_step": default["fluid_launches_per_step"],
        "coupled_ms": default["coupled_ms"],
        "fluid_only_ms": default["fluid_only_ms"],
        "ratio": default["coupled_ms"] / default["fluid_only_ms"],
        "fastest": {"threads": fastest[0], "serial": best["serial"]},
        "fastest_steps_per_s": 1e3 / best["coupled_ms"],
        "fastest_ratio": best["coupled_ms"] / best["fluid_only_ms"],
        "runs": {str(n): run for n, run in runs.items()},
        "machine": platform.processor() or platform.machine(),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
