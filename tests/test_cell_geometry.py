"""Evans–Fung geometry, particle placement, the link network and parameter checks (numpy only)."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from tirbc.cell.geometry import (
    MICROMETRE,
    EvansFung,
    cytosol_points,
    membrane_points,
    particle_spacing,
    place,
    polygon_area,
)
from tirbc.cell.network import (
    LinkKind,
    Network,
    adhered_rest_positions,
    cell_network,
    flatten,
    rbc_rest_positions,
    rbc_topology,
)
from tirbc.cell.params import (
    SEED_KS_MEMBRANE_PAPER,
    SHEAR_MODULUS_FORCE_SCALE,
    CellParams,
    Dynamics,
    Integrator,
    StrainRate,
    scaled_for_similarity,
)
from tirbc.cell.reference import link_matrix
from tirbc.units import SimilarityScaling

UM = MICROMETRE
SHAPE = EvansFung()


def test_analytic_shape_facts_of_the_model_brief():
    # The brief's checked numbers are given to the digits compared here.
    assert SHAPE.area_m2 / UM**2 == pytest.approx(13.627, abs=5e-4)
    assert SHAPE.diameter_m / UM == pytest.approx(7.82, abs=5e-3)
    rho, rim = SHAPE.rim()
    assert rho == pytest.approx(0.70, abs=5e-3)
    assert rim / UM == pytest.approx(2.566, abs=5e-4)
    assert SHAPE.dimple_thickness_m / UM == pytest.approx(0.810, abs=5e-4)
    assert SHAPE.perimeter_m / UM == pytest.approx(19.27, abs=5e-3)
    assert particle_spacing(SHAPE, 20) / UM == pytest.approx(0.964, abs=5e-4)


def test_rim_is_the_maximum_of_the_thickness():
    x = np.linspace(0, SHAPE.radius_m, 200001)
    h = SHAPE.thickness(x)
    assert h.max() == pytest.approx(SHAPE.rim()[1], rel=1e-9, abs=0)
    assert x[h.argmax()] / SHAPE.radius_m == pytest.approx(SHAPE.rim()[0], abs=1e-5)


def test_parametric_contour_is_the_evans_fung_profile_and_encloses_a0():
    theta = np.linspace(0, 2 * math.pi, 4001)
    pts = SHAPE.point(theta)
    np.testing.assert_allclose(np.abs(pts[:, 1]), SHAPE.half_thickness(pts[:, 0]), atol=1e-12 * UM)
    # Green's theorem on the periodic parametrisation, trapezoid rule (spectrally accurate):
    # the enclosed area equals the closed form pi R0^2 (C0/2 + C2/8 + C4/16) to round-off.
    th = np.linspace(0, 2 * math.pi, 2049)[:-1]
    x = SHAPE.point(th)[:, 0]
    c = np.cos(th)
    poly = SHAPE.c0 + SHAPE.c2 * c**2 + SHAPE.c4 * c**4
    dpoly = -(2 * SHAPE.c2 * c + 4 * SHAPE.c4 * c**3) * np.sin(th)
    dy = 0.5 * SHAPE.radius_m * (c * poly + np.sin(th) * dpoly)
    area = np.sum(x * dy) * 2 * math.pi / 2048
    assert area == pytest.approx(SHAPE.area_m2, rel=1e-12, abs=0)


def test_membrane_particles_are_evenly_spaced_in_arc_length():
    n = 20
    theta = SHAPE.arc_length_parameters(n)
    total = SHAPE.perimeter_m
    for k in range(n):
        a, b = theta[k], theta[(k + 1) % n] + (2 * math.pi if k == n - 1 else 0.0)
        t = np.linspace(a, b, 20001)
        sp = SHAPE.speed(t)
        arc = np.sum(0.5 * (sp[1:] + sp[:-1]) * np.diff(t))
        # trapezoid error on 20000 sub-intervals is ~1e-9 relative
        assert arc == pytest.approx(total / n, rel=1e-7, abs=0)


def test_membrane_particles_keep_both_mirror_symmetries():
    pts = membrane_points(SHAPE, 20)
    assert pts[0] == pytest.approx([SHAPE.radius_m, 0.0], abs=1e-15)
    assert pts[10] == pytest.approx([-SHAPE.radius_m, 0.0], abs=1e-12 * UM)
    assert pts[5] == pytest.approx([0.0, SHAPE.dimple_thickness_m / 2], abs=1e-9 * UM)
    mirror_y = pts * [1, -1]  # particle k <-> n - k
    np.testing.assert_allclose(mirror_y[1:], pts[1:][::-1], atol=1e-9 * UM)
    mirror_x = pts * [-1, 1]  # particle k <-> 10 - k
    np.testing.assert_allclose(mirror_x[:11], pts[:11][::-1], atol=1e-9 * UM)
    assert polygon_area(pts) > 0  # counter-clockwise


def test_polygon_area_of_the_sampled_contour_and_its_second_order_convergence():
    a20 = polygon_area(membrane_points(SHAPE, 20))
    # 20 chords cut off 3.4% of the area (the brief: the polygon area is below A0).
    assert a20 / UM**2 == pytest.approx(13.1586, abs=1e-4)
    errs = [SHAPE.area_m2 - polygon_area(membrane_points(SHAPE, n)) for n in (20, 40, 80, 160)]
    assert all(e > 0 for e in errs)
    orders = np.log2(np.array(errs[:-1]) / errs[1:])
    # an inscribed polygon's area error is O(h^2) for a smooth curve
    assert np.all(np.abs(orders - 2.0) < 0.1), orders


def test_cytosol_particles_sit_at_the_rim_centroids_and_the_centre():
    cyt = cytosol_points(SHAPE)
    x = np.linspace(0, SHAPE.radius_m, 400001)
    h = SHAPE.thickness(x)
    numeric = _trapezoid(x * h, x) / _trapezoid(h, x)
    assert SHAPE.rim_centroid_x_m == pytest.approx(numeric, rel=1e-6, abs=0)
    assert SHAPE.rim_centroid_x_m / UM == pytest.approx(2.198, abs=5e-4)
    np.testing.assert_allclose(cyt[:, 1], 0.0)
    assert cyt[1, 0] == 0.0 and cyt[0, 0] == -cyt[2, 0]
    # all three lie inside the cell, clear of the membrane
    assert np.all(SHAPE.half_thickness(cyt[:, 0]) > 0.4 * UM)


def _trapezoid(y, x):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def test_place_rotates_and_translates_rigidly():
    rest = rbc_rest_positions(CellParams())
    moved = place(rest, (12 * UM, -3 * UM), 0.7)
    d0 = np.linalg.norm(rest[:, None] - rest[None], axis=-1)
    d1 = np.linalg.norm(moved[:, None] - moved[None], axis=-1)
    np.testing.assert_allclose(d1, d0, atol=1e-12 * UM)
    assert moved[21] == pytest.approx([12 * UM, -3 * UM], rel=1e-6, abs=0)  # the centre particle
    tip = moved[0] - moved[21]
    assert math.atan2(tip[1], tip[0]) == pytest.approx(0.7)


def _segments_cross(p, q, a, b):
    def orient(u, v, w):
        return np.sign((v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0]))

    return orient(p, q, a) * orient(p, q, b) < 0 and orient(a, b, p) * orient(a, b, q) < 0


def _inside(point, polygon):
    x, y = point
    inside = False
    for (x1, y1), (x2, y2) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def test_network_of_the_20_plus_3_cell():
    params = CellParams()
    net = cell_network(params)
    n = 20
    assert net.n_particles == 23
    kinds = net.kinds
    assert np.sum(kinds == LinkKind.MEMBRANE) == n
    # 20 ring + 2 cytosol-cytosol + 20 fan links + 4 diagonals at the fan boundaries
    assert net.n_links == 46
    ring = net.links[:n]
    np.testing.assert_array_equal(ring, np.c_[np.arange(n), (np.arange(n) + 1) % n])
    pairs = {frozenset(map(int, link)) for link in net.links}
    assert len(pairs) == net.n_links  # no duplicates
    assert frozenset((20, 21)) in pairs and frozenset((21, 22)) in pairs
    assert frozenset((20, 22)) not in pairs
    np.testing.assert_allclose(
        net.rest_length_m,
        np.linalg.norm(net.positions_m[net.links[:, 1]] - net.positions_m[net.links[:, 0]], axis=1),
        rtol=1e-14,
    )
    # every membrane particle has at least one cytosol link
    cyto = net.links[kinds == LinkKind.CYTOSOL]
    assert set(cyto[cyto < n].tolist()) == set(range(n))
    # Ks, Av by kind
    assert np.all(net.ks_n[:n] == params.ks_membrane_n)
    assert np.all(net.av_n_s[n:] == params.av_cytosol_n_s)


@pytest.mark.parametrize("n_membrane", [8, 20, 33, 64])
def test_network_links_stay_inside_the_cell_and_make_it_rigid(n_membrane):
    _assert_links_inside_and_rigid(cell_network(CellParams(n_membrane=n_membrane)))


@pytest.mark.parametrize("n_membrane", [20, 40])
def test_the_adhered_shape_lies_flat_on_its_patch_keeps_the_area_and_is_stress_free(n_membrane):
    params = CellParams(n_membrane=n_membrane)
    rest = rbc_rest_positions(params)
    adhered, patch = adhered_rest_positions(params)
    ring = adhered[:n_membrane]
    # the patch: the membrane particles from rim to rim, on one line, ordered by x
    assert np.all(np.diff(ring[patch, 0]) > 0)
    np.testing.assert_allclose(ring[patch, 1], rest[:n_membrane, 1].min(), rtol=0, atol=1e-18)
    rims = np.flatnonzero(np.isclose(rest[:n_membrane, 1], rest[:n_membrane, 1].min()))
    assert set(rims.tolist()) == {int(patch[0]), int(patch[-1])}
    # every column keeps its thickness: the area is the biconcave polygon's to round-off
    assert polygon_area(ring) == pytest.approx(polygon_area(rest[:n_membrane]), rel=1e-12, abs=0)
    # outside the rims nothing moved
    outside = np.abs(rest[:, 0]) >= abs(rest[patch[0], 0])
    np.testing.assert_array_equal(adhered[outside], rest[outside])
    net = cell_network(params, rest_positions_m=adhered)
    np.testing.assert_array_equal(net.links, cell_network(params).links)
    lengths = np.linalg.norm(adhered[net.links[:, 1]] - adhered[net.links[:, 0]], axis=1)
    np.testing.assert_allclose(net.rest_length_m, lengths, rtol=1e-14)  # no link strained
    assert net.rest_area_m2 == pytest.approx(polygon_area(ring), rel=1e-14, abs=0)
    _assert_links_inside_and_rigid(net)


def _assert_links_inside_and_rigid(net):
    n_membrane = net.n_membrane
    pos, mem = net.positions_m, net.positions_m[:n_membrane]
    for i, j in net.links[n_membrane:]:
        mid = 0.5 * (pos[i] + pos[j])
        assert _inside(mid, mem)
        for k in range(n_membrane):
            a, b = mem[k], mem[(k + 1) % n_membrane]
            if k in (i, j) or (k + 1) % n_membrane in (i, j):
                continue
            assert not _segments_cross(pos[i], pos[j], a, b), (i, j, k)
    # rigid: the stiffness matrix at rest has exactly the 3 zero modes of rigid motion
    ev = np.linalg.eigvalsh(link_matrix(pos, net.links, net.rest_length_m, net.ks_n))
    assert np.sum(ev < 1e-9 * ev.max()) == 3
    assert ev[3] > 1e-7 * ev.max()


def test_particle_count_and_the_mass_and_drag_of_a_cell():
    params = CellParams(n_membrane=40, viscosity_pa_s=1.2e-3)
    net = cell_network(params, center_m=(5 * UM, 1 * UM), angle_rad=1.0)
    assert net.n_particles == 43
    assert net.mass_kg.sum() == pytest.approx(27.2e-15, rel=1e-6, abs=0)
    d_p = SHAPE.perimeter_m / 40
    np.testing.assert_allclose(net.drag_n_s_m[:40], 3 * math.pi * 1.2e-3 * d_p)
    np.testing.assert_array_equal(net.drag_n_s_m[40:], 0.0)
    assert net.rest_area_m2 == pytest.approx(
        polygon_area(membrane_points(SHAPE, 40)), rel=1e-6, abs=0
    )


def test_topology_refuses_wrong_shapes():
    with pytest.raises(ValueError, match="expected"):
        rbc_topology(np.zeros((10, 2)), 20)


def test_force_scale_is_documented_and_paper_values_stay_visible():
    params = CellParams()
    assert params.ks_membrane_paper == SEED_KS_MEMBRANE_PAPER
    # Ks_si = Ks_paper * scale; the scale was chosen so that Ks_mem = mu d_p with mu = 6 uN/m
    assert params.ks_membrane_n == pytest.approx(
        6e-6 * particle_spacing(SHAPE, 20), rel=1e-6, abs=0
    )
    assert params.ks_membrane_n == SHEAR_MODULUS_FORCE_SCALE.stiffness_to_si(1.58e6)
    assert params.tau_membrane_s == pytest.approx(52.6 / 1.58e6, rel=1e-6, abs=0)
    assert params.av_membrane_n_s / params.ks_membrane_n == pytest.approx(
        params.tau_membrane_s, rel=1e-6, abs=0
    )


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(ks_membrane_paper=-1.0), "ks_membrane_paper=-1.0"),
        (dict(ks_cytosol_paper=0.0), "ks_cytosol_paper=0.0"),
        (dict(av_cytosol_paper=-2.0), "av_cytosol_paper=-2.0"),
        (dict(viscosity_pa_s=-1e-3), "viscosity_pa_s=-0.001"),
        (dict(n_membrane=5), "n_membrane=5"),
        (dict(drag_sample_offset=float("nan")), "drag_sample_offset=nan"),
    ],
)
def test_cell_params_refuse_impossible_values(kwargs, name):
    with pytest.raises(ValueError, match=name) as info:
        CellParams(**kwargs)
    assert any(limit in str(info.value) for limit in ("> 0", ">= 0", ">= 8"))


def test_dynamics_refuses_a_bad_step_and_the_lagged_overdamped_rate():
    with pytest.raises(ValueError, match="dt_s=-1"):
        Dynamics(dt_s=-1.0)
    with pytest.raises(ValueError, match="FINITE_DIFFERENCE"):
        Dynamics(1e-6, Integrator.OVERDAMPED, StrainRate.FINITE_DIFFERENCE)
    assert Dynamics(1e-6, Integrator.INERTIAL, StrainRate.FINITE_DIFFERENCE).dt_s == 1e-6


def test_evans_fung_refuses_a_self_crossing_profile():
    with pytest.raises(ValueError, match="thickness polynomial"):
        EvansFung(c0=-0.1)


def _two_particles(**change):
    body = dict(
        positions_m=[[0.0, 0.0], [1 * UM, 0.0]],
        links=[[0, 1]],
        rest_length_m=[1 * UM],
        ks_n=[1e-12],
        av_n_s=[1e-17],
        drag_n_s_m=[0.0, 0.0],
        mass_kg=[1e-15, 1e-15],
    )
    body.update(change)
    return Network(**body)


def test_network_refuses_impossible_bodies():
    with pytest.raises(ValueError, match=r"ks_n\[0\]=-1.0: must be >= 0"):
        _two_particles(ks_n=[-1.0])
    with pytest.raises(ValueError, match=r"rest_length_m\[0\]=0.0: must be > 0"):
        _two_particles(rest_length_m=[0.0])
    with pytest.raises(ValueError, match="outside"):
        _two_particles(links=[[0, 2]])
    with pytest.raises(ValueError, match="itself"):
        _two_particles(links=[[1, 1]])
    with pytest.raises(ValueError, match="expected"):
        _two_particles(drag_n_s_m=[0.0])
    clockwise = [[0.0, 0.0], [0.0, 1 * UM], [1 * UM, 0.0]]
    with pytest.raises(ValueError, match="clockwise"):
        _two_particles(positions_m=clockwise, n_membrane=3, drag_n_s_m=[0] * 3, mass_kg=[1] * 3)


def test_flatten_offsets_particles_and_links_of_each_body():
    cell = cell_network(CellParams())
    lay = flatten([_two_particles(), cell, _two_particles()])
    np.testing.assert_array_equal(lay.particle_start, [0, 2, 25, 27])
    np.testing.assert_array_equal(lay.link_start, [0, 1, 47, 48])
    np.testing.assert_array_equal(lay.links[1:47], cell.links + 2)
    np.testing.assert_array_equal(lay.links[47], [25, 26])
    np.testing.assert_array_equal(lay.cell_of, [0, 0] + [1] * 23 + [2, 2])
    assert lay.is_membrane.sum() == 20 and lay.is_membrane[2:22].all()
    assert lay.ring_prev[2] == 21 and lay.ring_next[21] == 2 and lay.ring_prev[0] == -1


def test_figure_script_writes_the_network_png(tmp_path):
    path = Path(__file__).resolve().parents[1] / "scripts" / "cell_figure.py"
    spec = importlib.util.spec_from_file_location("cell_figure", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    out = tmp_path / "sub" / "net.png"
    script.main(["--out", str(out), "--n-membrane", "12"])
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_similarity_scaling_keeps_paper_numbers_and_divides_forces():
    base = CellParams()
    scaled = scaled_for_similarity(base, SimilarityScaling(50.0))
    assert scaled.ks_membrane_paper == base.ks_membrane_paper  # the seed's numbers stay visible
    assert scaled.viscosity_pa_s == pytest.approx(base.viscosity_pa_s / 50, rel=1e-6, abs=0)
    assert scaled.ks_cytosol_n == pytest.approx(base.ks_cytosol_n / 50, rel=1e-6, abs=0)
    assert scaled.av_membrane_n_s == pytest.approx(base.av_membrane_n_s / 50, rel=1e-6, abs=0)
    assert scaled.tau_membrane_s == base.tau_membrane_s
    # drag over stiffness (a capillary-number-like ratio) is unchanged
    ratio = base.drag_coefficient_n_s_m / base.ks_membrane_n
    assert scaled.drag_coefficient_n_s_m / scaled.ks_membrane_n == pytest.approx(
        ratio, rel=1e-6, abs=0
    )
