"""Sub-grid lubrication between a membrane and a flat wall: the squeeze film the lattice cannot
resolve, as an implicit resistance on the membrane particles (a force term,
:mod:`tirbc.cell.forces`).

The film law (2D, per unit depth). Where a membrane lies within a gap H(x) ≪ its length of a wall,
the plasma between them flows along the wall as in a channel: flux q = −H³/(12μ) ∂p/∂x with no slip
on both sides, and mass conservation ∂q/∂x = −∂H/∂t (Reynolds' equation). The film's pressure
pushes the membrane off the wall when it approaches and pulls it back when it leaves. Two exact
solutions it reproduces:

- flat plates of length L at gap h approaching at V: p = 6μV (L²/4 − x²)/h³, force
  F = μ V L³ / h³ per unit depth (:func:`flat_plate_force`);
- a cylinder of radius a at gap h ≪ a: H = h + x²/(2a), F = 3√2 π μ V (a/h)^(3/2) per unit depth
  (:func:`cylinder_force`; Jeffrey & Onishi 1981 give the same leading term).

Discretised on the membrane. The film is each run of consecutive ring particles closer to the
wall than the range h_c; it ends where the gap, interpolated between the last particle inside and
the first outside, reaches h_c, and the pressure is 0 there. Along the wall coordinate x, the
particles are the nodes of a vertex-centred finite-volume scheme: node j owns the width w_j from
the midpoints to its neighbours (the film's ends standing in for the neighbours outside), faces
carry the conductance ((H_j + H_j+1)/2)³ / (12 μ Δx). For a unit approach of the whole film the
tridiagonal system gives each node's pressure p_j, and its resistance R_j = p_j w_j d (N s/m, d
the cell's depth): the force −R_j v_j along the wall normal on a particle moving at v_j. That
keeps each particle's share of the rigid-approach film (exact for the two solutions above, to the
scheme's second-order error); it leaves out the film's coupling between particles that approach
at different speeds and any force from sliding along the wall.

What the lattice resolves. Above about a node the lattice carries the film's flow itself, so the
term adds only what it misses (Nguyen & Ladd 2002, Phys. Rev. E 66, 046708, for spheres): the
resistance of the film at its real gaps less that of the same film at gap h_c, which vanishes as
the film opens to h_c and grows as (h_c / H)³ as it closes. Gaps are floored at ``min_gap_m``
(a finite resistance when a particle reaches the wall; the contact repulsion keeps them apart).

Implicit: R enters the overdamped velocity solve beside the drag
(:mod:`tirbc.cell.velocity_solve`), so a film hundreds of times stiffer than the drag is stable at
any step; the inertial integrator is refused.
"""

import math

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.oriented import data_oriented

END_FLOOR = 1e-6
"""Shortest distance along the wall between two film nodes, or a node and the film's end, in
units of h_c: where a membrane meets the wall at a corner (a flat plate's edge) the film ends at
the node, and its pressure there is 0 to this fraction."""

MIN_GAP_FRACTION = 0.01
"""Default floor of the gap as a fraction of the range h_c: the film's resistance is capped at
(1/0.01)³ = 1e6 times that of a film at h_c."""


def flat_plate_force(viscosity_pa_s, speed_m_s, length_m, gap_m, depth_m=1.0):
    """Squeeze-film force [N] (per ``depth_m`` of depth) on a flat plate of length L at gap h from
    a wall, approaching at V: μ V L³ / h³ · depth."""
    return viscosity_pa_s * speed_m_s * length_m**3 / gap_m**3 * depth_m


def cylinder_force(viscosity_pa_s, speed_m_s, radius_m, gap_m, depth_m=1.0):
    """Squeeze-film force [N] on a cylinder of radius a at gap h ≪ a from a wall, approaching at
    V: 3√2 π μ V (a/h)^(3/2) · depth (the leading term in h/a)."""
    return (
        3.0
        * math.sqrt(2.0)
        * math.pi
        * viscosity_pa_s
        * speed_m_s
        * (radius_m / gap_m) ** 1.5
        * depth_m
    )


def check_range(range_m, min_gap_m, owner="WallLubrication"):
    """The floor of the gap for h_c = ``range_m`` (ValueError, naming ``owner``'s argument,
    unless 0 < floor < h_c)."""
    if not (range_m > 0) or not math.isfinite(range_m):
        raise ValueError(f"{owner}.range_m={range_m!r}: must be a finite number > 0")
    floor = MIN_GAP_FRACTION * range_m if min_gap_m is None else min_gap_m
    if not (0 < floor < range_m):
        raise ValueError(
            f"{owner}.min_gap_m={min_gap_m!r}: must be > 0 and below range_m={range_m!r}"
        )
    return floor


