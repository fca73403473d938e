"""Fit the force scale, and with it the cell's Ks and Av (membrane and cytosol, in the seed's
ratios), to a deformation-index curve or to a curve of cell length against cell velocity.

    python scripts/calibrate.py --di-curve tsukada.csv [--model-velocities 100,200,...] \\
        [--set resolution=31] [--workers 2] [--out results/calibrate]
    python scripts/calibrate.py --length-curve ../shared/reference/hochmuth1970_capillary_length.csv \\
        --tube-um 8.5 --check-tube-um 9.7 [--workers 2]

``--di-curve``: a CSV with columns ``velocity_um_s`` (mean flow) and ``DI``. ``--length-curve``: a
CSV with columns ``D_um`` (tube diameter), ``v_mm_s`` (the cell's velocity) and ``l_um`` (its
length along the tube), comment lines starting with "#" (Hochmuth et al. 1970); the rows of
``--tube-um`` are fitted, those of ``--check-tube-um`` only compared with the fitted model.

One sweep of the channel scene over velocity at the current constants gives the model's curve;
since the cell is quasi-static, elastic constants k times larger (Ks, Av, and for the membrane
model the bending and area moduli with them) give y_k(U) = y(U / k), so the fit is a
one-dimensional least squares (tirbc.calibration). The last line printed is one JSON object:
multiplier, force_scale_n_per_paper, the rms residual, and the constants the fit implies.
"""

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.batch import Case, parse_value, run_sweep  # noqa: E402
from tirbc.calibration import (  # noqa: E402
    curve_between,
    fit_between_sweeps,
    read_hochmuth,
)
from tirbc.io_utils import atomic_save_figure, atomic_write_text, ensure_writable_dir  # noqa: E402
from tirbc.scenes.building import cell_model
from tirbc.scenes.channel import Channel  # noqa: E402

CHANNEL_DEFAULTS = {p.name: p.default for p in Channel.PARAMS}


