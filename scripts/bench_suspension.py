"""Time the suspension scene's coupled step, and its cell pass stage by stage.

    python scripts/bench_suspension.py [--cells 128] [--width-um 60] [--haematocrit 0.3]
                                       [--warm 3000] [--steps 300] [--repeat 3] [--threads 2]

Builds ``scenes/suspension.py`` at its defaults but for the three flags above (f64, 12 nodes per
diameter), steps ``--warm`` steps from the start so that the cells are in contact and the link
list is that of a running suspension (a packed start's cells stay at their start size: no growth
events are taken), then times, each the median of ``--repeat`` rounds of ``--steps`` steps from
the same saved state:

* ``step_us``: ``Simulation.step()``, the fused step the scene runs;
* ``stages``: the same step with the cell pass run stage by stage (``tirbc.stages``: force terms,
  fluid to cells, cell model, prepare, classify, observers), µs per step of each, with the fluid
  pass and the cost of one empty kernel launch (each stage is a launch of its own here).

The last line printed is one JSON object.
"""

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from tirbc.cpu import cpu_model  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=128)
    parser.add_argument("--width-um", type=float, default=60.0)
    parser.add_argument("--haematocrit", type=float, default=0.3)
    parser.add_argument("--warm", type=int, default=3000, help="steps before the timing")
    parser.add_argument("--steps", type=int, default=300, help="steps a round")
    parser.add_argument("--repeat", type=int, default=3, help="rounds")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    args = parser.parse_args(argv)
    for name in ("warm", "steps", "repeat"):
        if getattr(args, name) < 1:
            parser.error(f"--{name}={getattr(args, name)}: must be at least 1")

    from tirbc import checkpoint, runtime
    from tirbc.scenes.params import SceneInputError
    from tirbc.scenes.suspension import Suspension

    values = {p.name: p.default for p in Suspension.PARAMS}
    values.update(cells=args.cells, width_um=args.width_um, haematocrit=args.haematocrit)
    try:
        plan = Suspension.plan(values)
        values, networks = Suspension.preflight(values, plan)
    except SceneInputError as err:
        print(f"bench_suspension: {err}", file=sys.stderr)
        return 2
    info = runtime.init(threads=args.threads, precision=values["precision"])
    import taichi as ti
    from bench_coupled import per_step_ms, timed_cell_stages

    scene = Suspension(values, plan, networks)
    sim = scene.sim
    started = time.perf_counter()
    sim.step(args.warm)
    ti.sync()
    sim.check_health()
    warm_s = time.perf_counter() - started
    with tempfile.TemporaryDirectory(prefix="tirbc-bench-") as folder:
        snapshot = Path(folder) / "state.npz"
        checkpoint.save(snapshot, sim)
        step_ms = per_step_ms(
            lambda: sim.step(), args.steps, args.repeat, lambda: checkpoint.load(snapshot, sim)
        )
        stages = timed_cell_stages(sim, args.steps, args.repeat, Path(folder) / "stages.npz")
    sim.check_health()
    result = {
        "cells": args.cells,
        "width_um": args.width_um,
        "haematocrit": args.haematocrit,
        "lattice": [sim.fluid.nx, sim.fluid.ny],
        "link_rows": sim.boundary.link_rows(),
        "threads": info.threads or os.cpu_count(),
        "precision": values["precision"],
        "warm_steps": args.warm,
        "warm_s": warm_s,
        "step_us": step_ms * 1e3,
        "stages": stages,
        "machine": platform.processor() or platform.machine(),
        "cpu": cpu_model(),
    }
    for key, value in stages.items():
        print(f"{key:>16} {value:10.1f}")
    print(f"{'fused step':>16} {step_ms * 1e3:10.1f} µs ({sim.fluid.nx} x {sim.fluid.ny} nodes)")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
