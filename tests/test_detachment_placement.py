"""The detachment's cell placed against the lattice (``--offset-nodes``): the shift the convergence
study varies moves the cell along the wall by that fraction of a node, and nothing else."""

import pytest

from tirbc.batch import scene_defaults
from tirbc.scenes.detachment import Detachment
from tirbc.scenes.params import SceneInputError


def _placement(**values):
    v = Detachment.Spec.of({**scene_defaults("detachment"), **values})
    plan = Detachment.plan(v)
    return Detachment.placements(v, plan, None)[0], plan.flow.units.dx_m


@pytest.mark.parametrize("offset", [0.125, 0.5, 0.75])
def test_the_offset_shifts_the_cell_along_the_wall_by_that_fraction_of_a_node(offset):
    base, dx = _placement()
    shifted, dx_shifted = _placement(offset_nodes=offset)
    assert dx_shifted == dx
    assert shifted.center_m[0] - base.center_m[0] == pytest.approx(offset * dx, rel=1e-12)
    assert shifted.center_m[1] == base.center_m[1]
    assert shifted.angle_rad == base.angle_rad


@pytest.mark.parametrize("offset", [-0.1, 1.0, 1.5])
def test_an_offset_outside_one_node_is_refused(offset):
    with pytest.raises(SceneInputError, match="--offset-nodes"):
        _placement(offset_nodes=offset)
