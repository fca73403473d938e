"""Unit conversions, similarity scaling and their input checks."""

import math

import pytest

from tirbc import units
from tirbc.units import LatticeUnits, PaperUnits, SimilarityScaling


def test_tau_viscosity_round_trip():
    assert units.nu_from_tau(1.0) == pytest.approx(1 / 6)
    assert units.tau_from_nu(units.nu_from_tau(0.73)) == pytest.approx(0.73)


def test_lattice_units_round_trips_and_dimensions():
    lu = LatticeUnits.from_viscosity(dx_m=0.2e-6, tau=1.0, nu_m2_s=1.2e-6)
    # dt = nu_lu dx^2 / nu = (1/6) 4e-14 / 1.2e-6
    assert lu.dt_s == pytest.approx((1 / 6) * 0.04e-12 / 1.2e-6)
    assert lu.viscosity_to_si(units.nu_from_tau(1.0)) == pytest.approx(1.2e-6)
    assert lu.tau_for_viscosity(1.2e-6) == pytest.approx(1.0)
    for to_si, to_lu, value in [
        (lu.velocity_to_si, lu.velocity_to_lattice, 1e-3),
        (lu.length_to_si, lu.length_to_lattice, 9.3e-6),
        (lu.time_to_si, lu.time_to_lattice, 1e-3),
        (lu.pressure_to_si, lu.pressure_to_lattice, 10.0),
        (lu.force_to_si, lu.force_to_lattice, 1e-11),
        (lu.acceleration_to_si, lu.acceleration_to_lattice, 9.81),
    ]:
        assert to_si(to_lu(value)) == pytest.approx(value, rel=1e-12)
    # force per depth times the slab depth dx is the force
    assert lu.force_per_depth_to_si(2.0) * lu.dx_m == pytest.approx(lu.force_to_si(2.0))


def test_from_velocity():
    lu = LatticeUnits.from_velocity(dx_m=1e-7, velocity_m_s=1e-3, velocity_lu=0.01)
    assert lu.velocity_to_lattice(1e-3) == pytest.approx(0.01)


def test_reynolds_and_mach():
    assert units.reynolds(1e-4, 9.3e-6, 1.2e-6) == pytest.approx(7.75e-4)
    assert units.mach(math.sqrt(1 / 3)) == pytest.approx(1.0)


def test_similarity_keeps_capillary_number_and_time_ratio():
    eta, u, ks, av, length = 1.2e-3, 1e-4, 2e-6, 1e-10, 8e-6
    s = SimilarityScaling(1e3)
    ca = units.capillary_number(eta, u, ks, length)
    ca_s = units.capillary_number(s.viscosity(eta), u, s.stiffness(ks), length)
    assert ca_s == pytest.approx(ca)
    # dimensionless: the same number in another system of units, here mN, mm and s (eta in
    # mN s/mm^2 = 1e3 Pa s, U in mm/s, Ks in mN, L in mm)
    assert units.capillary_number(eta * 1e-3, u * 1e3, ks * 1e3, length * 1e3) == pytest.approx(ca)
    ratio = units.relaxation_ratio(ks, av, length, u)
    assert units.relaxation_ratio(s.stiffness(ks), s.damping(av), length, u) == pytest.approx(ratio)
    assert s.reynolds(1e-3) == pytest.approx(1.0)
    assert s.force_to_physical(s.stiffness(ks)) == pytest.approx(ks)


def test_similar_flow_picks_factor_from_lattice_choice():
    flow = units.similar_flow(
        length_m=9.3e-6, velocity_m_s=1e-4, nodes_per_length=40, velocity_lu=0.01, tau=1.0
    )
    nu_model = flow.units.viscosity_to_si(units.nu_from_tau(1.0))
    assert flow.similarity.factor == pytest.approx(units.PLASMA_NU_M2_S / nu_model)
    assert flow.reynolds_model == pytest.approx(units.reynolds(1e-4, 9.3e-6, nu_model), rel=1e-12)
    assert flow.units.velocity_to_lattice(1e-4) == pytest.approx(0.01)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tau=0.5), "tau=0.5"),
        (dict(velocity_lu=0.5), "Mach"),
        (dict(max_reynolds=1e-9), "max_reynolds"),
        (dict(length_m=-1.0), "length_m"),
    ],
)
def test_similar_flow_refuses_bad_input(kwargs, match):
    args = dict(length_m=9.3e-6, velocity_m_s=1e-4, nodes_per_length=40, velocity_lu=0.01, tau=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        units.similar_flow(**args)


def test_similar_flow_refuses_viscosity_it_cannot_reach():
    # a fast flow on a coarse lattice: the lattice viscosity at tau=1 exceeds the real one
    with pytest.raises(ValueError, match="lower tau"):
        units.similar_flow(1.0, 10.0, 10, 0.05, 1.0, nu_m2_s=1e-6)


def test_paper_units_keep_relaxation_time():
    p = PaperUnits(newton_per_paper_force=1e-12)
    ks, av = 5e5, 100.0
    assert p.damping_to_si(av) / p.stiffness_to_si(ks) == pytest.approx(av / ks)
    assert p.stiffness_to_paper(p.stiffness_to_si(ks)) == pytest.approx(ks)
    with pytest.raises(ValueError, match="newton_per_paper_force"):
        PaperUnits(0.0)


@pytest.mark.parametrize("bad", [dict(dx_m=0.0), dict(dt_s=-1.0), dict(rho_kg_m3=float("nan"))])
def test_lattice_units_refuse_nonpositive(bad):
    args = dict(dx_m=1e-7, dt_s=1e-9, rho_kg_m3=1000.0)
    args.update(bad)
    with pytest.raises(ValueError, match=next(iter(bad))):
        LatticeUnits(**args)
