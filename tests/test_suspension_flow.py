"""The suspension's observables on lattices whose answer is known. Plasma alone: the relative
viscosity divides the mean velocity of plasma alone, run on a lattice of PLASMA_COLUMNS columns,
by the suspension's; with no cells the suspension's lattice holds the same x-invariant flow, so
the ratio is 1 to round-off, and there is no discharge haematocrit. Cells held on the axis: the
flux is the same through every cross-section."""

import math

import numpy as np
import pytest

from tirbc.cell.network import Placement
from tirbc.scenes import suspension
from tirbc.scenes.building import poiseuille_body_force, walled_channel
from tirbc.scenes.suspension import Suspension
from tirbc.scenes.suspension_geometry import suspension_flow
from tirbc.units import nu_from_tau

pytestmark = pytest.mark.slow


def test_plasma_alone_on_the_suspension_lattice_has_relative_viscosity_one():
    v = Suspension.Spec.of({})
    plan = Suspension.plan(v)
    units, nx, ny = plan.flow.units, plan.nx, plan.ny
    nu = nu_from_tau(v["tau"])
    g = poiseuille_body_force(nu, units.velocity_to_lattice(v["velocity_um_s"] * 1e-6), ny)
    plasma_lu = Suspension._plasma_mean_velocity(v, nx, ny, g, nu)
    fluid = walled_channel(v, nx, ny, body_force=(g, 0.0))
    y = np.arange(ny) + 0.5
    u = np.zeros((nx, ny, 2))
    u[:, :, 0] = g / (2 * nu) * y * (ny - y)
    fluid.initialize(u=u)
    fluid.step(int(suspension.PLASMA_STEPS_PER_DIFFUSION * ny**2 / nu) + 1)
    to_si = units.dx_m / units.dt_s
    flow = suspension_flow(fluid.velocity()[..., 0], to_si, units.dx_m, [], [], plasma_lu * to_si)
    # the same steady flow on both lattices; its start decays as exp(-pi^2 nu t / W^2), to 1e-26
    assert flow["relative_apparent_viscosity"] == pytest.approx(1.0, abs=1e-12)
    assert math.isnan(flow["tube_over_discharge_haematocrit"])
    # and the plasma's mean is Poiseuille's, g ny^2 / (12 nu), up to the half-way walls' slip, a
    # second-order error measured at 1.04 / ny^2 at tau = 1 (ny = 31)
    exact = g * ny**2 / (12 * nu)
    assert plasma_lu == pytest.approx(exact, rel=1.5 / ny**2)
    assert plasma_lu > exact  # the slip adds to the flux


class _OnTheAxis(Suspension):
    """Two cells lying along the axis, half the channel apart."""

    @classmethod
    def placements(cls, v, plan, params):
        dx = plan.flow.units.dx_m
        length, width = plan.nx * dx, plan.ny * dx
        return [Placement(center_m=((0.25 + 0.5 * k) * length, 0.5 * width)) for k in range(2)]


def test_cells_held_on_the_axis_report_the_flux_a_clear_column_carries():
    """Two cells held on the axis at 1.2 U_0 in the suspension's channel. The fluid cannot pile
    up, so every cross-section carries the same flux: the mean velocity U the scene reports (the
    nodes' flux plus the cells') must be that of a column no cell reaches, and H_T / H_D is then
    U over the cells' velocity, from the flow alone. Up to how far the clear columns' fluxes are
    from one another: the lattice is slightly compressible, and the cells covering and uncovering
    nodes as they move send sound along the channel (the 14 clear columns differed by 5.1e-5 after
    8000 steps, U from their mean by 4.0e-5). Counting each cell's polygon area instead of the
    nodes it covers (0.90 of it at 12 nodes) put U 0.19% to 0.54% high as the cells moved."""
    v = Suspension.Spec.of({"cells": 2, "haematocrit": 0.04, "frames": 0})
    scene = _OnTheAxis(v)
    sim, units = scene.sim, scene.units
    held = 1.2 * v["velocity_um_s"] * 1e-6
    for c in range(2):
        sim.cells.hold(c, (held, 0.0))
    sim.step(8000)  # 14 decay times W² / (π² ν) of the start's departure from the steady flow
    row = scene.sample()
    dx, to_si = units.dx_m, units.dx_m / units.dt_s
    ring_x = sim.cells.positions()[:, 0]
    covered = sim.covered_cells()
    reached = np.zeros(scene.nx, dtype=bool)  # columns within two nodes of a membrane particle
    for x in ring_x:
        node = int(np.floor(x / dx)) % scene.nx
        reached[[(node + k) % scene.nx for k in range(-2, 4)]] = True
    reached |= (covered >= 0).any(axis=1)
    assert (~reached).sum() >= 4
    columns = sim.fluid.velocity()[~reached, :, 0].mean(axis=1) * to_si
    clear_u = columns.mean()
    spread = np.ptp(columns) / clear_u  # how far the clear columns' fluxes are from one
    mean_u = row["mean_velocity_um_s"] * 1e-6
    assert mean_u == pytest.approx(clear_u, rel=spread)
    assert spread < 1e-3
    assert row["cell_velocity_um_s"] * 1e-6 == pytest.approx(held, rel=1e-12)
    assert row["tube_over_discharge_haematocrit"] == pytest.approx(mean_u / held, rel=1e-12)
    assert row["relative_apparent_viscosity"] > 1.0  # cells faster than the plasma's mean slow it
