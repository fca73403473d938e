"""The suspension scene's set-up and observables, without running it (the smoke run of every
registered scene is in tests/test_scenes.py).

Checked: the channel's length gives the haematocrit asked for; the cells start apart from each
other, their periodic images and the walls by the stated gap, measured exactly (not with the
placement's own sampled distance), and a haematocrit that does not fit is refused before Taichi
starts, naming the flags; the repulsion's range leaves the least gap the moving boundary needs.
The observables (cell-free layers, H_T / H_D, relative viscosity) on synthetic membranes and flows
whose answers are known.
"""

import math

import numpy as np
import pytest

from tirbc.cell.contact import MIN_GAP_NODES
from tirbc.cell.network import cell_network
from tirbc.cell.ring_checks import least_self_gap
from tirbc.scenes import suspension, suspension_contact, suspension_geometry
from tirbc.scenes.building import cell_params
from tirbc.scenes.params import SceneInputError
from tirbc.scenes.suspension import Suspension

DEFAULTS = {p.name: p.default for p in Suspension.PARAMS}
UM = 1e-6


def values(**changes):
    return {**DEFAULTS, **changes}


def rotate(ring, angle):
    c, s = math.cos(angle), math.sin(angle)
    return ring @ np.array([[c, s], [-s, c]])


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


def point_segment_distance(p, a, b):
    """Distances from the points p (m, 2) to the segment a-b [m]: to the foot of the
    perpendicular where it falls on the segment, else to the nearer end."""
    e = b - a
    t = np.clip((p - a) @ e / (e @ e), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * e), axis=1)


def segments_cross(a, b, c, d):
    """True if the segments a-b and c-d cross (proper intersection, by orientations)."""

    def side(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    return side(a, b, c) * side(a, b, d) < 0 and side(c, d, a) * side(c, d, b) < 0


def inside(point, ring):
    """Point-in-polygon by the even-odd rule: a ray along +x crosses the ring's edges."""
    x, y = point
    crossings = 0
    for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        if (a[1] > y) != (b[1] > y):
            x_cross = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            crossings += x_cross > x
    return crossings % 2 == 1


def exact_gap(a, b):
    """The least distance between the outlines of the polygons a and b [m], 0 where they overlap:
    the nearest points of two disjoint polygons include a vertex of one, so the least
    vertex-to-segment distance, both ways, is exact."""
    for i in range(len(a)):
        for j in range(len(b)):
            if segments_cross(a[i], a[(i + 1) % len(a)], b[j], b[(j + 1) % len(b)]):
                return 0.0
    if inside(a[0], b) or inside(b[0], a):
        return 0.0
    return min(
        point_segment_distance(p, q[k], q[(k + 1) % len(q)]).min()
        for p, q in ((a, b), (b, a))
        for k in range(len(q))
    )


def sampling_slack(ring):
    """How far the densified outlines' least distance can exceed the true one, as the largest
    squared error: the true nearest points are a vertex (itself a sample) and a point on a
    segment, where the gap is perpendicular to the segment; the nearest sample lies within half a
    sample spacing h along it, so the sampled distance is at most sqrt(d^2 + (h/2)^2)."""
    segment = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1).max()
    return (0.5 * segment / suspension_geometry.SUBSAMPLE) ** 2


def rest_ring(v, plan):
    net = cell_network(cell_params(v, plan.flow))
    ring = net.positions_m[: net.n_membrane]
    return ring - ring.mean(axis=0)


def test_polygon_gap_against_the_exact_distance():
    """The placement's gap (densified outlines) lies between the exact distance and the bound of
    its sampling, for two cells tilted and moved about."""
    v = values()
    ring = rest_ring(v, Suspension.plan(v))
    rng = np.random.default_rng(3)
    slack = sampling_slack(ring)
    for _ in range(20):
        a = rotate(ring, rng.uniform(0, np.pi)) + rng.uniform(-1, 1, 2) * UM
        b = (
            rotate(ring, rng.uniform(0, np.pi))
            + np.array([rng.uniform(8.5, 10.0), rng.uniform(-3.0, 3.0)]) * UM
        )
        exact = exact_gap(a, b)
        assert exact > 0
        sampled = suspension_geometry.polygon_gap(a, b)
        assert exact * (1 - 1e-12) <= sampled <= np.sqrt(exact**2 + slack) * (1 + 1e-12)


