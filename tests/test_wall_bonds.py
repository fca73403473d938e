"""Adhesive bonds to a wall (:class:`tirbc.cell.wall.WallForces`): the Kelvin-Voigt tension
k_b (L - L0) + c_b dL/dt along the bond, and the break past L_gr.

The kernel's force is compared with the law evaluated in numpy on the same state, to round-off
(f64: 1e-12 relative)."""

import numpy as np
import pytest

from tirbc.cell.forces import ForceSet
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics
from tirbc.cell.wall import Bond, WallForces

UM, NM = 1e-6, 1e-9
K_B, C_B = 2.0e-5, 3.0e-12
"""A bond's stiffness [N/m] and damping [N s/m], of the detachment's order."""


def one_bond(damping=C_B):
    """A cell, its lowest membrane particle bonded to the wall point 10 nm below it."""
    cells = CellModel.from_cells(
        CellParams(), [Placement(center_m=(0.0, 5 * UM))], Dynamics(1e-7), check_stability=False
    )
    pos = cells.positions()
    ring = np.flatnonzero(cells.layout.is_membrane)
    p = int(ring[np.argmin(pos[ring, 1])])
    anchor = (float(pos[p, 0]), float(pos[p, 1] - 10 * NM))
    bond = Bond(p, anchor, 10 * NM, 20 * NM, K_B, damping)
    wall = WallForces(cells, anchor[1], None, [bond])
    return cells, wall, p, np.array(anchor)


def law(x, v, anchor, damping):
    """The bond's force on its particle [N]."""
    d = x - anchor
    length = np.linalg.norm(d)
    e = d / length
    return -(K_B * (length - 10 * NM) + damping * e @ v) * e


@pytest.mark.parametrize("damping", [0.0, C_B])
def test_the_bond_pulls_with_its_spring_and_its_damper(damping):
    cells, wall, p, anchor = one_bond(damping)
    x, v = cells.positions(), np.zeros((cells.n_particles, 2))
    x[p] = anchor + np.array([6.0, 12.0]) * NM  # 13.4 nm long: stretched, intact
    v[p] = (1.0e-2, 2.0e-2)  # a damper force as large as the spring's
    cells.set_positions(x)
    cells.set_velocities(v)
    ForceSet(cells, [wall]).apply()
    got = cells.external_force.to_numpy()[p]
    want = law(x[p], v[p], anchor, damping)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    e = (x[p] - anchor) / np.linalg.norm(x[p] - anchor)
    np.testing.assert_allclose(wall.tensions_n()[0], -want @ e, rtol=1e-12)
    if damping:  # the damper's part is of the spring's order here: a missing one would show
        spring = law(x[p], v[p], anchor, 0.0)
        assert np.linalg.norm(got - spring) > 0.1 * np.linalg.norm(spring)


def test_a_bond_past_its_breaking_length_breaks_for_good():
    cells, wall, p, anchor = one_bond()
    x = cells.positions()
    x[p] = anchor + np.array([0.0, 21.0]) * NM
    cells.set_positions(x)
    forces = ForceSet(cells, [wall])
    forces.apply()
    assert not wall.intact()[0] and wall.broken_at()[0] == 0
    assert np.all(cells.external_force.to_numpy()[p] == 0)
    x[p] = anchor + np.array([0.0, 12.0]) * NM  # back within reach: stays broken
    cells.set_positions(x)
    forces.apply()
    assert not wall.intact()[0] and wall.tensions_n()[0] == 0


def test_a_negative_damping_is_refused():
    with pytest.raises(ValueError, match="damping_n_s_m"):
        Bond(0, (0.0, 0.0), 10 * NM, 20 * NM, K_B, -1e-12)
