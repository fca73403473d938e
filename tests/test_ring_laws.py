"""Tension laws of the ring links (:mod:`tirbc.cell.laws`): each law's force is the derivative of
its energy, the kernel computes the numpy reference's forces, and the time-step check sees a
hardening law's stiffness where a run may take it.

Tolerances: central differences with step h have truncation error ~h² f''' (1e-8 at h = 1e-4
at h = 1e-5 for the laws); kernel against reference in f64, round-off (1e-12 relative)."""

import math

import numpy as np
import pytest

from tirbc.cell import laws, reference
from tirbc.cell.laws import RingLaw
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement, cell_network
from tirbc.cell.params import CellParams, Dynamics, Integrator
from tirbc.cell.stability import at_checked_strain, overdamped_limit, stability_limit

FENE_MAX = 0.7
LAWS = [(RingLaw.LINEAR, math.inf), (RingLaw.EVANS, math.inf), (RingLaw.FENE, FENE_MAX)]


@pytest.mark.parametrize("law, max_strain", LAWS)
def test_tension_and_tangent_are_derivatives_of_the_energy(law, max_strain):
    eps = np.linspace(-0.45, 0.5, 39)  # both sides of rest, inside FENE's range
    h = 1e-5
    de = (laws.energy(law, eps + h, max_strain) - laws.energy(law, eps - h, max_strain)) / (2 * h)
    np.testing.assert_allclose(laws.tension(law, eps, max_strain), de, rtol=0, atol=1e-8)
    dt = (laws.tension(law, eps + h, max_strain) - laws.tension(law, eps - h, max_strain)) / (2 * h)
    np.testing.assert_allclose(laws.tangent(law, eps, max_strain), dt, rtol=0, atol=1e-6)
    assert laws.tension(law, 0.0, max_strain) == 0.0
    assert laws.tangent(law, 0.0, max_strain) == pytest.approx(1.0, abs=1e-15)


def test_fene_stiffens_and_bounds_the_strain_where_the_others_do_not():
    eps = np.array([0.3, 0.5, 0.65])
    fene = laws.tension(RingLaw.FENE, eps, FENE_MAX)
    assert np.all(fene > eps) and np.all(np.diff(fene / eps) > 0)
    assert laws.tension(RingLaw.FENE, 0.999 * FENE_MAX, FENE_MAX) > 300  # ~ 1/(1 - s²)
    evans = laws.tension(RingLaw.EVANS, eps)
    assert np.all(evans < eps)  # the seed's eq. 8 is softer than linear in extension here


def stretched_model(law, max_strain):
    params = CellParams(cytosol=True, ring_law=law, max_strain=max_strain)
    cells = CellModel.from_cells(params, [Placement(center_m=(1e-6, 2e-6), angle_rad=0.4)],
                                 Dynamics(dt_s=1e-9), check_stability=False)  # fmt: skip
    pos = cells.positions()
    centre = pos.mean(axis=0)
    pos = centre + (pos - centre) * np.array([1.35, 0.95])  # ring links up to ~0.35 strain
    pos += np.random.default_rng(5).normal(0.0, 2e-8, pos.shape)
    cells.set_positions(pos)
    return cells


@pytest.mark.parametrize("law, max_strain", LAWS)
def test_kernel_forces_are_minus_the_gradient_of_the_model_energy(law, max_strain):
    cells = stretched_model(law, max_strain)
    cells.clear_link_forces()
    cells.link_forces(True, False, True)
    got = cells.link_force.to_numpy()
    lay = cells.layout
    ring = lay.ring_link.astype(bool)
    pos = cells.positions()
    want = reference.link_forces(pos, lay.links, lay.rest_length_m, lay.ks_n, 0 * lay.av_n_s,
                                 np.zeros(lay.n_links), ring, law, max_strain)  # fmt: skip
    scale = np.abs(want).max()
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
    h = 1e-4 * float(lay.rest_length_m.min())
    fd = np.zeros_like(pos)
    for i in range(len(pos)):
        for k in range(2):
            up, down = pos.copy(), pos.copy()
            up[i, k] += h
            down[i, k] -= h
            e_up = reference.elastic_energy(up, lay.links, lay.rest_length_m, lay.ks_n, ring, law,
                                            max_strain)  # fmt: skip
            e_down = reference.elastic_energy(down, lay.links, lay.rest_length_m, lay.ks_n, ring,
                                              law, max_strain)  # fmt: skip
            fd[i, k] = -(e_up - e_down) / (2 * h)
    np.testing.assert_allclose(got, fd, rtol=0, atol=1e-6 * scale)
    assert cells.elastic_energy() == pytest.approx(
        reference.elastic_energy(
            pos, lay.links, lay.rest_length_m, lay.ks_n, ring, law, max_strain
        ),
        rel=1e-12,
        abs=0,
    )
    if law is not RingLaw.LINEAR:  # the law is not the linear one in this state
        linear = reference.link_forces(pos, lay.links, lay.rest_length_m, lay.ks_n,
                                       0 * lay.av_n_s, np.zeros(lay.n_links))  # fmt: skip
        assert np.abs(linear - got).max() > 1e-3 * scale


def test_time_step_is_checked_at_the_hardened_stiffness():
    params = CellParams(cytosol=True, ring_law=RingLaw.FENE, max_strain=FENE_MAX)
    net = cell_network(params)
    stiff = at_checked_strain(net)
    factor = laws.stiffening(RingLaw.FENE, FENE_MAX)
    assert factor == pytest.approx(
        laws.tangent(RingLaw.FENE, laws.FENE_CHECKED_FRACTION * FENE_MAX, FENE_MAX)
    )
    np.testing.assert_allclose(stiff.ks_n, np.where(net.ring_links, factor, 1.0) * net.ks_n)
    assert stability_limit(net, Integrator.OVERDAMPED) == pytest.approx(
        overdamped_limit(stiff), rel=1e-6, abs=0
    )
    assert overdamped_limit(stiff) < overdamped_limit(net)
    linear = cell_network(CellParams(cytosol=True))
    assert at_checked_strain(linear) is linear


def test_bad_laws_are_refused():
    with pytest.raises(ValueError, match="max_strain"):
        CellParams(ring_law=RingLaw.FENE)  # no largest strain given
    with pytest.raises(ValueError, match="ring_law"):
        CellParams(ring_law="fene")
    a = cell_network(CellParams(ring_law=RingLaw.FENE, max_strain=0.7))
    b = cell_network(CellParams())
    with pytest.raises(ValueError, match="ring laws"):
        CellModel([a, b], Dynamics(dt_s=1e-9), check_stability=False)
