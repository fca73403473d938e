"""Stability maps: where the lattice, the cell integrators and the moving boundary fail, measured and
predicted, on one chart each.

    python scripts/stability_maps.py [--quick] [--out results/stability]

* ``bgk``: a periodic 64 x 64 lattice at uniform velocity u along x, over (tau, u); the predicted
  bound is the von Neumann analysis of the BGK step on the same 64 x 64 modes
  (:mod:`tirbc.fluid.stability`), with the guard's bound (smallest over flow directions) dashed.
* ``integrators``: a red cell alone in still fluid, perturbed from rest, over (Ks, dt) for the
  inertial and the overdamped integrator, at the seed's Av and at Av / 10; the predicted bound is
  the linearised step's limit (:mod:`tirbc.cell.stability`).
* ``moving_boundary``: a rigid cell moved through a periodic box over (tau, membrane speed in nodes
  per step); the predicted bound is :func:`tirbc.simulation.membrane_speed_limit`.

Every point is run with the guards off (``tirbc.probes``). Each map is a PNG and a CSV (one row a
point: its coordinates, measured and predicted stability) in ``--out``. The last line printed is
one JSON object: per map, the points run, how many agree with the prediction, the ones that do not,
and the wall time.
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tirbc.io_utils import (  # noqa: E402
    atomic_save_figure,
    atomic_write_csv,
    ensure_writable_dir,
)

GRIDS = {
    "quick": {
        "bgk_tau": [0.505, 0.52, 0.55, 0.6, 0.8, 1.0, 1.5],
        "bgk_u": [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45],
        "bgk_steps": 2000,
        "curve_tau": [0.502, 0.51, 0.53, 0.56, 0.6, 0.7, 0.8, 1.0, 1.5],
        "ks_factor": [0.25, 1.0, 4.0, 16.0],
        "dt_points": 6,
        "cell_steps": 200,
        "mb_tau": [0.6, 1.0],
        "mb_speed": [0.1, 0.2, 0.3, 0.4, 0.6],
    },
    "full": {
        "bgk_tau": [0.502, 0.505, 0.51, 0.52, 0.55, 0.6, 0.7, 0.8, 1.0, 1.5, 2.0],
        "bgk_u": [round(0.025 * k, 3) for k in range(1, 21)],
        "bgk_steps": 4000,
        "curve_tau": list(np.round(0.5 + np.geomspace(0.001, 1.5, 25), 4)),
        "ks_factor": [0.0625, 0.25, 1.0, 4.0, 16.0, 64.0],
        "dt_points": 10,
        "cell_steps": 400,
        "mb_tau": [0.52, 0.6, 0.8, 1.0, 1.5],
        "mb_speed": [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.7, 1.0],
    },
}
CELL_UNSTABLE_GROWTH = 10.0
"""A cell run counts as unstable when its elastic energy grew by this factor."""


def tally(rows: list[dict], keys: tuple[str, ...]) -> dict:
    wrong = [{k: r[k] for k in keys} for r in rows if r["measured_stable"] != r["predicted_stable"]]
    return {"points": len(rows), "agree": len(rows) - len(wrong), "disagree": wrong}


def scatter(ax, x, y, stable):
    stable = np.asarray(stable, bool)
    x, y = np.asarray(x), np.asarray(y)
    ax.scatter(x[stable], y[stable], marker="o", c="tab:green", s=28, label="ran stably")
    ax.scatter(x[~stable], y[~stable], marker="x", c="tab:red", s=36, label="diverged")


def bgk_map(grid, out: Path) -> dict:
    import matplotlib.pyplot as plt

    from tirbc.fluid.stability import max_stable_speed
    from tirbc.probes import uniform_flow

    nodes = 64
    rows = []
    for tau in grid["bgk_tau"]:
        for u in grid["bgk_u"]:
            run = uniform_flow(tau, (u, 0.0), nodes=nodes, steps=grid["bgk_steps"])
            predicted = is_linearly_stable_along_x(tau, u, nodes)
            rows.append(
                {
                    "tau": tau,
                    "u_lu": u,
                    "measured_stable": run["stable"],
                    "predicted_stable": predicted,
                    "growth": run["growth"],
                    "steps": run["steps"],
                }
            )
            print(f"bgk tau={tau} u={u}: {'stable' if run['stable'] else 'unstable'}", flush=True)
    taus = grid["curve_tau"]
    along_x = [max_stable_speed(t, 0.0, nodes) for t in taus]
    guard = [max_stable_speed(t) for t in taus]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    scatter(
        ax,
        [r["tau"] for r in rows],
        [r["u_lu"] for r in rows],
        [r["measured_stable"] for r in rows],
    )
    ax.plot(taus, along_x, "k-", label="linear bound, flow along x (64² modes)")
    ax.plot(taus, guard, "k--", label="guard: smallest over directions")
    ax.axhline(0.3 / math.sqrt(3), color="0.5", lw=0.8, ls=":", label="Mach 0.3 refusal")
    ax.set_xscale("log")
    ax.set_xlabel("tau")
    ax.set_ylabel("uniform flow speed |u| [lattice units]")
    ax.set_title("BGK D2Q9: periodic 64 x 64 lattice, density perturbation 1e-6")
    ax.legend(fontsize=7, loc="lower right")
    atomic_save_figure(fig, out / "bgk.png", dpi=120)
    plt.close(fig)
    atomic_write_csv(out / "bgk.csv", rows)
    return tally(rows, ("tau", "u_lu"))


def is_linearly_stable_along_x(tau: float, u: float, nodes: int) -> bool:
    from tirbc.fluid.stability import RADIUS_TOLERANCE, amplification_radius

    return amplification_radius(tau, (u, 0.0), nodes) <= 1 + RADIUS_TOLERANCE


def integrator_map(grid, out: Path) -> dict:
    import matplotlib.pyplot as plt

    from tirbc.cell.model import CellModel
    from tirbc.cell.network import cell_network
    from tirbc.cell.params import CellParams, Dynamics, Integrator
    from tirbc.cell.stability import inertial_radius, overdamped_limit, stability_limit
    from tirbc.probes import cell_energy_growth

    base = CellParams()
    av_factors = (1.0, 0.1)

    def params(ks_factor, av_factor):
        return CellParams(
            ks_membrane_paper=base.ks_membrane_paper * ks_factor,
            ks_cytosol_paper=base.ks_cytosol_paper * ks_factor,
            av_membrane_paper=base.av_membrane_paper * av_factor,
            av_cytosol_paper=base.av_cytosol_paper * av_factor,
        )

    rows = []
    fig, axes = plt.subplots(2, 2, figsize=(9.6, 7.2), sharex=True)
    for r, integrator in enumerate((Integrator.INERTIAL, Integrator.OVERDAMPED)):
        for c, av in enumerate(av_factors):
            nets = {k: cell_network(params(k, av)) for k in grid["ks_factor"]}
            limits = {k: stability_limit(n, integrator) for k, n in nets.items()}
            # ends that are not a power of the Ks ratio, so that no point falls exactly on the
            # limit (there the fastest mode is neutral and round-off decides the verdict)
            dts = np.geomspace(
                min(limits.values()) / 3.7, max(limits.values()) * 3.3, grid["dt_points"]
            )
            for k, net in nets.items():
                model = CellModel([net], Dynamics(float(dts[0]), integrator), check_stability=False)
                for dt in dts:
                    growth = cell_energy_growth(model, float(dt), grid["cell_steps"])
                    if integrator is Integrator.OVERDAMPED:
                        predicted = dt <= overdamped_limit(net)
                    else:
                        predicted = inertial_radius(net, float(dt)) <= 1 + 1e-7
                    rows.append(
                        {
                            "integrator": integrator.value,
                            "av_factor": av,
                            "ks_factor": k,
                            "ks_membrane_paper": base.ks_membrane_paper * k,
                            "dt_s": float(dt),
                            "measured_stable": bool(growth < CELL_UNSTABLE_GROWTH),
                            "predicted_stable": bool(predicted),
                            "energy_growth": growth,
                        }
                    )
            print(f"integrators {integrator.value} Av x{av}: done", flush=True)
            ax = axes[r, c]
            mine = [x for x in rows if x["integrator"] == integrator.value and x["av_factor"] == av]
            scatter(
                ax,
                [x["ks_membrane_paper"] for x in mine],
                [x["dt_s"] for x in mine],
                [x["measured_stable"] for x in mine],
            )
            ks = sorted(limits)
            fine = np.geomspace(ks[0], ks[-1], 25)
            curve = [stability_limit(cell_network(params(k, av)), integrator) for k in fine]
            ax.plot(fine * base.ks_membrane_paper, curve, "k-", label="predicted limit")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_title(f"{integrator.value}, Av = {av:g} x seed", fontsize=9)
            if r == 1:
                ax.set_xlabel("membrane Ks [paper units] (cytosol Ks scaled with it)")
            if c == 0:
                ax.set_ylabel("time step dt [s]")
            if r == 0 and c == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Cell integrators: a cell alone in still fluid, perturbed from rest", fontsize=10)
    atomic_save_figure(fig, out / "integrators.png", dpi=120)
    plt.close(fig)
    atomic_write_csv(out / "integrators.csv", rows)
    return tally(rows, ("integrator", "av_factor", "ks_factor", "dt_s"))


def moving_boundary_map(grid, out: Path) -> dict:
    import matplotlib.pyplot as plt

    from tirbc.probes import translated_cell
    from tirbc.simulation import membrane_speed_limit

    rows = []
    for tau in grid["mb_tau"]:
        for v in grid["mb_speed"]:
            run = translated_cell(tau, v)
            rows.append(
                {
                    "tau": tau,
                    "speed_nodes_per_step": v,
                    "measured_stable": run["stable"],
                    "predicted_stable": v <= membrane_speed_limit(tau),
                    "peak_fluid_over_membrane_speed": run["max_speed_ratio"],
                    "steps": run["steps"],
                    "error": run["error"][:160],
                }
            )
            print(
                f"moving boundary tau={tau} v={v}: {'stable' if run['stable'] else 'unstable'}",
                flush=True,
            )
    taus = np.geomspace(0.505, max(2.0, max(grid["mb_tau"])), 20)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    scatter(
        ax,
        [r["tau"] for r in rows],
        [r["speed_nodes_per_step"] for r in rows],
        [r["measured_stable"] for r in rows],
    )
    ax.plot(taus, [membrane_speed_limit(t) for t in taus], "k-", label="predicted: BGK bound / 1.1")
    ax.axhline(1.0, color="0.4", ls="--", lw=0.8, label="one node per step")
    ax.set_xscale("log")
    ax.set_xlabel("tau")
    ax.set_ylabel("membrane speed [nodes per step]")
    ax.set_title("Moving boundary: a rigid cell moved through a periodic box")
    ax.legend(fontsize=7)
    atomic_save_figure(fig, out / "moving_boundary.png", dpi=120)
    plt.close(fig)
    atomic_write_csv(out / "moving_boundary.csv", rows)
    return tally(rows, ("tau", "speed_nodes_per_step"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="coarse grids (a few minutes)")
    parser.add_argument("--out", default="results/stability", help="output folder")
    parser.add_argument(
        "--maps",
        nargs="+",
        default=["bgk", "integrators", "moving_boundary"],
        choices=["bgk", "integrators", "moving_boundary"],
        help="which maps to draw",
    )
    args = parser.parse_args(argv)
    try:
        out = ensure_writable_dir(args.out)
    except ValueError as err:
        parser.error(f"--out={args.out!r}: {err}")
    import matplotlib

    matplotlib.use("Agg")
    from tirbc import runtime

    runtime.init("cpu", "f64")
    grid = GRIDS["quick" if args.quick else "full"]
    makers = {"bgk": bgk_map, "integrators": integrator_map, "moving_boundary": moving_boundary_map}
    result = {"grid": "quick" if args.quick else "full", "out": str(out), "maps": {}}
    for name in args.maps:
        start = time.perf_counter()
        summary = makers[name](grid, out)
        summary["wall_s"] = round(time.perf_counter() - start, 1)
        summary["png"] = str(out / f"{name}.png")
        result["maps"][name] = summary
        print(f"{name}: {summary['agree']} of {summary['points']} points as predicted", flush=True)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
