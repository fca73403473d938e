"""The repulsion between cells (:mod:`tirbc.cell.contact`).

Checked: the numpy reference's forces against a central finite difference of its energy (error
of order eps U / h, about 1e-8 relative here); the Taichi term against the reference to round-off
(1e-10 relative in f64); the bins' pairs against a brute-force search over every pair, in a
periodic box small enough that pairs reach across its side; Newton's third law and zero torque,
so the repulsion does no work on cells moving together as one rigid body; nothing beyond the
range; and two cells driven into each other without fluid: they stop at a gap above the stated
minimum, the contact forces on the two equal and opposite and balancing the drive. The
self-repulsion: against the reference on a cell pinched through its waist, pushing the two sides
apart with no net force or torque; none on the rest cell below its least self gap, some above.
The lists kept between steps: the forces of the whole search after every small move of cells
driven into each other, built again only once a particle has moved half the skin; a particle
whose list is full searched through the bins instead; the same forces to the bit from lists built
long ago and just now.
"""

import math

import numpy as np
import pytest

from tirbc.cell import reference as ref
from tirbc.cell.contact import MIN_GAP_NODES, CellContact, stiffness_limit
from tirbc.cell.forces import ForceSet
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement
from tirbc.cell.params import CellParams, Dynamics
from tirbc.cell.ring_checks import least_self_gap
from tirbc.cell.stability import stability_limit
from tirbc.cell.wall import WallForces

UM = 1e-6
DX = 0.4 * UM
"""A notional lattice spacing: the range and the minimum gap are set in its nodes."""
RANGE = 2.0 * DX
THICKNESS = 2.566 * UM
"""The rest cell's thickness at its rims."""


def side_by_side(gap_m, n=2, angle=0.5 * math.pi, y=0.0, dynamics_dt=None):
    """``n`` cells standing across the x axis, ``gap_m`` apart at their rims."""
    params = CellParams()
    step = THICKNESS + gap_m
    placements = [Placement(center_m=(k * step, y), angle_rad=angle) for k in range(n)]
    dt = 1e-7 if dynamics_dt is None else dynamics_dt
    return CellModel.from_cells(params, placements, Dynamics(dt_s=dt), check_stability=False)


def contact_for(
    cells, box=((-20 * UM, -10 * UM), (40 * UM, 20 * UM)), periodic=(True, False), k=1e-3
):
    (x0, y0), size = box
    return CellContact(cells, RANGE, k, (x0, y0), size, periodic)


def arrays(cells):
    lay = cells.layout
    return lay.ring_next, lay.cell_of, lay.is_membrane.astype(bool)


def test_reference_force_is_minus_the_energy_gradient():
    cells = side_by_side(0.6 * RANGE)
    x = cells.positions()
    x += 0.05 * UM * np.random.default_rng(1).standard_normal(x.shape)
    ring_next, cell_of, membrane = arrays(cells)
    k = 1e-3
    f = ref.contact_forces(x, ring_next, cell_of, membrane, RANGE, k)
    assert np.abs(f).max() > 0
    h = 1e-4 * DX
    fd = np.zeros_like(x)
    for i in np.flatnonzero(np.abs(f).sum(axis=1) > 0):
        for a in range(2):
            up, down = x.copy(), x.copy()
            up[i, a] += h
            down[i, a] -= h
            fd[i, a] = -(
                ref.contact_energy(up, ring_next, cell_of, membrane, RANGE, k)
                - ref.contact_energy(down, ring_next, cell_of, membrane, RANGE, k)
            ) / (2 * h)
    np.testing.assert_allclose(f, fd, atol=1e-7 * np.abs(f).max())


