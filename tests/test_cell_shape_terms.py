"""The membrane's shape terms: bending on the ring's turning angles and the enclosed-area penalty.

Their forces are checked against their energies (central finite differences, whose error here is
round-off of order eps E / h ~ 1e-9 relative), for Newton's third law (no net force, no net torque:
the energies depend on shape only), for zero force at the rest shape and for invariance under
rotation; the Taichi kernel against the numpy reference to round-off; the stability limit that
includes them against the growth of a perturbation stepped on either side of it (tests in f64). The
area term's modulus is checked by what it means: the area change under a uniform pressure.
"""

import numpy as np
import pytest

from tirbc.cell import reference as ref
from tirbc.cell.geometry import EvansFung, particle_spacing
from tirbc.cell.model import CellModel
from tirbc.cell.network import Placement, cell_network
from tirbc.cell.params import MODELS, RBC_BENDING_MODULUS_J, CellParams, Dynamics, Integrator
from tirbc.cell.stability import overdamped_limit, stability_limit
from tirbc.units import PaperUnits

UM = 1e-6
# Moduli far above the membrane model's, so the shape terms dominate the links in the checks below.
PARAMS = CellParams(bending_modulus_j=1e3 * RBC_BENDING_MODULUS_J, area_modulus_pa=1e4)
NET = cell_network(PARAMS)
RING = NET.positions_m[: NET.n_membrane]


def perturbed(seed=0, size=0.15 * UM):
    rng = np.random.default_rng(seed)
    return RING + size * rng.standard_normal(RING.shape)


def energy(ring):
    return ref.bending_energy(ring, NET.bending_stiffness_j, NET.rest_angle_rad) + ref.area_energy(
        ring, NET.area_stiffness_n_m3, NET.rest_area_m2
    )


def forces(ring):
    return ref.bending_forces(ring, NET.bending_stiffness_j, NET.rest_angle_rad) + ref.area_forces(
        ring, NET.area_stiffness_n_m3, NET.rest_area_m2
    )


def rotate(points, angle):
    c, s = np.cos(angle), np.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def ring_area(ring):
    """Enclosed area of a counter-clockwise ring by the trapezoid rule, -sum (x' - x)(y' + y) / 2
    [m^2] (written out here, apart from the code's shoelace)."""
    x, y = ring[:, 0], ring[:, 1]
    return -0.5 * float(np.sum((np.roll(x, -1) - x) * (np.roll(y, -1) + y)))


def pressure_forces(ring, pressure_pa, depth_m):
    """(n, 2) forces of a uniform pressure p pushing inward on the ring [N]: each segment s of the
    counter-clockwise ring carries p |s| per unit depth along its inward normal, times the depth,
    half on each of its two end particles."""
    seg = np.roll(ring, -1, axis=0) - ring
    inward_times_length = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    f_seg = pressure_pa * depth_m * inward_times_length
    return 0.5 * (f_seg + np.roll(f_seg, 1, axis=0))


def equilibrium_under_pressure(net, pressure_pa, depth_m):
    """Ring positions (n_membrane, 2) where the links, bending, the area term and the pressure
    balance: Newton's method on the net force (its Jacobian by central differences), the rigid
    motions left to the least-squares solve."""

    def net_force(x):
        ring = x.reshape(-1, 2)
        f = ref.link_forces(
            ring, net.links, net.rest_length_m, net.ks_n, net.av_n_s, np.zeros(net.n_links),
            net.ring_links, net.ring_law, net.max_strain,
        )  # fmt: skip
        f += ref.bending_forces(ring, net.bending_stiffness_j, net.rest_angle_rad)
        f += ref.area_forces(ring, net.area_stiffness_n_m3, net.rest_area_m2)
        return (f + pressure_forces(ring, pressure_pa, depth_m)).ravel()

    x = net.positions_m.ravel().copy()
    load = abs(pressure_pa) * depth_m * 1e-6  # the pressure's force on a micrometre of ring
    h = 1e-6 * 1e-6  # 1e-6 of a micrometre, far below the displacements (~1e-3 um)
    for _ in range(20):
        f = net_force(x)
        if np.abs(f).max() < 1e-9 * load:
            return x.reshape(-1, 2)
        jac = np.empty((x.size, x.size))
        for k in range(x.size):
            e = np.zeros(x.size)
            e[k] = h
            jac[:, k] = (net_force(x + e) - net_force(x - e)) / (2 * h)
        x = x + np.linalg.lstsq(jac, -f, rcond=1e-12)[0]
    raise AssertionError(f"no equilibrium: residual {np.abs(f).max() / load:.3g} of the load")


