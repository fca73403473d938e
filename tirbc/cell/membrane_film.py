"""Sub-grid lubrication between the membranes of two cells: the squeeze film the lattice cannot
resolve where two cells approach closer than about a node (a force term, :mod:`tirbc.cell.forces`).

The film law is the wall's (:mod:`tirbc.cell.lubrication`) with the other membrane in place of
the wall. Where a run of consecutive ring particles of cell A lies within h_c of cell B, the
plasma between them flows along the film as in a channel whose walls both move: Reynolds'
equation holds with H the gap between the two membranes and the approach speed V their relative
normal velocity, since only the gap's rate of change drives the flow. So the two exact solutions
carry over:

- two flat plates of length L at gap h approaching each other at V: F = μ V L³ / h³ per depth;
- two cylinders of radii a₁, a₂ at gap h ≪ a: H = h + x²/(2a) with 1/a = 1/a₁ + 1/a₂, so
  F = 3√2 π μ V (a/h)^(3/2) per depth (:func:`tirbc.cell.lubrication.cylinder_force` at the
  reduced radius).

Discretised on A's ring: particle j's gap H_j is its distance to B's nearest segment, the film's
coordinate is the separation of consecutive particles across the film's normal, and the same vertex-centred scheme
gives each particle its resistance R_j to a unit approach, less the resistance of the same film at
gap h_c, which the lattice carries itself (Nguyen & Ladd 2002). Each membrane solves its own
films, so B's particles facing A get theirs from B's ring: for a symmetric pair the two forces are
equal and opposite. A film ends where the gap reaches h_c (interpolated, as at a wall), or
half-way to a neighbour that faces another cell.

Time stepping. The force is F_j = −R_j n nᵀ (v_j − u_j), n the unit normal from B's nearest point
to particle j and u_j B's velocity there. B's velocity is known only from the last step, and the
cells' velocities are solved one cell at a time, so u_j cannot be implicit. Taking it at the last
step alone, v_j − u_j alternates in sign and decays only by R/(Γ + R) a step. Instead the
relative velocity is split evenly between the two sides, v_j − u_j ≈ 2 (v_j − m_j) with
m_j = (v_j,last + u_j,last)/2, which is exact when the two sides' velocities change by equal and
opposite amounts: F_j = −2 R_j n nᵀ v_j + 2 R_j n nᵀ m_j, the first term implicit (a resistance
in the velocity solve, :mod:`tirbc.cell.velocity_solve`), the second a force. Two particles
approaching then slow monotonically, by Γ / (Γ + 2R) a step, at any R. What it costs: a pair
moving together along n, with no relative motion, is held towards its last common velocity as
if it had a mass of 2 R dt, so a pair that changes speed lags by about 2 R / Γ steps. The term
caps R at ``cap`` times the particle's drag Γ (:data:`CAP`), which bounds that lag to
2 ``cap`` steps, a few hundredths of the time a cell takes to move one node at the scenes'
speeds.

Units: SI. Gaps below ``min_gap_m`` are floored (the contact repulsion keeps membranes apart).
"""

import math

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.cell.lubrication import END_FLOOR, ReynoldsFilm, check_range
from tirbc.oriented import data_oriented

CAP = 10.0
"""The largest film resistance a particle takes, as a multiple of its drag (module docstring)."""
NO_PARTNER = -1
"""``partner`` of a particle that faces no other cell within h_c."""