@pytest.mark.parametrize("haematocrit, cells", [(0.1, 8), (0.2, 8), (0.3, 8), (0.2, 12)])
def test_cells_start_apart_from_each_other_their_images_and_the_walls(haematocrit, cells):
    """Gaps measured exactly (vertex-to-segment distances, and no overlap: no crossing edges, no
    cell inside another), not with the placement's own sampled distance; they may fall short of
    the asked gap only by the placement's sampling error (:func:`sampling_slack`)."""
    v = values(haematocrit=haematocrit, cells=cells)
    plan = Suspension.plan(v)
    dx = plan.flow.units.dx_m
    ring = rest_ring(v, plan)
    gap = suspension.START_GAP_NODES * dx
    length, width = plan.nx * dx, plan.ny * dx
    placements = suspension_geometry.place_cells(
        cells, length, width, ring, gap, np.random.default_rng(v["seed"])
    )
    assert placements is not None and len(placements) == cells

    rings = [rotate(ring, p.angle_rad) + np.array(p.center_m) for p in placements]
    for r in rings:  # a polygon's extreme heights are at its vertices: exact
        assert r[:, 1].min() >= gap and r[:, 1].max() <= width - gap
    least = np.sqrt(gap**2 - sampling_slack(ring))
    assert least > 0.99 * gap  # the sampling is fine enough to be a test
    for a in range(cells):
        for b in range(a + 1, cells):
            for shift in (-length, 0.0, length):
                found = exact_gap(rings[a], rings[b] + np.array([shift, 0.0]))
                assert found >= least * (1 - 1e-12), (a, b, shift, found / gap)


def band(x0, x1, y0, y1, step):
    """A counter-clockwise rectangular membrane [x0, x1] x [y0, y1] with vertices every
    ``step`` or closer along its long sides (so that every lattice column it spans holds some)."""
    n = int(math.ceil((x1 - x0) / step))
    xs = np.linspace(x0, x1, n + 1)
    bottom = np.column_stack([xs, np.full(n + 1, y0)])
    top = np.column_stack([xs[::-1], np.full(n + 1, y1)])
    return np.vstack([bottom, top])


NX, NY, DX = 40, 30, 0.5 * UM
"""A synthetic channel for the observables: 20 x 15 µm, half-way walls at y = -DX/2 and
(NY - 1/2) DX."""
BOTTOM_WALL, TOP_WALL = -0.5 * DX, (NY - 0.5) * DX


def test_the_cell_free_layer_is_the_distance_from_the_walls_to_the_membranes():
    """A membrane spanning the whole channel 1.3 µm above the bottom wall and 2.1 µm below the
    top one: those are its layers, exactly (every column holds membrane points at those heights;
    the rest of it is farther from the walls)."""
    ring = band(0.0, (NX - 1) * DX, BOTTOM_WALL + 1.3 * UM, TOP_WALL - 2.1 * UM, 0.5 * DX)
    bottom, top = suspension_geometry.cell_free_layers([ring], NX, NY, DX)
    assert bottom == pytest.approx(1.3 * UM, rel=1e-12)
    assert top == pytest.approx(2.1 * UM, rel=1e-12)


def test_the_cell_free_layer_averages_the_columns_a_membrane_crosses():
    """Two membranes over different columns: the nearer one sets the layer of its columns, the
    columns no membrane crosses do not count. Cell A spans 10 columns (x 2 .. 6.5 µm) 1 µm above
    the bottom wall and 4 µm below the top; cell B 20 columns (x 10 .. 19.5 µm) 3 µm above the
    bottom and 1 µm below the top. Layers: bottom (10 x 1 + 20 x 3) / 30 µm, top (10 x 4 + 20 x 1)
    / 30 µm. Shifted by the channel's length (periodic), cell B gives the same."""
    a = band(4 * DX, 13 * DX, BOTTOM_WALL + 1.0 * UM, TOP_WALL - 4.0 * UM, 0.5 * DX)
    b = band(20 * DX, 39 * DX, BOTTOM_WALL + 3.0 * UM, TOP_WALL - 1.0 * UM, 0.5 * DX)
    want = ((10 * 1.0 + 20 * 3.0) / 30 * UM, (10 * 4.0 + 20 * 1.0) / 30 * UM)
    assert suspension_geometry.cell_free_layers([a, b], NX, NY, DX) == pytest.approx(
        want, rel=1e-12
    )
    shifted = b + np.array([NX * DX, 0.0])
    assert suspension_geometry.cell_free_layers([a, shifted], NX, NY, DX) == pytest.approx(
        want, rel=1e-12
    )
    assert all(math.isnan(x) for x in suspension_geometry.cell_free_layers([], NX, NY, DX))


