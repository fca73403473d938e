"""Speed against accuracy: each observable's error against a converged reference, and the wall time
it took, over a grid of numerical settings; error-against-time charts with the Pareto front.

    python scripts/study.py [--quick] [--out results/study] [--workers 2]

Observables and their references:

* impact ``1 - E_min`` (the cell's largest loss of area on the wall), channel ``DI - DI_rest`` at
  1.5 mm/s (the flow-induced part of the deformation index), detachment ``u_p,max``: each against
  a reference run of the scene at 16 nodes per cell diameter, model Reynolds number 0.1, f64;
* Poiseuille flow between half-way walls: the L2 error of the velocity profile against the exact
  parabola (``tirbc.fluid.cases``);
* the Schaefer-Turek 2D-1 cylinder: c_D against the benchmark's 5.57-5.59 (midpoint 5.58).

Settings varied one at a time about each scene's defaults: resolution (nodes per cell diameter),
model Reynolds number (the similarity factor: a higher Re means a larger lattice velocity and
fewer steps), tau, precision, coupling force model, refill, cell integrator and cell substeps
(the cell's time step); for the fluid cases width, tau, precision, cylinder resolution, inlet
velocity and wall interpolation. A setting a scene refuses (bad input, exit 2) is listed as
refused with the reason.

The chosen settings of an observable are the cheapest measured ones within its accuracy target
(TARGETS), cheapest by node updates (nodes x steps, the work, which repeats exactly; the wall time,
which two runs sharing two cores make noisy, breaks ties). The wall time charted is the stepping
time with the first stretch's kernel compilation taken out (``stepping_without_compile_s``). Before choosing, the cheapest value of
each work axis (resolution, Re, tau) within half the target is combined into one candidate, which
is run too. Each scene run is a subprocess on one thread, ``--workers``
at a time (the study's own wall time is spent mostly there); runs already finished in ``--out``
are reused, so an interrupted study resumes.

Writes ``study.csv`` (one row per run), ``study.png`` (one panel per observable) and
``study.json``; the last line printed is one JSON object with, per observable, the chosen
settings, their error and their wall time.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tirbc.batch import Case, case_dir, is_done, read_summary, run_case  # noqa: E402
from tirbc.io_utils import (  # noqa: E402
    atomic_save_figure,
    atomic_write_csv,
    atomic_write_text,
    ensure_writable_dir,
)
from tirbc.study import choose, combined_candidate, pareto  # noqa: E402

TARGETS = {
    "impact_E_min": 0.2,
    "channel_DI": 0.05,
    "detachment_u_p_max": 0.02,
    "poiseuille": 0.01,
    "cylinder_c_D": 0.02,
}
"""Accuracy target of each observable: the relative error its chosen settings must stay within
(for the impact and the channel, relative to the flow-induced change, 1 - E_min and DI - DI_rest).
The impact's is wide because its own reference is uncertain: 1 - E_min of the two finest runs
differ by 16% (docs/accuracy.md)."""


CYLINDER_CD = 5.58
"""Schaefer & Turek (1996) 2D-1: c_D lies in 5.57-5.59 (shared/reference/schafer_turek_2d1.csv)."""

CHANNEL_AXES = {
    "resolution": 31.0,
    "axes": {
        "quick": {"resolution": [20.0, 25.0], "reynolds": [0.4], "tau": [1.5]},
        "full": {
            "resolution": [20.0, 25.0, 36.0],
            "reynolds": [0.1, 0.4, 0.8],
            "tau": [0.8, 1.5, 2.0],
        },
    },
    "references": {"quick": [(40.0, 0.1)], "full": [(40.0, 0.1), (48.0, 0.05)]},
}
"""Base resolution, axes and references of the two scenes in the 9.3 µm channel."""

SCENE_STUDIES = {
    "impact_E_min": {
        "scene": "impact",
        "base": {},
        "summary_key": "E_min",
        "resolution": 12.0,
        "axes": {
            "quick": {"resolution": [8.0, 10.0], "reynolds": [0.4, 0.8], "tau": [0.8, 1.5]},
            "full": {
                "resolution": [8.0, 10.0, 14.0],
                "reynolds": [0.1, 0.4, 0.8],
                "tau": [0.7, 0.8, 1.5, 2.0],
            },
        },
        # the last is the reference; those before it say how converged it is
        "references": {
            "quick": [(16.0, 0.1), (20.0, 0.05)],
            "full": [(16.0, 0.1), (20.0, 0.05), (24.0, 0.05)],
        },
    },
    "channel_DI": {
        "scene": "channel",
        # the channel's reference-density follow when the study first ran: at once
        "base": {"velocity_um_s": 1500.0, "reference_travel": 0.0},
        "summary_key": "deformation_index",
        **CHANNEL_AXES,
    },
    "detachment_u_p_max": {
        "scene": "detachment",
        "base": {"bond_stiffness": 4.214e-5},  # the scene's k_b when the study first ran
        "summary_key": "u_p_max_um_s",
        **CHANNEL_AXES,
    },
}
"""Per scene: the summary key of the observable, the base resolution, its axes beyond
COMMON_AXES, and the reference runs (resolution, Re) in f64 at the other base settings."""

COMMON_AXES = {
    "precision": ["f32"],
    "coupling": ["drag"],
    "refill": ["equilibrium"],
    "integrator": ["inertial"],
    "cell_substeps": [2],
}
DEFAULTS = {
    "reynolds": 0.2,
    "tau": 1.0,
    "precision": "f64",
    "coupling": "momentum_exchange",
    "refill": "extrapolation",
    "integrator": "overdamped",
    "cell_substeps": 1,
}
"""The base the study varies about, with each scene's base resolution: the scenes' defaults when
the study was first run. Its choice then became the defaults (impact tau 1.5, channel and
detachment 20 nodes per diameter); varying about the same base keeps the study's runs, and its
result, the same when it is run again."""


FLUID = {
    "quick": {
        "poiseuille": [(ny, tau) for ny in (8, 16, 32) for tau in (0.6, 0.8, 1.0, 1.5)],
        "cylinder": [(10, 0.05, "quadratic"), (10, 0.05, "linear"), (10, 0.025, "quadratic")]
        + [(20, 0.05, "quadratic")],
        "cylinder_f32": [(10, 0.05, "quadratic")],
    },
    "full": {
        "poiseuille": [(ny, tau) for ny in (8, 16, 32, 64) for tau in (0.55, 0.6, 0.8, 1.0, 1.5)],
        "cylinder": [
            (d, u, i) for d in (10, 20, 30) for u in (0.05, 0.025) for i in ("quadratic", "linear")
        ],
        "cylinder_f32": [(10, 0.05, "quadratic"), (20, 0.05, "quadratic")],
    },
}


# ---------------------------------------------------------------------------------- fluid runs
def poiseuille(ny: int, tau: float, peak: float = 0.05) -> dict:
    """Body-force Poiseuille flow between half-way walls ny apart, run for 20 viscous times
    ny^2 / nu (the slowest mode has decayed by exp(-20 pi^2)): L2 error against the parabola."""
    from tirbc.fluid.boundaries import Periodic, Side, Wall
    from tirbc.fluid.config import FluidConfig
    from tirbc.fluid.solver import FluidSolver
    from tirbc.units import nu_from_tau

    nu = nu_from_tau(tau)
    force = 8.0 * nu * peak / ny**2
    solver = FluidSolver(
        FluidConfig(
            nx=3,
            ny=ny,
            tau=tau,
            boundaries=(Periodic("x"), Wall(Side.BOTTOM), Wall(Side.TOP)),
            body_force=(force, 0.0),
        )
    )
    steps = int(math.ceil(20 * ny**2 / nu))
    start = time.perf_counter()
    solver.step(steps)
    solver.check_health()
    s = np.arange(ny) + 0.5
    exact = force / (2 * nu) * s * (ny - s)
    u = solver.velocity()[1, :, 0]
    error = float(np.sqrt(np.sum((u - exact) ** 2) / np.sum(exact**2)))
    return {"error": error, "wall_s": time.perf_counter() - start, "node_updates": 3 * ny * steps}


def fluid_worker(precision: str, grid: str) -> list[dict]:
    from tirbc import runtime
    from tirbc.fluid.boundaries import Interpolation
    from tirbc.fluid.cases import cylinder_2d1

    runtime.init("cpu", precision, threads=1)
    rows = []
    for ny, tau in FLUID[grid]["poiseuille"]:
        r = poiseuille(ny, tau)
        rows.append(
            {
                "observable": "poiseuille",
                "setting": f"ny={ny} tau={tau} {precision}",
                "params": {"ny": ny, "tau": tau, "precision": precision},
                "value": r["error"],
                "error": r["error"],
                "wall_s": r["wall_s"],
                "node_updates": r["node_updates"],
                "status": "ok",
            }
        )
    cases = FLUID[grid]["cylinder"] if precision == "f64" else FLUID[grid]["cylinder_f32"]
    for d, u, interp in cases:
        start = time.perf_counter()
        r = cylinder_2d1(diameter=d, u_mean=u, interpolation=Interpolation(interp))
        nx, ny = r["grid"]
        rows.append(
            {
                "observable": "cylinder_c_D",
                "setting": f"D={d} u={u} {interp} {precision}",
                "params": {
                    "diameter": d,
                    "u_mean": u,
                    "interpolation": interp,
                    "precision": precision,
                },
                "value": r["cd"],
                "error": abs(r["cd"] - CYLINDER_CD) / CYLINDER_CD,
                "wall_s": time.perf_counter() - start,
                "node_updates": nx * ny * r["steps"],
                "status": "ok",
            }
        )
    return rows


def run_fluid(precision: str, grid: str, out: Path) -> list[dict]:
    """The fluid cases of one precision in a subprocess (Taichi fixes the precision at start);
    reused from ``out`` when done before."""
    path = out / f"fluid_{precision}.json"
    if path.exists():
        return json.loads(path.read_text())
    cmd = [sys.executable, __file__, "--fluid-worker", precision, "--grid", grid]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"fluid study ({precision}) failed: {proc.stderr[-1500:]}")
    rows = json.loads(proc.stdout.strip().splitlines()[-1])
    atomic_write_text(path, json.dumps(rows))
    return rows


# ---------------------------------------------------------------------------------- scene runs
def rest_deformation_index() -> float:
    """DI of the channel's cell at rest (diameter across the flow)."""
    from tirbc.cell.network import cell_network
    from tirbc.cell.observables import deformation_index
    from tirbc.cell.params import CellParams

    net = cell_network(CellParams(), (0.0, 0.0), 0.5 * math.pi)
    return deformation_index(net.positions_m[: net.n_membrane])


