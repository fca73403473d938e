"""The BGK bound's shortcuts give what the whole wavevector grid gives: one of each pair (k, -k)
the same spectral radius, the bisection that tries its least stable modes first the same speeds
as a plain bisection over every mode."""

import numpy as np
import pytest

from tirbc.fluid import stability
from tirbc.lattice import E


def whole_grid_radius(tau: float, u, samples: int) -> float:
    """Largest |eigenvalue| of the amplification matrix over every k of the grid, written out."""
    e = np.asarray(E, dtype=float)
    collide = np.eye(9) - (np.eye(9) - stability.equilibrium_jacobian(u)) / tau
    k = 2 * np.pi * np.arange(samples) / samples
    kx, ky = (a.ravel() for a in np.meshgrid(k, k, indexing="ij"))
    phase = np.exp(-1j * (kx[:, None] * e[None, :, 0] + ky[:, None] * e[None, :, 1]))
    return float(np.abs(np.linalg.eigvals(phase[:, :, None] * collide[None])).max())


def plain_bisection(tau: float, direction_deg: float, samples: int) -> float:
    d = np.array([np.cos(np.radians(direction_deg)), np.sin(np.radians(direction_deg))])
    lo, hi = 0.0, 0.7
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        if whole_grid_radius(tau, mid * d, samples) <= 1 + stability.RADIUS_TOLERANCE:
            lo = mid
        else:
            hi = mid
    return lo


@pytest.mark.parametrize("samples", [15, 16])
def test_one_wavevector_of_each_pair_gives_the_radius_of_the_whole_grid(samples):
    """Odd and even grids (an even one holds modes that are their own mirror, k = -k mod 2π).
    The radii differ by round-off only: -k is 2π - k on the grid, computed apart."""
    rng = np.random.default_rng(3)
    for tau in (0.51, 0.8, 1.5):
        for u in rng.uniform(-0.3, 0.3, size=(3, 2)):
            half = stability.amplification_radius(tau, u, samples)
            assert half == pytest.approx(whole_grid_radius(tau, u, samples), rel=1e-13, abs=0)


@pytest.mark.parametrize("tau", [0.505, 0.6, 1.0])
@pytest.mark.parametrize("direction_deg", stability.DIRECTIONS_DEG)
def test_the_bisection_finds_the_speed_a_plain_bisection_over_every_mode_finds(tau, direction_deg):
    samples = 16  # small, for the plain bisection's cost; the guard's 64 works the same way
    expected = plain_bisection(tau, direction_deg, samples)
    assert stability.max_stable_speed(tau, direction_deg, samples) == expected
