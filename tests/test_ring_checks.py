"""A membrane ring against itself (:mod:`tirbc.cell.ring_checks`), on polygons whose answers are
known: the least gap of a thin rectangle is its height, a simple polygon never crosses itself, a
bow tie and a ring folded through its own waist do; many rings at once give each ring's answer."""

import math

import numpy as np
import pytest

from tirbc.cell.ring_checks import crossed_rings, least_self_gap, self_crossings


def rectangle(width, height, per_side):
    """A counter-clockwise rectangle, its bottom and top cut into ``per_side`` segments each (its
    two ends one segment each)."""
    s = np.linspace(0.0, 1.0, per_side + 1)
    bottom = np.stack([s * width, 0 * s], 1)
    top = np.stack([(1 - s) * width, height + 0 * s], 1)
    return np.concatenate([bottom, top])


@pytest.mark.parametrize("per_side", [1, 3, 8])
def test_the_least_self_gap_of_a_thin_rectangle_is_its_height(per_side):
    """With points no closer along a side than the height, the nearest segment that does not end
    at a point is across the rectangle."""
    assert 10.0 / 8 > 0.5
    assert least_self_gap(rectangle(10.0, 0.5, per_side)) == pytest.approx(0.5, rel=1e-12)


def test_the_least_self_gap_leaves_out_only_the_two_segments_at_a_point():
    """A regular polygon of side s: the nearest segment not ending at a point is the next one
    along, nearest at its near end (the polygon's angles are obtuse), one side away."""
    n, radius = 12, 1.0
    angles = 2 * math.pi * np.arange(n) / n
    ring = radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    side = 2 * radius * math.sin(math.pi / n)
    assert least_self_gap(ring) == pytest.approx(side, rel=1e-12)


def test_simple_polygons_do_not_cross_themselves_and_a_bow_tie_does():
    assert self_crossings(rectangle(3.0, 1.0, 4)) == []
    n = 20
    angles = 2 * math.pi * np.arange(n) / n
    assert self_crossings(np.stack([np.cos(angles), 0.3 * np.sin(angles)], 1)) == []
    bow_tie = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert self_crossings(bow_tie) == [(0, 2)]


def test_a_ring_pinched_through_its_waist_is_found_crossing_itself():
    """The two sides of a thin rectangle pushed through each other at its middle: the bottom
    side's middle segments cross the top side's."""
    ring = rectangle(10.0, 1.0, 10)
    assert self_crossings(ring) == []
    bottom_middle = (ring[:, 1] == 0.0) & (ring[:, 0] > 3.5) & (ring[:, 0] < 6.5)
    ring[bottom_middle, 1] = 1.5
    crossings = self_crossings(ring)
    assert crossings
    top = {k for k in range(len(ring)) if ring[k, 1] == 1.0 and ring[(k + 1) % len(ring), 1] == 1.0}
    assert all((k in top) != (m in top) for k, m in crossings)


def test_many_rings_at_once_give_each_rings_own_answer():
    """Random jittered ellipses of two lengths, some crossing themselves and some not, with the
    bow tie and the rectangle: one pass over all agrees with each ring alone."""
    rng = np.random.default_rng(4)
    rings = [rectangle(3.0, 1.0, 4), np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])]
    for n in (20, 20, 20, 12, 12, 20, 12, 20):
        angles = 2 * math.pi * np.arange(n) / n
        ring = np.stack([np.cos(angles), 0.3 * np.sin(angles)], 1)
        rings.append(ring + 0.12 * rng.standard_normal(ring.shape))
    want = np.array([bool(self_crossings(ring)) for ring in rings])
    assert want.any() and not want.all()  # both kinds among them
    np.testing.assert_array_equal(crossed_rings(rings), want)