def test_kernel_matches_reference_and_conserves_momentum():
    cells = side_by_side(0.5 * RANGE, n=3)
    x = cells.positions() + 0.05 * UM * np.random.default_rng(2).standard_normal(
        (cells.n_particles, 2)
    )
    cells.set_positions(x)
    contact = contact_for(cells)
    forces = ForceSet(cells, [contact])
    forces.apply()
    got = cells.external_force.to_numpy()
    ring_next, cell_of, membrane = arrays(cells)
    want = ref.contact_forces(
        x, ring_next, cell_of, membrane, RANGE, 1e-3, period_m=(40 * UM, None)
    )
    assert np.abs(want).max() > 0
    np.testing.assert_allclose(got, want, atol=1e-10 * np.abs(want).max())
    per_cell = [got[s.particles].sum(axis=0) for s in cells.slices]
    scale = np.abs(got).sum()
    np.testing.assert_allclose(np.sum(per_cell, axis=0), 0.0, atol=1e-12 * scale)
    assert np.linalg.norm(per_cell[0]) > 1e-3 * scale  # the first cell is pushed, the last too
    torque = np.sum(x[:, 0] * got[:, 1] - x[:, 1] * got[:, 0])
    assert abs(torque) < 1e-12 * scale * np.abs(x).max()


def test_no_work_on_cells_moving_as_one_rigid_body():
    cells = side_by_side(0.5 * RANGE)
    x = cells.positions()
    contact = contact_for(cells)
    ForceSet(cells, [contact]).apply()
    f = cells.external_force.to_numpy()
    rng = np.random.default_rng(3)
    for _ in range(5):
        v0, omega = rng.standard_normal(2) * 1e-3, rng.standard_normal() * 1e2
        v = v0 + omega * np.stack([-x[:, 1], x[:, 0]], axis=1)
        power = float(np.sum(f * v))
        assert abs(power) < 1e-12 * np.sum(np.abs(f) * np.abs(v))


def test_nothing_acts_beyond_the_range():
    cells = side_by_side(1.05 * RANGE)
    contact = contact_for(cells)
    ForceSet(cells, [contact]).apply()
    assert np.all(cells.external_force.to_numpy() == 0.0)
    assert contact.pair_count[None] == 0
    assert contact.min_gap_m() == pytest.approx(1.05 * RANGE, rel=0.02)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bins_find_the_pairs_a_brute_force_search_finds(seed):
    """Six cells at random in a periodic box 20 µm wide: pairs across the periodic side too."""
    rng = np.random.default_rng(seed)
    period = 20.0 * UM
    placements = [
        Placement(
            center_m=(rng.uniform(0, period), rng.uniform(-4 * UM, 4 * UM)),
            angle_rad=rng.uniform(0, math.pi),
        )
        for _ in range(6)
    ]
    cells = CellModel.from_cells(
        CellParams(), placements, Dynamics(dt_s=1e-7), check_stability=False
    )
    contact = CellContact(cells, 3 * RANGE, 1e-3, (0.0, -10 * UM), (period, 20 * UM), (True, False))
    assert contact.bins[0] >= 3  # the search crosses bins, and the periodic side
    found = contact.pairs()
    ring_next, cell_of, membrane = arrays(cells)
    brute = ref.contact_pairs(
        cells.positions(), ring_next, cell_of, membrane, 3 * RANGE, (period, None)
    )
    assert {(i, j) for i, j, *_ in brute} == found
    assert found  # the placements overlap somewhere: the comparison is not empty


def test_a_cell_pressed_onto_another_stops_apart_with_equal_and_opposite_forces():
    """A free cell driven onto a held one (two free cells pressed head-on slide past each other,
    still apart: the symmetric stand-off is unstable)."""
    probe = side_by_side(0.0)
    dt = 0.5 * stability_limit(probe.networks[0], Dynamics(dt_s=1.0).integrator)
    cells = side_by_side(1.5 * RANGE, dynamics_dt=dt)
    drag = cells.least_membrane_drag()
    k = 0.5 * stiffness_limit(drag, dt)
    contact = contact_for(cells, k=k)
    contact.check_time_step(dt)
    # a total push that, borne by about three contacts, takes each half the range in
    total = 0.5 * RANGE * k * 3
    free, held = cells.slices
    drive = np.zeros((cells.n_particles, 2))
    drive[free.particles, 0] = total / (free.particles.stop - free.particles.start)
    cells.hold(1)
    forces = ForceSet(cells, [WallForces(cells, wall_y_m=-1.0, drive_n=drive), contact])
    # a contact spring relaxes in drag / k = 8 steps, the pushed cell against the drag of all
    # its particles in about 60: 3000 steps come near rest
    for _ in range(3000):
        forces.apply()
        cells.step()
    assert contact.min_gap_since_m() >= MIN_GAP_NODES * DX  # never closer than the minimum
    forces.apply()
    applied = cells.external_force.to_numpy()
    cells.step()
    # overdamped: on the free cell the applied forces and the drag balance (links are internal)
    on_free = applied[free.particles].sum(axis=0)
    drag_free = cells.drag_force.to_numpy()[free.particles].sum(axis=0)
    np.testing.assert_allclose(on_free + drag_free, 0.0, atol=1e-9 * total)
    pushed = on_free - drive[free.particles].sum(axis=0)  # the contact's part
    on_held = applied[held.particles].sum(axis=0)  # the held cell has no drive
    np.testing.assert_allclose(pushed, -on_held, atol=1e-10 * total)
    # near rest: the contact carries the drive but for the drag of the cell's last creep
    assert pushed[0] == pytest.approx(-total, rel=0.05, abs=0)
    assert np.linalg.norm(drag_free) < 0.05 * total