@data_oriented
class ReynoldsFilm:
    """The film solve the squeeze films share (a mixin; the module docstring gives the scheme).

    The class using it holds ``gap`` (in units of h_c while a film is solved), ``settings``
    (h_c [m], the floor / h_c, 12 μ d, END_FLOOR), the scratch fields ``_forward`` and
    ``_width``, and three functions: ``_end_distance`` and ``_spacing`` (distances along the
    film in h_c) and ``_take(i, r)``, which receives particle i's resistance r [N s/m].
    """

    @ti.func
    def _solve_film(self, p0, m, outside, start, stop):
        """Solve the film of ring positions start .. stop-1 for a unit approach at its real gaps
        (system A) and at gap h_c (system B); add R = (p_A - p_B) w 12 μ d to the resistance."""
        d_left = self._end_distance(p0, m, outside, start, start - 1)
        d_right = self._end_distance(p0, m, outside, stop - 1, stop)
        g_prev_a = 0.0  # conductance of the face before the node, systems A and B
        g_prev_b = 0.0
        dx_prev = d_left
        cp_a, dp_a, cp_b, dp_b = 0.0, 0.0, 0.0, 0.0
        for t in range(start, stop):
            s = p0 + t - start
            i = p0 + (outside + t) % m
            h = self.gap[i]
            if t == start:
                g_prev_a = (0.5 * (1.0 + h)) ** 3 / d_left
                g_prev_b = 1.0 / d_left
            dx_next = d_right
            h_next = 1.0
            if t < stop - 1:
                j = p0 + (outside + t + 1) % m
                dx_next = self._spacing(i, j)
                h_next = self.gap[j]
            g_next_a = (0.5 * (h + h_next)) ** 3 / dx_next
            g_next_b = 1.0 / dx_next
            width = 0.5 * (dx_prev + dx_next)
            upper_a = -g_next_a if t < stop - 1 else 0.0
            upper_b = -g_next_b if t < stop - 1 else 0.0
            lower_a = -g_prev_a if t > start else 0.0
            lower_b = -g_prev_b if t > start else 0.0
            denom_a = g_prev_a + g_next_a - lower_a * cp_a
            denom_b = g_prev_b + g_next_b - lower_b * cp_b
            cp_a = upper_a / denom_a
            dp_a = (width - lower_a * dp_a) / denom_a
            cp_b = upper_b / denom_b
            dp_b = (width - lower_b * dp_b) / denom_b
            self._forward[s] = ti.Vector([cp_a, dp_a, cp_b, dp_b])
            self._width[s] = width
            g_prev_a, g_prev_b, dx_prev = g_next_a, g_next_b, dx_next
        p_a, p_b = 0.0, 0.0
        for back in range(stop - start):
            t = stop - 1 - back
            s = p0 + t - start
            f = self._forward[s]
            p_a = f[1] - f[0] * p_a
            p_b = f[3] - f[2] * p_b
            r = ti.max(p_a - p_b, 0.0) * self._width[s] * self.settings[2]
            self._take(p0 + (outside + t) % m, r)


