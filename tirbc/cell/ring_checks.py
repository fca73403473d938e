"""How a membrane ring stands against itself: its least self gap and whether it crosses itself.

Pure numpy. A ring is the (n, 2) closed polygon of one cell's membrane particles in ring order
[m], segment k running from point k to point k + 1 (the last back to the first).
"""

from functools import lru_cache

import numpy as np


def _segments(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(ring, dtype=float)
    return a, np.roll(a, -1, axis=0)


def least_self_gap(ring: np.ndarray) -> float:
    """The smallest distance from a point of ``ring`` to a segment of it that does not end at
    that point [m]: the gap the membrane's self-repulsion (:class:`tirbc.cell.contact.CellContact`,
    ``self_range_m``) must stay below for the ring to feel none of it. For the rest red cell it is
    the thickness across its waist."""
    a, b = _segments(ring)
    n = len(a)
    e = b - a  # (n, 2) segment k
    d = a[:, None, :] - a[None, :, :]  # (n, n, 2) point i from segment k's start
    t = np.clip(np.einsum("ikc,kc->ik", d, e) / np.einsum("kc,kc->k", e, e), 0.0, 1.0)
    dist = np.linalg.norm(d - t[..., None] * e[None, :, :], axis=2)
    i, k = np.indices((n, n))
    dist[(i == k) | (i == (k + 1) % n)] = np.inf  # the two segments that end at point i
    return float(dist.min())


@lru_cache(maxsize=8)
def _segment_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (k, m), k < m, of an n-gon's segments that share no point."""
    k, m = np.triu_indices(n, 2)
    keep = ~((k == 0) & (m == n - 1))  # the last segment ends where the first starts
    return k[keep], m[keep]


def _side(p, q, r):
    """The sign of the turn p -> q -> r, over the last axis's (x, y)."""
    return np.sign(
        (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
        - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    )


def _crossing(a, b, k, m):
    """Whether segments k and m (ends a, b along the second-to-last axis) cross properly."""
    ak, bk, am, bm = a[..., k, :], b[..., k, :], a[..., m, :], b[..., m, :]
    return (_side(ak, bk, am) * _side(ak, bk, bm) < 0) & (_side(am, bm, ak) * _side(am, bm, bk) < 0)


def crossed_rings(rings) -> np.ndarray:
    """(C,) bool: which of the C ``rings`` (each (n, 2); the rings of one length in one numpy
    pass) cross themselves, as :func:`self_crossings` finds it."""
    rings = [np.asarray(ring, dtype=float) for ring in rings]
    out = np.zeros(len(rings), dtype=bool)
    for n in {len(ring) for ring in rings}:
        which = [c for c, ring in enumerate(rings) if len(ring) == n]
        a = np.stack([rings[c] for c in which])
        k, m = _segment_pairs(n)
        out[which] = _crossing(a, np.roll(a, -1, axis=1), k, m).any(axis=1)
    return out


def self_crossings(ring: np.ndarray) -> list[tuple[int, int]]:
    """The pairs (k, m), k < m, of segments of ``ring`` that do not share a point and cross (a
    proper crossing: each segment's ends strictly on either side of the other's line). Empty for
    a simple polygon."""
    a, b = _segments(ring)
    k, m = _segment_pairs(len(a))
    cross = _crossing(a, b, k, m)
    return [(int(x), int(y)) for x, y in zip(k[cross], m[cross], strict=True)]
