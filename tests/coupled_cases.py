"""Small coupled set-ups shared by the coupling tests and the coupling benchmark."""

from __future__ import annotations

import numpy as np

from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics, scaled_for_similarity
from tirbc.coupling import CouplingConfig
from tirbc.fluid.boundaries import Axis, Periodic, Side, Wall
from tirbc.fluid.config import FluidConfig
from tirbc.fluid.solver import FluidSolver
from tirbc.simulation import Simulation
from tirbc.units import nu_from_tau, similar_flow

CELL_DIAMETER_M = 7.82e-6


def coupled(
    nx: int,
    ny: int,
    nodes_per_diameter: float,
    center_lu: tuple[float, float],
    channel: bool = False,
    peak_velocity_lu: float = 0.0,
    stream_lu: float = 0.0,
    tau: float = 0.8,
    coupling: CouplingConfig | None = None,
    stiffness: float = 1.0,
    streaming: str = "auto",
    more_centers_lu: tuple = (),
) -> Simulation:
    """One red cell in a periodic box (``channel=False``) or a channel with walls at the bottom and
    top, periodic in x, driven by the body force of a Poiseuille flow of ``peak_velocity_lu``.

    The lattice is set up for a 1 mm/s flow over one cell diameter at 0.02 lattice velocity and
    ``tau`` (similarity scaling), the cell scaled with it; ``stiffness`` multiplies Ks and Av;
    ``streaming`` is the fluid's (:class:`~tirbc.fluid.config.FluidConfig`); ``more_centers_lu``:
    the centres of further cells, after the first.
    The fluid starts at rest, or as a uniform stream ``stream_lu`` along x, or as the Poiseuille
    profile.
    """
    dx = CELL_DIAMETER_M / nodes_per_diameter
    flow = similar_flow(
        length_m=CELL_DIAMETER_M,
        velocity_m_s=1e-3,
        nodes_per_length=nodes_per_diameter,
        velocity_lu=0.02,
        tau=tau,
    )
    assert abs(flow.units.dx_m - dx) < 1e-15
    base = CellParams()
    base = CellParams(
        ks_membrane_paper=base.ks_membrane_paper * stiffness,
        av_membrane_paper=base.av_membrane_paper * stiffness,
        ks_cytosol_paper=base.ks_cytosol_paper * stiffness,
        av_cytosol_paper=base.av_cytosol_paper * stiffness,
    )
    params = scaled_for_similarity(base, flow.similarity)
    if channel:
        nu = nu_from_tau(tau)
        g = 8.0 * nu * peak_velocity_lu / ny**2
        boundaries = (Periodic(Axis.X), Wall(Side.BOTTOM), Wall(Side.TOP))
        config = FluidConfig(
            nx=nx, ny=ny, tau=tau, boundaries=boundaries, body_force=(g, 0.0), streaming=streaming
        )
    else:
        boundaries = (Periodic(Axis.X), Periodic(Axis.Y))
        config = FluidConfig(nx=nx, ny=ny, tau=tau, boundaries=boundaries, streaming=streaming)
    fluid = FluidSolver(config)
    u = np.zeros((nx, ny, 2))
    if channel:
        y = np.arange(ny) + 0.5
        u[:, :, 0] = 4.0 * peak_velocity_lu * y * (ny - y) / ny**2
    else:
        u[:, :, 0] = stream_lu
    fluid.initialize(u=u)
    placements = [Placement(center_m=(x * dx, y * dx)) for x, y in (center_lu, *more_centers_lu)]
    cells = CellModel.from_cells(params, placements, Dynamics(dt_s=flow.units.dt_s))
    return Simulation(fluid, cells, flow.units, coupling)


def centroid_lu(sim: Simulation) -> np.ndarray:
    return sim.cells.observe(0).centroid_m / sim.units.dx_m


def cell_velocity_lu(sim: Simulation) -> np.ndarray:
    v = sim.cells.velocities()[sim.cells.slices[0].particles].mean(axis=0)
    return v * sim.units.dt_s / sim.units.dx_m
