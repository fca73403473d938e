"""The sub-grid squeeze film between a membrane and a wall: its resistance against the analytic
film forces, and its place in the implicit velocity solve."""

import math

import numpy as np
import pytest

from tirbc.cell import reference
from tirbc.cell.forces import Drive, ForceSet
from tirbc.cell.lubrication import (
    END_FLOOR,
    WallLubrication,
    cylinder_force,
    flat_plate_force,
)
from tirbc.cell.model import CellModel
from tirbc.cell.network import LinkKind, Network, cell_network
from tirbc.cell.params import CellParams, Dynamics, Integrator

MU = 1.2e-3  # Pa s
DEPTH = 1e-6  # m


def ring(points, drag=1e-9, av=1e-12, ks=1e-6):
    """A closed ring of particles (counter-clockwise), one link per side."""
    points = np.asarray(points, dtype=float)
    n = len(points)
    links = np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1)
    rest = np.linalg.norm(points[links[:, 1]] - points[links[:, 0]], axis=1)
    return Network(
        positions_m=points,
        links=links,
        rest_length_m=rest,
        ks_n=np.full(n, ks),
        av_n_s=np.full(n, av),
        drag_n_s_m=np.full(n, drag),
        mass_kg=np.full(n, 1e-15),
        n_membrane=n,
        kinds=np.full(n, LinkKind.MEMBRANE),
    )


def film_resistance(points, range_m, walls=((0.0, 1),), dt_s=1e-9):
    cells = CellModel([ring(points)], Dynamics(dt_s=dt_s), check_stability=False)
    film = WallLubrication(cells, walls, MU, DEPTH, range_m)
    ForceSet(cells, [film]).apply()
    return film.film_resistance.to_numpy(), cells


def rectangle(length, height, spacing, gap):
    """The outline of a length x height box at ``gap`` above y = 0, nodes ``spacing`` apart."""
    nx, ny = round(length / spacing), round(height / spacing)
    xs = np.linspace(0.0, length, nx + 1)
    ys = gap + np.linspace(0.0, height, ny + 1)
    bottom = np.stack([xs[:-1], np.full(nx, ys[0])], axis=1)
    right = np.stack([np.full(ny, xs[-1]), ys[:-1]], axis=1)
    top = np.stack([xs[::-1][:-1], np.full(nx, ys[-1])], axis=1)
    left = np.stack([np.full(ny, xs[0]), ys[::-1][:-1]], axis=1)
    return np.concatenate([bottom, right, top, left])


@pytest.mark.parametrize("nodes", [20, 40])
def test_a_flat_plate_feels_the_squeeze_film_less_the_part_the_lattice_resolves(nodes):
    """A plate of length L at gap h, its film ending at its corners: the scheme's pressure is the
    exact parabola at the nodes (three-point differences are exact for it), and the force sums it
    by the trapezoid rule, short by (δ/L)² of μVL³/h³ for node spacing δ; less the same film at
    h_c, μVL³/h_c³, the part the lattice carries. Held to that, up to the film's end floor."""
    length, gap, range_m = 10e-6, 20e-9, 100e-9
    spacing = length / nodes
    r, _ = film_resistance(rectangle(length, 2e-6, spacing, gap), range_m)
    expected = flat_plate_force(MU, 1.0, length, gap, DEPTH) - flat_plate_force(
        MU, 1.0, length, range_m, DEPTH
    )
    expected *= 1.0 - (spacing / length) ** 2
    assert r.sum() == pytest.approx(expected, rel=10 * END_FLOOR)
    assert np.count_nonzero(r > 1e-4 * r.max()) == nodes - 1  # the bottom but its corners (p = 0)


def test_a_cylinder_near_a_wall_feels_the_analytic_film_force():
    """A cylinder of radius a at gap h = a/1000: 3√2 π μ V (a/h)^(3/2) is the film's force to
    leading order in h/a with the film reaching to infinity. The term's film ends at h_c = a/20
    (the part beyond it, 0.5% of the force, and the flat film at h_c it subtracts, 0.5%, are
    added back from the circle's exact profile), and the film's width √(2ah) spans 14 node
    spacings. Measured against the closed form: −3.2%, −1.1%, −0.54% and −0.40% at 500, 1000,
    2000 and 4000 nodes (second order down to the closed form's own neglect, about 0.3%).
    Within 2%, the law's tolerance."""
    a, n = 4e-6, 2000
    gap, range_m = a / 1000, a / 20
    theta = -0.5 * math.pi + 2.0 * math.pi * np.arange(n) / n
    points = np.stack([a * np.cos(theta), gap + a + a * np.sin(theta)], axis=1)
    r, _ = film_resistance(points, range_m)
    x = np.linspace(-a, a, 400001)
    profile = gap + a - np.sqrt(a**2 - x**2)
    film = profile < range_m
    beyond = 12.0 * MU * np.trapezoid(np.where(film, 0.0, x**2 / profile**3), x) * DEPTH
    width = float(np.ptp(x[film]))
    at_range = flat_plate_force(MU, 1.0, width, range_m, DEPTH)
    assert r.sum() + beyond + at_range == pytest.approx(
        cylinder_force(MU, 1.0, a, gap, DEPTH), rel=0.02
    )
    assert beyond / r.sum() < 0.01 and at_range / r.sum() < 0.01  # small corrections


