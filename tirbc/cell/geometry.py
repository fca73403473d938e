"""Evans–Fung biconcave contour of a red cell, sampled into membrane and cytosol particles.

Pure numpy; lengths in metres unless a name says otherwise.

The cell is the meridional cross-section of the Evans & Fung (1972) axisymmetric profile

    z(x) = ± (R0/2) sqrt(1 − ρ²) (C0 + C2 ρ² + C4 ρ⁴),   ρ = x / R0,  −1 ≤ ρ ≤ 1,

with dimensionless C0, C2, C4 (the seed's eq. 5 prints R0 instead of R0/2 in front and gives the
coefficients in µm; that form is dimensionally inconsistent). The closed contour is written with one
smooth periodic parameter θ ∈ [0, 2π):

    x(θ) = R0 cos θ,   y(θ) = (R0/2) sin θ (C0 + C2 cos²θ + C4 cos⁴θ),

which runs counter-clockwise from the right tip (θ = 0) over the upper surface to the left tip
(θ = π) and back along the lower surface. At the tips dz/dx is infinite but (x(θ), y(θ)) is
smooth, so arc length is integrated accurately in θ.

Body frame: the cell's symmetry axis (its diameter) along x, its centre at the origin. Placing a
cell rotates that frame by an angle and moves the origin to a centre (:func:`place`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

MICROMETRE = 1.0e-6
"""Metres per micrometre."""

_ARC_SAMPLES = 1 << 15
"""Points of the θ grid used to tabulate arc length (periodic trapezoid rule; the cumulative
arc-length error is O(h²) ≈ 1e-9 of the perimeter)."""


@dataclass(frozen=True)
class EvansFung:
    """Evans–Fung shape coefficients (isotonic values of Evans & Fung 1972).

    Attributes:
        radius_m: R0, half the cell diameter [m].
        c0, c2, c4: dimensionless coefficients of the thickness polynomial.
    """

    radius_m: float = 3.91 * MICROMETRE
    c0: float = 0.207161
    c2: float = 2.002558
    c4: float = -1.122762

    def __post_init__(self):
        if not (self.radius_m > 0) or not math.isfinite(self.radius_m):
            raise ValueError(f"radius_m={self.radius_m!r}: must be a finite number > 0")
        rho = np.linspace(0.0, 1.0, 1001)
        if np.any(self._poly(rho) <= 0):
            raise ValueError(
                f"c0={self.c0}, c2={self.c2}, c4={self.c4}: the thickness polynomial must stay > 0 "
                "on 0 <= rho <= 1, or the contour crosses itself"
            )

    def _poly(self, rho2_or_rho, squared: bool = False):
        r2 = rho2_or_rho if squared else np.asarray(rho2_or_rho) ** 2
        return self.c0 + self.c2 * r2 + self.c4 * r2**2

    # --- analytic facts --------------------------------------------------------------------
    def half_thickness(self, x_m):
        """z(x) >= 0: half the thickness at distance x from the axis [m]; 0 outside |x| <= R0."""
        rho = np.clip(np.abs(np.asarray(x_m, dtype=float)) / self.radius_m, 0.0, 1.0)
        return 0.5 * self.radius_m * np.sqrt(1.0 - rho**2) * self._poly(rho)

    def thickness(self, x_m):
        """Full thickness h(x) = 2 z(x) [m]."""
        return 2.0 * self.half_thickness(x_m)

    @property
    def diameter_m(self) -> float:
        return 2.0 * self.radius_m

    @property
    def dimple_thickness_m(self) -> float:
        """Thickness on the axis, h(0) = R0 C0 [m]."""
        return self.radius_m * self.c0

    def rim(self) -> tuple[float, float]:
        """(ρ, h) at the thickest point of the rim.

        With s = ρ², h² ∝ (1 − s) P(s)² with P(s) = C0 + C2 s + C4 s²; it is stationary where
        (1 − s) P'(s) = P(s) / 2, a quadratic in s whose root in (0, 1) is the rim.
        """
        # (1 - s)(C2 + 2 C4 s) - (C0 + C2 s + C4 s^2)/2 = 0
        a = -2.0 * self.c4 - 0.5 * self.c4
        b = 2.0 * self.c4 - self.c2 - 0.5 * self.c2
        c = self.c2 - 0.5 * self.c0
        roots = np.roots([a, b, c])
        s = [r.real for r in roots if abs(r.imag) < 1e-12 and 0.0 < r.real < 1.0]
        best = max(s, key=lambda v: (1.0 - v) * self._poly(v, squared=True) ** 2)
        rho = math.sqrt(best)
        return rho, float(self.thickness(rho * self.radius_m))

    @property
    def area_m2(self) -> float:
        """Enclosed area of the cross-section, A0 = π R0² (C0/2 + C2/8 + C4/16) [m²]
        (∫ sqrt(1−ρ²) ρ^(2k) dρ over [−1, 1] is π/2, π/8, π/16 for k = 0, 1, 2)."""
        return math.pi * self.radius_m**2 * (self.c0 / 2 + self.c2 / 8 + self.c4 / 16)

    @property
    def rim_centroid_x_m(self) -> float:
        """x of the centroid of the half section x > 0 [m]:
        x̄ = R0³ (C0/3 + 2 C2/15 + 8 C4/105) / (A0/2), from ∫₀¹ ρ^(2k+1) sqrt(1−ρ²) dρ = 1/3,
        2/15, 8/105."""
        moment = self.radius_m**3 * (self.c0 / 3 + 2 * self.c2 / 15 + 8 * self.c4 / 105)
        return moment / (0.5 * self.area_m2)

    # --- the contour -------------------------------------------------------------------------
    def point(self, theta):
        """Contour points at parameter θ, shape θ.shape + (2,) [m]."""
        theta = np.asarray(theta, dtype=float)
        c = np.cos(theta)
        x = self.radius_m * c
        y = 0.5 * self.radius_m * np.sin(theta) * self._poly(c)
        return np.stack([x, y], axis=-1)

    def speed(self, theta):
        """|d(x, y)/dθ| [m per radian]."""
        theta = np.asarray(theta, dtype=float)
        c, s = np.cos(theta), np.sin(theta)
        dx = -self.radius_m * s
        poly = self._poly(c)
        dpoly = -(2 * self.c2 * c + 4 * self.c4 * c**3) * s
        dy = 0.5 * self.radius_m * (c * poly + s * dpoly)
        return np.hypot(dx, dy)

    def _arc_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(θ, s(θ)) on _ARC_SAMPLES + 1 points, read-only: made once per shape (a scene's set-up
        asked for it 46 times, 0.3 s)."""
        return _arc_table(self)

    @property
    def perimeter_m(self) -> float:
        """Contour length [m] (periodic trapezoid rule, spectrally accurate)."""
        return float(self._arc_table()[1][-1])

    def arc_length_parameters(self, n: int, start_theta: float = 0.0) -> np.ndarray:
        """θ of ``n`` points spaced evenly in arc length, the first at ``start_theta``."""
        theta, s = self._arc_table()
        total = s[-1]
        s0 = np.interp(start_theta % (2 * math.pi), theta, s)
        targets = (s0 + total * np.arange(n) / n) % total
        th = np.interp(targets, s, theta)
        # one Newton step on s(θ) = target with the exact speed removes the interpolation error
        th = th - (np.interp(th, theta, s) - targets) / self.speed(th)
        return th