def pinched_cell(squeeze):
    """One cell standing across the x axis, its x coordinates pressed towards its centre by the
    factor ``squeeze``: its waist, 0.81 µm thick at rest, closes first."""
    cells = side_by_side(RANGE, n=1)
    x = cells.positions()
    x[:, 0] *= squeeze
    cells.set_positions(x)
    return cells, x


def test_self_repulsion_pushes_a_pinched_waist_apart_as_the_reference_and_conserves_momentum():
    rest = side_by_side(RANGE, n=1).positions()
    self_range = 0.5 * least_self_gap(rest[side_by_side(RANGE, n=1).slices[0].membrane])
    cells, x = pinched_cell(0.3)
    box = (-20 * UM, -10 * UM), (40 * UM, 20 * UM)
    off = CellContact(cells, RANGE, 1e-3, *box, (True, False))
    ForceSet(cells, [off]).apply()
    assert np.all(cells.external_force.to_numpy() == 0.0)  # one cell: nothing without the term
    contact = CellContact(cells, RANGE, 1e-3, *box, (True, False), self_range_m=self_range)
    ForceSet(cells, [contact]).apply()
    got = cells.external_force.to_numpy()
    ring_next, cell_of, membrane = arrays(cells)
    want = ref.contact_forces(
        x, ring_next, cell_of, membrane, RANGE, 1e-3, (40 * UM, None), self_range_m=self_range
    )
    assert np.abs(want).max() > 0
    np.testing.assert_allclose(got, want, atol=1e-10 * np.abs(want).max())
    scale = np.abs(got).sum()
    np.testing.assert_allclose(got.sum(axis=0), 0.0, atol=1e-12 * scale)
    torque = np.sum(x[:, 0] * got[:, 1] - x[:, 1] * got[:, 0])
    assert abs(torque) < 1e-12 * scale * np.abs(x).max()
    pushed = np.abs(got[:, 0]) > 1e-6 * np.abs(got).max()
    assert pushed.any()
    assert np.all(np.sign(got[pushed, 0]) == np.sign(x[pushed, 0]))  # the sides pushed apart
    assert contact.pair_count[None] == 0  # the cells' pairs only


def test_the_rest_cell_feels_no_self_repulsion_below_its_least_self_gap():
    cells = side_by_side(RANGE, n=1)
    gap = least_self_gap(cells.positions()[cells.slices[0].membrane])
    box = (-20 * UM, -10 * UM), (40 * UM, 20 * UM)
    for factor, felt in ((0.999, False), (1.001, True)):
        cells.external_force.fill(0.0)
        term = CellContact(cells, 2 * gap, 1e-3, *box, (True, False), self_range_m=factor * gap)
        ForceSet(cells, [term]).apply()
        assert bool(np.abs(cells.external_force.to_numpy()).max() > 0) == felt


def test_a_self_range_beyond_the_contact_range_is_refused():
    cells = side_by_side(RANGE, n=1)
    with pytest.raises(ValueError, match="self_range_m=.*must be from 0 to range_m"):
        CellContact(cells, RANGE, 1e-3, (0.0, 0.0), (1e-5, 1e-5), self_range_m=1.1 * RANGE)


