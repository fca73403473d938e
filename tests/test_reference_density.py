"""The cells' interior reference density (tirbc/coupling/membrane_links.py,
``take_reference_density``): at once the mean density at the cell's membrane links, or, with
``CouplingConfig.reference_relaxation_steps`` n > 0, relaxed towards it by exp(-1/n) a step."""

import math

import numpy as np
import pytest
from coupled_cases import coupled

from tirbc.coupling import CouplingConfig
from tirbc.fluid.solver import RHO0


def _one_step_with_the_links_mean(sim):
    """One coupled step as Simulation.step runs it, returning the reference before, the mean
    density at the links that the step's fluid pass summed, and the reference after."""
    fluid, boundary = sim.fluid, sim.boundary
    before = boundary.ref_rho.to_numpy()
    cur = fluid.cur
    boundary.fluid_step(cur)
    mean = boundary.ref_sum.to_numpy() / boundary.ref_links.to_numpy()
    boundary.update_count += 1
    sim._advance_cells(1 - cur, boundary.parity, boundary.update_count)
    fluid.swap()
    boundary.flip()
    return before, mean, boundary.ref_rho.to_numpy()


@pytest.mark.parametrize("n", [0.0, 10.0])
def test_the_reference_takes_its_share_of_the_links_mean(n):
    config = CouplingConfig(reference_relaxation_steps=n)
    sim = coupled(48, 40, 16.0, (24.0, 20.0), stream_lu=0.02, coupling=config)
    sim.step(30)  # the stream past the cell has moved the density off RHO0
    before, mean, after = _one_step_with_the_links_mean(sim)
    assert np.abs(mean - RHO0).max() > 1e-6
    keep = math.exp(-1.0 / n) if n > 0 else 0.0
    if n == 0:
        np.testing.assert_array_equal(after, mean)
    else:
        np.testing.assert_allclose(after, keep * before + (1.0 - keep) * mean, rtol=0, atol=1e-14)
        assert np.abs(after - mean).max() > 1e-8  # it lags the mean


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan, "10"])
def test_a_bad_relaxation_is_refused(bad):
    with pytest.raises(ValueError, match="reference_relaxation_steps"):
        CouplingConfig(reference_relaxation_steps=bad)


@pytest.mark.slow  # builds the channel scene: its kernels compile
@pytest.mark.parametrize("travel", [0.0, 1.0])
def test_the_channel_relaxes_its_cells_reference_over_the_travel_it_is_given(travel):
    """--reference-travel reaches the kernels as the share kept a step, exp(-1/n), n the steps the
    cell takes to travel that many diameters at --velocity-um-s (0: the reference at once)."""
    from tirbc.coupling.membrane_links import REF_KEEP
    from tirbc.scenes.base import CELL_DIAMETER_M
    from tirbc.scenes.channel import Channel

    v = {p.name: p.default for p in Channel.PARAMS}
    v.update(resolution=10.0, width_um=12.0, length=3.0, reference_travel=travel)
    v, _ = Channel.preflight(v, Channel.plan(v))
    sim = Channel(v).sim
    steps = travel * CELL_DIAMETER_M / (v["velocity_um_s"] * 1e-6) / sim.units.dt_s
    keep = float(sim.boundary.scales.to_numpy()[REF_KEEP])
    if travel == 0:
        assert keep == 0.0
    else:
        assert steps > 1000  # a slow follow, many steps, not the lattice's sound
        assert keep == pytest.approx(math.exp(-1.0 / steps), rel=1e-12)
