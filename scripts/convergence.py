"""How much of a scene's observables is the lattice: the scene at three resolutions (its own,
1.5 and 2 times finer), at a second tau and at a quarter of its Reynolds number, run through the
sweep runner (resumable, ``--workers``); Richardson extrapolation in the node spacing, the observed
order and the default's error against the extrapolated value (tirbc/convergence.py).

    python scripts/convergence.py channel --workers 2
    python scripts/convergence.py impact --set model=network --out results/convergence_network
    python scripts/convergence.py detachment --record   # keep the result for scenes' summaries
    python scripts/convergence.py suspension --seeds 1,2,3 --workers 2   # each case at 3 seeds
    python scripts/convergence.py detachment --offsets 0,0.25,0.5,0.75 --workers 2
    python scripts/convergence.py impact --set model=red-cell   # the realistic cell's shape

``--factors 1,2,3`` runs the resolutions at 1, 2 and 3 times the base instead of 1, 1.5 and 2;
fractions are taken as written (``--resolution 60 --factors 1,7/6,4/3``: 60, 70 and 80 nodes).

Writes <out>/convergence.json and <out>/convergence.png; the runs are in <out>/runs/. The last line
printed is one JSON object: scene, observables (each with values, extrapolated, order,
default_error, basis and the tau and Reynolds changes) and runs. ``--record`` stores the errors in
tirbc/scenes/numerical_error.json (or the file the variable TIRBC_NUMERICAL_ERROR_TABLE names), in
place of the scene's study at the same settings and beside its studies at others, from which a
run at exactly these settings reports
``numerical_error`` in its summary. ``--seeds`` (scenes with a random start: the suspension) runs
every case at each seed and studies the means, with each mean's standard error and one run's
scatter over the seeds (tirbc/convergence.py); ``--offsets`` (the detachment, whose adhered cell
stays where it was put) does the same over the cell's shift against the lattice, in fractions of
a node. Exit code 0 when every run gave its observables, 3
when some did not (their values are null), 1 when a run failed.
"""

import argparse
import json
import os
import shlex
import sys
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.batch import Case, case_dir, parse_value, run_sweep, scene_defaults  # noqa: E402
from tirbc.convergence import (  # noqa: E402
    STUDIES,
    TABLE,
    TABLE_VARIABLE,
    cases,
    read_table,
    report,
    table_entry,
    with_entry,
)
from tirbc.io_utils import atomic_save_figure, atomic_write_text, ensure_writable_dir  # noqa: E402
from tirbc.scenes.params import RUN_CONTROLS, SceneInputError  # noqa: E402
from tirbc.scenes.registry import scene_class  # noqa: E402

FAILED = ("failed", "diverged", "interrupted", "window_closed")


def _settings(scene: str, pairs) -> dict:
    fixed = {}
    for text in pairs:
        name, sep, value = text.partition("=")
        if not sep or not name:
            raise SystemExit(f"convergence: error: --set {text!r}: expected name=value")
        fixed[name.replace("-", "_")] = parse_value(value)
    for name in ("resolution", "tau", "reynolds"):
        if name in fixed:
            raise SystemExit(f"convergence: error: --set {name}: the study varies it itself")
    try:
        spec = scene_class(scene).Spec.of({**scene_defaults(scene), **fixed})
    except (SceneInputError, TypeError) as err:
        raise SystemExit(f"convergence: error: --set: {err}") from None
    return fixed, spec


STARTS = {
    # flag -> (parameter, type, example, what a value is, its range, test of the range)
    "--seeds": ("seed", int, "1,2,3", "integers", "seeds >= 0", lambda x: x >= 0),
    "--offsets": ("offset_nodes", float, "0,0.25,0.5,0.75", "numbers", "shifts in [0, 1) nodes",
                  lambda x: 0 <= x < 1),
}  # fmt: skip
"""The flags that run every case at several starts: the random seed (the suspension), the cell's
sub-node shift along the wall (the detachment)."""


def _start_flag(parameter: str) -> str:
    """The flag (``--seeds``, ``--offsets``) that gives the values of ``parameter``."""
    return next(flag for flag, (name, *_) in STARTS.items() if name == parameter)


