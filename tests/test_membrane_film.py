"""The sub-grid squeeze film between two membranes: its resistance against the analytic film
forces of two plates and two cylinders, and its semi-implicit step."""

import math

import numpy as np
import pytest
import taichi as ti
from test_lubrication import DEPTH, MU, rectangle, ring

from tirbc.cell.contact import CellContact
from tirbc.cell.forces import Drive, ForceSet
from tirbc.cell.lubrication import END_FLOOR, cylinder_force, flat_plate_force
from tirbc.cell.membrane_film import MembraneFilm
from tirbc.cell.model import CellModel
from tirbc.cell.params import Dynamics

BOX = (-50e-6, -50e-6), (100e-6, 100e-6)
"""The contact's bins: a box around every test's cells [m]."""


def film_of(rings, range_m, dt_s=1e-9, drag=1e-9, check=True, **kwargs):
    nets = [ring(p, drag=drag) for p in rings]
    cells = CellModel(nets, Dynamics(dt_s=dt_s), check_stability=check)
    contact = CellContact(cells, range_m, 1e-30, *BOX, periodic=(False, False))
    film = MembraneFilm(cells, contact, MU, DEPTH, range_m, **kwargs)
    return cells, contact, film


def resistances(rings, range_m, **kwargs):
    """Each particle's film resistance R_j [N s/m], uncapped (a drag far above any R_j; no step
    is taken, so the links' stability is not checked)."""
    cells, _, film = film_of(rings, range_m, drag=1e3, check=False, **kwargs)
    ForceSet(cells, [film]).apply()
    return film.film_resistance.to_numpy(), cells


def plates(length, gap, spacing):
    """Two length x 2 µm boxes, one above the other, ``gap`` apart."""
    lower = rectangle(length, 2e-6, spacing, 0.0)
    upper = rectangle(length, 2e-6, spacing, 2e-6 + gap)
    return lower, upper


@pytest.mark.parametrize("nodes", [20, 40])
def test_two_plates_feel_the_squeeze_film_less_the_part_the_lattice_resolves(nodes):
    """Two plates of length L at gap h: each one's facing side is a film against the other,
    solved as against a wall, so each gets the wall's force, μVL³/h³ short by (δ/L)² (the
    trapezoid rule on the exact parabola) less the same film at h_c; held to the wall's bound, up
    to the film's end floor."""
    length, gap, range_m = 10e-6, 20e-9, 100e-9
    spacing = length / nodes
    r, cells = resistances(plates(length, gap, spacing), range_m)
    expected = flat_plate_force(MU, 1.0, length, gap, DEPTH) - flat_plate_force(
        MU, 1.0, length, range_m, DEPTH
    )
    expected *= 1.0 - (spacing / length) ** 2
    lower, upper = (r[s.particles] for s in cells.slices)
    assert lower.sum() == pytest.approx(expected, rel=10 * END_FLOOR)
    assert upper.sum() == pytest.approx(expected, rel=10 * END_FLOOR)
    # the lower box's film is its top side, the upper box's its bottom side, corners left out
    positions = cells.position.to_numpy()
    lower, upper = lower > 1e-4 * lower.max(), upper > 1e-4 * upper.max()  # the corners: p = 0
    assert np.allclose(positions[cells.slices[0].particles][lower, 1], 2e-6)
    assert np.allclose(positions[cells.slices[1].particles][upper, 1], 2e-6 + gap)
    assert np.count_nonzero(lower) == np.count_nonzero(upper) == nodes - 1


def circle(radius, n, center):
    theta = 2.0 * math.pi * np.arange(n) / n
    return np.stack([center[0] + radius * np.cos(theta), center[1] + radius * np.sin(theta)], 1)