def test_no_film_beyond_the_range_and_a_film_against_the_top_wall_too():
    length, range_m = 10e-6, 100e-9
    far = rectangle(length, 2e-6, 0.5e-6, 2 * range_m)
    r, cells = film_resistance(far, range_m)
    assert not r.any()
    # the same box under a top wall 20 nm above its top side: the film is its top
    top = far[:, 1].max() + 20e-9
    r, cells = film_resistance(far, range_m, walls=((0.0, 1), (top, -1)))
    film = np.flatnonzero(r)
    assert film.size and np.allclose(far[film, 1], far[:, 1].max())
    resistance = cells.resistance.to_numpy()
    assert np.allclose(resistance[film, 1, 1], r[film]) and not resistance[:, 0, :].any()


def cell_above_wall(params, gap_m):
    """A red cell lying flat, its lowest particle ``gap_m`` above y = 0, and its diameter."""
    net = cell_network(params)
    diameter = float(np.ptp(net.positions_m[:, 0]))
    return cell_network(params, center_m=(0.0, gap_m - net.positions_m[:, 1].min())), diameter


def test_the_film_enters_the_velocity_solve_as_an_implicit_resistance():
    """A red cell resting 1% of its diameter above the wall, pushed down: its velocities solve
    (Γ + C + R) v = F, checked against a dense solve of the same matrices; the film slows the
    particles next to the wall, and no other."""
    params = CellParams()
    net, diameter = cell_above_wall(params, 0.08e-6)
    dynamics = Dynamics(dt_s=1e-8, integrator=Integrator.OVERDAMPED)
    cells = CellModel([net], dynamics)
    film = WallLubrication(cells, [(0.0, 1)], MU, params.depth_m, range_m=0.05 * diameter)
    push = np.tile([0.0, -1e-11], (cells.n_particles, 1))
    ForceSet(cells, [film, Drive(cells, push)]).apply()
    cells.step()
    r = film.film_resistance.to_numpy()
    assert 0 < np.count_nonzero(r) < net.n_membrane
    v = cells.velocity.to_numpy()
    _, damper, drag, _ = reference.network_matrices(net)
    system = damper + np.diag(drag)
    system[1::2, 1::2] += np.diag(r)
    # the links' spring forces at the start positions: none (a cell at rest shape)
    solved = np.linalg.solve(system, push.ravel()).reshape(-1, 2)
    assert np.allclose(v, solved, rtol=1e-8, atol=1e-12 * np.abs(solved).max())
    free = CellModel([net], dynamics)
    ForceSet(free, [Drive(free, push)]).apply()
    free.step()
    v_free = free.velocity.to_numpy()
    slowed = v[:, 1] > v_free[:, 1]  # downwards, so less negative is slower
    assert slowed[r > 0].all()


def test_a_film_much_stiffer_than_the_drag_stays_stable_at_a_large_step():
    """An explicit −R v_n-1 overshoots and grows once R exceeds the drag Γ (v_n = (F − R v_n-1)/Γ
    alternates in sign and grows, at any step); the implicit one only slows the cell: pushed down from 1% of a diameter above the wall for 200 steps, no particle crosses
    the floor of the gap and the lowest one moves down monotonically."""
    params = CellParams()
    net, diameter = cell_above_wall(params, 0.08e-6)
    cells = CellModel([net], Dynamics(dt_s=1e-7))
    range_m = 0.05 * diameter
    film = WallLubrication(cells, [(0.0, 1)], MU, params.depth_m, range_m=range_m)
    push = np.tile([0.0, -1e-11], (cells.n_particles, 1))
    forces = ForceSet(cells, [film, Drive(cells, push)])
    lowest = []
    for _ in range(200):
        forces.apply()
        cells.step()
        lowest.append(cells.position.to_numpy()[:, 1].min())
    r = film.film_resistance.to_numpy()
    assert r.max() > 10 * net.drag_n_s_m.max()  # an explicit film would oscillate and grow
    assert np.all(np.diff(lowest) <= 0) and lowest[-1] > film.min_gap_m


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(range_m=-1.0), "range_m"),
        (dict(range_m=1e-7, min_gap_m=2e-7), "min_gap_m"),
        (dict(viscosity_pa_s=0.0), "viscosity_pa_s"),
        (dict(walls=[(0.0, 0)]), "walls"),
    ],
)
def test_bad_settings_are_refused(kwargs, match):
    cells = CellModel([cell_network(CellParams())], Dynamics(dt_s=1e-8))
    args = dict(walls=[(0.0, 1)], viscosity_pa_s=MU, depth_m=DEPTH, range_m=1e-7) | kwargs
    with pytest.raises(ValueError, match=match):
        WallLubrication(cells, **args)


def test_the_inertial_integrator_is_refused():
    dynamics = Dynamics(dt_s=1e-9, integrator=Integrator.INERTIAL)
    cells = CellModel([cell_network(CellParams())], dynamics, check_stability=False)
    with pytest.raises(ValueError, match="overdamped"):
        WallLubrication(cells, [(0.0, 1)], MU, DEPTH, 1e-7)
