"""Kelvin–Voigt links: the per-link force, kernels against the numpy reference, rigid-motion
invariance, and the creep law of one massless link (tests run in f64: 'round-off' means f64)."""

import math

import numpy as np
import pytest
import taichi as ti

from tirbc import runtime
from tirbc.cell import reference
from tirbc.cell.laws import kelvin_voigt_force
from tirbc.cell.model import CellModel
from tirbc.cell.network import Network, Placement, cell_network
from tirbc.cell.params import CellParams, Dynamics, Integrator, StrainRate
from tirbc.cell.stability import overdamped_limit

UM = 1e-6
PARAMS = CellParams()

# One link: Ks, Av of the seed's membrane links in the documented force scale, rest length d_p.
L0 = PARAMS.particle_diameter_m
KS = PARAMS.ks_membrane_n
AV = PARAMS.av_membrane_n_s
TAU = AV / KS
F0 = 0.1 * KS  # a load that creeps to 10% strain


def test_kelvin_voigt_force_is_ks_strain_plus_av_rate():
    out = ti.field(runtime.real(), shape=3)

    @ti.kernel
    def run(ks: ti.f64, av: ti.f64, eps: ti.f64, rate: ti.f64):
        out[0] = kelvin_voigt_force(ks, av, eps, rate)
        out[1] = kelvin_voigt_force(ks, 0.0, eps, rate)
        out[2] = kelvin_voigt_force(0.0, av, eps, rate)

    run(2.0, 3.0, 0.25, -0.5)
    np.testing.assert_allclose(out.to_numpy(), [2 * 0.25 - 3 * 0.5, 0.5, -1.5])


@pytest.fixture(scope="module")
def inertial_cells():
    """Two cells (inertial, FD rate) whose link kernels are compared with numpy."""
    dyn = Dynamics(1e-7, Integrator.INERTIAL, StrainRate.FINITE_DIFFERENCE)
    return CellModel.from_cells(
        PARAMS, [Placement((0, 0), 0.2), Placement((12 * UM, 3 * UM), -1.1)], dyn
    )


def _random_state(model, seed, amplitude=0.05):
    rng = np.random.default_rng(seed)
    x0 = np.concatenate([net.positions_m for net in model.networks])
    x = x0 + amplitude * L0 * rng.standard_normal(x0.shape)
    v = 1e-4 * rng.standard_normal(x0.shape)
    return x, v


def test_link_force_kernel_matches_numpy_for_both_rates(inertial_cells):
    m = inertial_cells
    x, v = _random_state(m, 0)
    lay = m.layout
    links, rest, ks, av = lay.links, lay.rest_length_m, lay.ks_n, lay.av_n_s
    m.set_positions(x)
    m.set_velocities(v)
    scale = np.abs(reference.link_forces(x, links, rest, ks, av, np.zeros(len(links)))).max()

    m.clear_link_forces()
    m.link_forces(True, True, True)
    rates = reference.strain_rates(x, v, links, rest)
    expected = reference.link_forces(x, links, rest, ks, av, rates)
    np.testing.assert_allclose(m.link_force.to_numpy(), expected, atol=1e-12 * scale)

    # finite difference: previous strains of another configuration, rate (eps - eps_prev)/dt
    x_prev, _ = _random_state(m, 1)
    m.set_positions(x_prev)
    m.set_positions(x, reset_strain_history=False)
    m.clear_link_forces()
    m.link_forces(True, True, False)
    eps = reference.link_geometry(x, links, rest)[2]
    eps_prev = reference.link_geometry(x_prev, links, rest)[2]
    rates = (eps - eps_prev) / m.dynamics.dt_s
    expected = reference.link_forces(x, links, rest, ks, av, rates)
    big = np.abs(expected).max()
    np.testing.assert_allclose(m.link_force.to_numpy(), expected, atol=1e-12 * big)
    np.testing.assert_allclose(m.strain.to_numpy(), eps, atol=1e-14)


