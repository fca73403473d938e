"""Fit the force scale, and with it the cell's Ks and Av (membrane and cytosol, in the seed's
ratios), to a deformation-index curve: a CSV with columns ``velocity_um_s`` and ``DI``.

    python scripts/calibrate.py --di-curve tsukada.csv [--model-velocities 100,200,...] \\
        [--set resolution=31] [--workers 2] [--out results/calibrate]

One sweep of the channel scene over velocity at the current force scale gives the model's curve;
since the cell is quasi-static, a force scale k times larger gives DI_k(U) = DI(U / k), so the fit
is a one-dimensional least squares (tirbc.calibration). The last line printed is one JSON object:
multiplier, force_scale_n_per_paper, rms_DI, and Ks, Av of membrane and cytosol in paper units at
the scenes' default force scale.
"""

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tirbc.batch import Case, parse_value, run_sweep  # noqa: E402
from tirbc.calibration import fit_force_scale  # noqa: E402
from tirbc.cell.params import AREA_MODULUS_FORCE_SCALE  # noqa: E402
from tirbc.io_utils import atomic_write_text, ensure_writable_dir  # noqa: E402

SEED_CELL = {"ks_membrane": 1.58e6, "av_membrane": 52.6, "ks_cytosol": 2.38e5, "av_cytosol": 11.3}


def read_curve(path):
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows or not {"velocity_um_s", "DI"} <= set(rows[0]):
        raise ValueError(f"--di-curve={path}: need a CSV with columns velocity_um_s and DI")
    u = np.array([float(r["velocity_um_s"]) for r in rows])
    di = np.array([float(r["DI"]) for r in rows])
    return u, di


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--di-curve", required=True, help="CSV: velocity_um_s, DI")
    parser.add_argument("--model-velocities", default=None,
                        help="comma-separated velocities of the model sweep [µm/s] (default: 12 "
                             "from a fifth of the data's lowest to 5 times its highest)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="NAME=V",
                        help="a channel-scene parameter for every model run")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--out", default="results/calibrate")
    a = parser.parse_args(argv)
    try:
        u, di = read_curve(a.di_curve)
        out = ensure_writable_dir(a.out)
    except (OSError, ValueError) as err:
        print(f"calibrate: error: {err}", file=sys.stderr)
        return 2
    if a.model_velocities:
        model_u = np.array(sorted(float(v) for v in a.model_velocities.split(",")))
    else:
        model_u = np.geomspace(u.min() / 5, u.max() * 5, 12)
    fixed = {}
    for text in a.set:
        name, _, value = text.partition("=")
        fixed[name.replace("-", "_")] = parse_value(value)
    base = {**SEED_CELL, **fixed}
    scale = float(base.get("force_scale", AREA_MODULUS_FORCE_SCALE.newton_per_paper_force))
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


if __name__ == "__main__":
    sys.exit(main())