def test_the_lists_give_the_whole_searchs_forces_as_the_cells_move():
    """Three pinched cells driven together from 1.5 R apart to 0.3 R, each particle also
    jittered, a little at a time, so that pairs come into the range and leave it: the forces
    from the lists match the reference after every move, and the lists are built again only
    after some particle has moved more than half the skin, and reused in between."""
    skin = 0.5 * RANGE
    cells = side_by_side(1.5 * RANGE, n=3)
    rng = np.random.default_rng(7)
    x = cells.positions()
    centre = np.array([x[s.particles, 0].mean() for s in cells.slices])
    x[:, 0] = centre[cells.layout.cell_of] + 0.9 * (x[:, 0] - centre[cells.layout.cell_of])
    toward = np.sign(centre[1] - centre[cells.layout.cell_of])  # the outer two onto the middle
    self_range = 0.9 * RANGE
    contact = CellContact(
        cells, RANGE, 1e-3, (-20 * UM, -10 * UM), (40 * UM, 20 * UM), (True, False),
        self_range_m=self_range, skin_m=skin,
    )  # fmt: skip
    forces = ForceSet(cells, [contact])
    ring_next, cell_of, membrane = arrays(cells)
    built_at = x.copy()
    builds = 0
    pairs = []
    for _ in range(40):
        x = x + 0.01 * skin * rng.standard_normal(x.shape)
        x[:, 0] += 0.06 * skin * toward
        cells.set_positions(x)
        forces.apply()
        moved = np.linalg.norm(x - built_at, axis=1)[membrane].max()
        if builds == 0 or moved > 0.5 * skin:
            builds += 1
            built_at = x.copy()
        assert contact.builds[None] == builds
        want = ref.contact_forces(
            x, ring_next, cell_of, membrane, RANGE, 1e-3, (40 * UM, None), self_range_m=self_range
        )
        np.testing.assert_allclose(
            cells.external_force.to_numpy(), want, atol=1e-10 * np.abs(want).max()
        )
        pairs.append(int(contact.pair_count[None]))
    assert pairs[0] == 0 and pairs[-1] > 10  # the cells came into each other's range
    assert 5 <= builds <= 30  # built again, and reused in between


def test_a_particle_with_a_full_list_is_searched_through_the_bins(monkeypatch):
    from tirbc.cell import contact_lists

    monkeypatch.setattr(contact_lists, "LIST_CAPACITY", 2)
    cells = side_by_side(0.5 * RANGE, n=3)
    x = cells.positions()
    contact = contact_for(cells)
    ForceSet(cells, [contact]).apply()
    assert contact.full_search[None] == 1 and (contact.near_count.to_numpy() == -1).any()
    ring_next, cell_of, membrane = arrays(cells)
    want = ref.contact_forces(x, ring_next, cell_of, membrane, RANGE, 1e-3, (40 * UM, None))
    np.testing.assert_allclose(
        cells.external_force.to_numpy(), want, atol=1e-10 * np.abs(want).max()
    )


def test_the_forces_do_not_depend_on_when_the_lists_were_built():
    """The forces are added in the order of the segments, so a term whose lists were built many
    moves ago and one built just now give the same forces to the bit (a resumed run, whose
    lists are built at its first step, repeats the run it continues). The cells, pressed to
    within the range of several segments, drift along x by more than a bin, so that the bins
    offer the segments in another order at each build."""
    skin = 0.5 * RANGE
    cells = side_by_side(0.3 * RANGE, n=3)
    box = (-20 * UM, -10 * UM), (40 * UM, 20 * UM)
    args = (cells, RANGE, 1e-3, *box, (True, False))
    old = CellContact(*args, self_range_m=0.9 * RANGE, skin_m=skin)
    kept = ForceSet(cells, [old])
    rng = np.random.default_rng(11)
    x = cells.positions()
    for _ in range(30):
        x = x + 0.01 * skin * rng.standard_normal(x.shape)
        x[:, 0] += 0.4 * skin
        cells.set_positions(x)
        kept.apply()
    assert 30 * 0.4 * skin > old.reach_m  # farther than a bin's side
    assert old.builds[None] < 30  # some of the moves used an older list
    forces = cells.external_force.to_numpy()
    new = CellContact(*args, self_range_m=0.9 * RANGE, skin_m=skin)
    ForceSet(cells, [new]).apply()
    assert new.pair_count[None] > 3 * cells.n_cells and old.pair_count[None] == new.pair_count[None]
    np.testing.assert_array_equal(cells.external_force.to_numpy(), forces)