@data_oriented
class WallLubrication(ReynoldsFilm):
    """The sub-grid squeeze film between every membrane and flat walls (module docstring).

    Args:
        cells: the :class:`~tirbc.cell.model.CellModel` (overdamped; it is switched to take
            resistances).
        walls: ((y_m, side), ...): each wall is the line y = y_m [m] with the fluid on the side
            ``side`` (+1: above, a bottom wall; −1: below, a top wall).
        viscosity_pa_s: μ of the plasma [Pa s].
        depth_m: the 2D cell's depth d [m] (``CellParams.depth_m``).
        range_m: h_c, the gap below which the film is sub-grid [m] (about a node).
        min_gap_m: floor of the gap [m]; None: ``MIN_GAP_FRACTION`` h_c.

    Fields: ``gap`` (n,) each particle's gap to the last wall applied, floored [m];
    ``film_resistance`` (n,) the resistance the term added at the last apply [N s/m].
    """

    NAME = "lubrication"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("wall_y", "wall_side", "settings")
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = ("gap", "film_resistance", "_forward", "_width")
    """Fields made again at every apply, not saved."""

    def __init__(self, cells, walls, viscosity_pa_s, depth_m, range_m, min_gap_m=None):
        walls = [(float(y), int(side)) for y, side in walls]
        if not walls or any(side not in (1, -1) or not math.isfinite(y) for y, side in walls):
            raise ValueError(
                f"WallLubrication.walls={walls!r}: give one or more (y_m, side), side +1 or -1"
            )
        for name, value in (("viscosity_pa_s", viscosity_pa_s), ("depth_m", depth_m)):
            if not (value > 0) or not math.isfinite(value):
                raise ValueError(f"WallLubrication.{name}={value!r}: must be a finite number > 0")
        check_range(range_m, min_gap_m)
        cells.use_resistance()
        self.cells = cells
        self.n_walls = len(walls)
        real = runtime.real()
        n = cells.n_particles
        self.wall_y = ti.field(real, shape=self.n_walls)
        self.wall_side = ti.field(ti.i32, shape=self.n_walls)
        self.settings = ti.field(real, shape=4)  # h_c [m], floor / h_c, 12 μ d, END_FLOOR
        self.gap = ti.field(real, shape=n)
        self.film_resistance = ti.field(real, shape=n)
        self._forward = ti.Vector.field(4, real, shape=n)  # c'_j, d'_j of both systems
        self._width = ti.field(real, shape=n)
        self.wall_y.from_numpy(np.array([y for y, _ in walls], dtype=runtime.numpy_real()))
        self.wall_side.from_numpy(np.array([s for _, s in walls], dtype=np.int32))
        self.viscosity_pa_s, self.depth_m = float(viscosity_pa_s), float(depth_m)
        self.set_range(range_m, min_gap_m)

    def set_range(self, range_m: float, min_gap_m: float | None = None) -> None:
        """Change h_c (and the floor; None: ``MIN_GAP_FRACTION`` of it) between steps."""
        min_gap_m = check_range(range_m, min_gap_m)
        self.range_m, self.min_gap_m = float(range_m), float(min_gap_m)
        twelve_mu_d = 12.0 * self.viscosity_pa_s * self.depth_m
        values = [range_m, min_gap_m / range_m, twelve_mu_d, END_FLOOR]
        self.settings.from_numpy(np.array(values, dtype=runtime.numpy_real()))

    @ti.func
    def add_func(self):
        cells = self.cells
        ti.loop_config(serialize=True)
        for i in range(cells.n_particles):
            self.film_resistance[i] = 0.0
        ti.loop_config(serialize=True)
        for c in range(cells.n_cells):
            for w in range(self.n_walls):
                self._films(cells.particle_start[c], cells.membrane_count[c], w)

    @ti.func
    def _films(self, p0, m, w):
        """Find the films of one membrane ring (particles p0 .. p0+m-1) against wall w and solve
        each. Gaps are in units of h_c."""
        cells = self.cells
        h_c = self.settings[0]
        floor = self.settings[1]
        outside = -1
        for k in range(m):
            g = self.wall_side[w] * (cells.position[p0 + k][1] - self.wall_y[w]) / h_c
            self.gap[p0 + k] = ti.max(g, floor)
            if g >= 1.0:
                outside = k
        if outside >= 0:  # a ring wholly within h_c of the wall has no film end: left alone
            t = 1
            while t <= m:
                if self.gap[p0 + (outside + t) % m] < 1.0:
                    start = t
                    while self.gap[p0 + (outside + t) % m] < 1.0:
                        t += 1
                    self._solve_film(p0, m, outside, start, t)
                t += 1
        for k in range(m):
            self.gap[p0 + k] *= h_c

    @ti.func
    def _end_distance(self, p0, m, outside, inner, outer):
        """Distance along the wall (in h_c) from the film's end particle ``inner`` to where the
        gap reaches h_c towards its neighbour ``outer`` (ring positions from ``outside``)."""
        i = p0 + (outside + inner) % m
        o = p0 + (outside + outer) % m
        gi, go = self.gap[i], self.gap[o]
        dx = ti.abs(self.cells.position[o][0] - self.cells.position[i][0]) / self.settings[0]
        return ti.max(dx * (1.0 - gi) / (go - gi), self.settings[3])

    @ti.func
    def _spacing(self, i, j):
        """Distance along the wall between particles i and j [h_c], at least END_FLOOR."""
        cells = self.cells
        dx = ti.abs(cells.position[j][0] - cells.position[i][0])
        return ti.max(dx / self.settings[0], self.settings[3])

    @ti.func
    def _take(self, i, r):
        """Particle i's share r of the film [N s/m]: a resistance along the wall's normal."""
        self.film_resistance[i] += r
        self.cells.resistance[i][1, 1] += r
