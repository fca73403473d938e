"""Whole cells: uniform flow, relaxation, force balance, several cells, observables, and the
stability limits of both integrators shown to be real (tests run in f64)."""

import numpy as np
import pytest

from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement, cell_network
from tirbc.cell.params import CellParams, Dynamics, Integrator, StrainRate
from tirbc.cell.stability import inertial_radius, stability_limit

UM = 1e-6
PARAMS = CellParams()
NET = cell_network(PARAMS)
OVERDAMPED_LIMIT = stability_limit(NET, Integrator.OVERDAMPED)
INERTIAL_LIMIT = stability_limit(NET, Integrator.INERTIAL)
U = np.array([1.0e-4, 2.0e-5])  # 100 µm/s along x, 20 µm/s across [m/s]


def uniform(u):
    return lambda points: np.tile(u, (len(points), 1))


def shear(rate):
    return lambda points: np.c_[rate * points[:, 1], np.zeros(len(points))]


@pytest.fixture(scope="module")
def overdamped():
    return CellModel.from_cells(PARAMS, [Placement()], Dynamics(0.5 * OVERDAMPED_LIMIT))


@pytest.fixture(scope="module")
def inertial():
    dyn = Dynamics(0.5 * INERTIAL_LIMIT, Integrator.INERTIAL)
    return CellModel.from_cells(PARAMS, [Placement()], dyn)


def reset(model, positions=None, velocities=None):
    x = np.concatenate([n.positions_m for n in model.networks]) if positions is None else positions
    model.set_positions(x)
    model.set_velocities(np.zeros_like(x) if velocities is None else velocities)
    model.set_fluid_velocity(np.zeros_like(x))
    model.set_external_forces(np.zeros_like(x))


def test_limits_exceed_their_closed_form_bounds():
    # overdamped: at least twice the shortest link relaxation time (see tirbc.cell.stability)
    tau_min = min(PARAMS.tau_membrane_s, PARAMS.tau_cytosol_s)
    assert OVERDAMPED_LIMIT >= 2 * tau_min * (1 - 1e-12)
    # inertial: at the limit the spectral radius of the linearised step crosses 1
    assert inertial_radius(NET, 0.99 * INERTIAL_LIMIT) <= 1 + 1e-7
    assert inertial_radius(NET, 1.01 * INERTIAL_LIMIT) > 1 + 1e-4


def test_overdamped_cell_in_uniform_flow_moves_with_it_undeformed(overdamped):
    m = overdamped
    reset(m)
    x0 = m.positions()
    m.sample_fluid(uniform(U))
    steps = 40
    m.step(steps)
    # Force balance with no strain gives v = u at once; only round-off (CG tolerance 1e-12) remains.
    np.testing.assert_allclose(m.velocities(), np.tile(U, (23, 1)), rtol=0, atol=1e-12 * 1e-4)
    assert np.abs(m.link_strains()).max() < 1e-12
    shift = m.positions() - x0
    np.testing.assert_allclose(shift, np.tile(U * steps * m.dynamics.dt_s, (23, 1)), rtol=1e-10)
    obs = m.observe()
    assert obs.area_ratio == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(obs.velocity_m_s, U, rtol=1e-10)


def test_inertial_cell_in_uniform_flow_reaches_the_flow_velocity(inertial):
    m = inertial
    reset(m)
    m.sample_fluid(uniform(U))
    dt = m.dynamics.dt_s
    worst = 0.0
    for _ in range(500):
        m.step()
        worst = max(worst, np.abs(m.link_strains()).max())
    # The drag-free cytosol particles are pulled up to speed through their links, so the cell
    # strains briefly: about m |u| / (dt Ks_cyt) with dt ~ the few steps the membrane needs; the
    # measured peak is 7e-4 (upper bound m|u|/(dt Ks_cyt) = 3e-2 for a one-step start).
    bound = PARAMS.particle_mass_kg * np.linalg.norm(U) / (dt * PARAMS.ks_cytosol_n)
    assert worst < bound
    # After 500 steps (2.2 ms, many cytosol damping times m L0/Av_cyt ~ 60 µs) the cell moves with
    # the flow to 1e-5 and is left with a strain below 1e-6 (its softest shape modes relax against
    # the drag over ~ 0.1 s).
    np.testing.assert_allclose(m.observe().velocity_m_s, U, rtol=1e-5)
    np.testing.assert_allclose(m.velocities(), np.tile(U, (23, 1)), atol=1e-5 * 1e-4)
    assert np.abs(m.link_strains()).max() < 1e-6


