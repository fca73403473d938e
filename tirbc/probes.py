"""Small runs that find out where a method fails, to hold the predicted bounds against.

* :func:`uniform_flow`: a periodic lattice at a uniform velocity plus a small density perturbation
  (the BGK bound, :mod:`tirbc.fluid.stability`);
* :func:`cell_energy_growth`: a cell network alone, perturbed from rest, at a given time step (the
  integrators' bounds, :mod:`tirbc.cell.stability`);
* :func:`translated_cell`: a rigid cell moved at a given speed through a periodic box (the moving
  boundary's bound, :func:`tirbc.simulation.membrane_speed_limit`).

Each switches the guards off (they would refuse the unstable points) and needs Taichi started.
"""

from __future__ import annotations

import math

import numpy as np

GROWTH_UNSTABLE = 1e3
"""A perturbation that grew by this factor (or a broken state) counts as unstable."""


def uniform_flow(tau: float, u, nodes: int = 64, steps: int = 3000, seed: int = 0) -> dict:
    """A periodic ``nodes`` x ``nodes`` lattice at uniform velocity ``u`` (2,) (lattice units)
    with a random density perturbation of rms 1e-6, run for ``steps`` steps.

    Returns ``{"stable", "growth", "steps"}``: growth is the rms density deviation over its start
    (inf once the lattice broke); unstable when it exceeds GROWTH_UNSTABLE or the lattice broke.
    """
    from tirbc.fluid.config import FluidConfig
    from tirbc.fluid.diagnostics import DivergenceError
    from tirbc.fluid.solver import FluidSolver

    u = tuple(float(c) for c in u)
    solver = FluidSolver(
        FluidConfig(
            nx=nodes, ny=nodes, tau=tau, initial_velocity=u, max_mach=1.0, check_stability=False
        )
    )
    rho = 1.0 + 1e-6 * np.random.default_rng(seed).standard_normal((nodes, nodes))
    solver.initialize(rho=rho, u=np.broadcast_to(np.array(u), (nodes, nodes, 2)))
    start, done, growth = float(np.std(rho)), 0, 1.0
    while done < steps:
        n = min(250, steps - done)
        solver.step(n)
        done += n
        try:
            solver.check_health()
        except DivergenceError:
            return {"stable": False, "growth": math.inf, "steps": done}
        growth = float(np.std(solver.density())) / start
        if not growth <= GROWTH_UNSTABLE:
            return {"stable": False, "growth": growth, "steps": done}
    return {"stable": True, "growth": growth, "steps": done}


def cell_energy_growth(model, dt_s: float, steps: int, seed: int = 0) -> float:
    """Elastic energy after ``steps`` steps of ``dt_s`` over the energy at the start, for
    ``model`` (a CellModel in still fluid) started from rest plus a perturbation of 1e-9 of its
    shortest link; inf when the state broke. Beyond the stability limit the fastest mode grows by the
    step's spectral radius each step."""
    model.set_time_step(dt_s, check_stability=False)
    x = np.concatenate([n.positions_m for n in model.networks])
    scale = float(model.layout.rest_length_m.min())
    x = x + 1e-9 * scale * np.random.default_rng(seed).standard_normal(x.shape)
    model.set_positions(x)
    model.set_velocities(np.zeros_like(x))
    model.set_fluid_velocity(np.zeros_like(x))
    model.set_external_forces(np.zeros_like(x))
    e0 = model.elastic_energy()
    model.step(steps)
    e = model.elastic_energy()
    return e / e0 if math.isfinite(e) else math.inf


def translated_cell(tau: float, speed_lu: float, resolution: float = 12.0, steps=None) -> dict:
    """A rigid red cell moved along x at ``speed_lu`` nodes per step through a periodic box of 4 x 2
    cell diameters at ``resolution`` nodes per diameter, until it has travelled two diameters
    (at least 300 and at most 3000 steps).

    Returns ``{"stable", "steps", "max_speed_ratio", "error"}``: max_speed_ratio is the peak
    fluid speed over the membrane's (None when broken); error the failure's message.
    """
    from tirbc.cell.model import CellModel
    from tirbc.cell.network import Placement
    from tirbc.cell.params import CellParams, Dynamics
    from tirbc.coupling import CouplingConfig
    from tirbc.fluid.config import FluidConfig
    from tirbc.fluid.diagnostics import DivergenceError
    from tirbc.fluid.solver import FluidSolver
    from tirbc.simulation import CouplingError, Simulation
    from tirbc.units import CS, PLASMA_NU_M2_S, LatticeUnits

    params = CellParams()
    dx = 2 * params.shape.radius_m / resolution
    units = LatticeUnits.from_viscosity(dx, tau, PLASMA_NU_M2_S)
    nx, ny = int(round(4 * resolution)), int(round(2 * resolution))
    fluid = FluidSolver(FluidConfig(nx=nx, ny=ny, tau=tau, check_stability=False))
    cells = CellModel.from_cells(
        params, [Placement(center_m=(0.5 * nx * dx, 0.5 * ny * dx))], Dynamics(dt_s=units.dt_s)
    )
    sim = Simulation(fluid, cells, units, CouplingConfig(), check_stability=False)
    cells.hold(0, (speed_lu * dx / units.dt_s, 0.0))
    if steps is None:
        steps = int(min(3000, max(300, 2 * resolution / speed_lu)))
    try:
        sim.run(steps, check_every=50)
    except (DivergenceError, CouplingError) as err:
        return {"stable": False, "steps": sim.steps, "max_speed_ratio": None, "error": str(err)}
    ratio = fluid.max_mach() * CS / speed_lu
    return {"stable": True, "steps": sim.steps, "max_speed_ratio": ratio, "error": ""}