def scene_case(study: dict, settings: dict) -> Case:
    return Case(study["scene"], {**study["base"], **settings, "threads": 1})


def scene_defaults(study: dict) -> dict:
    return {**DEFAULTS, "resolution": study["resolution"]}


def label(settings: dict, defaults: dict) -> str:
    changed = {k: v for k, v in settings.items() if defaults.get(k) != v}
    return "defaults" if not changed else " ".join(f"{k}={v}" for k, v in changed.items())


def scene_value(name: str, summary: dict, di_rest: float) -> float | None:
    value = summary.get(SCENE_STUDIES[name]["summary_key"])
    if value is None:
        return None
    if name == "impact_E_min":
        return 1.0 - value
    if name == "channel_DI":
        return value - di_rest
    return value


def run_all(jobs, workers: int) -> dict:
    """Run (key, callable) jobs ``workers`` at a time; returns key -> result."""
    results = {}
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(fn): key for key, fn in jobs}
        for k, future in enumerate(as_completed(futures), 1):
            key = futures[future]
            results[key] = future.result()
            print(f"[{k}/{len(jobs)}] {key}", file=sys.stderr, flush=True)
    return results


def run_and_keep(root: Path, case: Case) -> dict:
    """Run a case and keep what run_case says of it (exit code, the message of a refusal) in
    its folder as run.json."""
    result = run_case(str(root), case)
    atomic_write_text(case_dir(root, case) / "run.json", json.dumps(result, default=str))
    return result


