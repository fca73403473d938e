"""The suspension's geometry: where its cells start (packed in rows or columns, at random tilts)
and what is measured of them (the cell-free layers, the flux of fluid and cells). Pure numpy, in
SI units; :mod:`tirbc.scenes.suspension` is the scene."""

import math
from dataclasses import replace

import numpy as np

from tirbc.cell.network import Placement

TILT_RAD = 0.3
"""The cells start tilted by up to this angle, at random (less where that does not fit)."""
START_SCALES = (0.9, 0.8, 0.7, 0.6, 0.5)
"""Sizes, against the rest cell, at which cells that do not fit at full size are tried in turn;
below half the size the links and the bending are four times stiffer (the cell time step's
limit, docs/cell_model.md)."""
SUBSAMPLE = 8
"""Points per membrane segment where the cell-free layer looks for the membrane."""


def densified(ring: np.ndarray, points: int = SUBSAMPLE) -> np.ndarray:
    """(n * points, 2) points along the closed polygon ``ring`` (n, 2)."""
    nxt = np.roll(ring, -1, axis=0)
    t = np.arange(points)[None, :, None] / points
    return (ring[:, None, :] + t * (nxt - ring)[:, None, :]).reshape(-1, 2)


def polygon_gap(a: np.ndarray, b: np.ndarray) -> float:
    """The least distance between the outlines of two polygons, from densified points [m]."""
    pa, pb = densified(a), densified(b)
    return float(np.sqrt(((pa[:, None, :] - pb[None, :, :]) ** 2).sum(-1)).min())


LAYOUTS = ("rows", "columns")
"""The start's layouts, in the order they are tried."""


