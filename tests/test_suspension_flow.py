"""The suspension's observables on a lattice whose answer is known: plasma alone. The relative
viscosity divides the mean velocity of plasma alone, run on a lattice of PLASMA_COLUMNS columns,
by the suspension's; with no cells the suspension's lattice holds the same x-invariant flow, so
the ratio is 1 to round-off, and there is no discharge haematocrit."""

import math

import numpy as np
import pytest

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