def scene_jobs(cases: dict, out: Path):
    jobs = []
    for key, case in cases.items():
        if is_done(out / "runs", case) or (case_dir(out / "runs", case) / "run.json").exists():
            continue
        jobs.append((key, lambda case=case: run_and_keep(out / "runs", case)))
    return jobs


def scene_row(name: str, settings: dict, case: Case, out: Path, di_rest: float) -> dict:
    defaults = scene_defaults(SCENE_STUDIES[name])
    try:
        summary = json.loads((case_dir(out / "runs", case) / "run.json").read_text())
    except (OSError, ValueError):
        summary = read_summary(out / "runs", case) or {}
    status = summary.get("status", "failed")
    config = {}
    try:
        config = json.loads((case_dir(out / "runs", case) / "config.json").read_text())
    except (OSError, ValueError):
        pass
    derived = config.get("derived", {})
    nodes = derived["nx"] * derived["ny"] if "nx" in derived else None
    steps = summary.get("steps")
    message = summary.get("message", "")
    if summary.get("exit_code") == 2:
        status = "refused"  # bad input for this scene: the message says why
    return {
        "observable": name,
        "setting": label(settings, defaults),
        "params": settings,
        "value": scene_value(name, summary, di_rest)
        if status in ("settled", "max_steps")
        else None,
        "error": None,
        # stepping only: start-up and the first stretch's kernel compilation left out
        "wall_s": summary.get("stepping_without_compile_s") or summary.get("stepping_s"),
        "node_updates": nodes * steps if nodes and steps else None,
        "status": status,
        "message": message[:300],
    }


