"""D2Q9 velocity set, defined once; everything else is derived from it.

Directions (x to the right, y up)::

    6  2  5
    3  0  1
    7  4  8

``E[i]`` is the lattice velocity of direction i (integers), ``W[i]`` its weight, ``OPP[i]`` the
direction with ``E[OPP[i]] == -E[i]``. The equilibrium (seed eq. 22 with its typo corrected: the last
term is -u^2/(2 cs^2)) is

    f_eq_i = rho W_i (1 + e_i.u / cs^2 + (e_i.u)^2 / (2 cs^4) - u.u / (2 cs^2)).

The numpy functions here are the reference the Taichi kernels are tested against.
"""

from __future__ import annotations

import numpy as np

from tirbc.units import CS2

Q = 9
E = np.array(
    [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.int64
)
"""Lattice velocities, shape (9, 2)."""
W = np.array([4 / 9] + [1 / 9] * 4 + [1 / 36] * 4)
"""Weights, shape (9,)."""
OPP = np.array([int(np.flatnonzero((E == -e).all(axis=1))[0]) for e in E], dtype=np.int64)
"""Opposite directions, shape (9,), derived from E."""


def equilibrium(rho: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Second-order BGK equilibrium.

    Args:
        rho: density, shape S (any).
        u: velocity, shape S + (2,).

    Returns:
        f_eq of shape (9,) + S.
    """
    rho = np.asarray(rho, dtype=float)
    u = np.asarray(u, dtype=float)
    eu = np.einsum("qd,...d->q...", E.astype(float), u)
    uu = np.einsum("...d,...d->...", u, u)
    w = W.reshape((Q,) + (1,) * rho.ndim)
    return rho * w * (1.0 + eu / CS2 + 0.5 * eu**2 / CS2**2 - 0.5 * uu / CS2)


def moments(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Density and velocity of populations ``f`` of shape (9,) + S: rho (S), u (S + (2,))."""
    rho = f.sum(axis=0)
    mom = np.einsum("qd,q...->...d", E.astype(float), f)
    return rho, mom / rho[..., None]


def vorticity(u: np.ndarray, dx: float) -> np.ndarray:
    """omega = du_y/dx - du_x/dy of a (nx, ny, 2) nodal velocity field on nodes ``dx`` apart, as
    (nx, ny): second-order central differences inside, first-order one-sided ones on the edges
    (``np.gradient``). Units: those of u over those of dx."""
    return np.gradient(u[..., 1], dx, axis=0) - np.gradient(u[..., 0], dx, axis=1)
