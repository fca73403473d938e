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
    covered_range,
    fit_force_scale,
    model_at,
    read_hochmuth,
)
from tirbc.io_utils import atomic_write_text, ensure_writable_dir  # noqa: E402
from tirbc.scenes.base import cell_model  # noqa: E402
from tirbc.scenes.channel import Channel  # noqa: E402

CHANNEL_DEFAULTS = {p.name: p.default for p in Channel.PARAMS}

SEED_CELL = {"ks_membrane": 1.58e6, "av_membrane": 52.6, "ks_cytosol": 2.38e5, "av_cytosol": 11.3}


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
    if a.model_velocities:
        model_u = np.array(sorted(float(v) for v in a.model_velocities.split(",")))
    else:
        model_u = np.geomspace(u.min() / 5, u.max() * 5, 12)
    fixed = {}
    for text in a.set:
        name, _, value = text.partition("=")
        fixed[name.replace("-", "_")] = parse_value(value)
    base = {**SEED_CELL, **fixed}
    scale = cell_model({**CHANNEL_DEFAULTS, **base})["force_scale_n_per_paper"]
    cases = [Case("channel", {**base, "velocity_um_s": float(v)}) for v in model_u]
    results = run_sweep(cases, out / "runs", workers=a.workers, scheduler=a.scheduler)
    model_di = np.array([r.get("deformation_index", np.nan) for r in results], dtype=float)
    ok = np.isfinite(model_di)
    k, rms = fit_force_scale(u, di, model_u[ok], model_di[ok])
    result = {
        "multiplier": k,
        "force_scale_n_per_paper": k * scale,
        "rms_DI": rms,
        "model_velocity_um_s": model_u.tolist(),
        "model_DI": model_di.tolist(),
        "cell_paper_units_at_base_scale": {
            name: base[name] * k
            for name in ("ks_membrane", "av_membrane", "ks_cytosol", "av_cytosol")
        },
    }
    atomic_write_text(out / "calibration.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))
    return 0


def fit_length(a, data_v, data_l, check, out) -> int:
    """Fit the multiplier of the elastic constants to cell length against cell velocity, over the
    data at or above ``--min-velocity-um-s``; every such point must lie within the model's range."""
    if a.model_velocities:
        model_u = np.array(sorted(float(v) for v in a.model_velocities.split(",")))
    else:
        model_u = np.array([100.0, 185.0, 342.0, 632.0, 1000.0, 1400.0, 1800.0, 2200.0, 2600.0])
    fixed = {}
    for text in a.set:
        name, _, value = text.partition("=")
        fixed[name.replace("-", "_")] = parse_value(value)
    base = {**SEED_CELL, **fixed}
    model = cell_model({**CHANNEL_DEFAULTS, **base})
    cases = [Case("channel", {**base, "velocity_um_s": float(v)}) for v in model_u]
    results = run_sweep(cases, out / "runs", workers=a.workers, scheduler=a.scheduler)
    status = [r.get("status") for r in results]
    model_v = np.array([r.get("cell_velocity_um_s", np.nan) for r in results], dtype=float)
    model_l = np.array([r.get("length_um", np.nan) for r in results], dtype=float)
    ok = np.array([s == "settled" for s in status]) & np.isfinite(model_v) & np.isfinite(model_l)
    if ok.sum() < 2 or np.any(np.diff(model_v[ok]) <= 0):
        print(f"calibrate: error: the model sweep settled in {ok.sum()} runs (statuses {status}) "
              f"with cell velocities {model_v[ok].tolist()}; need 2 or more, increasing",
              file=sys.stderr)  # fmt: skip
        return 1
    fitted = data_v >= a.min_velocity_um_s
    if fitted.sum() < 2:
        print(f"calibrate: error: --min-velocity-um-s={a.min_velocity_um_s}: fewer than 2 data "
              "points at or above it", file=sys.stderr)  # fmt: skip
        return 2
    mv, ml = model_v[ok], model_l[ok]
    lo, hi = covered_range(data_v[fitted], mv)
    try:
        k, rms = fit_force_scale(data_v[fitted], data_l[fitted], mv, ml, require_all=True)
    except ValueError as err:
        print(f"calibrate: error: {err} (multipliers covering the data: {lo:.3g} to {hi:.3g}; the "
              f"model settled up to {mv.max():.0f} µm/s)", file=sys.stderr)  # fmt: skip
        return 1
    pred = model_at(k, mv, ml, data_v)
    result = {
        "observable": "length_um against cell_velocity_um_s",
        "fit_tube_um": a.tube_um,
        "channel_width_um": float(base.get("width_um", CHANNEL_DEFAULTS["width_um"])),
        "min_velocity_um_s": a.min_velocity_um_s,
        "multiplier": k,
        "covered_multipliers": [lo, hi],
        "at_edge_of_covered_range": bool(min(abs(k / lo - 1), abs(k / hi - 1)) < 1e-3),
        "force_scale_n_per_paper": k * model["force_scale_n_per_paper"],
        "bending_modulus_j": k * model["bending_modulus_j"],
        "area_modulus_pa": k * model["area_modulus_pa"],
        "model": model["model"],
        "rms_length_um": rms,
        "fit_points": int(fitted.sum()),
        "data_velocity_um_s": data_v.tolist(),
        "data_length_um": data_l.tolist(),
        "predicted_length_um": [None if not np.isfinite(x) else float(x) for x in pred],
        "model_velocity_um_s": model_u.tolist(),
        "model_status": status,
        "model_cell_velocity_um_s": model_v.tolist(),
        "model_length_um": model_l.tolist(),
    }
    if check is not None:
        pred = model_at(k, mv, ml, check[0])
        covered = np.isfinite(pred)
        resid = pred[covered] - check[1][covered]
        result["check_tube_um"] = a.check_tube_um
        result["check_points"] = f"{int(covered.sum())} of {len(pred)}"
        result["check_rms_length_um"] = float(np.sqrt(np.mean(resid**2))) if covered.any() else None
        result["check_mean_residual_um"] = float(np.mean(resid)) if covered.any() else None
    atomic_write_text(out / "calibration.json", json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