def chart(rows: list[dict], chosen: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    names = list(TARGETS)
    fig, axes = plt.subplots(2, 3, figsize=(13.5, 8.2))
    for ax, name in zip(axes.ravel(), names, strict=False):
        mine = [
            r for r in rows
            if r["observable"] == name and r["error"] is not None and r["setting"] != "reference"
        ]  # fmt: skip
        ref = [r for r in rows if r["observable"] == name and r["setting"] == "reference"]
        if not mine:
            ax.set_visible(False)
            continue
        floor = 1e-6
        x = [r["wall_s"] for r in mine]
        y = [max(r["error"], floor) for r in mine]
        ax.scatter(x, y, s=22, c="tab:blue", zorder=3)
        for r, xi, yi in zip(mine, x, y, strict=True):
            ax.annotate(
                r["setting"], (xi, yi), fontsize=6, xytext=(3, 2), textcoords="offset points"
            )
        front = pareto(mine)
        ax.plot(
            [r["wall_s"] for r in front],
            [max(r["error"], floor) for r in front],
            "k-",
            lw=1,
            label="Pareto front",
        )
        ax.axhline(
            TARGETS[name], color="tab:red", ls="--", lw=0.8, label=f"target {TARGETS[name]:g}"
        )
        pick = chosen.get(name)
        if pick:
            ax.scatter(
                [pick["wall_s"]],
                [max(pick["error"], floor)],
                marker="*",
                s=180,
                c="tab:orange",
                zorder=4,
                label="chosen",
            )
        if ref and ref[0]["wall_s"]:
            ax.axvline(ref[0]["wall_s"], color="0.5", ls=":", lw=0.8, label="reference run")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("wall time of the stepping [s] (one thread)")
        ax.set_ylabel("relative error")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=6)
    axes.ravel()[-1].set_visible(False)
    fig.suptitle("Speed against accuracy (2-core machine, one run per thread)", fontsize=10)
    fig.tight_layout()
    atomic_save_figure(fig, out / "study.png", dpi=110)
    plt.close(fig)