def _deformed(center=(0.0, 0.0)):
    """The rest cell stretched 15% along x, squeezed to keep its area, plus a small random shake."""
    rng = np.random.default_rng(7)
    x = NET.positions_m * [1.15, 1 / 1.15] + np.asarray(center)
    return x + 0.02 * PARAMS.particle_diameter_m * rng.standard_normal(x.shape)


def test_elastic_energy_falls_monotonically_while_a_cell_relaxes_in_still_fluid(overdamped):
    m = overdamped
    reset(m, _deformed())
    energy = [m.elastic_energy()]
    for _ in range(1000):
        m.step()
        energy.append(m.elastic_energy())
    energy = np.array(energy)
    # dU/dt = −vᵀ(Γ + C)v ≤ 0, and explicit Euler keeps U falling for dt below the stability
    # limit (dt = half of it here): every step must lower the energy.
    assert np.all(np.diff(energy) < 0)
    # 1000 steps = 47 ms; the stiff modes are gone, the softest shape modes (drag-limited, ~0.1 s)
    # carry what is left (measured: 3% of the initial energy)
    assert energy[-1] < 0.05 * energy[0]
    obs = m.observe()
    rest_di = 2 * PARAMS.shape.radius_m / np.ptp(NET.positions_m[:20, 1])
    di0 = 2 * 1.15 * PARAMS.shape.radius_m / np.ptp(_deformed()[:20, 1])
    assert abs(obs.deformation_index - rest_di) < 0.5 * abs(di0 - rest_di)
    assert abs(obs.area_ratio - 1) < 0.02


def test_overdamped_step_balances_drag_links_and_external_forces(overdamped):
    m = overdamped
    reset(m, _deformed())
    m.sample_fluid(shear(200.0))
    rng = np.random.default_rng(2)
    f_ext = 1e-3 * PARAMS.ks_membrane_n * rng.standard_normal((23, 2))
    m.set_external_forces(f_ext)
    m.step()
    total = m.link_force.to_numpy() + m.external_force.to_numpy() + m.drag_force.to_numpy()
    scale = np.abs(m.link_force.to_numpy()).max()
    # the CG stops at a relative residual of 1e-12
    assert np.abs(total).max() < 1e-10 * scale
    assert m.cg_residual.to_numpy()[0] < 1e-12
    # CG needs at most the dimension (46) of iterations in exact arithmetic
    assert 0 < m.cg_iterations.to_numpy()[0] <= 46


def test_drag_points_lie_one_particle_diameter_out_along_the_normal(overdamped):
    m = overdamped
    reset(m)
    pts = m.drag_point.to_numpy()
    x = m.positions()
    d_p = PARAMS.particle_diameter_m
    np.testing.assert_allclose(np.linalg.norm(pts[:20] - x[:20], axis=1), d_p, rtol=1e-12)
    np.testing.assert_array_equal(pts[20:], x[20:])
    # outward: the sample points are farther from the centre than their particles
    assert np.all(np.linalg.norm(pts[:20], axis=1) > np.linalg.norm(x[:20], axis=1))
    np.testing.assert_allclose(pts[0], [PARAMS.shape.radius_m + d_p, 0.0], atol=1e-12 * d_p)


def test_several_cells_step_independently_and_like_one_cell_each(overdamped):
    placements = [Placement((0.0, 0.0), 0.3), Placement((15 * UM, 4 * UM), -1.2)]
    dyn = overdamped.dynamics
    two = CellModel.from_cells(PARAMS, placements, dyn)
    nets = [cell_network(PARAMS, p.center_m, p.angle_rad) for p in placements]
    x_two = np.concatenate([n.positions_m * 1.02 for n in nets])  # stretched 2% about the origin
    reset(two, x_two)
    two.sample_fluid(shear(150.0))
    two.step(30)
    assert two.slices[1].particles == slice(23, 46) and two.slices[1].links == slice(46, 92)
    one = overdamped
    for c in range(2):
        reset(one, x_two[two.slices[c].particles])
        one.sample_fluid(shear(150.0))
        one.step(30)
        # same arithmetic in a different place in memory: equal to round-off of the CG
        np.testing.assert_allclose(
            two.positions()[two.slices[c].particles], one.positions(), atol=1e-9 * UM
        )


