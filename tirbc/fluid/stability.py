"""Linear (von Neumann) stability of the D2Q9 BGK step about a uniform flow.

A small perturbation δf of the uniform equilibrium f_eq(1, u) evolves, one Fourier mode k at a
time, by the 9 x 9 amplification matrix

    G(k) = diag(exp(-i k . e_i)) (I - ω (I - J)),   J = ∂f_eq/∂f at (ρ = 1, u),

(collision, then streaming). The step is linearly stable when every eigenvalue of G(k) lies in the
unit disc for every k the lattice carries (Sterling & Chen 1996 did this analysis for BGK lattices).
The largest stable |u| depends on τ and on the flow's direction: about 0.42 for τ >= 0.8 along an axis
(where the rest population's equilibrium turns negative near |u| = 1 - 1/sqrt(3)), falling to about
0.1 as τ -> 1/2. :func:`max_stable_speed` finds it by bisection; :func:`check_flow_speed` is the guard
the fluid configuration applies to the speeds it knows before a run (initial, inlet, wall velocities).

The analysis is linear: it says nothing of shocks or of boundaries. ``scripts/stability_maps.py``
compares it with runs of a periodic lattice.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from tirbc.lattice import E, W

_E = np.asarray(E, dtype=float)
_W = np.asarray(W, dtype=float)

K_SAMPLES = 64
"""Wavenumbers per axis of the guard's k grid (2π m / K_SAMPLES): close to the continuous bound
(a 32-node grid sees fewer modes and can be more stable near τ = 1/2)."""
DIRECTIONS_DEG = (0.0, 22.5, 45.0)
"""Flow directions sampled (the lattice's symmetry maps every direction into 0..45 degrees)."""
RADIUS_TOLERANCE = 1e-9
"""Spectral radius allowed above 1: the conserved modes at k = 0 have eigenvalue 1 exactly."""
ALWAYS_STABLE_SPEED = 0.05
"""Below this |u| (lattice units) the guard does not compute: the bound on the K_SAMPLES grid is
above 0.09 for every τ from 0.5001 up (measured by :func:`max_stable_speed`)."""


def equilibrium_jacobian(u) -> np.ndarray:
    """J[i, j] = ∂f_eq_i / ∂f_j at density 1 and velocity ``u`` (2,), shape (9, 9)."""
    u = np.asarray(u, dtype=float)
    eu = _E @ u
    f0 = _W * (1 + 3 * eu + 4.5 * eu**2 - 1.5 * u @ u)
    dfeq_du = _W[:, None] * (3 * _E + 9 * eu[:, None] * _E - 3 * u[None, :])  # (9, 2)
    du_df = (_E - u).T  # ∂u/∂f_j = (e_j - u) / ρ, (2, 9)
    return f0[:, None] + dfeq_du @ du_df


@functools.lru_cache(maxsize=8)
def _phases(samples: int) -> np.ndarray:
    """exp(-i k . e_i) for one wavevector k of each pair (k, -k) of the samples x samples grid,
    shape (modes, 9). G(-k) is the complex conjugate of G(k) (the collision matrix is real), so
    both have eigenvalues of the same moduli and one of each pair is enough."""
    m = np.arange(samples)
    mx, my = (a.ravel() for a in np.meshgrid(m, m, indexing="ij"))
    flat = mx * samples + my
    mirror = ((-mx) % samples) * samples + (-my) % samples
    keep = flat <= mirror
    k = 2 * np.pi / samples
    kx, ky = k * mx[keep], k * my[keep]
    return np.exp(-1j * (kx[:, None] * _E[None, :, 0] + ky[:, None] * _E[None, :, 1]))


def _mode_radii(tau: float, u, phases: np.ndarray) -> np.ndarray:
    """Largest |eigenvalue| of G(k) for each row of ``phases`` (see :func:`_phases`)."""
    omega = 1.0 / tau
    collide = np.eye(9) - omega * (np.eye(9) - equilibrium_jacobian(u))
    return np.abs(np.linalg.eigvals(phases[:, :, None] * collide[None])).max(axis=1)


def amplification_radius(tau: float, u, samples: int = K_SAMPLES) -> float:
    """Largest |eigenvalue| of G(k) over a samples x samples grid of k, for flow velocity u (2,)."""
    return float(_mode_radii(tau, u, _phases(samples)).max())


HOT_MODES = 32
"""Wavevectors a bisection tries first: the least stable ones of its last full evaluation. One of
them past the bound settles an unstable speed without the rest of the grid."""


def _stable(tau: float, u, phases: np.ndarray, hot: np.ndarray) -> tuple[bool, np.ndarray]:
    """(every mode within the unit disc, the modes to try first next time). The verdict is that
    of the whole grid: a speed is unstable as soon as one mode is, stable only when all are."""
    if hot.size and _mode_radii(tau, u, phases[hot]).max() > 1 + RADIUS_TOLERANCE:
        return False, hot
    radii = _mode_radii(tau, u, phases)
    return bool(radii.max() <= 1 + RADIUS_TOLERANCE), np.argsort(radii)[-HOT_MODES:]


def _direction(deg: float) -> np.ndarray:
    return np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


def is_linearly_stable(tau: float, speed: float, samples: int = K_SAMPLES) -> bool:
    """True when a uniform flow of ``speed`` is linearly stable in every sampled direction."""
    return all(
        amplification_radius(tau, speed * _direction(d), samples) <= 1 + RADIUS_TOLERANCE
        for d in DIRECTIONS_DEG
    )


@functools.lru_cache(maxsize=256)
def max_stable_speed(
    tau: float, direction_deg: float | None = None, samples: int = K_SAMPLES
) -> float:
    """Largest linearly stable |u| (lattice units) at ``tau``, to 1e-4; along ``direction_deg``
    or, with None, the smallest over DIRECTIONS_DEG."""
    if direction_deg is None:
        return min(max_stable_speed(tau, d, samples) for d in DIRECTIONS_DEG)
    d = _direction(direction_deg)
    phases, hot = _phases(samples), np.arange(0)
    lo, hi = 0.0, 0.7
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        stable, hot = _stable(tau, mid * d, phases, hot)
        if stable:
            lo = mid
        else:
            hi = mid
    return lo


def check_flow_speed(tau: float, speed: float, name: str) -> None:
    """Raise ValueError when a uniform flow of ``speed`` (lattice units) at ``tau`` is linearly
    unstable, naming the parameter, its value, the bound and what to change."""
    if abs(speed) <= ALWAYS_STABLE_SPEED or is_linearly_stable(tau, abs(speed)):
        return
    bound = max_stable_speed(tau)
    raise ValueError(
        f"{name}={speed:.4g} lattice units at tau={tau}: beyond the BGK linear stability bound "
        f"|u| <= {bound:.3g} at this tau (docs/accuracy.md); lower the lattice velocity (finer dt) "
        "or raise tau, or pass check_stability=False to run it anyway"
    )
