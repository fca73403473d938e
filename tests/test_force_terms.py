"""Force terms (:mod:`tirbc.cell.forces`): the set that sums them, the constant drive and the
contact with both walls of a channel. Exact arithmetic on a few particles: compared to round-off."""

import math

import numpy as np
import pytest

from tirbc.cell.forces import Drive, ForceSet
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics
from tirbc.cell.wall import ChannelWalls, Contact

UM = 1e-6


def one_cell(center=(0.0, 0.0), cytosol=True):
    params = CellParams(cytosol=cytosol)
    return CellModel.from_cells(
        params, [Placement(center_m=center, angle_rad=0.5 * math.pi)], Dynamics(dt_s=1e-7)
    )


def test_the_set_sums_its_terms_in_order_and_refuses_strangers():
    cells = one_cell()
    n = cells.n_particles
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, 2)) * 1e-12, rng.standard_normal((n, 2)) * 1e-12
    first = Drive(cells, a)
    forces = ForceSet(cells, [first])
    with pytest.raises(ValueError, match="listed twice"):
        forces.add(Drive(cells, b))
    with pytest.raises(ValueError, match="another cell model"):
        forces.add(Drive(one_cell(), b))
    cells.set_external_forces(np.full((n, 2), 1.0))  # cleared by the set
    forces.apply()
    np.testing.assert_allclose(cells.external_force.to_numpy(), a, rtol=1e-15)
    first.set(a + b)
    forces.apply()
    np.testing.assert_allclose(cells.external_force.to_numpy(), a + b, rtol=1e-15)
    assert forces.named("drive") is first and forces.named("nothing") is None
    with pytest.raises(ValueError, match="Drive.force_n"):
        first.set(np.zeros((n + 1, 2)))


def test_channel_walls_push_membrane_particles_off_both_walls():
    cells = one_cell()
    ring = cells.positions()[cells.slices[0].membrane]
    low, high = float(ring[:, 1].min()), float(ring[:, 1].max())
    reach, k = 0.5 * UM, 2e-6
    # the bottom wall 0.2 µm below the lowest particle, the top 0.3 µm above the highest
    walls = ChannelWalls(cells, low - 0.2 * UM, high + 0.3 * UM, Contact(reach, k))
    ForceSet(cells, [walls]).apply()
    f = cells.external_force.to_numpy()
    y = cells.positions()[:, 1]
    membrane = cells.layout.is_membrane.astype(bool)
    below = np.clip(reach - (y - (low - 0.2 * UM)), 0.0, None)
    above = np.clip(reach - ((high + 0.3 * UM) - y), 0.0, None)
    want = np.where(membrane, k * (below - above), 0.0)
    np.testing.assert_allclose(f[:, 1], want, atol=1e-12 * k * reach)
    assert np.all(f[:, 0] == 0.0) and np.all(f[~membrane] == 0.0)  # frictionless; no cytosol
    assert f[:, 1].max() > 0 and f[:, 1].min() < 0
    bottom, top = walls.forces_n()
    assert bottom == pytest.approx(f[f[:, 1] > 0, 1].sum(), rel=1e-12, abs=0)
    assert top == pytest.approx(-f[f[:, 1] < 0, 1].sum(), rel=1e-12, abs=0)


def test_channel_walls_refuse_a_contact_too_stiff_for_the_step():
    cells = one_cell()
    gamma = cells.least_membrane_drag()
    dt = 1e-6
    limit = 0.5 * gamma / dt
    ChannelWalls(cells, -5 * UM, 5 * UM, Contact(0.1 * UM, 0.99 * limit)).check_time_step(dt)
    with pytest.raises(ValueError, match="ChannelWalls: contact stiffness"):
        ChannelWalls(cells, -5 * UM, 5 * UM, Contact(0.1 * UM, 1.01 * limit)).check_time_step(dt)
    with pytest.raises(ValueError, match="must lie below"):
        ChannelWalls(cells, 5 * UM, -5 * UM, Contact(0.1 * UM, 1.0))