def test_two_cylinders_feel_the_film_of_their_reduced_radius():
    """Two cylinders of radius a at gap h = a/1000: the gap between them is that of one cylinder
    of radius a/2 at a wall, H = h + x²/(a/2) + O(x⁴), so each feels 3√2 π μ V (a/(2h))^(3/2).
    As in the wall's test the film ends at h_c = a/20; the part of the film beyond it and the
    flat film at h_c it subtracts are added back from the pair's exact profile. The gap is the
    distance to the other circle and the film's coordinate the separation across the normal,
    both equal to the profile's to second order in x/a. Measured against the closed form: −1.8%,
    −0.74% and −0.47% at 1000, 2000 and 4000 nodes a circle, the two cells alike to 1e-13
    (second order down to the closed form's own neglect, as at the wall). Within 2%, the law's
    tolerance."""
    a, n = 4e-6, 2000
    gap, range_m = a / 1000, a / 20
    lower = circle(a, n, (0.0, -a - gap / 2))
    upper = circle(a, n, (0.0, a + gap / 2))
    r, cells = resistances([lower, upper], range_m)
    x = np.linspace(-a, a, 400001)
    profile = gap + 2.0 * (a - np.sqrt(a**2 - x**2))
    film = profile < range_m
    beyond = 12.0 * MU * np.trapezoid(np.where(film, 0.0, x**2 / profile**3), x) * DEPTH
    width = float(np.ptp(x[film]))
    at_range = flat_plate_force(MU, 1.0, width, range_m, DEPTH)
    expected = cylinder_force(MU, 1.0, a / 2, gap, DEPTH)
    for cell in cells.slices:
        total = r[cell.particles].sum()
        assert total + beyond + at_range == pytest.approx(expected, rel=0.02)
    assert beyond / total < 0.02 and at_range / total < 0.02  # small corrections


def test_no_film_beyond_the_range_or_within_one_cell():
    """Plates 2 h_c apart have no film; nor has one box alone, however close its sides."""
    length, range_m = 10e-6, 100e-9
    r, _ = resistances(plates(length, 2 * range_m, 0.5e-6), range_m)
    assert not r.any()
    thin = rectangle(length, 0.5 * range_m, 0.5e-6, 0.0)
    far = rectangle(length, 2e-6, 0.5e-6, 10e-6)
    r, _ = resistances([thin, far], range_m)
    assert not r.any()


def test_the_film_acts_on_the_relative_velocity_only():
    """Its force is −2R n nᵀ (v − m), m the mean of the particle's and the other membrane's last
    velocities: a plate pushed down onto one at rest is slowed across its film only; at the
    velocities it was set up with, the force is the film law's −R n nᵀ (v − u), equal and
    opposite on the two plates; and a pair moving together, with no relative motion, feels
    nothing."""
    length, gap, range_m = 10e-6, 20e-9, 100e-9
    cells, contact, film = film_of(plates(length, gap, 0.5e-6), range_m, dt_s=1e-9)
    n = cells.n_particles
    lower, upper = (s.particles for s in cells.slices)
    push = np.zeros((n, 2))
    push[upper, 1] = -1e-12
    forces = ForceSet(cells, [film, Drive(cells, push)])
    forces.apply()
    cells.step()
    v = cells.velocity.to_numpy()
    r = film.film_resistance.to_numpy()
    assert np.count_nonzero(r[upper]) and np.all(r <= film.cap * 1e-9 * (1 + 1e-12))
    assert v[upper][:, 1].max() < 0  # the whole plate moves down ...
    assert np.all(v[lower][r[lower] > 0, 1] == 0.0)  # ... and its partner is not pushed yet

    def film_force(velocities):
        """The film's force on each particle at ``velocities`` [m/s], set as the last ones."""
        cells.set_velocities(velocities)
        forces.apply()
        external = cells.external_force.to_numpy() - push
        held = np.einsum("nij,nj->ni", cells.resistance.to_numpy(), velocities)
        return external - held, film.film_resistance.to_numpy()

    speed = 1e-3
    closing = np.zeros((n, 2))
    closing[upper, 1] = -speed
    f, r = film_force(closing)
    assert np.count_nonzero(r[upper]) == np.count_nonzero(r[lower]) > 0
    other = np.zeros((n, 2))  # the other plate's velocity: the lower one's is the upper's
    other[lower] = closing[upper.start]
    normal = film.normal.to_numpy()
    relative = np.einsum("ni,ni->n", normal, closing - other)
    law = -(r * relative)[:, None] * normal
    scale = r.max() * speed
    assert np.allclose(f, law, rtol=1e-12, atol=1e-12 * scale)
    assert f[upper, 1].sum() == pytest.approx(-f[lower, 1].sum(), rel=1e-12)
    assert f[upper, 1].sum() == pytest.approx(r[upper].sum() * speed, rel=1e-3)  # n about ŷ
    f, _ = film_force(np.tile([0.0, -speed], (n, 1)))  # both at U along the normal
    assert np.allclose(f, 0.0, atol=1e-12 * scale)