def test_no_link_force_under_rigid_translation_and_rotation(inertial_cells):
    m = inertial_cells
    x0 = np.concatenate([net.positions_m for net in m.networks])
    centre = np.array([3 * UM, -2 * UM])
    angle, omega, u = 0.9, 250.0, np.array([3e-4, -1e-4])  # rad, rad/s, m/s
    c, s = math.cos(angle), math.sin(angle)
    x = (x0 - centre) @ np.array([[c, -s], [s, c]]).T + centre + 7 * UM
    r = x - (centre + 7 * UM)
    v = u + omega * np.c_[-r[:, 1], r[:, 0]]  # rigid velocity field
    # Round-off: coordinates ~10 µm over links ~1 µm leave strains of ~1e-15; allow 1e-13, which
    # the finite-difference rate divides by dt.
    strain_tol = 1e-13
    tol = KS * strain_tol + AV * strain_tol / m.dynamics.dt_s
    # exact rate: dε/dt = ê·(v_j − v_i)/L0 vanishes for a rigid velocity field
    m.set_positions(x0)
    m.set_positions(x, reset_strain_history=False)  # finite rotation since the last strains
    m.set_velocities(v)
    for exact in (True, False):
        m.clear_link_forces()
        m.link_forces(True, True, exact)
        assert np.abs(m.link_force.to_numpy()).max() < tol
        assert np.abs(m.strain.to_numpy()).max() < strain_tol
    # the spring term alone is not trivially zero: a stretched configuration gives a force
    m.set_positions(x * 1.01)
    m.clear_link_forces()
    m.link_forces(True, False, True)
    assert np.abs(m.link_force.to_numpy()).max() > 1e-3 * KS


def _link(drag=0.0):
    return Network(
        positions_m=[[0.0, 0.0], [L0, 0.0]],
        links=[[0, 1]],
        rest_length_m=[L0],
        ks_n=[KS],
        av_n_s=[AV],
        drag_n_s_m=[drag, drag],
        mass_kg=[1e-15, 1e-15],
    )


@pytest.fixture(scope="module")
def creep_model():
    """One massless link pulled at both ends by ±F0 (overdamped integrator, no drag)."""
    m = CellModel([_link()], Dynamics(TAU / 10))
    m.set_external_forces(np.array([[-F0, 0.0], [F0, 0.0]]))
    return m


def _creep(model, dt, t_end, check_stability=True):
    """Strain history of the loaded link from rest up to t_end with step dt."""
    model.set_time_step(dt, check_stability)
    model.set_positions(np.array([[0.0, 0.0], [L0, 0.0]]))
    model.set_velocities(np.zeros((2, 2)))
    n = int(round(t_end / dt))
    eps = np.empty(n)
    for k in range(n):
        model.step()
        x = model.positions()
        eps[k] = (x[1, 0] - x[0, 0] - L0) / L0
    return dt * np.arange(1, n + 1), eps


def test_one_massless_link_follows_the_creep_law_at_first_order(creep_model):
    eps_inf = F0 / KS
    dts = [TAU / 10, TAU / 20, TAU / 40, TAU / 80]
    errors = []
    for dt in dts:
        t, eps = _creep(creep_model, dt, 3 * TAU)
        # Explicit Euler on dε/dt = (F0/Ks − ε)/τ has the exact discrete solution
        # ε_n = (F0/Ks)(1 − (1 − dt/τ)^n); the model must reproduce it to round-off.
        discrete = eps_inf * (1 - (1 - dt / TAU) ** np.arange(1, len(t) + 1))
        np.testing.assert_allclose(eps, discrete, atol=1e-12 * eps_inf)
        exact = eps_inf * (1 - np.exp(-t / TAU))
        err = np.abs(eps - exact).max()
        # leading error term (F0/Ks)(dt/2τ)(t/τ)e^(−t/τ), largest at t = τ: (F0/Ks) dt/(2 e τ)
        assert err <= 1.1 * eps_inf * dt / (2 * math.e * TAU)
        errors.append(err)
    orders = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(orders > 0.95), orders
    # the sideways direction carries no stiffness and no load: the link stays on the x axis
    assert np.abs(creep_model.positions()[:, 1]).max() == 0.0


