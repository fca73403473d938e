"""The pressure-gradient force term (:class:`tirbc.cell.forces.PressureGradient`): the linear
pressure on each cell's ring pushes it by exactly G d A along the flow, with no cross force and
no torque about its centroid. The forces are sums of products of the positions, so the kernel
agrees with the formula to f64 round-off (1e-12 relative leaves a margin of ~1e3 over it)."""

import math

import numpy as np
import pytest

from tirbc.cell import reference
from tirbc.cell.forces import ForceSet, PressureGradient
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics

UM = 1e-6
ROUND_OFF = 1e-12


def polygon_area(ring):
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(ring):
    x, y = ring[:, 0], ring[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    return np.array([np.sum((x + xn) * cross), np.sum((y + yn) * cross)]) / (3 * cross.sum())


@pytest.fixture(scope="module")
def two_cells():
    """Two cells of the seed's network, translated and rotated, one of them deformed."""
    params = CellParams()
    placements = [
        Placement(center_m=(12.0 * UM, -3.0 * UM), angle_rad=0.37),
        Placement(center_m=(-40.0 * UM, 25.0 * UM), angle_rad=2.1),
    ]
    cells = CellModel.from_cells(params, placements, Dynamics(dt_s=1e-7))
    pos = cells.positions()
    s = cells.slices[1].membrane
    rng = np.random.default_rng(3)
    pos[s] += rng.normal(0.0, 0.2 * UM, pos[s].shape)  # an arbitrary, non-symmetric ring
    cells.set_positions(pos)
    return cells


@pytest.mark.parametrize("direction", [(1.0, 0.0), (math.cos(0.8), math.sin(0.8))])
def test_net_push_is_gradient_times_area_and_depth_with_no_cross_force_or_torque(
    two_cells, direction
):
    cells = two_cells
    gradient, depth = 3.7e5, 0.964 * UM  # Pa/m, m
    term = PressureGradient(cells, gradient, depth, direction)
    ForceSet(cells, [term]).apply()
    f = cells.external_force.to_numpy()
    pos = cells.positions()
    g = np.asarray(direction) / np.linalg.norm(direction)
    for s in cells.slices:
        ring, forces = pos[s.membrane], f[s.membrane]
        push = gradient * depth * polygon_area(ring)
        total = forces.sum(axis=0)
        along, across = total @ g, total @ np.array([-g[1], g[0]])
        assert abs(along / push - 1.0) < ROUND_OFF
        assert abs(across / push) < ROUND_OFF
        r = ring - polygon_centroid(ring)
        torque = float(np.sum(r[:, 0] * forces[:, 1] - r[:, 1] * forces[:, 0]))
        size = np.ptp(ring, axis=0).max()
        assert abs(torque) < ROUND_OFF * push * size
        np.testing.assert_allclose(
            forces,
            reference.pressure_gradient_forces(ring, gradient, depth, direction),
            rtol=0,
            atol=ROUND_OFF * np.abs(forces).max(),
        )
        np.testing.assert_array_equal(f[s.particles][len(ring) :], 0.0)  # cytosol: none
    np.testing.assert_allclose(
        term.push_n(),
        [gradient * depth * polygon_area(pos[s.membrane]) * g for s in cells.slices],
        rtol=ROUND_OFF,
    )


def test_forces_are_the_work_of_the_linear_pressure(two_cells):
    """F_i = −∂U/∂x_i with U = d ∫∫ p dA, p = −G ĝ·(x − c) and c held where it is: checked
    by central differences of the polygon's first moment (truncation error ~1e-9 relative at
    this step)."""
    ring = two_cells.positions()[two_cells.slices[1].membrane]
    gradient, depth, g = 2.0e5, 1.0 * UM, np.array([0.6, 0.8])
    forces = reference.pressure_gradient_forces(ring, gradient, depth, g)
    centre = polygon_centroid(ring)

    def work(x):
        r = x - centre
        rn = np.roll(r, -1, axis=0)
        cross = r[:, 0] * rn[:, 1] - r[:, 1] * rn[:, 0]
        return gradient * depth * float(g @ ((r + rn) * cross[:, None]).sum(axis=0)) / 6.0

    h = 1e-4 * UM
    fd = np.zeros_like(ring)
    for i in range(len(ring)):
        for k in range(2):
            up, down = ring.copy(), ring.copy()
            up[i, k] += h
            down[i, k] -= h
            fd[i, k] = (work(up) - work(down)) / (2 * h)
    np.testing.assert_allclose(forces, fd, rtol=0, atol=1e-7 * np.abs(forces).max())


def test_bad_arguments_are_refused(two_cells):
    with pytest.raises(ValueError, match="direction"):
        PressureGradient(two_cells, 1.0, 1e-6, (0.0, 0.0))
    with pytest.raises(ValueError, match="depth_m"):
        PressureGradient(two_cells, 1.0, 0.0)
    with pytest.raises(ValueError, match="gradient_pa_m"):
        PressureGradient(two_cells, float("nan"), 1e-6)
