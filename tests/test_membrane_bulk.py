"""The fluid nodes by a membrane that the bulk streams (MOVING_FLUID, tirbc/coupling/
membrane_links.py ``_links_across``): with each membrane link's population put where the bulk's
pull reads it, a fluid pass gives what it gives when every such node is streamed and collided on
its own by its link-list row (the MOVING_BOUNDARY path), in both streaming patterns."""

import numpy as np
import pytest
from coupled_cases import coupled

from tirbc.fluid.rasterize import MOVING_BOUNDARY, MOVING_FLUID, SOLID
from tirbc.launch import launch

ROUND_OFF = 1e-13
"""f64 populations of order 0.1 after a collision's few dozen operations, done in another order
(the bulk's vectorised loop against a node's own): a few 1e-16 apart, far below the 1e-4 a wrong
population would move them by."""


def _fluid_pass(sim, state):
    """One fluid pass from the population memory ``state``: (the post-step populations (nx, ny,
    9), the momentum it gave each particle (n_particles, 2))."""
    fluid, boundary = sim.fluid, sim.boundary
    fluid.f.from_numpy(state)
    before = boundary.link_force.to_numpy()
    launch(boundary, "fluid_step", fluid.cur)
    given = boundary.link_force.to_numpy() - before
    fluid.cur = 1 - fluid.cur  # read the new state, then go back
    after = fluid.populations()
    fluid.cur = 1 - fluid.cur
    return after, given


def _populations_of(sim, state):
    """The populations (nx, ny, 9) the memory ``state`` holds at the fluid's current buffer."""
    fluid = sim.fluid
    held = fluid.f.to_numpy()
    fluid.f.from_numpy(state)
    out = fluid.populations()
    fluid.f.from_numpy(held)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("streaming", ["pull", "aa"])
def test_nodes_by_a_membrane_in_the_bulk_stream_as_on_their_own(streaming):
    sim = coupled(
        48, 24, 10, (20.3, 12.2), channel=True, peak_velocity_lu=0.03, streaming=streaming
    )
    sim.run(40)  # a moved, deformed cell
    fluid = sim.fluid
    flag = fluid.flag.to_numpy()
    by_membrane = flag == MOVING_FLUID
    assert by_membrane.sum() > 20 and not (flag == MOVING_BOUNDARY).any()
    state = fluid.f.to_numpy()
    in_bulk, given_in_bulk = _fluid_pass(sim, state)
    alone = flag.copy()
    alone[by_membrane] = MOVING_BOUNDARY
    fluid.flag.from_numpy(alone)
    on_their_own, given_on_their_own = _fluid_pass(sim, state)
    fluid.flag.from_numpy(flag)
    open_nodes = flag != SOLID
    moved = np.abs(in_bulk - _populations_of(sim, state))[by_membrane].max()
    assert moved > 1e-4  # the step changed the nodes compared
    np.testing.assert_allclose(
        in_bulk[open_nodes], on_their_own[open_nodes], rtol=0, atol=ROUND_OFF
    )
    scale = np.abs(given_on_their_own).max()
    np.testing.assert_allclose(given_in_bulk, given_on_their_own, rtol=0, atol=ROUND_OFF * scale)
