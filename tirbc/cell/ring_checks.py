"""How a membrane ring stands against itself: its least self gap and whether it crosses itself.

Pure numpy. A ring is the (n, 2) closed polygon of one cell's membrane particles in ring order
[m], segment k running from point k to point k + 1 (the last back to the first).
"""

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


def self_crossings(ring: np.ndarray) -> list[tuple[int, int]]:
    """The pairs (k, m), k < m, of segments of ``ring`` that do not share a point and cross (a
    proper crossing: each segment's ends strictly on either side of the other's line). Empty for
    a simple polygon."""
    a, b = _segments(ring)
    n = len(a)
    k, m = np.triu_indices(n, 2)
    keep = ~((k == 0) & (m == n - 1))  # the last segment ends where the first starts

    def side(p, q, r):
        return np.sign(
            (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
        )

    k, m = k[keep], m[keep]
    cross = (side(a[k], b[k], a[m]) * side(a[k], b[k], b[m]) < 0) & (
        side(a[m], b[m], a[k]) * side(a[m], b[m], b[k]) < 0
    )
    return [(int(x), int(y)) for x, y in zip(k[cross], m[cross], strict=True)]
