"""Time the coupled channel step (fluid + red cells) against the fluid alone on the same grid.

    python scripts/bench_coupled.py [--steps 2000] [--repeat 5] [--threads 1 2] [--precision f32]
                                    [--streaming auto|pull|aa]

The grid and the cell are the channel scene's (``scenes/channel.py``: a 9.3 µm channel, four
diameters long, periodic, driven by a body force) at 20 nodes per cell diameter and the interior
reference density taken at once (``BENCH_SETTINGS``; the scene's defaults are 40 and a diameter's
travel). Timed per
step, each the median of ``--repeat`` rounds of ``--steps`` steps after a warm-up, every round
from the same saved state:

* fluid only: ``FluidSolver.step()`` of a solver built from the scene's fluid configuration;
* coupled: ``Simulation.step()`` (fluid pass, then cell pass: cell forces, cell model, geometry);
* fluid pass: the coupled fluid pass alone (bulk, moving-boundary, wall and prescribed nodes);
* cell pass: the coupled cell pass alone (``Simulation.cell_pass``: forces on the particles, the
  cell model, the classification of the nodes around the cell, the link list and the refill);
* each again with the per-node loops' other setting (serial where the default is parallel, and
  the other way round: ``tirbc.runtime.SERIAL_BELOW_NODES``), to check the thread count that is
  fastest at this size.

Then, in a channel of 512 x 128 nodes (the same resolution, 50 µm wide, periodic, 25.6 diameters
long), with ``--steps / 4`` steps a round:

* ``ratio_large``: the coupled step with one cell over the fluid alone;
* ``cell_us_per_cell``: for 1, 4, 16, 64 and 128 cells (in columns of four, 32 nodes apart
  across the channel; the columns 128 nodes apart for 4 and 16 cells, 32 for 64 and 16 for 128),
  the cell pass's cost (coupled step minus fluid pass, the median of the differences within each
  round, the two timed one after the other) divided by the number of cells [µs]. The cell pass
  alone is not used there: without the fluid's forces, the cells drift and deform over a round;
* ``stages``: at 128 cells, the cell pass run stage by stage (``tirbc.stages``: force terms,
  fluid to cells, cell model, prepare, classify, observers), µs per step of each, with the fluid
  pass and the cost of one empty kernel launch (each stage is a launch of its own here).

Launches per step are counted by wrapping Taichi's kernel call and tirbc's direct launch
(``tirbc.launch``) during a separate run of steps.
Each thread count runs in a process of its own (Taichi fixes it at start-up). The last line
printed is one JSON object; its ``steps_per_s``, ``ratio``, ``ratio_large`` and
``cell_us_per_cell`` are the coupled step's on the default thread count (all cores).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from tirbc.cpu import cpu_model
from tirbc.simulation import RESTORE_MASS_EVERY

LARGE_GRID = (512, 128)
"""The large channel's lattice [nodes]."""
BENCH_SETTINGS = {"resolution": 20.0, "reference_travel": 0.0}
"""The channel's settings the benchmark keeps: its defaults until the channel moved to 40 nodes
per diameter, so that its cost per cell stays comparable between versions."""
CELL_COUNTS = (1, 4, 16, 64, 128)
"""Cells in the large channel for the cost per cell."""
STAGE_CELLS = 128
"""Cells in the large channel of the ``stages`` table."""


def channel_values(large: bool, streaming: str = "auto") -> dict:
    """The channel scene's defaults at BENCH_SETTINGS; ``large``: its lattice stretched to
    LARGE_GRID; ``streaming``: the lattice's (``--streaming``)."""
    from tirbc.scenes.base import CELL_DIAMETER_M
    from tirbc.scenes.channel import Channel

    values = {p.name: p.default for p in Channel.PARAMS}
    values.update(BENCH_SETTINGS, streaming=streaming)
    if large:
        dx_um = CELL_DIAMETER_M / values["resolution"] * 1e6
        values["length"] = LARGE_GRID[0] / values["resolution"]
        values["width_um"] = LARGE_GRID[1] * dx_um
    values, _ = Channel.preflight(values, Channel.plan(values))  # chooses the cell substeps
    return values