def model_params(name: str) -> CellParams:
    """The cell of model ``name`` as the scenes build it (without similarity scaling)."""
    model = MODELS[name]
    if model.physical:
        depth = particle_spacing(EvansFung(), CellParams().n_membrane)
        links = {
            "ks_membrane_paper": model.membrane_modulus_n_m * depth,
            "av_membrane_paper": model.membrane_viscosity_n_s_m * depth,
            "paper_units": PaperUnits(1.0),
        }
    else:
        links = {"paper_units": model.force_scale}
    return CellParams(
        **links,
        bending_modulus_j=model.bending_modulus_j,
        area_modulus_pa=model.area_modulus_pa,
        cytosol=model.cytosol,
        ring_law=model.ring_law,
        max_strain=model.max_strain,
    )


@pytest.mark.parametrize("model", ["membrane", "red-cell"])
@pytest.mark.parametrize("pressure_pa", [2.0, -2.0])
def test_a_pressure_p_changes_the_area_by_p_over_the_modulus(pressure_pa, model):
    """The membrane and red-cell models' cells (ring links, bending, the area term at K = 1000 Pa,
    no cytosol) under a uniform pressure p (> 0: pushing in) settle at dA / A0 = -p / K.

    The area term alone gives exactly that: its force and the pressure's are both multiples of
    grad A (k_A (A - A0) = -p d_p, with k_A = K d_p / A0), at any p. Bending cannot resist a
    change of size (turning angles do not change under a dilation), and the ring links resist it
    at most as they resist a uniform dilation: the elastic cost of an area change is at most
    Ks P s^2 / 2 for a dilation by 1 + s (P the perimeter, dA = 2 A0 s), so the response is
    softened by at most a fraction Ks P / (4 A0 d_p K), 0.17% here; p = 2 Pa (dA / A0 = 2e-3, the
    scenes' few pascals) keeps the response linear. The 2% tolerance is ten times that share, and
    the second check holds the response to it. The red cell's FENE ring is linear to within
    (dA / A0)^2 / epsilon_m^2 ~ 1e-5 at these strains."""
    params = model_params(model)
    net = cell_network(params)
    assert net.n_particles == net.n_membrane  # the ring alone: the area term holds the interior
    ring = equilibrium_under_pressure(net, pressure_pa, params.depth_m)
    rest = ring_area(net.positions_m)
    change = (ring_area(ring) - rest) / rest
    expected = -pressure_pa / params.area_modulus_pa
    assert change == pytest.approx(expected, rel=0.02)
    perimeter = float(
        np.sum(np.linalg.norm(np.roll(net.positions_m, -1, axis=0) - net.positions_m, axis=1))
    )
    links_share = (
        params.ks_membrane_n * perimeter / (4 * rest * params.depth_m * params.area_modulus_pa)
    )
    assert 0.002 > links_share > 0  # the links cannot hide the area term
    # Newton stops at 1e-9 of the load; the links' and bending's non-linear terms are ~ p / K
    # times their share, below 1e-5
    assert 1.0 / (1.0 + links_share) - 1e-5 <= change / expected <= 1.0 + 1e-5


def test_the_rest_ring_turns_once():
    """The rest ring is a simple counter-clockwise polygon: its turning angles sum to 2 pi."""
    assert ref.turning_angles(RING).sum() == pytest.approx(2 * np.pi, rel=1e-12)


def test_the_seed_network_has_no_shape_terms():
    net = cell_network(CellParams())
    assert not net.has_shape_terms
    assert np.all(net.bending_stiffness_j == 0) and net.area_stiffness_n_m3 == 0
    assert not CellModel([net], Dynamics(1e-7)).has_shape_terms