@data_oriented
class MembraneFilm(ReynoldsFilm):
    """The sub-grid squeeze film between the membranes of different cells (module docstring).

    Args:
        cells: the :class:`~tirbc.cell.model.CellModel` (overdamped; it is switched to take
            resistances).
        contact: the :class:`~tirbc.cell.contact.CellContact` of the same cells, whose bins find
            the nearest segments; h_c must not exceed its range.
        viscosity_pa_s: μ of the plasma [Pa s].
        depth_m: the 2D cell's depth d [m].
        range_m: h_c, the gap below which the film is sub-grid [m] (about a node).
        min_gap_m: floor of the gap [m]; None: ``MIN_GAP_FRACTION`` h_c.
        cap: the largest resistance as a multiple of each particle's drag.

    Fields (n,): ``gap`` each membrane particle's distance to the nearest other cell [m]
    (floored; h_c or more where it faces none within h_c); ``partner`` that cell, or -1;
    ``film_resistance`` the resistance R_j of the last apply [N s/m] (the force is
    −2 R_j n nᵀ (v_j − m_j), module docstring).
    """

    NAME = "membrane_film"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("settings",)
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = (
        "gap",
        "partner",
        "normal",
        "partner_velocity",
        "film_resistance",
        "_forward",
        "_width",
    )
    """Fields made again at every apply, not saved."""

    def __init__(self, cells, contact, viscosity_pa_s, depth_m, range_m, min_gap_m=None, cap=CAP):
        for name, value in (("viscosity_pa_s", viscosity_pa_s), ("depth_m", depth_m), ("cap", cap)):
            if not (value > 0) or not math.isfinite(value):
                raise ValueError(f"MembraneFilm.{name}={value!r}: must be a finite number > 0")
        floor = check_range(range_m, min_gap_m, owner="MembraneFilm")
        if range_m > contact.range_m:
            raise ValueError(
                f"MembraneFilm.range_m={range_m!r}: beyond the contact's range "
                f"{contact.range_m!r} m, whose bins find the membranes' nearest segments"
            )
        if contact.cells is not cells:
            raise ValueError("MembraneFilm.contact: built for another cell model")
        cells.use_resistance()
        self.cells, self.contact = cells, contact
        real, n = runtime.real(), cells.n_particles
        self.settings = ti.field(real, shape=5)  # h_c, floor / h_c, 12 μ d, END_FLOOR, cap
        self.gap = ti.field(real, shape=n)
        self.partner = ti.field(ti.i32, shape=n)
        self.normal = ti.Vector.field(2, real, shape=n)
        self.partner_velocity = ti.Vector.field(2, real, shape=n)
        self.film_resistance = ti.field(real, shape=n)
        self._forward = ti.Vector.field(4, real, shape=n)
        self._width = ti.field(real, shape=n)
        self.viscosity_pa_s, self.depth_m = float(viscosity_pa_s), float(depth_m)
        self.range_m, self.min_gap_m, self.cap = float(range_m), float(floor), float(cap)
        values = [range_m, floor / range_m, 12.0 * self.viscosity_pa_s * self.depth_m]
        values += [END_FLOOR, cap]
        self.settings.from_numpy(np.array(values, dtype=runtime.numpy_real()))

    # ------------------------------------------------------------------ kernels
    @ti.func
    def add_func(self):
        cells, contact = self.cells, self.contact
        contact.sort_func()  # the contact's own pass may come later in the set
        h_c = self.settings[0]
        ti.loop_config(serialize=True)
        for i in range(cells.n_particles):
            self.film_resistance[i] = 0.0
            self.partner[i] = NO_PARTNER
            self.gap[i] = contact.reach_m / h_c
            if cells.is_membrane[i]:
                dist, j, t, r = contact.nearest_segment(i)
                if j >= 0 and dist < h_c:
                    self.partner[i] = cells.cell_of[j]
                    self.gap[i] = ti.max(dist / h_c, self.settings[1])
                    self.normal[i] = r / ti.max(dist, 1e-30)
                    u = (1.0 - t) * cells.velocity[j] + t * cells.velocity[cells.ring_next[j]]
                    self.partner_velocity[i] = u
                elif j >= 0:
                    self.gap[i] = dist / h_c
        ti.loop_config(serialize=True)
        for c in range(cells.n_cells):
            self._films(cells.particle_start[c], cells.membrane_count[c])
        ti.loop_config(serialize=True)
        for i in range(cells.n_particles):
            r = self.film_resistance[i]
            if r > 0.0:
                r = ti.min(r, self.settings[4] * cells.drag[i])
                self.film_resistance[i] = r
                n = self.normal[i]
                k = 2.0 * r * n.outer_product(n)
                mean = 0.5 * (cells.velocity[i] + self.partner_velocity[i])
                cells.resistance[i] += k
                cells.external_force[i] += k @ mean
            self.gap[i] *= h_c

    @ti.func
    def _films(self, p0, m):
        """Find the films of one membrane ring (particles p0 .. p0+m-1), each a run of
        consecutive particles facing one other cell, and solve each."""
        # a particle at which a run cannot continue from its predecessor: one outside every film,
        # or one facing another cell than its predecessor
        outside = -1
        for k in range(m):
            before = p0 + (k + m - 1) % m
            if self.partner[p0 + k] == NO_PARTNER or self.partner[p0 + k] != self.partner[before]:
                if outside < 0:
                    outside = k
        if outside >= 0:  # a ring facing one cell all round has no film end: left alone
            # ring positions t are counted from `outside`, which is position 0 (and m)
            t = 0
            while t < m:
                other = self.partner[p0 + (outside + t) % m]
                if other != NO_PARTNER:
                    start = t
                    t += 1
                    while t < m and self.partner[p0 + (outside + t) % m] == other:
                        t += 1
                    self._solve_film(p0, m, outside, start, t)
                else:
                    t += 1

    @ti.func
    def _end_distance(self, p0, m, outside, inner, outer):
        """Distance along the film (in h_c) from its end particle ``inner`` to where it ends
        towards its neighbour ``outer`` (ring positions from ``outside``): where the gap reaches
        h_c, or half-way to a neighbour that faces another cell."""
        i = p0 + (outside + inner) % m
        o = p0 + (outside + outer + m) % m
        spacing = self._spacing(i, o)
        d = 0.5 * spacing
        if self.partner[o] == NO_PARTNER:
            gi, go = self.gap[i], self.gap[o]
            d = ti.max(spacing * (1.0 - gi) / (go - gi), self.settings[3])
        return d

    @ti.func
    def _spacing(self, i, j):
        """Distance along the film between ring particles i and j [h_c]: their separation
        across i's normal (the film's coordinate, not the ring's), at least END_FLOOR."""
        cells = self.cells
        d = cells.position[j] - cells.position[i]
        n = self.normal[i]
        along = (d - d.dot(n) * n).norm()
        return ti.max(along / self.settings[0], self.settings[3])

    @ti.func
    def _take(self, i, r):
        self.film_resistance[i] += r