@functools.lru_cache(maxsize=32)
def _arc_table(shape: EvansFung) -> tuple[np.ndarray, np.ndarray]:
    theta = np.linspace(0.0, 2.0 * math.pi, _ARC_SAMPLES + 1)
    sp = shape.speed(theta)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (sp[1:] + sp[:-1]) * np.diff(theta))])
    theta.setflags(write=False)
    s.setflags(write=False)
    return theta, s


def membrane_points(shape: EvansFung, n: int) -> np.ndarray:
    """``n`` membrane particles evenly spaced in arc length, counter-clockwise, particle 0 at the
    right tip (θ = 0). For n divisible by 4, particles n/4, n/2, 3n/4 sit at the upper dimple, the
    left tip and the lower dimple, so the particle set has both mirror symmetries of the shape.

    Returns:
        (n, 2) positions in the body frame [m].
    """
    if n < 4:
        raise ValueError(f"n_membrane={n!r}: at least 4 membrane particles are needed (limit 4)")
    return shape.point(shape.arc_length_parameters(n))


def cytosol_points(shape: EvansFung) -> np.ndarray:
    """Three cytosol particles on the symmetry axis: the left rim centroid, the centre, the right
    rim centroid (centroids of the halves x < 0 and x > 0 of the section; ±2.198 µm for the
    isotonic shape). Each stands for the cytoplasm of its part of the cell; the centre one sits
    between the two dimple walls.

    Returns:
        (3, 2) positions in the body frame [m], ordered left, centre, right.
    """
    xr = shape.rim_centroid_x_m
    return np.array([[-xr, 0.0], [0.0, 0.0], [xr, 0.0]])


def particle_spacing(shape: EvansFung, n_membrane: int) -> float:
    """d_p = contour length / number of membrane particles (the seed's drag diameter) [m]."""
    return shape.perimeter_m / n_membrane


def place(points: np.ndarray, center_m=(0.0, 0.0), angle_rad: float = 0.0) -> np.ndarray:
    """Rotate body-frame points by ``angle_rad`` (counter-clockwise) about the origin, then move the
    origin to ``center_m``. Shape (n, 2) in and out [m]."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(points, dtype=float) @ rot.T + np.asarray(center_m, dtype=float)


def polygon_area(points: np.ndarray) -> float:
    """Signed area of a closed polygon (shoelace; > 0 counter-clockwise). Points (n, 2)."""
    x, y = np.asarray(points, dtype=float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