def poiseuille_nodes(ny, mean_u):
    """Plane Poiseuille flow of mean ``mean_u`` sampled at the nodes, (ny,): the half-way walls
    lie half a node beyond the first and last node, so node j sits at s = (j + 1/2) / ny of the
    width, u = 6 U s (1 - s)."""
    s = (np.arange(ny) + 0.5) / ny
    return 6.0 * mean_u * s * (1.0 - s)


@pytest.mark.parametrize("core", [0.2, 0.5, 0.8])
def test_cells_in_the_core_of_a_poiseuille_flow_give_the_faehraeus_ratio(core):
    """Cells fill the central fraction ``core`` = b of the channel's width and move at that core's
    mean velocity; the plasma outside keeps its Poiseuille profile. Then the suspension carries
    plasma's flux (relative viscosity 1), and H_T / H_D = U / V = 1 / (1.5 (1 - b^2 / 3)), the
    Fåhræus ratio of a core in plane Poiseuille flow (2/3 as b -> 0). The cells differ in size and
    speed, their area-weighted mean velocity being the core's. The nodes sample the profile by the
    midpoint rule: the mean of 6 s (1 - s) at s = (j + 1/2) / ny is 1 + 1 / (2 ny^2), 1.3e-7 off at
    ny = 2000, and the core's edges fall between nodes (b ny even); hence rel=1e-5."""
    nx, ny, dx, to_si = 3, 2000, 0.01 * UM, 2.0
    mean_u = 1e-3  # m/s
    u = poiseuille_nodes(ny, mean_u)
    half = int(round(0.5 * core * ny))
    in_core = np.zeros(ny, dtype=bool)
    in_core[ny // 2 - half : ny // 2 + half] = True
    fluid_u_lu = np.tile(np.where(in_core, 0.0, u / to_si), (nx, 1))
    core_area = nx * in_core.sum() * dx * dx
    areas = core_area * np.array([0.1, 0.2, 0.3, 0.4])
    core_mean_u = 1.5 * mean_u * (1 - core**2 / 3)
    core_u = core_mean_u * (1 + np.array([0.4, 0.1, -0.2, 0.0]))  # area-weighted: the core's
    flow = suspension.suspension_flow(fluid_u_lu, to_si, dx, areas, core_u, mean_u)
    assert flow["mean_velocity_m_s"] == pytest.approx(mean_u, rel=1e-5)
    assert flow["cell_velocity_m_s"] == pytest.approx(core_mean_u, rel=1e-12)
    assert flow["relative_apparent_viscosity"] == pytest.approx(1.0, rel=1e-5)
    want = 1.0 / (1.5 * (1 - core**2 / 3))
    assert flow["tube_over_discharge_haematocrit"] == pytest.approx(want, rel=1e-5)
    # the same suspension at half the flux takes twice plasma's pressure gradient
    slow = suspension.suspension_flow(0.5 * fluid_u_lu, to_si, dx, areas, 0.5 * core_u, mean_u)
    assert slow["relative_apparent_viscosity"] == pytest.approx(2.0, rel=1e-5)
    assert slow["tube_over_discharge_haematocrit"] == pytest.approx(want, rel=1e-5)


def test_plug_flow_and_cells_that_carry_all_the_flux():
    """Everything at one velocity: H_T / H_D = 1, and the relative viscosity is plasma's mean
    over that velocity. Plasma at rest and cells covering a fifth of the channel, at any
    velocities: the cells carry the whole flux, H_D = 1, so H_T / H_D = H_T = 0.2."""
    to_si, v = 3.0, 2e-3
    covered = np.zeros((NX, NY), dtype=bool)
    covered[:, 12:18] = True  # a fifth of the width
    cells_area = covered.sum() * DX * DX
    areas = np.array([0.25, 0.75]) * cells_area
    plug = suspension.suspension_flow(
        np.where(covered, 0.0, v / to_si), to_si, DX, areas, [v, v], 3e-3
    )
    assert plug["mean_velocity_m_s"] == pytest.approx(v, rel=1e-12)
    assert plug["tube_over_discharge_haematocrit"] == pytest.approx(1.0, rel=1e-12)
    assert plug["relative_apparent_viscosity"] == pytest.approx(1.5, rel=1e-12)
    still = suspension.suspension_flow(np.zeros((NX, NY)), to_si, DX, areas, [v, 3 * v], 3e-3)
    assert still["tube_over_discharge_haematocrit"] == pytest.approx(0.2, rel=1e-12)
    stopped = suspension.suspension_flow(np.zeros((NX, NY)), to_si, DX, areas, [0.0, 0.0], 1.0)
    assert math.isnan(stopped["relative_apparent_viscosity"])
    assert math.isnan(stopped["tube_over_discharge_haematocrit"])


def test_a_haematocrit_that_does_not_fit_is_refused_naming_the_flags():
    """Cells that fit neither at rest shape nor shrunk (tests/test_growth.py) in a 3 µm channel."""
    v = values(haematocrit=0.3, cells=8, width_um=3.0)
    plan = Suspension.plan(v)
    v["cell_substeps"] = None
    with pytest.raises(SceneInputError, match="--haematocrit=0.3, --cells=8, --width-um=3"):
        Suspension.preflight(v, plan)


def test_the_contact_range_leaves_the_least_gap():
    assert suspension.CONTACT_RANGE_NODES > MIN_GAP_NODES
    assert suspension.START_GAP_NODES > suspension.CONTACT_RANGE_NODES


@pytest.mark.parametrize("resolution", [12.0, 18.0, 24.0])
def test_the_contact_range_is_fixed_in_metres_on_finer_lattices(resolution):
    dx = Suspension.plan(values(resolution=resolution)).flow.units.dx_m
    reach = suspension.contact_range_m(values(resolution=resolution), dx)
    assert reach == suspension.CONTACT_RANGE_M
    assert reach / dx >= suspension.CONTACT_RANGE_NODES * (1 - 1e-12)


def test_the_default_range_is_the_shortest_at_the_default_resolution_and_floors_coarser_ones():
    # bit for bit: the default run is the one before the range was fixed in metres
    dx12 = Suspension.plan(values()).flow.units.dx_m
    assert suspension.contact_range_m(values(), dx12) == suspension.CONTACT_RANGE_NODES * dx12
    dx8 = Suspension.plan(values(resolution=8.0)).flow.units.dx_m
    assert suspension.contact_range_m(values(resolution=8.0), dx8) == (
        suspension.CONTACT_RANGE_NODES * dx8
    )


def test_a_contact_range_the_lattice_cannot_hold_is_refused_naming_the_flag():
    v = values(resolution=12.0, contact_range_um=0.8)
    dx = Suspension.plan(values(resolution=12.0)).flow.units.dx_m
    with pytest.raises(SceneInputError, match=r"--contact-range-um=0\.8: below the 1\.14 µm"):
        suspension.contact_range_m(v, dx)
    with pytest.raises(SceneInputError, match=r"--contact-range-um=0\.8"):  # before Taichi
        Suspension.plan(v)
    assert suspension.contact_range_m(values(contact_range_um=2.0), dx) == pytest.approx(2e-6)


def test_squeeze_films_beyond_the_contact_range_are_refused_before_taichi_starts():
    """The films find the nearest membranes through the contact's bins, which reach its range:
    1.75 nodes at the default resolution is the longest film range accepted."""
    Suspension.plan(values(lubrication_nodes=suspension.CONTACT_RANGE_NODES))
    with pytest.raises(SceneInputError, match=r"--lubrication-nodes=2: .* beyond the contact"):
        Suspension.plan(values(lubrication_nodes=2.0))
    Suspension.plan(values(lubrication_nodes=2.0, contact_range_um=1.4))


def test_the_self_repulsion_is_within_the_rest_waist_and_what_would_push_the_rest_cell_is_refused():
    """The rest ring's least self gap is its waist (the Evans–Fung thickness at the centre, R0
    C0, to the ring's sampling); the default range is a fixed fraction of it below 1, so the rest
    cell feels none. A
    range at the gap or beyond the cells' contact range is refused before Taichi starts."""
    v = values()
    plan = Suspension.plan(v)
    params = cell_params(v, plan.flow)
    ring = suspension.rest_ring_m(params)
    gap = least_self_gap(ring)
    waist = params.shape.radius_m * params.shape.c0
    assert gap == pytest.approx(waist, rel=0.01)
    dx = plan.flow.units.dx_m
    reach = suspension.contact_range_m(v, dx)
    fraction = suspension_contact.SELF_CONTACT_FRACTION
    assert 0 < fraction < 1
    assert suspension.self_contact_range_m(v, ring, reach) == fraction * gap
    assert suspension.self_contact_range_m(values(self_contact_um=0.0), ring, reach) == 0.0
    assert suspension.self_contact_range_m(values(self_contact_um=0.6), ring, reach) == 0.6e-6
    with pytest.raises(SceneInputError, match=r"--self-contact-um=0\.81: must be below the rest"):
        Suspension.plan(values(self_contact_um=0.81))
    with pytest.raises(SceneInputError, match=r"--self-contact-um=0\.7: .* contact range 0\.6"):
        suspension.self_contact_range_m(values(self_contact_um=0.7), ring, 0.6e-6)
