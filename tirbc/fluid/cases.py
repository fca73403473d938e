"""Validation cases with known answers, shared by the tests and ``scripts/validate_fluid.py``.

Each function builds a flow, runs it (to a steady state where the case is steady) and returns its
error against the analytic or benchmark answer. Lattice units throughout. Formulas:
``shared/reference/analytic_formulas.md``; cylinder benchmark: Schaefer & Turek (1996), case 2D-1.
"""

from __future__ import annotations

import math
import time

import numpy as np

from tirbc.fluid.boundaries import (
    InletMethod,
    InletProfile,
    Interpolation,
    MovingWall,
    Obstacle,
    Periodic,
    PressureOutlet,
    Side,
    VelocityInlet,
    Wall,
)
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.shapes import Circle, rectangle
from tirbc.fluid.solver import FluidSolver
from tirbc.units import nu_from_tau


def run_to_steady(
    solver: FluidSolver, rtol: float = 1e-9, chunk: int = 500, max_steps: int = 400_000
) -> int:
    """Step until the velocity changes by less than ``rtol`` (relative to its maximum) per step,
    averaged over ``chunk`` steps. Returns the steps taken; raises RuntimeError past ``max_steps``."""
    previous = solver.velocity()
    while solver.time < max_steps:
        solver.step(chunk)
        solver.check_health()
        current = solver.velocity()
        scale = max(np.abs(current).max(), 1e-30)
        if np.abs(current - previous).max() / (scale * chunk) < rtol:
            return solver.time
        previous = current
    raise RuntimeError(f"no steady state within {max_steps} steps (rtol={rtol})")


def observed_order(sizes, errors) -> float:
    """Least-squares slope of -log(error) against log(size)."""
    return float(-np.polyfit(np.log(sizes), np.log(errors), 1)[0])


def couette(
    ny: int = 16, wall_velocity: float = 0.05, tau: float = 0.8, streaming: str = "auto"
) -> dict:
    """Plane Couette flow: fixed bottom wall, top wall moving at ``wall_velocity``.
    Exact profile u = U (y + 1/2) / ny with half-way walls at y = -1/2 and ny - 1/2."""
    config = FluidConfig(
        nx=4,
        ny=ny,
        tau=tau,
        boundaries=(Periodic("x"), Wall(Side.BOTTOM), MovingWall(Side.TOP, wall_velocity)),
        streaming=streaming,
    )
    solver = FluidSolver(config)
    steps = run_to_steady(solver, rtol=1e-11)
    u = solver.velocity()[1, :, 0]
    exact = wall_velocity * (np.arange(ny) + 0.5) / ny
    return {"max_rel_err": float(np.abs(u - exact).max() / wall_velocity), "steps": steps}


def poiseuille_halfway(
    ny: int,
    tau: float = 0.8,
    peak_velocity: float = 0.05,
    rtol: float = 1e-11,
    streaming: str = "auto",
) -> dict:
    """Body-force-driven channel between half-way bounce-back walls (H = ny).
    u(y) = F/(2 nu) s (H - s), s = y + 1/2, peak F H^2 / (8 nu). ``rtol``: the steady-state
    test of :func:`run_to_steady` (in f32 no run gets below about 1e-9)."""
    nu = nu_from_tau(tau)
    force = 8.0 * nu * peak_velocity / ny**2
    config = FluidConfig(
        nx=3,
        ny=ny,
        tau=tau,
        boundaries=(Periodic("x"), Wall(Side.BOTTOM), Wall(Side.TOP)),
        body_force=(force, 0.0),
        streaming=streaming,
    )
    solver = FluidSolver(config)
    steps = run_to_steady(solver, rtol=rtol)
    s = np.arange(ny) + 0.5
    exact = force / (2 * nu) * s * (ny - s)
    u = solver.velocity()[1, :, 0]
    wall = solver.wall_force(Side.BOTTOM)[0] + solver.wall_force(Side.TOP)[0]
    return {
        "l2_rel_err": _l2(u, exact),
        "steps": steps,
        "wall_force": float(wall),
        "body_force_total": float(force * config.nx * ny),
    }


def poiseuille_bouzidi(
    n: int,
    q: float,
    interpolation: Interpolation = Interpolation.LINEAR,
    tau: float = 0.8,
    peak_velocity: float = 0.05,
    streaming: str = "auto",
) -> dict:
    """Body-force channel whose walls cut the links at fraction ``q``.

    Fluid nodes y = 1..n; solid rows y = 0 and n + 1; walls at y = 1 - q and n + q (polygon
    obstacles), so the width is H = n - 1 + 2q. The analytic profile is the Poiseuille parabola
    between those walls."""
    if not 0 < q <= 1:
        raise ValueError(f"q={q!r}: must lie in (0, 1]")
    height = n - 1 + 2 * q
    nu = nu_from_tau(tau)
    force = 8.0 * nu * peak_velocity / height**2
    nx, ny = 3, n + 2
    y_bottom, y_top = 1.0 - q, n + q
    walls = (
        Obstacle(rectangle(-2.0, -1.0, nx + 1.0, y_bottom), interpolation, "bottom"),
        Obstacle(rectangle(-2.0, y_top, nx + 1.0, ny + 1.0), interpolation, "top"),
    )
    config = FluidConfig(
        nx=nx,
        ny=ny,
        tau=tau,
        boundaries=(Periodic("x"), Periodic("y")) + walls,
        body_force=(force, 0.0),
        streaming=streaming,
    )
    solver = FluidSolver(config)
    y = np.arange(ny, dtype=float)
    s = y - y_bottom
    exact = force / (2 * nu) * s * (height - s)
    solver.initialize(
        u=np.stack([np.broadcast_to(np.clip(exact, 0, None), (nx, ny)), np.zeros((nx, ny))], -1)
    )
    steps = run_to_steady(solver, rtol=1e-11)
    u = solver.velocity()[1, 1 : n + 1, 0]
    return {"l2_rel_err": _l2(u, exact[1 : n + 1]), "steps": steps, "height": height}