def write_rows(path: Path, rows: list[dict]) -> None:
    keys = [
        "observable",
        "setting",
        "status",
        "value",
        "error",
        "wall_s",
        "node_updates",
        "params",
        "message",
    ]
    flat = [{**r, "params": json.dumps(r["params"], sort_keys=True)} for r in rows]
    atomic_write_csv(path, flat, keys)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--quick", action="store_true", help="the coarse grid (under 20 minutes on 2 cores)"
    )
    parser.add_argument(
        "--out", default="results/study", help="output folder (reused runs are kept here)"
    )
    parser.add_argument("--workers", type=int, default=2, help="runs at a time (one thread each)")
    parser.add_argument("--fluid-worker", choices=["f32", "f64"], help=argparse.SUPPRESS)
    parser.add_argument("--grid", choices=["quick", "full"], default="full", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.fluid_worker:
        print(json.dumps(fluid_worker(args.fluid_worker, args.grid)))
        return 0
    if args.workers < 1:
        parser.error(f"--workers={args.workers}: must be >= 1")
    try:
        out = ensure_writable_dir(args.out)
    except ValueError as err:
        parser.error(f"--out={args.out!r}: {err}")
    grid = "quick" if args.quick else "full"
    started = time.perf_counter()
    di_rest = rest_deformation_index()

    plan = {}  # (observable, label) -> (settings, case, role: "variant", "reference", "check")
    for name, study in SCENE_STUDIES.items():
        defaults = scene_defaults(study)
        variants = [dict(defaults)]
        for axis, values in {**study["axes"][grid], **COMMON_AXES}.items():
            variants += [{**defaults, axis: v} for v in values]
        for settings in variants:
            plan[(name, label(settings, defaults))] = (
                settings,
                scene_case(study, settings),
                "variant",
            )
        references = study["references"][grid]
        for k, (resolution, re) in enumerate(references):
            ref = {**defaults, "resolution": resolution, "reynolds": re}
            role = "reference" if k == len(references) - 1 else "check"
            tag = "reference" if role == "reference" else f"reference check {label(ref, defaults)}"
            plan[(name, tag)] = (ref, scene_case(study, ref), role)

    # the longest runs first, so that the pool ends together
    order = sorted(plan, key=lambda k: -(plan[k][0]["resolution"] ** 4 / plan[k][0]["reynolds"]))
    cases = {f"{k[0]}: {k[1]}": plan[k][1] for k in order}
    jobs = [(f"fluid {p}", lambda p=p: run_fluid(p, grid, out)) for p in ("f64", "f32")]
    results = run_all(jobs[:1] + scene_jobs(cases, out) + jobs[1:], args.workers)
    fluid_rows = results.get("fluid f64") or run_fluid("f64", grid, out)
    fluid_rows = fluid_rows + (results.get("fluid f32") or run_fluid("f32", grid, out))

    rows = []
    for (name, tag), (settings, case, role) in plan.items():
        row = scene_row(name, settings, case, out, di_rest)
        row["reference"] = role != "variant"
        if role != "variant":
            row["setting"] = tag
        rows.append(row)
    for name in SCENE_STUDIES:
        ref = next(r for r in rows if r["observable"] == name and r["setting"] == "reference")
        if ref["value"] is None:
            raise RuntimeError(f"{name}: the reference run did not finish: {ref['message']}")
        for r in rows:
            if r["observable"] == name and r["value"] is not None:
                r["error"] = abs(r["value"] - ref["value"]) / abs(ref["value"])

    # the combined candidate of each scene observable, then the choice
    extra = {}
    for name, study in SCENE_STUDIES.items():
        mine = [r for r in rows if r["observable"] == name]
        settings = combined_candidate(mine, TARGETS[name], scene_defaults(study))
        if label(settings, scene_defaults(study)) not in {r["setting"] for r in mine}:
            extra[name] = (settings, scene_case(study, settings))
    if extra:
        run_all(scene_jobs({f"{n}: combined": c for n, (s, c) in extra.items()}, out), args.workers)
        for name, (settings, case) in extra.items():
            row = scene_row(name, settings, case, out, di_rest)
            row["setting"] = "combined: " + row["setting"]
            ref = next(r for r in rows if r["observable"] == name and r["setting"] == "reference")
            if row["value"] is not None:
                row["error"] = abs(row["value"] - ref["value"]) / abs(ref["value"])
            row["reference"] = False
            rows.append(row)
    for r in fluid_rows:
        r["reference"] = False
    rows += fluid_rows

    chosen = {
        name: choose([r for r in rows if r["observable"] == name], t) for name, t in TARGETS.items()
    }
    write_rows(out / "study.csv", rows)
    chart(rows, chosen, out)
    result = {
        "grid": grid,
        "wall_s": round(time.perf_counter() - started, 1),
        "di_rest": di_rest,
        "observables": {
            name: (
                {
                    "settings": pick["params"],
                    "setting": pick["setting"],
                    "error": pick["error"],
                    "wall_s": pick["wall_s"],
                    "node_updates": pick["node_updates"],
                    "target": TARGETS[name],
                }
                if pick
                else {
                    "settings": None,
                    "target": TARGETS[name],
                    "note": "no measured setting within the target",
                }
            )
            for name, pick in chosen.items()
        },
    }
    atomic_write_text(
        out / "study.json", json.dumps({**result, "rows": rows}, indent=1, default=str)
    )
    print(json.dumps(result, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