def test_no_force_at_the_rest_shape_however_placed():
    placed = cell_network(PARAMS, center_m=(3 * UM, -2 * UM), angle_rad=0.7)
    f = forces(placed.positions_m[: placed.n_membrane])
    # round-off of the rest angles and area: far below the forces of a 1 nm perturbation
    scale = np.abs(forces(perturbed(1, 1e-3 * UM))).max()
    assert np.abs(f).max() < 1e-6 * scale


def test_forces_are_minus_the_energy_gradient():
    ring = perturbed()
    f = forces(ring)
    h = 1e-6 * UM
    grad = np.zeros_like(ring)
    for i in range(len(ring)):
        for d in range(2):
            up, down = ring.copy(), ring.copy()
            up[i, d] += h
            down[i, d] -= h
            grad[i, d] = (energy(up) - energy(down)) / (2 * h)
    np.testing.assert_allclose(f, -grad, atol=1e-7 * np.abs(f).max())


def test_newtons_third_law_no_net_force_or_torque():
    ring = perturbed(2)
    f = forces(ring)
    scale = np.abs(f).max()
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * scale * len(ring)
    torque = np.sum(ring[:, 0] * f[:, 1] - ring[:, 1] * f[:, 0])
    assert abs(torque) < 1e-12 * scale * len(ring) * np.abs(ring).max()


def test_forces_turn_with_the_cell():
    ring = perturbed(3)
    angle = 1.1
    np.testing.assert_allclose(
        forces(rotate(ring, angle)),
        rotate(forces(ring), angle),
        atol=1e-12 * np.abs(forces(ring)).max(),
    )
    assert energy(rotate(ring, angle) + 5 * UM) == pytest.approx(energy(ring), rel=1e-10, abs=0)


def test_kernel_matches_the_reference():
    model = CellModel([NET, cell_network(PARAMS, center_m=(20 * UM, 0))], Dynamics(1e-9))
    x = model.positions()
    x[: NET.n_membrane] = perturbed(4)
    x[model.slices[1].membrane] = perturbed(5) + [20 * UM, 0]
    model.set_positions(x)
    model.clear_link_forces()
    model.shape_forces()
    got = model.link_force.to_numpy()
    for c in (0, 1):
        s = model.slices[c]
        want = forces(x[s.membrane] - ([20 * UM, 0] if c else 0))
        np.testing.assert_allclose(got[s.membrane], want, atol=1e-12 * np.abs(want).max())
        assert np.all(got[s.particles][NET.n_membrane :] == 0)  # cytosol: no shape force
    assert model.shape_energy() == pytest.approx(
        energy(perturbed(4)) + energy(perturbed(5)), rel=1e-6, abs=0
    )


def test_shape_terms_lower_the_stability_limit_and_the_limit_is_real():
    plain = overdamped_limit(cell_network(CellParams()))
    limit = stability_limit(NET, Integrator.OVERDAMPED)
    assert limit < 0.5 * plain  # the stiff penalty, not the links, sets the step here

    def growth(dt):
        model = CellModel.from_cells(PARAMS, [Placement()], Dynamics(dt), check_stability=False)
        x0 = model.positions()
        rng = np.random.default_rng(6)
        model.set_positions(x0 + 1e-4 * UM * rng.standard_normal(x0.shape))
        first = np.abs(model.positions() - x0).max()
        model.step(400)
        return np.abs(model.positions() - x0).max() / first

    assert growth(0.95 * limit) < 2.0
    assert growth(1.05 * limit) > 10.0
    with pytest.raises(ValueError, match="exceeds the stability limit"):
        CellModel.from_cells(PARAMS, [Placement()], Dynamics(1.05 * limit))


def test_area_term_alone_has_the_closed_form_limit():
    """Ring links with no stiffness: the only stiff mode is the area gradient, resisted by the drag
    of every membrane particle, so the overdamped limit is 2 gamma / (k_A |grad A|^2) exactly."""
    params = CellParams(
        area_modulus_pa=1e3, cytosol=False, ks_membrane_paper=1e-12, av_membrane_paper=0.0
    )
    net = cell_network(params)
    g = ref.area_gradient(net.positions_m[: net.n_membrane]).ravel()
    closed = 2 * params.drag_coefficient_n_s_m / (net.area_stiffness_n_m3 * (g @ g))
    assert overdamped_limit(net) == pytest.approx(closed, rel=1e-6)