def taylor_green(
    n: int = 32, tau: float = 0.8, u0: float = 0.02, decay: float = 0.5, streaming: str = "auto"
) -> dict:
    """Decaying Taylor-Green vortex in an n x n periodic box.

    The kinetic energy decays as exp(-4 nu k^2 t), k = 2 pi / n. The measured viscosity is the decay
    rate between the time the energy has fallen by a few percent (start-up transients gone) and the
    time it has fallen by the factor ``decay``."""
    k = 2 * math.pi / n
    x, y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    u = np.stack([-u0 * np.cos(k * x) * np.sin(k * y), u0 * np.sin(k * x) * np.cos(k * y)], -1)
    rho = 1.0 - 3.0 * (u0**2 / 4) * (np.cos(2 * k * x) + np.cos(2 * k * y))
    config = FluidConfig(nx=n, ny=n, tau=tau, streaming=streaming)
    solver = FluidSolver(config)
    solver.initialize(rho=rho, u=u)
    nu = nu_from_tau(tau)
    total = int(math.log(1 / decay) / (4 * nu * k * k))
    t1 = max(total // 10, 1)
    solver.step(t1)
    e1 = _kinetic(solver)
    solver.step(total - t1)
    e2 = _kinetic(solver)
    measured = math.log(e1 / e2) / (4 * k * k * (total - t1))
    return {
        "nu": nu,
        "nu_measured": measured,
        "nu_rel_err": abs(measured - nu) / nu,
        "steps": total,
    }


def cylinder_2d1(
    diameter: int = 20,
    u_mean: float = 0.05,
    interpolation: Interpolation = Interpolation.QUADRATIC,
    rtol: float = 1e-6,
    max_steps: int = 400_000,
    progress=None,
    streaming: str = "auto",
) -> dict:
    """Schaefer-Turek 2D-1: steady flow past a cylinder at Re = 20 in a 2.2 x 0.41 channel.

    ``diameter`` nodes per cylinder diameter D (0.1 m) fix dx; the channel is 4.1 D high (walls
    half-way outside the outermost nodes) and 22 D long; the cylinder centre is at (2 D, 2 D) from
    the inlet and the bottom wall. Parabolic inlet (non-equilibrium), pressure outlet. c_D and c_L
    are 2F/(rho U_mean^2 D) with F from momentum exchange; stops when c_D changes by less than
    ``rtol`` per 1000 steps."""
    d = int(diameter)
    ny = round(4.1 * d)
    if abs(ny - 4.1 * d) > 1e-9:
        raise ValueError(f"diameter={diameter!r}: 4.1 * diameter must be a whole number of nodes")
    nx = 22 * d + 1
    nu = u_mean * d / 20.0
    tau = 3 * nu + 0.5
    center = (2.0 * d, 2.0 * d - 0.5)
    config = FluidConfig(
        nx=nx,
        ny=ny,
        tau=tau,
        boundaries=(
            VelocityInlet(Side.LEFT, u_mean, InletProfile.PARABOLIC, InletMethod.NON_EQUILIBRIUM),
            PressureOutlet(Side.RIGHT, 1.0),
            Wall(Side.BOTTOM),
            Wall(Side.TOP),
            Obstacle(Circle(center, d / 2.0), interpolation, "cylinder"),
        ),
        streaming=streaming,
    )
    solver = FluidSolver(config)
    start = time.perf_counter()
    scale = 0.5 * u_mean**2 * d
    cd_old = math.inf
    while solver.time < max_steps:
        solver.step(1000)
        solver.check_health()
        fx, fy = solver.obstacle_force(0)
        cd, cl = fx / scale, fy / scale
        if progress is not None:
            progress(solver.time, cd, cl)
        if abs(cd - cd_old) < rtol * abs(cd):
            break
        cd_old = cd
    else:
        raise RuntimeError(f"cylinder: c_D not steady within {max_steps} steps")
    return {
        "cd": float(cd),
        "cl": float(cl),
        "diameter_nodes": d,
        "grid": (nx, ny),
        "tau": tau,
        "steps": solver.time,
        "seconds": time.perf_counter() - start,
    }


def _kinetic(solver: FluidSolver) -> float:
    u = solver.velocity()
    return float((solver.density() * (u**2).sum(-1)).sum())


def _l2(u, exact) -> float:
    return float(np.sqrt(((u - exact) ** 2).sum() / (exact**2).sum()))
