"""What a scene reports about a cell, from numpy arrays of its particles. SI units.

- P, the enclosed area: the shoelace area of the membrane polygon (the membrane particles in ring
  order). E = P / P0 with P0 the same polygon at rest, so E = 1 exactly at rest; the polygon of 20
  particles encloses 13.16 µm², 3.4% less than the smooth contour's A0 = 13.627 µm².
- DI = L / D: L is the extent of the membrane particles along the flow direction, D their extent
  across it (seed eq. 25, Fig. 9). For a cell at rest with its diameter along the flow, DI = 7.82 µm
  over the thickness of the particle polygon.
- centroid: area centroid of the membrane polygon; velocity: mean over all particles of the cell
  (all particles have the same mass, so this is the centre-of-mass velocity).
- link strains (L − L0)/L0 and the elastic energy Σ ½ Ks L0 ε² (:mod:`tirbc.cell.reference`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tirbc.cell.geometry import polygon_area
from tirbc.cell.reference import elastic_energy, link_geometry


def enclosed_area(membrane_m: np.ndarray) -> float:
    """P: area of the membrane polygon (n, 2) in ring order, counter-clockwise [m²]."""
    return polygon_area(membrane_m)


def centroid(membrane_m: np.ndarray) -> np.ndarray:
    """Area centroid of the membrane polygon (n, 2) -> (2,) [m]."""
    x, y = np.asarray(membrane_m, dtype=float).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    a = 0.5 * cross.sum()
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * a)


def deformation_index(membrane_m: np.ndarray, flow_direction=(1.0, 0.0)) -> float:
    """DI = L / D: extent of the membrane particles along ``flow_direction`` over their extent
    across it."""
    d = np.asarray(flow_direction, dtype=float)
    d = d / np.linalg.norm(d)
    pts = np.asarray(membrane_m, dtype=float)
    along = pts @ d
    across = pts @ np.array([-d[1], d[0]])
    return float(np.ptp(along) / np.ptp(across))


def link_strains(positions_m, links, rest_length_m) -> np.ndarray:
    """(L − L0)/L0 of each link, (m,)."""
    return link_geometry(positions_m, links, rest_length_m)[2]


def outline(membrane_m: np.ndarray) -> np.ndarray:
    """The membrane polygon closed for drawing: (n + 1, 2), the first point repeated at the end."""
    pts = np.asarray(membrane_m, dtype=float)
    return np.vstack([pts, pts[:1]])


@dataclass(frozen=True)
class CellObservables:
    """One cell at one time.

    Attributes:
        area_m2: P, the membrane polygon area [m²].
        area_ratio: E = P / P0.
        deformation_index: DI = L / D along / across the flow direction.
        centroid_m: (2,) area centroid [m].
        velocity_m_s: (2,) mean particle velocity [m/s].
        max_abs_strain: largest |ε| over the cell's links.
        elastic_energy_j: Σ ½ Ks L0 ε² [J].
    """

    area_m2: float
    area_ratio: float
    deformation_index: float
    centroid_m: np.ndarray
    velocity_m_s: np.ndarray
    max_abs_strain: float
    elastic_energy_j: float


def observe(
    positions_m,
    velocities_m_s,
    n_membrane: int,
    links,
    rest_length_m,
    ks_n,
    rest_area_m2: float,
    flow_direction=(1.0, 0.0),
) -> CellObservables:
    """Observables of one cell from its particles (membrane first) and links (local indices)."""
    membrane = np.asarray(positions_m, dtype=float)[:n_membrane]
    area = enclosed_area(membrane)
    return CellObservables(
        area_m2=area,
        area_ratio=area / rest_area_m2,
        deformation_index=deformation_index(membrane, flow_direction),
        centroid_m=centroid(membrane),
        velocity_m_s=np.asarray(velocities_m_s, dtype=float).mean(axis=0),
        max_abs_strain=float(np.abs(link_strains(positions_m, links, rest_length_m)).max()),
        elastic_energy_j=elastic_energy(positions_m, links, rest_length_m, ks_n),
    )
