"""The lattice's state from and to numpy (a mixin of :class:`~tirbc.fluid.solver.FluidSolver`):
initialisation at equilibrium from density and velocity, the populations, and the density and
velocity of every node."""

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.fieldcopy import read_field
from tirbc.fluid.kernels import (
    density,
    feq,
)
from tirbc.fluid.rasterize import (
    SOLID,
)
from tirbc.launch import launch
from tirbc.oriented import data_oriented


@data_oriented
class FluidState:
    """The lattice's state from and to numpy (module docstring)."""

    # ------------------------------------------------------------------ state
    def initialize(self, rho: np.ndarray | None = None, u: np.ndarray | None = None) -> None:
        """Set populations to equilibrium.

        Args:
            rho: density, shape (nx, ny); default ``config.initial_density``.
            u: velocity, shape (nx, ny, 2); default ``config.initial_velocity``. Solid nodes get 0.
        """
        shape = (self.nx, self.ny)
        rho = np.full(shape, self.config.initial_density) if rho is None else np.asarray(rho, float)
        if u is None:
            u = np.broadcast_to(np.asarray(self.config.initial_velocity, float), shape + (2,))
        u = np.array(u, dtype=float)
        if rho.shape != shape or u.shape != shape + (2,):
            raise ValueError(
                f"initialize: rho of shape {rho.shape} and u of shape {u.shape}; "
                f"expected {shape} and {shape + (2,)}"
            )
        if not (np.all(np.isfinite(rho)) and np.all(rho > 0) and np.all(np.isfinite(u))):
            raise ValueError("initialize: rho must be finite and > 0, u finite")
        solid = self.raster.flag == SOLID
        u[solid] = 0.0
        dt = runtime.numpy_real()
        self.rho.from_numpy(rho.astype(dt))
        self.vel.from_numpy(u.astype(dt))
        if self.in_place:
            self.cur = 0  # the parity the equilibrium is written at
        self._init_equilibrium()
        self.time = 0
        self.moments_time = 0

    def set_populations(self, f: np.ndarray) -> None:
        """Load populations of shape (nx, ny, 9) into the current buffer (and update rho, u)."""
        f = np.asarray(f)
        if f.shape != (self.nx, self.ny, 9):
            raise ValueError(f"f of shape {f.shape}: expected {(self.nx, self.ny, 9)}")
        held = self.f.to_numpy()
        if self.in_place:
            held[0] = self.buffers.to_memory(f.astype(held.dtype), self.cur)
        else:
            held[self.cur] = f
        self.f.from_numpy(held)
        self.refresh_moments(force=True)

    def populations(self) -> np.ndarray:
        """Current (post-collision) populations, shape (nx, ny, 9)."""
        held = self.f.to_numpy()
        if self.in_place:
            return self.buffers.to_state(held[0], self.cur)
        return held[self.cur]

    def density(self) -> np.ndarray:
        """Density, shape (nx, ny)."""
        self.refresh_moments()
        return read_field(self, "rho")

    def velocity(self) -> np.ndarray:
        """Velocity, shape (nx, ny, 2); zero in solid nodes (of the geometry or covered by a
        cell)."""
        self.refresh_moments()
        return read_field(self, "vel")

    def refresh_moments(self, force: bool = False) -> None:
        """Bring ``rho`` and ``vel`` up to date with the current populations (if a step ran since
        they were last computed, or ``force``)."""
        if force or self.moments_time != self.time:
            launch(self, "_moments", self.cur)
            self.moments_time = self.time

    @ti.kernel
    def _init_equilibrium(self):
        for x, y in self.rho:
            e = feq(self.rho[x, y], self.vel[x, y][0], self.vel[x, y][1])
            if ti.static(self.in_place):
                start, _after = ti.static(self.buffers.pair(0))
                self.put(start, x, y, e)
            else:
                self.f[0, x, y] = e
                self.f[1, x, y] = e

    @ti.kernel
    def _moments(self, s: ti.i32):
        src, _next = ti.static(self.buffers.pair(s))
        for x, y in self.flag:
            if self.flag[x, y] != SOLID:
                rho, ux, uy = self.node_moments(src, x, y)
                self.rho[x, y] = rho
                self.vel[x, y] = ti.Vector([ux, uy])
            else:  # at rest; the density of the populations it holds (or held when covered)
                self.rho[x, y] = density(src[x, y])
                self.vel[x, y] = ti.Vector([0.0, 0.0])
