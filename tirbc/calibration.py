"""Fitting the force scale (paper units -> newtons) to a measured deformation-index curve.

In the channel the cell is quasi-static: its links relax in tens of microseconds, while the flow
takes milliseconds to carry it its own length (at 1 mm/s, (Av/Ks) U / D = 0.004). Its shape then
depends on the flow only through the capillary number eta U / (Ks scale), with Ks and Av of
membrane and cytosol all in the same paper units. Multiplying the force scale by k is the same as
dividing the velocity by k: DI_k(U) = DI_1(U / k). One sweep of the model over velocity, at one
scale, therefore gives the curve at every scale, and the fit is one-dimensional (all four
constants, membrane and cytosol Ks and Av, scale together; their ratios stay the seed's).
"""

import csv

import numpy as np


def read_hochmuth(path) -> dict:
    """Cells measured in capillaries (Hochmuth et al. 1970), one row per cell, from a CSV with
    columns D_um (tube diameter), v_mm_s (the cell's velocity) and l_um (its length); lines
    starting with "#" are comments. Returns arrays ``tube_um``, ``velocity_um_s`` and
    ``length_um``; ValueError names what is missing."""
    with open(path) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.lstrip().startswith("#")))
    if not rows or not {"D_um", "v_mm_s", "l_um"} <= set(rows[0]):
        raise ValueError("need a CSV with columns D_um, v_mm_s, l_um")
    return {
        "tube_um": np.array([float(r["D_um"]) for r in rows]),
        "velocity_um_s": np.array([1e3 * float(r["v_mm_s"]) for r in rows]),
        "length_um": np.array([float(r["l_um"]) for r in rows]),
    }


def model_at(multiplier: float, model_u, model_di, u) -> np.ndarray:
    """DI at velocities ``u`` [any unit, as model_u] for the force scale times ``multiplier``,
    from a model curve (model_u increasing) at the base scale, by linear interpolation in U / k;
    NaN outside the model's velocity range."""
    model_u = np.asarray(model_u, dtype=float)
    x = np.asarray(u, dtype=float) / multiplier
    di = np.interp(x, model_u, np.asarray(model_di, dtype=float))
    return np.where((x < model_u[0]) | (x > model_u[-1]), np.nan, di)


def fit_force_scale(
    data_u, data_di, model_u, model_di, lo: float = 1e-3, hi: float = 1e3, require_all=False
) -> tuple[float, float]:
    """The multiplier k of the model's force scale that best fits ``data_di`` at ``data_u``
    (least squares over the data points the model covers at that k), and the rms residual.
    ``data_di`` may be any observable of the quasi-static cell (DI, a length). With
    ``require_all``, only multipliers under which the model covers every data point count, so the
    fit cannot improve by leaving points out; the best k may then lie at the edge of that range
    (see :func:`covered_range`).

    Raises:
        ValueError: fewer than 2 data points, a model curve that does not increase in velocity,
            or no multiplier in [lo, hi] under which the model covers at least 2 data points.
    """
    data_u, data_di = np.asarray(data_u, float), np.asarray(data_di, float)
    model_u = np.asarray(model_u, float)
    if len(data_u) < 2 or len(data_u) != len(data_di):
        raise ValueError("data: need at least 2 (velocity, DI) points of equal count")
    if len(model_u) < 2 or np.any(np.diff(model_u) <= 0):
        raise ValueError("model_u: must increase, with at least 2 points")

    def cost(log_k):
        pred = model_at(np.exp(log_k), model_u, model_di, data_u)
        ok = np.isfinite(pred)
        if ok.sum() < 2 or (require_all and not ok.all()):
            return np.inf
        return float(np.sqrt(np.mean((pred[ok] - data_di[ok]) ** 2)))

    grid = np.linspace(np.log(lo), np.log(hi), 2001)
    costs = np.array([cost(g) for g in grid])
    if not np.isfinite(costs).any():
        raise ValueError(
            f"no force-scale multiplier in [{lo}, {hi}] lets the model's velocity range cover "
            f"{'every' if require_all else 'two'} data point(s): widen the model sweep"
        )
    i = int(np.argmin(costs))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    for _ in range(60):  # golden-section refinement around the best grid point
        c = b - 0.618 * (b - a)
        d = a + 0.618 * (b - a)
        if cost(c) < cost(d):
            b = d
        else:
            a = c
    best = 0.5 * (a + b)
    return float(np.exp(best)), cost(best)


def covered_range(data_u, model_u) -> tuple[float, float]:
    """The multipliers k under which the model's velocity range, divided into U / k, covers every
    data point: [max(data) / max(model), min(data) / min(model)] (empty when the first is
    larger)."""
    data_u, model_u = np.asarray(data_u, float), np.asarray(model_u, float)
    return float(data_u.max() / model_u.max()), float(data_u.min() / model_u.min())