def test_a_film_much_stiffer_than_the_drag_stays_stable_and_slows_the_approach():
    """Pressed together with the film at its cap, ten times the drag, the gap closes
    monotonically and more slowly than without the film, and never below the floor."""
    length, gap, range_m = 10e-6, 60e-9, 100e-9

    def gaps(with_film):
        cells, contact, film = film_of(plates(length, gap, 0.5e-6), range_m, dt_s=1e-8)
        upper = cells.slices[1].particles
        push = np.zeros((cells.n_particles, 2))
        push[upper, 1] = -2e-13
        push[cells.slices[0].particles, 1] = 2e-13
        terms = [film, Drive(cells, push)] if with_film else [Drive(cells, push)]
        forces = ForceSet(cells, terms)
        out = []
        for _ in range(100):
            forces.apply()
            cells.step()
            y = cells.position.to_numpy()[:, 1]
            out.append(y[upper].min() - y[cells.slices[0].particles].max())
        r = film.film_resistance.to_numpy()
        return np.array(out), r.max() / 1e-9

    slowed, stiffness = gaps(True)
    free, _ = gaps(False)
    assert stiffness == pytest.approx(10.0)  # at its cap
    assert np.all(np.diff(slowed) < 0) and slowed[-1] > 0.01 * range_m
    assert np.all(slowed[1:] > free[1:])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(range_m=2e-7), "contact's range"),
        (dict(min_gap_m=2e-7), "min_gap_m"),
        (dict(viscosity_pa_s=0.0), "viscosity_pa_s"),
        (dict(cap=-1.0), "cap"),
    ],
)
def test_bad_settings_are_refused(kwargs, match):
    lower, upper = plates(10e-6, 20e-9, 0.5e-6)
    cells = CellModel([ring(lower), ring(upper)], Dynamics(dt_s=1e-9))
    contact = CellContact(cells, 1e-7, 1e-30, *BOX, periodic=(False, False))
    args = dict(viscosity_pa_s=MU, depth_m=DEPTH, range_m=1e-7) | kwargs
    with pytest.raises(ValueError, match=match):
        MembraneFilm(cells, contact, **args)


def test_the_suspension_lists_both_films_when_asked():
    """``--lubrication-nodes`` adds the membranes' film, searching the scene's own contact bins,
    and the walls' film at h_c in nodes, with every field declared for the checkpoints. (The coupled pass compiled with both was run by hand: docs/cell_model.md.)"""
    from tirbc import checkpoint
    from tirbc.scenes.suspension import Suspension

    defaults = {p.name: p.default for p in Suspension.PARAMS}
    assert defaults["lubrication_nodes"] == 0  # off: every other suspension test runs without
    scene = Suspension({**defaults, "lubrication_nodes": 1.5}, None, None)
    sim = scene.sim
    film, wall = sim.forces.named("membrane_film"), sim.forces.named("lubrication")
    assert film.contact is scene.contact
    assert film.range_m == wall.range_m == pytest.approx(1.5 * sim.units.dx_m)
    part = checkpoint.parts(sim)["membrane_film"]
    fields = {k for k, value in vars(part).items() if isinstance(value, ti.Field)}
    assert fields == set(MembraneFilm.STATE_FIELDS) | set(MembraneFilm.REBUILT_FIELDS)
    sim.forces.apply()  # the terms alone, on the cells as placed: apart, so no film yet
    assert np.isfinite(film.gap.to_numpy()).all() and not film.film_resistance.to_numpy().any()