def test_drag_adds_to_the_damping_of_a_pulled_link():
    # Each end moves at L0 dε/dt / 2, so the drag gamma adds gamma L0 / 2 to Av:
    # ε(t) = (F0/Ks)(1 − exp(−t/τ')), τ' = (Av + gamma L0/2)/Ks.
    gamma = 2 * AV / L0
    tau_eff = (AV + gamma * L0 / 2) / KS
    m = CellModel([_link(drag=gamma)], Dynamics(tau_eff / 200))
    m.set_external_forces(np.array([[-F0, 0.0], [F0, 0.0]]))
    t, eps = _creep(m, tau_eff / 200, 2 * tau_eff)
    exact = F0 / KS * (1 - np.exp(-t / tau_eff))
    # first-order error bound as in the massless test, dt = τ'/200
    assert np.abs(eps - exact).max() <= 1.1 * F0 / KS / (2 * math.e * 200)
    # force balance of the overdamped step: link + external + drag = 0 on each particle
    total = m.link_force.to_numpy() + m.external_force.to_numpy() + m.drag_force.to_numpy()
    assert np.abs(total).max() < 1e-10 * F0


def test_overdamped_limit_of_one_link_is_twice_its_relaxation_time(creep_model):
    assert overdamped_limit(_link()) == pytest.approx(2 * TAU, rel=1e-10, abs=0)
    with pytest.raises(ValueError, match=r"dt_s=.* exceeds the stability limit"):
        creep_model.set_time_step(2.1 * TAU)
    # The same step forced through: the deviation from F0/Ks is multiplied by 1 − dt/τ = −1.1 each
    # step (exactly: one link along x is a linear problem) until the link collapses (ε → −1).
    _, eps = _creep(creep_model, 2.1 * TAU, 30 * 2.1 * TAU, check_stability=False)
    dev = eps - F0 / KS
    np.testing.assert_allclose(dev[1:15] / dev[:14], -1.1, rtol=1e-9)
    assert eps.min() < -0.5 and np.abs(dev).max() > 5 * abs(dev[0])
    creep_model.set_time_step(TAU / 10)


def test_network_matrices_are_the_derivatives_of_the_link_forces():
    # K = −dF/dx at rest and C = −dF/dv: check against differences of the reference forces.
    # Central difference with |dx| ~ 1e-6 L0: truncation ~1e-12, round-off ~1e-10 relative.
    net = cell_network(PARAMS, (1 * UM, 2 * UM), 0.4)
    k, c, _, _ = reference.network_matrices(net)
    x0, links, rest = net.positions_m, net.links, net.rest_length_m
    rng = np.random.default_rng(3)
    dx = 1e-6 * L0 * rng.standard_normal(x0.shape)
    zero = np.zeros(len(links))
    fp = reference.link_forces(x0 + dx, links, rest, net.ks_n, net.av_n_s, zero)
    fm = reference.link_forces(x0 - dx, links, rest, net.ks_n, net.av_n_s, zero)
    f = 0.5 * (fp - fm)
    np.testing.assert_allclose(f.ravel(), -k @ dx.ravel(), atol=1e-8 * np.abs(f).max())
    dv = 1e-4 * rng.standard_normal(x0.shape)
    rates = reference.strain_rates(x0, dv, links, rest)
    fd = reference.link_forces(x0, links, rest, 0 * net.ks_n, net.av_n_s, rates)
    np.testing.assert_allclose(fd.ravel(), -c @ dv.ravel(), atol=1e-12 * np.abs(fd).max())