def place_cells(n, length_m, width_m, ring_m, gap_m, rng, tilt_rad=TILT_RAD, layouts=LAYOUTS):
    """Centres and angles of ``n`` cells in a periodic channel [0, L) x [0, W], each at least
    ``gap_m`` from the others (and their periodic images) and from both walls, tilted at random
    by up to ``tilt_rad``. Lying along the flow in staggered rows where that fits (the cells'
    orientation in a developed flow); else standing across the channel in columns (a denser
    packing, which takes the flow longer to break up); ``layouts`` names those tried, of
    LAYOUTS. ``ring_m``: the rest ring (n_m, 2) centred at the origin, its diameter along x.
    Returns a list of Placement, or None when none fits."""
    diameter = float(np.ptp(ring_m[:, 0]))
    thickness = float(np.ptp(ring_m[:, 1]))

    def outline(p):
        c, s = math.cos(p.angle_rad), math.sin(p.angle_rad)
        return ring_m @ np.array([[c, s], [-s, c]]) + np.array(p.center_m)

    reach = 2.0 * float(np.linalg.norm(ring_m, axis=1).max()) + gap_m  # farther: no test needed

    def fits(p, placed):
        ring = outline(p)
        if ring[:, 1].min() < gap_m or ring[:, 1].max() > width_m - gap_m:
            return False
        for q in placed:
            other = None
            for shift in (-length_m, 0.0, length_m):
                dx = q.center_m[0] + shift - p.center_m[0]
                if math.hypot(dx, q.center_m[1] - p.center_m[1]) > reach:
                    continue
                other = outline(q) if other is None else other
                if polygon_gap(ring, other + np.array([shift, 0.0])) < gap_m:
                    return False
        return True

    def arrange(spots, angle):
        placed = []
        for x, y in spots:
            choice = None
            for attempt in range(50):
                tilt = tilt_rad * rng.uniform(-1.0, 1.0) * (1.0 - attempt / 49)
                p = Placement(center_m=(float(x), float(y)), angle_rad=angle + tilt)
                if fits(p, placed):
                    choice = p
                    break
            if choice is None:
                return None
            placed.append(choice)
        return placed

    # rows along the flow, every other one shifted by half a cell's pitch
    per_row = int(length_m // (diameter + gap_m))
    if "rows" in layouts and per_row >= 1:
        rows = math.ceil(n / per_row)
        if rows * (thickness + gap_m) + gap_m <= width_m:
            pitch = length_m / per_row
            spots = [
                ((k % per_row + 0.5 + 0.5 * ((k // per_row) % 2)) * pitch,
                 gap_m + (k // per_row + 0.5) * (width_m - 2 * gap_m) / rows)
                for k in range(n)
            ]  # fmt: skip
            placed = arrange(spots, 0.0)
            if placed is not None:
                return placed
    if "columns" not in layouts:
        return None
    # columns across the channel
    rows = max(1, int((width_m - gap_m) // (diameter + gap_m)))
    columns = math.ceil(n / rows)
    pitch = length_m / columns
    spots = []
    for k in range(n):
        column, row = divmod(k, rows)
        in_column = min(rows, n - column * rows)
        spots.append(
            (
                (column + 0.5) * pitch,
                0.5 * width_m + (row - 0.5 * (in_column - 1)) * (diameter + gap_m),
            )
        )
    return arrange(spots, 0.5 * math.pi)


def packed_start(n, length_m, width_m, ring_m, gap_m, rng, scales=START_SCALES, layouts=LAYOUTS):
    """:func:`place_cells` in rows along the flow, at full size or else at the largest of
    ``scales`` at which the cells, shrunk about their centres, fit (to be grown to full size in
    the flow: the start of a suspension denser than rigid cells can be placed); where rows do not
    fit at any of these sizes, columns across the channel the same way. Rows shrunk come before
    columns at full size because they develop sooner: 5 channel widths of growth and 10 of
    start-up from rows, against 30 from columns (measured: ``suspension_schedule``). Shrunk
    cells are tried only where one cell at full size, lying along the flow, clears both walls
    and its own periodic image by ``gap_m``: narrower or shorter channels cannot hold the grown
    cells. ``layouts``: those tried, of LAYOUTS. Returns the placements, each with its ``size``,
    or None when they do not fit."""
    thickness = float(np.ptp(ring_m[:, 1]))
    sizes = (1.0,)
    if thickness + 2.0 * gap_m <= width_m and thickness + gap_m <= length_m:
        sizes += tuple(scales)
    for layout in layouts:
        for size in sizes:
            placed = place_cells(n, length_m, width_m, ring_m * size, gap_m, rng, layouts=(layout,))
            if placed is not None:
                return placed if size == 1.0 else [replace(p, size=size) for p in placed]
    return None


def _mean_finite(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if len(finite) else math.nan


def cell_free_layers(rings, nx: int, ny: int, dx_m: float) -> tuple[float, float]:
    """The cell-free layer at the bottom and at the top wall [m].

    In each lattice column that a membrane crosses (column i holds x in [(i - 1/2) dx,
    (i + 1/2) dx), taken modulo the channel's nx columns), the distance from the half-way wall
    (y = -dx/2 at the bottom, (ny - 1/2) dx at the top) to the nearest point of any membrane, its
    polygon densified to SUBSAMPLE points per segment; averaged over those columns (nan where no
    membrane is). ``rings``: the membrane polygons, each (n, 2) [m]."""
    columns_bottom = np.full(nx, np.inf)
    columns_top = np.full(nx, np.inf)
    for ring in rings:
        points = densified(ring)
        column = np.floor((points[:, 0] + 0.5 * dx_m) / dx_m).astype(int) % nx
        np.minimum.at(columns_bottom, column, points[:, 1] + 0.5 * dx_m)
        np.minimum.at(columns_top, column, (ny - 0.5) * dx_m - points[:, 1])
    return _mean_finite(columns_bottom), _mean_finite(columns_top)


def suspension_flow(
    fluid_u_lu,
    velocity_to_si: float,
    dx_m: float,
    areas_m2,
    cell_u_m_s,
    plasma_u_m_s: float,
    covered_m2=None,
) -> dict:
    """The suspension's mean velocity and what it gives, from the fluid's nodes and the cells.

    Args:
        fluid_u_lu: (nx, ny) velocity along the channel of every lattice node, 0 inside the cells
            [lattice units].
        velocity_to_si: metres per second per lattice unit of velocity (dx / dt).
        dx_m: node spacing [m]; the channel is nx dx long and ny dx wide.
        areas_m2: (n_cells,) the cells' areas; cell_u_m_s: (n_cells,) their velocities along the
            channel [m/s].
        plasma_u_m_s: U_0', the mean velocity of plasma alone at the same pressure gradient [m/s].
        covered_m2: (n_cells,) the area of the nodes each cell covers on the lattice (their count
            times dx²) [m²]; None: ``areas_m2``. The nodes' flux leaves out exactly these nodes,
            so the cells carry their own velocity over these areas: a membrane's polygon covers
            other nodes than its area says (0.90 of it for two red cells at 12 nodes per
            diameter), and its area in their place would count the nodes between the polygon
            and the covered ones twice or not at all.

    Returns:
        ``mean_velocity_m_s`` U (the nodes' flux plus each cell's covered area times its
        velocity, over the channel's area), ``cell_velocity_m_s`` V (the cells' area-weighted
        mean), ``relative_apparent_viscosity`` U_0' / U and ``tube_over_discharge_haematocrit``
        H_T / H_D = U / V (nan where U, or V, is not positive).
    """
    nx, ny = fluid_u_lu.shape
    areas = np.asarray(areas_m2, dtype=float)
    cell_u = np.asarray(cell_u_m_s, dtype=float)
    fluid_m3_s = float(fluid_u_lu.sum()) * velocity_to_si * dx_m * dx_m
    carried = areas if covered_m2 is None else np.asarray(covered_m2, dtype=float)
    flux_m3_s = fluid_m3_s + float(np.dot(carried, cell_u))
    mean_u = flux_m3_s / (nx * dx_m * ny * dx_m)
    mean_cell_u = float(np.dot(areas, cell_u) / areas.sum()) if areas.sum() > 0 else math.nan
    return {
        "mean_velocity_m_s": mean_u,
        "cell_velocity_m_s": mean_cell_u,
        "relative_apparent_viscosity": plasma_u_m_s / mean_u if mean_u > 0 else math.nan,
        "tube_over_discharge_haematocrit": mean_u / mean_cell_u if mean_cell_u > 0 else math.nan,
    }
