"""Shapes of static obstacles, in lattice units (node (i, j) sits at the point (i, j)).

A shape answers two questions, vectorised over numpy arrays:

* ``inside(x, y)``: is a point solid (bool array);
* ``link_fraction(x, y, dx, dy)``: for links that start at a fluid point (x, y) and end inside the
  shape at (x + dx, y + dy), the fraction q in (0, 1] of the link that lies in the fluid, i.e. the
  wall sits at (x, y) + q (dx, dy). These q drive interpolated bounce-back.

:class:`Circle` and :class:`Polygon` compute q exactly; :class:`ImplicitShape` wraps any
inside-function or signed-distance function and finds q by bisection (error below 1e-9 lattice units).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

BISECTION_STEPS = 40
"""Halvings of the unit link in :class:`ImplicitShape` (2^-40 ~ 1e-12 lattice units)."""


class Shape:
    """Interface of an obstacle shape (see module docstring)."""

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def link_fraction(
        self, x: np.ndarray, y: np.ndarray, dx: np.ndarray, dy: np.ndarray
    ) -> np.ndarray:
        raise NotImplementedError

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the shape."""
        raise NotImplementedError

    def reference_point(self) -> tuple[float, float]:
        """Point about which torques are reported."""
        xmin, xmax, ymin, ymax = self.bounds()
        return 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)


@dataclass(frozen=True)
class Circle(Shape):
    """Disc of ``radius`` about ``center`` (lattice units)."""

    center: tuple[float, float]
    radius: float

    def __post_init__(self):
        if not self.radius > 0:
            raise ValueError(f"radius={self.radius!r}: must be > 0")

    def inside(self, x, y):
        cx, cy = self.center
        return (np.asarray(x) - cx) ** 2 + (np.asarray(y) - cy) ** 2 <= self.radius**2

    def link_fraction(self, x, y, dx, dy):
        # |p + t d - c|^2 = r^2, p outside and p + d inside: the smaller root lies in (0, 1].
        px = np.asarray(x, float) - self.center[0]
        py = np.asarray(y, float) - self.center[1]
        dx = np.asarray(dx, float)
        dy = np.asarray(dy, float)
        a = dx * dx + dy * dy
        b = 2.0 * (px * dx + py * dy)
        c = px * px + py * py - self.radius**2
        disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
        return np.clip((-b - disc) / (2.0 * a), 0.0, 1.0)

    def bounds(self):
        cx, cy = self.center
        r = self.radius
        return cx - r, cx + r, cy - r, cy + r

    def reference_point(self):
        return tuple(self.center)


@dataclass(frozen=True)
class Polygon(Shape):
    """Simple polygon with vertices ``(n, 2)`` in order (either orientation), lattice units."""

    vertices: np.ndarray

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"vertices of shape {v.shape}: a polygon needs an (n >= 3, 2) array")
        if not np.all(np.isfinite(v)):
            raise ValueError("vertices: contain non-finite values")
        object.__setattr__(self, "vertices", v)

    def inside(self, x, y):
        # Even-odd rule, vectorised over points.
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        v = self.vertices
        result = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for (x0, y0), (x1, y1) in zip(v, np.roll(v, -1, axis=0), strict=True):
            crosses = (y0 > y) != (y1 > y)
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            result ^= crosses & (x < xc)
        return result

    def link_fraction(self, x, y, dx, dy):
        # Smallest t in [0, 1] where p + t d meets an edge a + s (b - a), s in [0, 1].
        px = np.asarray(x, float)
        py = np.asarray(y, float)
        dx = np.asarray(dx, float)
        dy = np.asarray(dy, float)
        best = np.full(np.broadcast(px, py, dx, dy).shape, np.inf)
        v = self.vertices
        for (ax, ay), (bx, by) in zip(v, np.roll(v, -1, axis=0), strict=True):
            ex, ey = bx - ax, by - ay
            denom = dx * ey - dy * ex
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((ax - px) * ey - (ay - py) * ex) / denom
                s = ((ax - px) * dy - (ay - py) * dx) / denom
            ok = (denom != 0) & (t >= 0) & (t <= 1) & (s >= 0) & (s <= 1)
            best = np.where(ok & (t < best), t, best)
        return np.clip(np.where(np.isfinite(best), best, 1.0), 0.0, 1.0)

    def bounds(self):
        v = self.vertices
        return v[:, 0].min(), v[:, 0].max(), v[:, 1].min(), v[:, 1].max()


@dataclass(frozen=True)
class ImplicitShape(Shape):
    """Shape given by a function that is <= 0 inside (a signed distance, or any level set).

    Args:
        level_set: f(x, y) -> array, vectorised; a point is solid where f <= 0.
        box: (xmin, xmax, ymin, ymax) enclosing the shape, lattice units.
        reference: point for torques (default: the box centre).
    """

    level_set: Callable[[np.ndarray, np.ndarray], np.ndarray]
    box: tuple[float, float, float, float]
    reference: tuple[float, float] | None = field(default=None)

    def inside(self, x, y):
        return np.asarray(self.level_set(np.asarray(x, float), np.asarray(y, float))) <= 0.0

    def link_fraction(self, x, y, dx, dy):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        lo = np.zeros(np.broadcast(x, y, dx, dy).shape)
        hi = np.ones_like(lo)
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            solid = self.inside(x + mid * dx, y + mid * dy)
            hi = np.where(solid, mid, hi)
            lo = np.where(solid, lo, mid)
        return 0.5 * (lo + hi)

    def bounds(self):
        return tuple(float(b) for b in self.box)

    def reference_point(self):
        return self.reference if self.reference is not None else super().reference_point()


def rectangle(x0: float, y0: float, x1: float, y1: float) -> Polygon:
    """Axis-aligned rectangle from corner (x0, y0) to (x1, y1) as a :class:`Polygon`."""
    return Polygon(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float))
