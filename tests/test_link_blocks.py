"""The link list in one block of rows per cell (tirbc/coupling/membrane_links.py ``each_row``,
``_pass_on``): a row belongs to the cell whose region classified its node, and on the CPU the
links of a row into its own cell add their momentum without atomics, those into another cell
through ``cross_force`` and ``cross_ref``. Which cell owns a row between two cells depends only
on the cells' order, so two runs with the cells in either order must give each cell the same
forces and reference density."""

import numpy as np
import pytest
from coupled_cases import coupled

from tirbc.launch import launch

CENTERS = ((12.3, 12.2), (23.6, 12.6))
"""Two cells end to end, 10 nodes long, their tips about 1.3 nodes apart: the fluid nodes
between them have links into both."""
REORDERED = 1e-11
"""Relative difference allowed between the two orders: the same sums of f64 terms in another
order (round-off of a few 1e-16 a term, over a few steps), far below the share of the momentum
that passes between the cells' blocks, which the test checks is over 1e-3."""


def _pair(order):
    centers = [CENTERS[k] for k in order]
    return coupled(
        40, 24, 10, centers[0], stream_lu=0.02, streaming="pull", more_centers_lu=centers[1:]
    )


def _per_cell(sim, values):
    """``values`` (n_particles, ...) split by cell, as a list."""
    start = sim.cells.layout.particle_start
    return [values[start[c] : start[c + 1]] for c in range(sim.cells.n_cells)]


def _cross_share(sim):
    """The largest momentum passed through ``cross_force`` in one fluid pass, over the largest
    link force (the fluid pass is run once more from the same state, then undone)."""
    boundary, fluid = sim.boundary, sim.fluid
    held = {name: getattr(boundary, name).to_numpy() for name in boundary.STATE_FIELDS}
    state = fluid.f.to_numpy()
    launch(boundary, "fluid_step", fluid.cur)
    share = (
        np.abs(boundary.cross_force.to_numpy()).max()
        / np.abs(boundary.link_force.to_numpy() + boundary.cross_force.to_numpy()).max()
    )
    for name, value in held.items():
        getattr(boundary, name).from_numpy(value)
    fluid.f.from_numpy(state)
    return share


@pytest.mark.slow
@pytest.mark.parametrize("loops", ["serial", "parts"])
def test_the_cells_order_does_not_change_what_the_links_give_them(loops, monkeypatch):
    """``parts``: the loops over cells not serialised and cut into more parts than cells
    (tirbc.runtime.parallel_parts), as on threads."""
    from tirbc import runtime

    if loops == "parts":  # read when the set-up is built and when its kernels compile
        monkeypatch.setattr(runtime, "serial_below", lambda nodes, limit=0: False)
        monkeypatch.setattr(runtime, "parallel_parts", lambda items, serial=False: 4 * items + 3)
    runs = [_pair((0, 1)), _pair((1, 0))]
    for sim in runs:
        sim.step(1)
        assert sim.boundary.serial == (loops == "serial")
    monkeypatch.undo()
    for sim in runs:
        sim.run(5)
        assert _cross_share(sim) > 1e-3
        sim.run(1)
    a, b = runs
    forces = [_per_cell(sim, sim.boundary.last_link_force.to_numpy()) for sim in runs]
    scale = np.abs(forces[0][0]).max()
    for c in range(2):
        np.testing.assert_allclose(forces[0][c], forces[1][1 - c], rtol=0, atol=REORDERED * scale)
    rho_a, rho_b = a.boundary.ref_rho.to_numpy(), b.boundary.ref_rho.to_numpy()
    np.testing.assert_allclose(rho_a, rho_b[::-1], rtol=REORDERED, atol=0)
    assert abs(rho_a[0] - rho_a[1]) > 0  # the cells' references differ, so the order shows


def _lowest_region(sim, x, y):
    """The lowest cell whose region holds lattice node (x, y) (the box periodic in x and y)."""
    boundary = sim.boundary
    nx, ny = boundary.nx, boundary.ny
    lo, hi = boundary.reg_lo.to_numpy(), boundary.reg_hi.to_numpy()
    for c in range(boundary.n_cells):
        in_x = any(lo[c, 0] <= x + k * nx <= hi[c, 0] for k in (-1, 0, 1))
        in_y = any(lo[c, 1] <= y + k * ny <= hi[c, 1] for k in (-1, 0, 1))
        if in_x and in_y:
            return c
    return -1


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_a_node_in_two_regions_is_classified_by_the_lowest_cells_region(order, monkeypatch):
    """A row lies in the lower half of its cell's block where that cell's own region classified
    its node, so the rows in a lower half are exactly those whose owner is the lowest cell whose
    region holds the node, with the loops over cells cut into parts as on threads (the rule
    does not depend on which thread reaches a node first)."""
    from tirbc import runtime

    monkeypatch.setattr(runtime, "serial_below", lambda nodes, limit=0: False)
    monkeypatch.setattr(runtime, "parallel_parts", lambda items, serial=False: 4 * items + 3)
    sim = _pair(order)
    sim.step(3)
    boundary = sim.boundary
    half = boundary.rows_per_cell // 2
    xy = boundary.row_xy.to_numpy()
    shared = 0
    for row in boundary.used_rows():
        owner, side = divmod(int(row), boundary.rows_per_cell)
        x, y = (int(v) for v in xy[row])
        lowest = _lowest_region(sim, x, y)
        assert (side < half) == (owner == lowest), (row, owner, side, lowest)
        shared += int(lowest != owner)
    assert shared > 0  # some rows were classified by the other cell's region


def test_the_cell_pass_is_serial_by_the_nodes_of_the_regions_not_the_windows():
    """``MembraneBoundary.serial`` counts the nodes of the cells' regions as placed: after a few
    steps the regions hold that many nodes to within their rounding (a node at each end of each
    axis: the estimate rounds the ring's span up, the region takes floor and ceiling), and the
    windows several times as many."""
    from tirbc import runtime

    sim = _pair((0, 1))
    sim.step(3)
    boundary = sim.boundary
    lo, hi = boundary.reg_lo.to_numpy(), boundary.reg_hi.to_numpy()
    held = int(np.prod(hi - lo + 1, axis=1).sum())
    sides = (hi - lo + 1).sum()  # one node more or less along each side of each region
    assert abs(boundary.region_nodes - held) <= sides
    assert boundary.n_cells * boundary.window[0] * boundary.window[1] > 2 * held
    assert boundary.serial == (boundary.region_nodes < runtime.CELL_SERIAL_BELOW_NODES)
