"""The suspension scene's set-up and observables, without running it (the smoke run of every
registered scene is in tests/test_scenes.py).

Checked: the channel's length gives the haematocrit asked for; the cells start apart from each
other, their periodic images and the walls by the stated gap, and a haematocrit that does not fit
is refused before Taichi starts, naming the flags; the repulsion's range leaves the least gap the
moving boundary needs.
"""

import math

import numpy as np
import pytest

from tirbc.cell.contact import MIN_GAP_NODES
from tirbc.scenes import suspension
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.suspension import Suspension

DEFAULTS = {p.name: p.default for p in Suspension.PARAMS}


def values(**changes):
    return {**DEFAULTS, **changes}


@pytest.mark.parametrize("haematocrit", [0.1, 0.2, 0.3])
def test_the_channel_length_gives_the_haematocrit(haematocrit):
    v = values(haematocrit=haematocrit)
    plan = Suspension.plan(v)
    area = suspension.cell_area_m2(v, plan.flow)
    dx = plan.flow.units.dx_m
    tube = v["cells"] * area / (plan.nx * dx * plan.ny * dx)
    # the lattice rounds the length and width to whole nodes: half a node each
    rounding = 0.5 / plan.nx + 0.5 / plan.ny
    assert tube == pytest.approx(haematocrit, rel=rounding)


@pytest.mark.parametrize("haematocrit, cells", [(0.1, 8), (0.2, 8), (0.3, 8), (0.2, 12)])
def test_cells_start_apart_from_each_other_their_images_and_the_walls(haematocrit, cells):
    v = values(haematocrit=haematocrit, cells=cells)
    plan = Suspension.plan(v)
    dx = plan.flow.units.dx_m
    from tirbc.cell.network import cell_network
    from tirbc.scenes.base import cell_params

    net = cell_network(cell_params(v, plan.flow))
    ring = net.positions_m[: net.n_membrane] - net.positions_m[: net.n_membrane].mean(axis=0)
    gap = suspension.START_GAP_NODES * dx
    length, width = plan.nx * dx, plan.ny * dx
    placements = suspension.place_cells(
        cells, length, width, ring, gap, np.random.default_rng(v["seed"])
    )
    assert placements is not None and len(placements) == cells

    def outline(p):
        c, s = math.cos(p.angle_rad), math.sin(p.angle_rad)
        return ring @ np.array([[c, s], [-s, c]]) + np.array(p.center_m)

    rings = [outline(p) for p in placements]
    for r in rings:
        assert r[:, 1].min() >= gap and r[:, 1].max() <= width - gap
    for a in range(cells):
        for b in range(a + 1, cells):
            for shift in (-length, 0.0, length):
                shifted = rings[b] + np.array([shift, 0.0])
                assert suspension.polygon_gap(rings[a], shifted) >= gap * (1 - 1e-9)


def test_a_haematocrit_that_does_not_fit_is_refused_naming_the_flags():
    v = values(haematocrit=0.45, cells=16)
    plan = Suspension.plan(v)
    v["cell_substeps"] = None
    with pytest.raises(SceneInputError, match="--haematocrit=0.45"):
        Suspension.preflight(v, plan)


def test_the_contact_range_leaves_the_least_gap():
    assert suspension.CONTACT_RANGE_NODES > MIN_GAP_NODES
    assert suspension.START_GAP_NODES > suspension.CONTACT_RANGE_NODES
