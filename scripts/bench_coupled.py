"""Time one coupled step (fluid + one red cell) against the fluid alone on the same grid.

The grid is the channel scene's: a 9.3 µm channel at dx = 0.25 µm (37 nodes across, walls at the
bottom and top), 120 nodes (30 µm, about four cell diameters) long and periodic, driven by a body
force, one cell on the centreline. The stages are timed as separately launched kernels (each call
then pays its own launch), the coupled step as it runs (two kernels a step):

* fluid only: FluidSolver.step() of a solver with no cell;
* fluid + membrane links: the coupled fluid kernel (bulk, moving-boundary and fixed boundary nodes);
* membrane links: the moving-boundary nodes alone (a kernel of their own, for the split);
* geometry + refill: classification, link fractions q, link list, refill of uncovered nodes (the
  refill touches a node every few steps and is not timed apart);
* cell: forces and integration of the cell model.

Usage: python scripts/bench_coupled.py [--steps N] [--precision f32|f64] [--threads N]
The last line printed is one JSON object.
"""

import argparse
import json
import platform
import sys
import time

import numpy as np

from tirbc import runtime

CHANNEL_WIDTH_M = 9.3e-6
DX_M = 0.25e-6
LENGTH_NODES = 120


def build():
    from tirbc.cell.model import CellModel
    from tirbc.cell.network import Placement
    from tirbc.cell.params import CellParams, Dynamics, scaled_for_similarity
    from tirbc.coupling import CouplingConfig
    from tirbc.fluid.boundaries import Axis, Periodic, Side, Wall
    from tirbc.fluid.config import FluidConfig
    from tirbc.fluid.solver import FluidSolver
    from tirbc.simulation import Simulation
    from tirbc.units import nu_from_tau, similar_flow

    ny = int(round(CHANNEL_WIDTH_M / DX_M))
    tau = 0.8
    flow = similar_flow(CHANNEL_WIDTH_M, 1e-3, ny, velocity_lu=0.02, tau=tau)
    g = 8.0 * nu_from_tau(tau) * 0.03 / ny**2
    config = FluidConfig(
        nx=LENGTH_NODES,
        ny=ny,
        tau=tau,
        boundaries=(Periodic(Axis.X), Wall(Side.BOTTOM), Wall(Side.TOP)),
        body_force=(g, 0.0),
    )
    params = scaled_for_similarity(CellParams(), flow.similarity)
    cells = CellModel.from_cells(
        params,
        [Placement(center_m=(30 * DX_M, (ny - 1) / 2 * DX_M))],
        Dynamics(dt_s=flow.units.dt_s),
    )
    sim = Simulation(FluidSolver(config), cells, flow.units, CouplingConfig())
    plain = FluidSolver(config)
    return sim, plain


def timed(fn, steps: int, sync) -> float:
    """Mean wall time of fn() over ``steps`` calls after one warm-up call [ms]."""
    fn()
    sync()
    t = time.perf_counter()
    for _ in range(steps):
        fn()
    sync()
    return (time.perf_counter() - t) / steps * 1e3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="steps per timing (default 500)")
    parser.add_argument("--precision", choices=("f32", "f64"), default="f64")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    parser.add_argument("--repeat", type=int, default=3, help="timing rounds; the best is kept")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1:
        parser.error("--steps and --repeat must be >= 1")
    info = runtime.init(arch="cpu", precision=args.precision, threads=args.threads)
    import taichi as ti

    sim, plain = build()
    sim.step(10)
    plain.step(10)
    boundary, fluid, cells = sim.boundary, sim.fluid, sim.cells

    from tirbc.fluid.rasterize import MOVING_BOUNDARY

    @ti.kernel
    def membrane_links(src: ti.template(), dst: ti.template()):
        for x, y in fluid.flag:
            if fluid.flag[x, y] == MOVING_BOUNDARY:
                boundary._moving_node(src, dst, x, y)

    def fluid_stage():
        src, dst = fluid.buffers()
        boundary.fluid_step(src, dst)

    def membrane_stage():
        src, dst = fluid.buffers()
        membrane_links(src, dst)

    def geometry_stage():
        boundary.update_count += 1
        boundary._update(fluid.f[fluid.cur], boundary.parity, boundary.update_count, False)
        boundary.flip()

    stages = {
        "fluid_only_ms": lambda: plain.step(),
        "coupled_ms": lambda: sim.step(),
        "fluid_and_membrane_links_ms": fluid_stage,
        "membrane_links_ms": membrane_stage,
        "geometry_and_refill_ms": geometry_stage,
        "cell_ms": lambda: cells._step_kernel(),
    }
    best = {name: float("inf") for name in stages}
    for _ in range(args.repeat):
        for name, fn in stages.items():
            best[name] = min(best[name], timed(fn, args.steps, ti.sync))
    ratio = best["coupled_ms"] / best["fluid_only_ms"]
    print(f"grid {fluid.nx} x {fluid.ny}, one cell, {args.precision}, backend {info.arch}")
    for name, value in best.items():
        print(f"  {name:30s} {value * 1e3:8.1f} µs")
    print(f"  coupled / fluid only           {ratio:8.2f}")
    refilled = sim.coupling_stats()["nodes_refilled"] / max(sim.steps, 1)
    print(
        f"  moving-boundary nodes {boundary.link_rows()}, nodes per cell region "
        f"{np.prod(boundary.window)} at most, {refilled:.2f} nodes refilled per step"
    )
    result = {
        **{k: round(v, 4) for k, v in best.items()},
        "ratio": round(ratio, 3),
        "grid": [fluid.nx, fluid.ny],
        "precision": args.precision,
        "threads": args.threads,
        "steps": args.steps,
        "machine": platform.processor() or platform.machine(),
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