def test_finite_difference_and_exact_rates_agree_as_dt_shrinks():
    dyn = Dynamics(0.4 * INERTIAL_LIMIT, Integrator.INERTIAL, StrainRate.FINITE_DIFFERENCE)
    fd = CellModel.from_cells(PARAMS, [Placement()], dyn)
    exact = CellModel.from_cells(PARAMS, [Placement()], Dynamics(dyn.dt_s, Integrator.INERTIAL))
    t_end = 40 * 0.4 * INERTIAL_LIMIT
    gaps = []
    for factor in (1, 2, 4):
        dt = 0.4 * INERTIAL_LIMIT / factor
        for m in (fd, exact):
            m.set_time_step(dt)
            reset(m, _deformed())
            m.step(int(round(t_end / dt)))
        gaps.append(np.abs(fd.positions() - exact.positions()).max())
    gaps = np.array(gaps)
    assert gaps[0] > 0  # the two rates are different schemes
    # Both are first-order consistent with the same ODE: their difference halves with dt.
    orders = np.log2(gaps[:-1] / gaps[1:])
    assert np.all(orders > 0.9), orders


def test_an_unstable_inertial_step_is_refused_and_really_diverges(inertial):
    too_big = 1.2 * INERTIAL_LIMIT
    with pytest.raises(ValueError) as info:
        CellModel([NET], Dynamics(too_big, Integrator.INERTIAL))
    msg = str(info.value)
    assert f"dt_s={too_big:.6g}" in msg and f"{INERTIAL_LIMIT:.6g}" in msg and "inertial" in msg

    m = inertial
    rng = np.random.default_rng(1)
    tiny = 1e-12 * PARAMS.particle_diameter_m * rng.standard_normal((23, 2))
    growth = {}
    for factor in (0.9, 1.2):
        m.set_time_step(factor * INERTIAL_LIMIT, check_stability=False)
        reset(m, NET.positions_m + tiny)
        energy = [m.elastic_energy()]
        for _ in range(60):
            m.step()
            energy.append(m.elastic_energy())
        growth[factor] = np.array(energy)
    m.set_time_step(0.5 * INERTIAL_LIMIT)
    # beyond the limit the perturbation grows by the spectral radius each step (energy by its
    # square); measured over steps 20..60, when the fastest mode dominates (the others, with
    # |λ| <= 1, have faded by 1.48^-40 ~ 1e-7) and is still far below d_p (linear regime)
    rho = inertial_radius(NET, 1.2 * INERTIAL_LIMIT)
    rate = np.exp(np.log(growth[1.2][60] / growth[1.2][20]) / 80)
    assert rate == pytest.approx(rho, rel=1e-4)
    assert growth[1.2][60] > 1e10 * growth[1.2][0]
    # within the limit it decays
    assert growth[0.9][60] < growth[0.9][0]


def test_an_unstable_overdamped_step_is_refused_and_really_diverges(overdamped):
    with pytest.raises(ValueError, match=r"dt_s=.*overdamped"):
        CellModel([NET], Dynamics(1.05 * OVERDAMPED_LIMIT))
    m = overdamped
    rng = np.random.default_rng(4)
    tiny = 1e-9 * PARAMS.particle_diameter_m * rng.standard_normal((23, 2))
    final = {}
    for factor in (0.95, 1.1):
        m.set_time_step(factor * OVERDAMPED_LIMIT, check_stability=False)
        reset(m, NET.positions_m + tiny)
        e0 = m.elastic_energy()
        m.step(100)
        final[factor] = m.elastic_energy() / e0
    m.set_time_step(0.5 * OVERDAMPED_LIMIT)
    # the fastest mode's factor is 1 − 1.1·2 = −1.2 per step: 1.2^200 in energy over 100 steps
    assert final[1.1] > 1e10
    assert final[0.95] < 1


def test_rest_observables(overdamped):
    m = overdamped
    reset(m)
    obs = m.observe()
    thickness = np.ptp(NET.positions_m[:20, 1])
    assert obs.area_ratio == pytest.approx(1.0, abs=1e-14)
    assert obs.area_m2 / UM**2 == pytest.approx(13.1586, abs=1e-4)
    assert obs.deformation_index == pytest.approx(7.82 * UM / thickness, rel=1e-12)
    assert m.observe(flow_direction=(0.0, 1.0)).deformation_index == pytest.approx(
        thickness / (7.82 * UM), rel=1e-12
    )
    np.testing.assert_allclose(obs.centroid_m, 0.0, atol=1e-12 * UM)
    assert obs.max_abs_strain < 1e-14 and obs.elastic_energy_j < 1e-40
    outline = m.outline()
    assert outline.shape == (21, 2) and np.array_equal(outline[0], outline[-1])


def test_model_refuses_bad_input(overdamped):
    with pytest.raises(ValueError, match="shape"):
        overdamped.set_fluid_velocity(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="shape"):
        overdamped.sample_fluid(lambda p: np.zeros((len(p), 3)))
    with pytest.raises(ValueError, match="empty"):
        CellModel([], overdamped.dynamics)