def build(serial: bool | None, large: bool = False, n_cells: int = 1, streaming: str = "auto"):
    """The channel scene (at its defaults, or stretched to LARGE_GRID with ``n_cells`` cells),
    and a fluid-only solver of the same configuration."""
    import math

    from tirbc.cell.model import CellModel
    from tirbc.cell.network import Placement
    from tirbc.fluid.solver import FluidSolver
    from tirbc.scenes.building import build_simulation, cell_dynamics, cell_params, coupling_config
    from tirbc.scenes.channel import Channel

    values = channel_values(large, streaming)
    scene = Channel(values)
    sim = scene.sim
    if n_cells > 1:  # the scene's lattice and flow, with the cells in columns of 4
        fluid = sim.fluid
        dx = sim.units.dx_m
        nx, ny = fluid.nx, fluid.ny
        columns = max(4, n_cells // 4)
        pitch = nx // columns  # 128 nodes for 4 and 16 cells, 16 for 128
        spots = [
            (pitch // 2 + pitch * (k % columns), 16 + 32 * ((k // columns + k % columns) % 4))
            for k in range(n_cells)
        ]
        placements = [
            Placement(center_m=(x * dx, (y - 0.5) * dx), angle_rad=0.5 * math.pi) for x, y in spots
        ]
        assert max(x for x, _ in spots) < nx and max(y for _, y in spots) < ny
        flow = Channel.plan(values).flow
        cells = CellModel.from_cells(
            cell_params(values, flow), placements, cell_dynamics(values, sim.units.dt_s)
        )
        sim = build_simulation(values, fluid, cells, sim.units, coupling_config(values))
    plain = FluidSolver(sim.fluid.config)
    if serial is not None:  # read when the kernels compile, at the first step
        sim.fluid.serial = plain.serial = serial
    return sim, plain


def one_round_ms(fn, steps: int, reset) -> float:
    """The mean wall time of fn() over ``steps`` calls [ms], from the state ``reset()`` restores
    (a stage run alone, the cell pass without the fluid's, would otherwise carry the next round
    into states no run reaches)."""
    import taichi as ti

    reset()
    fn()
    ti.sync()
    start = time.perf_counter()
    for _ in range(steps):
        fn()
    ti.sync()
    return (time.perf_counter() - start) / steps * 1e3


def per_step_ms(fn, steps: int, repeat: int, reset) -> float:
    """Median over ``repeat`` rounds of :func:`one_round_ms`."""
    import statistics

    rounds = [one_round_ms(fn, steps, reset) for _ in range(repeat)]
    reset()
    return statistics.median(rounds)


def launches_per_step(step, steps: int = 2 * RESTORE_MASS_EVERY) -> float:
    """Taichi kernel launches per call of ``step``, counted by wrapping the kernel call and the
    direct launch (tirbc.launch; over whole periods of the mass restoration, whose two launches
    come every RESTORE_MASS_EVERY)."""
    from taichi.lang import kernel_impl

    from tirbc.launch import DirectLaunch

    count, inside = 0, False
    original, original_direct = kernel_impl.Kernel.__call__, DirectLaunch.__call__

    def counted(self, *args, **kwargs):
        nonlocal count
        count += not inside  # a direct launch's first call goes through Taichi's: counted once
        return original(self, *args, **kwargs)

    def counted_direct(self, *args):
        nonlocal count, inside
        count, inside = count + 1, True
        try:
            return original_direct(self, *args)
        finally:
            inside = False

    kernel_impl.Kernel.__call__, DirectLaunch.__call__ = counted, counted_direct
    try:
        for _ in range(steps):
            step()
    finally:
        kernel_impl.Kernel.__call__, DirectLaunch.__call__ = original, original_direct
    return count / steps


def stages(sim, plain) -> dict:
    from tirbc.launch import launch

    fluid, boundary = sim.fluid, sim.boundary

    def fluid_pass():
        launch(boundary, "fluid_step", fluid.cur)  # launched as Simulation.step launches it

    return {
        "fluid_only": lambda: plain.step(),
        "coupled": lambda: sim.step(),
        "fluid_pass": fluid_pass,
        "cell_pass": sim.cell_pass,
    }


def timed_stages(sim, plain, names, steps, repeat, snapshot) -> dict:
    """``{name}_ms`` of each stage in ``names``, the median over ``repeat`` rounds, from a state
    saved to ``snapshot``. Each round times every stage in turn, and where ``names`` holds the
    coupled step and the fluid pass, ``cell_pass_by_rounds_ms`` is the median of the rounds'
    differences between the two: timed seconds apart, they share the machine's state of the
    moment more than two medians do. The coupled run timed is then checked to be healthy."""
    import statistics

    from tirbc import checkpoint

    sim.step(10)
    plain.step(10)
    checkpoint.save(snapshot, sim)

    def reset():
        checkpoint.load(snapshot, sim)

    table = stages(sim, plain)
    rounds = [
        {name: one_round_ms(table[name], steps, reset) for name in names} for _ in range(repeat)
    ]
    reset()
    timed = {f"{name}_ms": statistics.median(r[name] for r in rounds) for name in names}
    if {"coupled", "fluid_pass"} <= set(names):
        timed["cell_pass_by_rounds_ms"] = statistics.median(
            r["coupled"] - r["fluid_pass"] for r in rounds
        )
    sim.step(steps)
    sim.check_health()
    return timed


def timed_cell_stages(sim, steps: int, repeat: int, snapshot) -> dict:
    """µs per step of each stage of the cell pass run stage by stage (tirbc.stages), the median
    over ``repeat`` rounds from the same saved state, with the fluid pass and the cost of one
    empty launch."""
    import statistics

    from tirbc import checkpoint
    from tirbc.stages import STAGES, StagedCellPass

    staged = StagedCellPass(sim)
    checkpoint.save(snapshot, sim)
    staged.step({})  # compiles the stages' kernels
    rounds = []
    for _ in range(repeat):
        checkpoint.load(snapshot, sim)
        seconds = {}
        for _ in range(steps):
            staged.step(seconds)
        rounds.append({k: v / steps * 1e6 for k, v in seconds.items()})
    checkpoint.load(snapshot, sim)
    table = {k: statistics.median(r[k] for r in rounds) for k in ("fluid_pass", *STAGES)}
    table["launch"] = staged.launch_s() * 1e6
    table["cells"] = sim.cells.n_cells
    return table


def worker(args) -> dict:
    import tempfile

    from tirbc import runtime

    info = runtime.init(arch=args.arch, precision=args.precision, threads=args.threads)
    folder = Path(tempfile.mkdtemp(prefix="tirbc-bench-"))
    result = {"arch": info.arch, "threads": args.threads or os.cpu_count()}
    other_serial = None
    everything = ("fluid_only", "coupled", "fluid_pass", "cell_pass")
    for mode in ("default", "other"):
        sim, plain = build(
            None if mode == "default" else not other_serial, streaming=args.streaming
        )
        timed = timed_stages(
            sim, plain, everything, args.steps, args.repeat, folder / f"{mode}.npz"
        )
        timed["launches_per_step"] = launches_per_step(sim.step)
        timed["fluid_launches_per_step"] = launches_per_step(plain.step)
        timed["serial"] = bool(sim.fluid.serial)
        other_serial = timed["serial"]
        result[mode] = timed
        if mode == "default":
            result["grid"] = [sim.fluid.nx, sim.fluid.ny]
            result["moving_boundary_nodes"] = int(sim.boundary.link_rows())
    if args.large:
        steps = max(1, args.steps // 4)
        large = {}
        for n in CELL_COUNTS:
            sim, plain = build(None, large=True, n_cells=n, streaming=args.streaming)
            names = ("fluid_only", "coupled", "fluid_pass") if n == 1 else ("coupled", "fluid_pass")
            timed = timed_stages(sim, plain, names, steps, args.repeat, folder / f"large{n}.npz")
            timed["cell_us_per_cell"] = timed["cell_pass_by_rounds_ms"] * 1e3 / sim.cells.n_cells
            timed["moving_boundary_nodes"] = int(sim.boundary.link_rows())
            timed["serial"] = bool(sim.fluid.serial)
            large[str(n)] = timed
            if n == STAGE_CELLS:
                result["stages"] = timed_cell_stages(
                    sim, steps, args.repeat, folder / f"stages{n}.npz"
                )
        large["grid"] = [sim.fluid.nx, sim.fluid.ny]
        result["large"] = large
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=2000, help="steps per timing round")
    parser.add_argument("--repeat", type=int, default=5, help="timing rounds; the median is kept")
    parser.add_argument(
        "--no-large",
        dest="large",
        action="store_false",
        help="leave out the 512 x 128 channel (ratio_large, cell_us_per_cell)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        nargs="+",
        default=None,
        help="CPU thread counts to compare (default: 1 and all cores)",
    )
    parser.add_argument("--precision", choices=("f32", "f64"), default="f32")
    parser.add_argument(
        "--streaming",
        choices=("auto", "pull", "aa"),
        default="auto",
        help="the lattice's streaming (the scenes' --streaming)",
    )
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
        cmd += ["--precision", args.precision, "--arch", args.arch, "--streaming", args.streaming]
        cmd += [] if args.large else ["--no-large"]
        print(f"timing with {n} thread(s) ...", file=sys.stderr, flush=True)
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            sys.stderr.write(proc.stderr[-4000:])
            print(f"the timing run with {n} thread(s) failed (its errors above)", file=sys.stderr)
            return 1
        runs[n] = json.loads(proc.stdout.strip().splitlines()[-1])

    first = next(iter(runs.values()))
    nx, ny = first["grid"]
    cpu = cpu_model()
    print(
        f"channel scene defaults: grid {nx} x {ny} ({nx * ny} nodes), one cell, "
        f"{first['moving_boundary_nodes']} moving-boundary nodes, {args.precision}, "
        f"backend {first['arch']}, {cpu}, {cores} cores"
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
    if args.large:
        print(f"{'threads':>7} {'cells':>5} {'fluid':>8} {'coupled':>8} {'fluid pass':>10} "
              f"{'per cell':>8}  [µs per step], {LARGE_GRID[0]} x {LARGE_GRID[1]}")  # fmt: skip
        for n, run in runs.items():
            for cells in CELL_COUNTS:
                t = run["large"][str(cells)]
                fluid = run["large"]["1"]["fluid_only_ms"]
                print(
                    f"{n:>7} {cells:>5} {fluid * 1e3:8.1f} {t['coupled_ms'] * 1e3:8.1f} "
                    f"{t['fluid_pass_ms'] * 1e3:10.1f} {t['cell_us_per_cell']:8.1f}"
                )
        print(f"cell pass stage by stage, {STAGE_CELLS} cells, {LARGE_GRID[0]} x {LARGE_GRID[1]} "
              "[µs per step; launch: one empty kernel launch]")  # fmt: skip
        names = [k for k in first["stages"] if k != "cells"]
        print(f"{'threads':>7} " + " ".join(f"{k:>14}" for k in names))
        for n, run in runs.items():
            print(f"{n:>7} " + " ".join(f"{run['stages'][k]:14.1f}" for k in names))
    default = runs[max(runs)]["default"]
    fastest = min(
        ((n, mode) for n in runs for mode in ("default", "other")),
        key=lambda k: runs[k[0]][k[1]]["coupled_ms"],
    )
    best = runs[fastest[0]][fastest[1]]
    summary = {
        "grid": [nx, ny],
        "precision": args.precision,
        "streaming": args.streaming,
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
        "cell_pass_ms": default["cell_pass_ms"],
        "fluid_pass_ms": default["fluid_pass_ms"],
        **(
            {
                "ratio_large": runs[max(runs)]["large"]["1"]["coupled_ms"]
                / runs[max(runs)]["large"]["1"]["fluid_only_ms"],
                "cell_us_per_cell": {
                    str(n): runs[max(runs)]["large"][str(n)]["cell_us_per_cell"]
                    for n in CELL_COUNTS
                },
                "stages": runs[max(runs)]["stages"],
            }
            if args.large
            else {}
        ),
        "runs": {str(n): run for n, run in runs.items()},
        "machine": platform.processor() or platform.machine(),
        "cpu": cpu,
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
