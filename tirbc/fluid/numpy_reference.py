"""A plain, vectorised numpy D2Q9 BGK step on a fully periodic lattice.

It is the oracle the Taichi kernels are tested against and the numpy baseline of the benchmarks.
Populations are an array of shape (9, nx, ny) of post-collision values, as in the solver.
"""

from __future__ import annotations

import numpy as np

from tirbc.lattice import E, Q, W, equilibrium


def stream(f: np.ndarray) -> np.ndarray:
    """Periodic pull streaming: f_i(x) <- f_i(x - e_i), shape (9, nx, ny)."""
    return np.stack([np.roll(f[i], shift=tuple(E[i]), axis=(0, 1)) for i in range(Q)])


def collide(f: np.ndarray, tau: float, force=(0.0, 0.0)) -> np.ndarray:
    """BGK collision with Guo forcing for a uniform force density ``force``."""
    fx, fy = force
    rho = f.sum(axis=0)
    ux = (np.tensordot(E[:, 0].astype(float), f, axes=1) + 0.5 * fx) / rho
    uy = (np.tensordot(E[:, 1].astype(float), f, axes=1) + 0.5 * fy) / rho
    omega = 1.0 / tau
    out = f + omega * (equilibrium(rho, np.stack([ux, uy], axis=-1)) - f)
    if fx or fy:
        for i in range(Q):
            ex, ey = E[i]
            eu = ex * ux + ey * uy
            sx = 3.0 * (ex - ux) + 9.0 * eu * ex
            sy = 3.0 * (ey - uy) + 9.0 * eu * ey
            out[i] += (1.0 - 0.5 * omega) * W[i] * (sx * fx + sy * fy)
    return out


def step(f: np.ndarray, tau: float, force=(0.0, 0.0)) -> np.ndarray:
    """One stream-then-collide step."""
    return collide(stream(f), tau, force)