def read_curve(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows or not {"velocity_um_s", "DI"} <= set(rows[0]):
        raise ValueError(f"--di-curve={path}: need a CSV with columns velocity_um_s and DI")
    u = np.array([float(r["velocity_um_s"]) for r in rows])
    di = np.array([float(r["DI"]) for r in rows])
    return u, di


def read_length_curve(path, tube_um: float):
    """(cell velocity [µm/s], length [µm]) of the rows of ``path`` with D_um == tube_um."""
    try:
        cells = read_hochmuth(path)
    except ValueError as err:
        raise ValueError(f"--length-curve={path}: {err}") from None
    chosen = np.abs(cells["tube_um"] - tube_um) < 1e-9
    if chosen.sum() < 2:
        tubes = sorted(set(cells["tube_um"].tolist()))
        raise ValueError(f"--tube-um={tube_um}: fewer than 2 rows; the file has tubes {tubes}")
    v, length = cells["velocity_um_s"][chosen], cells["length_um"][chosen]
    order = np.argsort(v)
    return v[order], length[order]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    target = parser.add_mutually_exclusive_group(required=True)
    target.add_argument("--di-curve", help="CSV: velocity_um_s, DI")
    target.add_argument("--length-curve", help="CSV: D_um, v_mm_s, l_um (cell velocity, length)")
    parser.add_argument("--tube-um", type=float, default=8.5, help="tube of --length-curve to fit")
    parser.add_argument(
        "--check-tube-um",
        type=float,
        default=None,
        help="tube of --length-curve to compare with, not fitted",
    )
    parser.add_argument("--min-velocity-um-s", type=float, default=300.0,
                        help="fit --length-curve only at cell velocities at or above this (default "
                             "300: below it the 3D tube's confinement, not the flow, folds the "
                             "cell; docs/scenes.md)")  # fmt: skip
    parser.add_argument("--model-velocities", default=None,
                        help="comma-separated velocities of the model sweep [µm/s] (default: 12 "
                             "from a fifth of the data's lowest to 5 times its highest)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V",
                        help="a channel-scene parameter for every model run")  # fmt: skip
    parser.add_argument("--multipliers", default="0.5,0.7,1,1.4,2",
                        help="--length-curve: comma-separated multipliers of the ring's constants "
                             "to sweep (bending and the area penalty held; default "
                             "0.5,0.7,1,1.4,2)")  # fmt: skip
    parser.add_argument("--bound-velocity-um-s", type=float, default=3000.0,
                        help="--length-curve: mean flow velocity at which every fitted cell must "
                             "settle without a ring link beyond --bound-strain (default 3000; 0: "
                             "no bound)")  # fmt: skip
    parser.add_argument("--bound-strain", type=float, default=0.5,
                        help="--length-curve: largest ring-link strain allowed at "
                             "--bound-velocity-um-s (default 0.5)")  # fmt: skip
    parser.add_argument("--ship", action="store_true",
                        help="--length-curve with the red cell: write the fit as its shipped "
                             "constants (tirbc/cell/red_cell_fit.py)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--out", default="results/calibrate")
    a = parser.parse_args(argv)
    check = None
    try:
        if a.di_curve:
            u, di = read_curve(a.di_curve)
        else:
            u, di = read_length_curve(a.length_curve, a.tube_um)
            if a.check_tube_um is not None:
                check = read_length_curve(a.length_curve, a.check_tube_um)
        out = ensure_writable_dir(a.out)
    except (OSError, ValueError) as err:
        print(f"calibrate: error: {err}", file=sys.stderr)
        return 2
    if a.length_curve:
        return fit_length(a, u, di, check, out)
    return fit_di(a, u, di, out)


def parse_sets(a) -> dict:
    fixed = {}
    for text in a.set:
        name, _, value = text.partition("=")
        fixed[name.replace("-", "_")] = parse_value(value)
    return fixed


def fit_di(a, u, di, out) -> int:
    """Fit the multiplier of the ring's constants (bending and the area penalty held) to DI
    against the mean flow velocity."""
    if a.model_velocities:
        model_u = np.array(sorted(float(v) for v in a.model_velocities.split(",")))
    else:
        model_u = np.geomspace(u.min() / 5, u.max() * 5, 12)
    multipliers = np.array(sorted(float(m) for m in a.multipliers.split(",")))
    base = parse_sets(a)
    model = cell_model({**CHANNEL_DEFAULTS, **base})
    curves, statuses, rows = model_curves(
        a, base, model, multipliers, model_u, out, "mean_flow_velocity_um_s", "deformation_index"
    )
    try:
        k, rms, covered, at_edge = fit_between_sweeps(u, di, multipliers, curves)
    except ValueError as err:
        print(f"calibrate: error: {err} (statuses {statuses})", file=sys.stderr)
        return 1
    result = {
        "observable": "deformation_index against mean_flow_velocity_um_s",
        "model": model["model"],
        "multiplier": k,
        "covered_multipliers": list(covered),
        "at_edge_of_covered_range": at_edge,
        "rms_DI": rms,
        **scaled_constants(model, k),
        "model_velocity_um_s": model_u.tolist(),
        "sweeps": rows,
    }
    atomic_write_text(out / "calibration.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))
    return 0


def scaled_constants(model: dict, k: float) -> dict:
    """The ring's constants the multiplier ``k`` implies."""
    if model["physical"]:
        return {
            "membrane_modulus_n_m": k * model["membrane_modulus_n_m"],
            "membrane_viscosity_n_s_m": k * model["membrane_viscosity_n_s_m"],
        }
    return {"force_scale_n_per_paper": k * model["force_scale_n_per_paper"]}


RING_CONSTANTS = {True: ("membrane_modulus", "membrane_viscosity"), False: ("force_scale",)}
"""What a multiplier scales: the ring's modulus and viscosity (a physical model) or the force
scale of every paper-unit Ks and Av (a paper model); bending and the area penalty stay."""


def model_curves(a, base, model, multipliers, model_u, out, x_key, y_key):
    """One channel sweep over the mean velocities ``model_u`` per multiplier of the ring's
    constants. Returns, per multiplier, (summary[x_key], summary[y_key]) of the settled runs in
    increasing x, the statuses of all runs and the sweeps' rows."""
    physical = model["physical"]
    unscaled = {
        "membrane_modulus": model.get("membrane_modulus_n_m"),
        "membrane_viscosity": model.get("membrane_viscosity_n_s_m"),
        "force_scale": model.get("force_scale_n_per_paper"),
    }
    cases = []
    for m in multipliers:
        scaled = {name: m * unscaled[name] for name in RING_CONSTANTS[physical]}
        cases += [Case("channel", {**base, **scaled, "velocity_um_s": float(u)}) for u in model_u]
    results = run_sweep(cases, out / "runs", workers=a.workers, scheduler=a.scheduler)
    curves, statuses, rows = [], [], []
    for k, m in enumerate(multipliers):
        res = results[k * len(model_u) : (k + 1) * len(model_u)]
        status = [r.get("status") for r in res]
        x = np.array([r.get(x_key, np.nan) for r in res], dtype=float)
        y = np.array([r.get(y_key, np.nan) for r in res], dtype=float)
        strain = np.array([r.get("max_strain", np.nan) for r in res], dtype=float)
        ok = np.flatnonzero(
            np.array([st == "settled" for st in status]) & np.isfinite(x) & np.isfinite(y)
        )
        ok = ok[np.argsort(x[ok])]
        keep = ok[np.concatenate([[True], np.diff(x[ok]) > 0])] if len(ok) else ok
        curves.append((x[keep], y[keep]))
        statuses.append(status)
        rows.append({"multiplier": float(m), "status": status, x_key: x.tolist(),
                     y_key: y.tolist(), "max_strain": strain.tolist()})  # fmt: skip
    return curves, statuses, rows


def strain_bound(a, base, model, multipliers, out) -> dict:
    """One channel run per multiplier at ``--bound-velocity-um-s``: ``allowed`` (bool per
    multiplier) is true where that run and the runs of every stiffer multiplier settled with
    their largest ring-link strain at most ``--bound-strain`` (a softer ring strains more), so
    the fit keeps only cells that carry that flow without tearing."""
    if not a.bound_velocity_um_s:
        return {"allowed": np.ones(len(multipliers), bool), "multipliers": multipliers.tolist(),
                "velocity_um_s": None, "strain": None, "rows": []}  # fmt: skip
    curves, statuses, rows = model_curves(
        a, base, model, multipliers, np.array([a.bound_velocity_um_s]), out,
        "cell_velocity_um_s", "length_um",
    )  # fmt: skip
    ok = np.array(
        [st == ["settled"] and row["max_strain"][0] <= a.bound_strain
         for st, row in zip(statuses, rows, strict=True)]
    )  # fmt: skip
    allowed = np.flip(np.logical_and.accumulate(np.flip(ok)))
    return {
        "allowed": allowed,
        "multipliers": multipliers.tolist(),
        "velocity_um_s": a.bound_velocity_um_s,
        "strain": a.bound_strain,
        "rows": [
            {
                "multiplier": r["multiplier"],
                "status": r["status"][0],
                "max_strain": r["max_strain"][0],
            }
            for r in rows
        ],  # fmt: skip
    }


def fit_length(a, data_v, data_l, check, out) -> int:
    """Fit the multiplier of the ring's elastic constants (κ and the area penalty held) to cell
    length against cell velocity, over the data at or above ``--min-velocity-um-s``; every such
    point must lie within the model's range at the fitted multiplier, and the fit is kept to
    the multipliers whose cell carries ``--bound-velocity-um-s`` within ``--bound-strain``
    (:func:`strain_bound`)."""
    if a.model_velocities:
        model_u = np.array(sorted(float(v) for v in a.model_velocities.split(",")))
    else:
        model_u = np.array([100.0, 185.0, 342.0, 632.0, 1000.0, 1400.0, 1800.0, 2200.0, 2600.0])
    multipliers = np.array(sorted(float(m) for m in a.multipliers.split(",")))
    base = parse_sets(a)
    model = cell_model({**CHANNEL_DEFAULTS, **base})
    if a.ship and model["model"] != "red-cell":
        print(f"calibrate: error: --ship writes the red cell's constants; this fit runs "
              f"--model={model['model']}", file=sys.stderr)  # fmt: skip
        return 2
    curves, statuses, rows = model_curves(
        a, base, model, multipliers, model_u, out, "cell_velocity_um_s", "length_um"
    )
    fitted = data_v >= a.min_velocity_um_s
    if fitted.sum() < 2:
        print(f"calibrate: error: --min-velocity-um-s={a.min_velocity_um_s}: fewer than 2 data "
              "points at or above it", file=sys.stderr)  # fmt: skip
        return 2

    bound = strain_bound(a, base, model, multipliers, out)
    allowed = bound["allowed"]
    if not allowed.any():
        print(f"calibrate: error: at no multiplier in {multipliers.tolist()} does the cell settle "
              f"at {a.bound_velocity_um_s} µm/s with its ring-link strain <= {a.bound_strain} "
              f"({bound['rows']}); run stiffer --multipliers", file=sys.stderr)  # fmt: skip
        return 1
    try:
        k, rms, (lo, hi), at_edge = fit_between_sweeps(
            data_v[fitted], data_l[fitted], multipliers[allowed],
            [c for c, ok in zip(curves, allowed, strict=True) if ok],
        )  # fmt: skip
    except ValueError as err:
        print(f"calibrate: error: {err} (statuses {statuses}); widen --model-velocities or "
              "--multipliers", file=sys.stderr)  # fmt: skip
        return 1
    curves = [c for c, ok in zip(curves, allowed, strict=True) if ok]
    multipliers = multipliers[allowed]
    pred = curve_between(k, multipliers, curves, data_v)
    result = {
        "observable": "length_um against cell_velocity_um_s",
        "fit_tube_um": a.tube_um,
        "channel_width_um": float(base.get("width_um", CHANNEL_DEFAULTS["width_um"])),
        "min_velocity_um_s": a.min_velocity_um_s,
        "model": model["model"],
        "held": {
            "bending_modulus_j": model["bending_modulus_j"],
            "area_modulus_pa": model["area_modulus_pa"],
        },  # fmt: skip
        "ring_law": model["ring_law"],
        "fene_max_strain": model["fene_max_strain"],
        "multiplier": k,
        "multipliers_run": bound["multipliers"],
        "strain_bound": {key: bound[key] for key in ("velocity_um_s", "strain", "rows")},
        "multipliers_within_strain_bound": multipliers.tolist(),
        "covered_multipliers": [lo, hi],
        "at_edge_of_covered_range": at_edge,
        "rms_length_um": rms,
        "fit_points": int(fitted.sum()),
        "data_velocity_um_s": data_v.tolist(),
        "data_length_um": data_l.tolist(),
        "predicted_length_um": [None if not np.isfinite(x) else float(x) for x in pred],
        "model_velocity_um_s": model_u.tolist(),
        "sweeps": rows,
    }
    result.update(scaled_constants(model, k))
    if check is not None:
        pred = curve_between(k, multipliers, curves, check[0])
        covered_check = np.isfinite(pred)
        resid = pred[covered_check] - check[1][covered_check]
        result["check_tube_um"] = a.check_tube_um
        result["check_points"] = f"{int(covered_check.sum())} of {len(pred)}"
        result["check_rms_length_um"] = (
            float(np.sqrt(np.mean(resid**2))) if covered_check.any() else None
        )
        result["check_mean_residual_um"] = float(np.mean(resid)) if covered_check.any() else None
    atomic_write_text(out / "calibration.json", json.dumps(result, indent=2) + "\n")
    plot_lengths(out / "calibration.png", result, multipliers, curves, check)
    if a.ship:
        ship(result, model, k, a)
    print(json.dumps(result))
    return 0


def plot_lengths(path, result: dict, multipliers, curves, check) -> None:
    """Cell length against cell velocity: Hochmuth's cells (fitted tube filled, check tube open),
    the model's curve at each multiplier run (thin) and at the fit (thick)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for m, (x, y) in zip(multipliers, curves, strict=True):
        ax.plot(np.asarray(x) / 1e3, y, "-", color="0.75", lw=0.8)
        if len(x):
            ax.annotate(f"{m:g}", (x[-1] / 1e3, y[-1]), fontsize=7, color="0.5")
    v = np.linspace(
        min(min(c[0]) for c in curves if len(c[0])), max(max(c[0]) for c in curves), 200
    )
    fit = curve_between(result["multiplier"], multipliers, curves, v)
    ax.plot(v / 1e3, fit, "-", color="C0", lw=2, label=f"model, k = {result['multiplier']:.3g}")
    dv, dl = np.array(result["data_velocity_um_s"]), np.array(result["data_length_um"])
    ax.plot(dv / 1e3, dl, "o", color="C1", label=f"Hochmuth {result['fit_tube_um']:g} µm (fitted)")
    if check is not None:
        ax.plot(check[0] / 1e3, check[1], "o", mfc="none", color="C2",
                label=f"Hochmuth {result['check_tube_um']:g} µm (check)")  # fmt: skip
    ax.set_xlabel("cell velocity [mm/s]")
    ax.set_ylabel("cell length along the flow [µm]")
    ax.set_title(f"{result['model']} in the {result['channel_width_um']:g} µm channel: rms "
                 f"{result['rms_length_um']:.2f} µm", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    atomic_save_figure(fig, path)
    plt.close(fig)


def ship(result: dict, model: dict, k: float, a) -> None:
    """Write the fit as the red cell's constants (tirbc/cell/red_cell_fit.py), whole."""
    fit = {
        "membrane_modulus_n_m": result["membrane_modulus_n_m"],
        "membrane_viscosity_n_s_m": result["membrane_viscosity_n_s_m"],
        "bending_modulus_j": model["bending_modulus_j"],
        "area_modulus_pa": model["area_modulus_pa"],
        "ring_law": model["ring_law"],
        "max_strain": model["fene_max_strain"],
        "multiplier": k,
        "base_membrane_modulus_n_m": model["membrane_modulus_n_m"],
        "base_membrane_viscosity_n_s_m": model["membrane_viscosity_n_s_m"],
        "command": "python scripts/calibrate.py " + " ".join(sys.argv[1:]),
        "rms_length_um": result["rms_length_um"],
        "check_rms_length_um": result.get("check_rms_length_um"),
    }
    body = ",\n".join(
        f"    {json.dumps(key)}: {shipped_literal(value)}" for key, value in fit.items()
    )
    text = FIT_MODULE.format(body=body)
    atomic_write_text(FIT_PATH, text)
    print(f"calibrate: wrote the red cell's constants to {FIT_PATH}", file=sys.stderr)


def shipped_literal(value) -> str:
    """A Python literal of ``value``: floats to 6 significant digits (the fit's grid is far
    coarser), strings in double quotes, None as None."""
    if isinstance(value, float):
        return repr(float(f"{value:.6g}"))
    if value is None:
        return "None"
    return json.dumps(value)


FIT_PATH = Path(__file__).resolve().parents[1] / "tirbc" / "cell" / "red_cell_fit.py"
FIT_MODULE = '''"""The red cell's fitted constants (the ``red-cell`` model of :data:`tirbc.cell.params.MODELS`).

Written by ``python scripts/calibrate.py --length-curve ... --ship`` from its fit; edit by
rerunning it, not by hand (``tests/test_calibration.py`` checks that the model ships these).
"""

FIT = {{
{body},
}}
'''

if __name__ == "__main__":
    sys.exit(main())