def _starts(study, flag: str, text: str | None, fixed: dict) -> list | None:
    """The values of ``--seeds`` ("1,2,3") or ``--offsets`` ("0,0.5"): at least two, distinct,
    in range, for a scene whose study varies that parameter."""
    if text is None:
        return None
    parameter, kind, example, what, allowed, ok = STARTS[flag]
    _starts_allowed(study, parameter, flag, fixed)
    try:
        values = [kind(v) for v in text.split(",")]
    except ValueError:
        raise SystemExit(
            f"convergence: error: {flag}={text!r}: expected {what}, {example}"
        ) from None
    if len(values) < 2 or len(set(values)) != len(values) or not all(map(ok, values)):
        raise SystemExit(
            f"convergence: error: {flag}={text!r}: give two or more distinct {allowed}"
        )
    return values


def _starts_allowed(study, parameter: str, flag: str, fixed: dict) -> None:
    """Refuse ``flag`` where the scene's study does not vary ``parameter``, or where ``--set``
    fixes it too."""
    if study.scatter != parameter or parameter not in scene_defaults(study.scene):
        raise SystemExit(
            f"convergence: error: {flag}: the {study.scene} scene's study does not vary "
            f"{parameter} (its runs differ by {study.scatter})"
        )
    if parameter in fixed:
        raise SystemExit(
            f"convergence: error: --set {parameter} with {flag}: give the values in {flag}"
        )


def _factors(text: str | None) -> tuple | None:
    """The resolutions of ``--factors`` ("1,2,3", or fractions such as "1,7/6,4/3"): three,
    increasing, the first 1 (the base)."""
    if text is None:
        return None
    try:
        factors = tuple(float(Fraction(v.strip())) for v in text.split(","))
    except (ValueError, ZeroDivisionError):
        raise SystemExit(
            f"convergence: error: --factors={text!r}: expected numbers or fractions, 1,2,3 or "
            "1,7/6,4/3"
        ) from None
    if len(factors) != 3 or factors[0] != 1.0 or not factors[0] < factors[1] < factors[2]:
        raise SystemExit(
            f"convergence: error: --factors={text!r}: give three increasing factors, the first 1 "
            "(the base resolution)"
        )
    return factors


def ran_with(root: Path, case: Case) -> dict:
    """The settings the default run ran at (its config.json, with what its preflight chose, such
    as --cell-substeps), less the run controls: what a run must match to report the errors."""
    config = json.loads((case_dir(root, case) / "config.json").read_text())
    values = {**config["parameters"], **config["numerics"]}
    return {k: v for k, v in values.items() if k not in RUN_CONTROLS}


