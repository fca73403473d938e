"""Fitting the cell's elastic constants to a measured curve (a deformation index, or a cell length,
against velocity).

In the channel the cell is quasi-static: its links relax in tens of microseconds, while the flow
takes milliseconds to carry it its own length. Were every elastic constant scaled together (the
ring's modulus and viscosity, bending, the area penalty), constants k times larger would give
y_k(U) = y(U / k) and one sweep would do. The fits hold the bending modulus at a literature value
and the area penalty where it is, so that scaling does not hold: the model is swept at a few
multipliers of the ring's constants and read between them (:func:`curve_between`), and the fit is
one-dimensional in the multiplier (:func:`fit_between_sweeps`).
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


def curve_between(k: float, multipliers, curves, u) -> np.ndarray:
    """A model observable at velocities ``u`` for the ring's constants times ``k``, from sweeps
    run at ``multipliers`` (increasing) of them with other constants held (e.g. the bending
    modulus), where the scaling above does not hold: ``curves[i]`` = (velocities increasing,
    values) of sweep i. Each sweep's curve is interpolated in velocity, then the two sweeps
    around k linearly in log(multiplier). NaN where either does not cover a velocity, or k lies
    outside the multipliers."""
    logs = np.log(np.asarray(multipliers, dtype=float))
    u = np.asarray(u, dtype=float)
    x = np.log(k)
    if x < logs[0] - 1e-12 or x > logs[-1] + 1e-12:
        return np.full(len(u), np.nan)

    def one(i):
        cu, cy = (np.asarray(c, dtype=float) for c in curves[i])
        if len(cu) < 2:
            return np.full(len(u), np.nan)
        return np.where((u < cu[0]) | (u > cu[-1]), np.nan, np.interp(u, cu, cy))

    if len(logs) == 1:
        return one(0)
    j = int(np.clip(np.searchsorted(logs, x) - 1, 0, len(logs) - 2))
    w = (x - logs[j]) / (logs[j + 1] - logs[j])
    return (1 - w) * one(j) + w * one(j + 1)


def fit_between_sweeps(data_u, data_y, multipliers, curves, grid_points: int = 801):
    """The multiplier k in [min, max] of ``multipliers`` that best fits ``data_y`` at
    ``data_u`` by :func:`curve_between`, counting only multipliers under which the model covers
    every data point. Returns (k, rms residual, (lowest, highest) covering multiplier, at_edge):
    at_edge is True when k lies within two grid steps of either end of the covering range, i.e.
    the best fit may lie beyond what was run.

    Raises:
        ValueError: no multiplier covers every data point.
    """
    data_u, data_y = np.asarray(data_u, float), np.asarray(data_y, float)

    def cost(log_k):
        pred = curve_between(np.exp(log_k), multipliers, curves, data_u)
        if not np.all(np.isfinite(pred)):
            return np.inf
        return float(np.sqrt(np.mean((pred - data_y) ** 2)))

    logs = np.log(np.asarray(multipliers, dtype=float))
    grid = np.linspace(logs[0], logs[-1], grid_points) if len(logs) > 1 else logs
    costs = np.array([cost(g) for g in grid])
    covered = grid[np.isfinite(costs)]
    if not len(covered):
        raise ValueError(
            f"at no multiplier in {np.exp(logs).tolist()} does the model cover every data point"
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
    best = 0.5 * (a + b) if np.isfinite(cost(0.5 * (a + b))) else grid[i]
    step = (grid[1] - grid[0]) if len(grid) > 1 else 0.0
    at_edge = bool(min(best - covered[0], covered[-1] - best) < 2 * step) or len(grid) == 1
    return (
        float(np.exp(best)),
        cost(best),
        (float(np.exp(covered[0])), float(np.exp(covered[-1]))),
        at_edge,
    )
