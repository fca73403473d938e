"""What is measured of the lattice, the part of :class:`~tirbc.fluid.solver.FluidSolver` that
reduces (a mixin): the health check (finite and positive density, Mach), the totals of mass and
momentum, the forces on obstacles and walls, and the mass correction."""

import numpy as np
import taichi as ti

from tirbc.fieldcopy import read_field
from tirbc.fluid.boundaries import Side
from tirbc.fluid.diagnostics import DivergenceError
from tirbc.fluid.kernels import (
    WT,
)
from tirbc.fluid.rasterize import (
    SOLID,
    side_owner,
)
from tirbc.fluid.stability import ALWAYS_STABLE_SPEED, max_stable_speed
from tirbc.launch import launch
from tirbc.oriented import data_oriented
from tirbc.units import CS

HUGE_DENSITY = 1e30
"""A density above this counts as diverged (it overflows f32 soon after)."""


@data_oriented
class FluidMeasures:
    """The lattice's reductions and checks (module docstring)."""

    # ------------------------------------------------------------------ diagnostics
    def check_health(self) -> None:
        """Raise :class:`DivergenceError` naming the step, node and reason if the state is broken:
        a NaN or infinite population, a density <= 0, or (with ``config.check_stability``) a
        speed beyond the BGK linear stability bound at tau (:mod:`tirbc.fluid.stability`)."""
        launch(self, "_check", self.cur)
        count, first = read_field(self, "_health")
        if count:
            x, y = divmod(int(first), self.ny)
            f = self.populations()[x, y]
            finite = np.all(np.isfinite(f))
            what = "density is <= 0" if finite else "a population is NaN or infinite"
            raise DivergenceError(
                step=self.time,
                location=(x, y),
                reason=f"{what} at {count} node(s)",
                hint=(
                    f"tau={self.config.tau}, max Mach before the failure {self.max_mach():.3g}; "
                    "raise tau, lower the lattice velocity or the forcing"
                ),
            )
        # measured by _check in the same pass
        speed = float(np.sqrt(read_field(self, "_health_speed2")))
        if speed > ALWAYS_STABLE_SPEED and self.config.check_stability:
            bound = max_stable_speed(float(self.config.tau))
            if speed > bound:
                u = np.linalg.norm(self.velocity(), axis=2)
                x, y = np.unravel_index(int(np.argmax(u)), u.shape)
                raise DivergenceError(
                    step=self.time,
                    location=(int(x), int(y)),
                    reason=(
                        f"the speed {speed:.3g} (Mach {speed / CS:.3g}) is beyond the BGK linear "
                        f"stability bound {bound:.3g} at tau={self.config.tau}"
                    ),
                    hint="lower the lattice velocity or the forcing, or raise tau",
                )

    def totals(self) -> dict:
        """Mass sum(f), momentum sum(rho u) and max Mach over non-solid nodes (float64 sums)."""
        launch(self, "_reduce", self.cur)
        mass, mx, my, umax2, nodes = read_field(self, "_sums")
        return {
            "mass": mass,
            "momentum": (mx, my),
            "max_mach": float(np.sqrt(umax2)) / CS,
            "nodes": int(nodes),
        }

    def total_mass(self) -> float:
        return self.totals()["mass"]

    def total_momentum(self) -> tuple[float, float]:
        return self.totals()["momentum"]

    def max_mach(self) -> float:
        return self.totals()["max_mach"]

    def obstacle_force(self, index: int = 0) -> np.ndarray:
        """Force (fx, fy) on obstacle ``index`` in the last step, by momentum exchange [lattice]."""
        return read_field(self, "owner_force")[self._owner(index)]

    def obstacle_torque(self, index: int = 0) -> float:
        """Torque on obstacle ``index`` about its shape's reference point in the last step."""
        return float(read_field(self, "owner_torque")[self._owner(index)])

    def wall_force(self, side) -> np.ndarray:
        """Force (fx, fy) on a wall side in the last step."""
        side = side if isinstance(side, Side) else Side(side)
        return read_field(self, "owner_force")[side_owner(self.config, side)]

    def _owner(self, index: int) -> int:
        n = len(self.config.obstacles())
        if not 0 <= index < n:
            raise ValueError(f"index={index!r}: this fluid has {n} obstacle(s)")
        return index

    @ti.kernel
    def _check(self, s: ti.i32):
        src, _next = ti.static(self.buffers.pair(s))
        self._health[0] = 0
        self._health[1] = self.nx * self.ny
        self._health_speed2[None] = 0.0
        for x, y in self.flag:
            if self.flag[x, y] != SOLID:
                rho = src[x, y].sum()
                # rho > 0 is false for NaN; the bound catches infinities
                if not (rho > 0 and rho < HUGE_DENSITY):
                    ti.atomic_add(self._health[0], 1)
                    ti.atomic_min(self._health[1], x * self.ny + y)
                _, ux, uy = self.node_moments(src, x, y)
                ti.atomic_max(self._health_speed2[None], ti.cast(ux * ux + uy * uy, ti.f64))

    @ti.func
    def _node_sums(self, src: ti.template(), x, y):
        """(mass, x momentum, y momentum, speed², 1) of a non-solid node, zeros for a solid one."""
        sums = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0], dt=ti.f64)
        if self.flag[x, y] != SOLID:
            rho, ux, uy = self.node_moments(src, x, y)
            sums = ti.Vector(
                [src[x, y].sum(), rho * ux, rho * uy, ux * ux + uy * uy, 1.0], dt=ti.f64
            )
        return sums

    @ti.kernel
    def _reduce(self, s: ti.i32):
        src, _next = ti.static(self.buffers.pair(s))
        for j in range(5):
            self._sums[j] = 0.0
        if ti.static(self.row_loops):
            # a row per iteration, summed locally: one atomic per row and sum, not per node (the
            # node-wise atomics took 5 ms at 512 x 128 on 2 threads)
            for y in range(self.ny):
                row = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0], dt=ti.f64)
                for x in range(self.nx):
                    n = self._node_sums(src, x, y)
                    row[0] += n[0]
                    row[1] += n[1]
                    row[2] += n[2]
                    row[3] = ti.max(row[3], n[3])
                    row[4] += n[4]
                for j in ti.static((0, 1, 2, 4)):
                    ti.atomic_add(self._sums[j], row[j])
                ti.atomic_max(self._sums[3], row[3])
        else:
            for x, y in self.flag:
                n = self._node_sums(src, x, y)
                for j in ti.static((0, 1, 2, 4)):
                    ti.atomic_add(self._sums[j], n[j])
                ti.atomic_max(self._sums[3], n[3])

    @ti.kernel
    def _shift_density(self, s: ti.i32, delta: ti.f64):
        src, _next = ti.static(self.buffers.pair(s))
        # plain stores, not `+=`: each node is its own, and Taichi makes `+=` on another field
        # than the one looped over an atomic add
        shift = ti.Vector([WT[i] * delta for i in range(9)], dt=src.dtype)  # rounded as before
        for x, y in self.flag:
            if self.flag[x, y] != SOLID:
                self.put(src, x, y, src[x, y] + shift)

    def add_mass(self, mass: float, nodes: int | None = None) -> None:
        """Spread ``mass`` (lattice units) evenly over the non-solid nodes, as a density change
        at rest (w_i delta on each population): momentum is unchanged. ``nodes``: their number,
        if known from :meth:`totals`."""
        if nodes is None:
            nodes = self.totals()["nodes"]
        if nodes:
            launch(self, "_shift_density", self.cur, float(mass) / nodes)