def chart(result: dict, path: Path) -> None:
    """Each observable against the node spacing 1/N: the three resolutions, the extrapolation at
    0, and the runs at the other tau and Reynolds number at the default resolution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obs = result["observables"]
    fig, axes = plt.subplots(1, len(obs), figsize=(4.2 * len(obs), 3.4), squeeze=False)
    h0 = 1.0 / result["resolution"]
    for ax, (name, o) in zip(axes[0], obs.items(), strict=True):
        pts = [(1.0 / float(n), v) for n, v in o["values"].items() if v is not None]
        errors = o.get("standard_errors")
        if pts and errors:
            bars = [
                errors[f"resolution {n}"] or 0.0 for n, v in o["values"].items() if v is not None
            ]
            starts = _start_flag(result.get("scatter_parameter", "seed")).lstrip("-")
            label = f"resolutions (mean of {len(result['seeds'])} {starts} ± s.e.)"
            ax.errorbar(*zip(*pts, strict=True), yerr=bars, fmt="o-", capsize=3, label=label)
        elif pts:
            ax.plot(*zip(*pts, strict=True), "o-", label="resolutions")
        if o["extrapolated"] is not None:
            ax.plot(
                [0.0],
                [o["extrapolated"]],
                "k*",
                ms=10,
                label=f"extrapolated (p = {o['order']:.2f})",
            )
        for axis, marker in (("tau", "s"), ("reynolds", "^")):
            other = [(k, v) for k, v in o[axis].items() if k != "change"][1]
            if other[1] is not None:
                ax.plot([h0], [other[1]], marker, label=f"{axis} {other[0]}")
        ax.set_xlabel("node spacing 1/N [cell diameters]")
        ax.set_title(name)
        ax.set_xlim(left=0.0)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"{result['scene']}: convergence")
    fig.tight_layout()
    atomic_save_figure(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", choices=sorted(STUDIES))
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V",
                        help="a scene parameter for every run (not resolution, tau, reynolds)")  # fmt: skip
    parser.add_argument("--resolution", type=float, default=None,
                        help="the base resolution [nodes per cell diameter] (default: the scene's)")  # fmt: skip
    parser.add_argument("--seeds", default=None, metavar="S1,S2,...",
                        help="run every case at these seeds and study the means")  # fmt: skip
    parser.add_argument("--offsets", default=None, metavar="X1,X2,...",
                        help="run every case with the cell shifted by these fractions of a node "
                             "(the detachment) and study the means")  # fmt: skip
    parser.add_argument("--factors", default=None, metavar="1,F1,F2",
                        help="the three resolutions as multiples of the base, numbers or fractions "
                             "(default 1,1.5,2; 1,7/6,4/3 runs 60, 70 and 80 from 60)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1, help="runs at a time")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per run")
    parser.add_argument("--out", default=None, help="folder (default results/convergence_<scene>)")
    parser.add_argument("--record", action="store_true", help=f"store the errors in {TABLE.name}")
    a = parser.parse_args(argv)
    fixed, spec = _settings(a.scene, a.set)
    study = STUDIES[a.scene].for_model(spec.get("model"))
    factors = _factors(a.factors)
    if factors is not None:
        study = replace(study, resolution_factors=factors)
    if a.seeds is not None and a.offsets is not None:
        raise SystemExit("convergence: error: --seeds with --offsets: give one of them")
    seeds = _starts(study, "--seeds", a.seeds, fixed) or _starts(
        study, "--offsets", a.offsets, fixed
    )
    if a.resolution is not None:
        if not a.resolution > 0:
            raise SystemExit(f"convergence: error: --resolution={a.resolution:g}: must be > 0")
        spec = spec.replace(resolution=a.resolution)
    out = ensure_writable_dir(a.out or f"results/convergence_{a.scene}")
    base = {**fixed, **{k: spec[k] for k in ("resolution", "tau", "reynolds")}}
    runs = cases(study, base, seeds)
    sweep = [Case(a.scene, params) for params in runs.values()]
    try:
        summaries = run_sweep(sweep, out / "runs", workers=a.workers, timeout_s=a.timeout)
    except ValueError as err:
        print(f"convergence: error: {err}", file=sys.stderr)
        return 2
    result = report(study, base, dict(zip(runs, summaries, strict=True)), seeds)
    sets = [f"--set={k}={v}" for k, v in sorted(fixed.items()) if k not in RUN_CONTROLS]
    if a.resolution is not None:
        sets.insert(0, f"--resolution={a.resolution:g}")
    if factors is not None:
        sets.insert(0, "--factors=" + ",".join(v.strip() for v in a.factors.split(",")))
    if seeds:
        sets.insert(0, f"{_start_flag(study.scatter)}=" + ",".join(f"{x:g}" for x in seeds))
    result["command"] = shlex.join(["python", "scripts/convergence.py", a.scene, *sets])
    atomic_write_text(out / "convergence.json", json.dumps(result, indent=2) + "\n")
    chart(result, out / "convergence.png")
    statuses = [r["status"] for r in result["runs"].values()]
    print(json.dumps(result))
    if a.record:
        path = Path(os.environ.get(TABLE_VARIABLE) or TABLE)
        if result["runs"][next(iter(runs))]["status"] not in ("settled", "max_steps"):
            print("convergence: not recorded: the default run gave no result", file=sys.stderr)
            return 1
        entry = table_entry(result, ran_with(out / "runs", sweep[0]), result["command"])
        table = with_entry(read_table(path), a.scene, entry)
        atomic_write_text(path, json.dumps(table, indent=2, sort_keys=True) + "\n")
    if any(s in FAILED or s is None for s in statuses):
        return 1
    missing = any(v is None for o in result["observables"].values() for v in o["values"].values())
    return 3 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
