"""Repulsion between the membranes of different cells, found through bins (a force term).

Why. The moving boundary needs fluid between two membranes: a lattice link that crosses the gap
between two cells must cross one membrane only, so that each link knows the one surface it bounces
back from. Along an axis nodes lie one spacing apart and along a diagonal √2, so a gap of at least
√2 nodes (:data:`MIN_GAP_NODES`) leaves a fluid node on every lattice line through it. Without a
force, two cells driven together close that gap and the coupling stops the run.

Energy and force. For a membrane particle P of one cell and a membrane segment S = [A, B] of
another (A a ring particle, B the next one), with d the distance from P to its nearest point
A + t (B − A) of S (0 <= t <= 1):

    U = ½ k (R − d)²  for d < R,  0 beyond;   F_P = k (R − d) r̂,  r̂ from the segment point to P,

and −F_P goes to the segment, (1 − t) F_P on A and t F_P on B. The pair's forces sum to zero and,
being central (along r̂ through the point A + t(B − A), where the segment's share acts), so do their
torques: the repulsion conserves momentum and angular momentum, and does no work on a pair of cells
moving together as one rigid body. Every particle is tried against every segment of the other
cells near it, both ways, so U is the sum over (particle, segment) pairs. Two segments that do not
cross are nearest at an end of one of them: the smallest particle-to-segment distance is the
membranes' gap.

Bins. Membrane particles are sorted into square bins of side at least R + 2 L (L the longest
ring segment at rest; a link longer than 2 L stops the run, :data:`tirbc.simulation.MAX_LINK_STRAIN`),
so a segment within R of P has its first particle A in P's bin or one of the eight around it; only
those are tried. The cost grows with the number of particles, not of pairs of cells.

Stiffness. The term is explicit: over a lattice step dt a particle of drag γ relaxes a spring k by
dt k / γ. Pressed between at most ``MAX_CONTACTS`` segments (each pair's relative stiffness at most
2 k / γ) the update is stable for k < γ / (dt MAX_CONTACTS) (:func:`stiffness_limit`).

Self-repulsion. The same law, at its own shorter range R_s, between a particle and the segments
of its own ring that do not end at it (``self_range_m``; 0, the default, leaves it out). Nothing
else keeps a membrane from passing through itself: in the suspension at H_T 0.2 the waist of a
pressed cell (0.81 µm thick at rest) closed and crossed, in 84% of the health checks at least one
of the eight membranes crossed itself. With R_s below the rest ring's least self gap
(:func:`tirbc.cell.ring_checks.least_self_gap`) the rest shape feels none of it, and a bend feels
it only once it is sharper than a hairpin of opening asin(R_s / L). Its pairs are not counted in
``pair_count`` or the gaps. They are found along each particle's own ring, not through the bins:
at 128 packed cells, trying the ring's segments from the bins cost 300 µs a step, more than half
the rest of the repulsion.

Lists: :mod:`tirbc.cell.contact_lists` (each particle's segments within reach, kept between
steps).

Units: SI (m, N), like the cell model. The bin box: ``origin_m``, ``size_m``; along a periodic
axis positions are wrapped into it and distances are taken to the nearest image.
"""

import math

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.cell.contact_lists import ContactLists, checked_skin
from tirbc.oriented import data_oriented

MIN_GAP_NODES = math.sqrt(2.0)
"""The least gap between two membranes that the moving boundary accepts [lattice nodes]."""
MAX_CONTACTS = 4
"""Segments a particle is taken to be pressed by at once, for the stiffness bound."""
BIN_CAPACITY = 64
"""Particles a bin holds; more is an error the run reports (a bin this full means membranes far
closer than the repulsion allows)."""
PARALLEL_FROM = 2048
"""Membrane particles from which the passes run in parallel (below, one thread is faster)."""
LISTED_PER_PARTICLE = 16
"""Room in :meth:`CellContact.pairs`'s list, per membrane particle."""
COINCIDENT_M = 1e-15
"""A particle closer than this to a segment has no direction to be pushed in; it is left alone."""


CONTACT_RELAXATION_STEPS = 8.0
"""The scenes' contact springs (cell-cell, cell-wall, the detachment's bonds at most) relax under a
particle's drag in this many steps: within the explicit limit of :func:`stiffness_limit`, which
allows MAX_CONTACTS, and of one spring alone (explicit Euler of the overdamped update is stable
above half a step)."""


def relaxed_stiffness(drag_n_s_m: float, dt_s: float) -> float:
    """k = γ / (CONTACT_RELAXATION_STEPS dt) [N/m]: the spring that relaxes under the drag
    ``drag_n_s_m`` [N s/m] in CONTACT_RELAXATION_STEPS steps of ``dt_s`` [s]."""
    return drag_n_s_m / (CONTACT_RELAXATION_STEPS * dt_s)


def stiffness_limit(drag_n_s_m: float, dt_s: float) -> float:
    """The stiffest stable repulsion [N/m] for particles of drag ``drag_n_s_m`` [N s/m] stepped by
    ``dt_s`` [s]: γ / (dt MAX_CONTACTS)."""
    return float(drag_n_s_m) / (float(dt_s) * MAX_CONTACTS)


@data_oriented
class CellContact(ContactLists):
    """Short-range repulsion between the membranes of different cells (module docstring).

    Args:
        cells: the :class:`~tirbc.cell.model.CellModel`.
        range_m: R, the distance below which a particle and another cell's segment repel [m].
        stiffness_n_m: k [N/m].
        origin_m, size_m: the box the bins cover [m] (the lattice's domain).
        periodic: (x, y): which axes of the box are periodic.
        self_range_m: R_s, the range of each membrane's repulsion from its own ring's segments
            (0: none) [m]; at most R.
        skin_m: s, the skin of each particle's list of nearby segments [m] (None:
            :data:`~tirbc.cell.contact_lists.SKIN_FRACTION` R).

    Fields (SI): ``pair_count`` () pairs within R at the last apply; ``min_gap`` () the smallest
    particle-to-segment distance between different cells at the last apply, exact below R,
    capped at the bins' reach (:mod:`tirbc.cell.contact_lists`); ``min_gap_since`` () its smallest
    value since :meth:`reset_min_gap`; ``builds`` () how many times the lists were built.
    """

    NAME = "cell_contact"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 2
    STATE_FIELDS = tuple(
        "bin_count bin_items listed members min_gap min_gap_since origin overflow pair_count "
        "pair_list range self_range size stiffness".split()
    )
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = "self_reach build builds built_at full_search near near_count skin".split()
    """Constants made again when the term is built (R_s + L, from the rest links), and the
    lists, built again at the first apply after a load (the forces do not depend on when a
    list was built), not saved."""

    def __init__(
        self,
        cells,
        range_m,
        stiffness_n_m,
        origin_m,
        size_m,
        periodic=(True, False),
        self_range_m=0.0,
        skin_m=None,
    ):
        for name, value in (("range_m", range_m), ("stiffness_n_m", stiffness_n_m)):
            if not (value > 0) or not math.isfinite(value):
                raise ValueError(f"CellContact.{name}={value!r}: must be a finite number > 0")
        if not (0.0 <= self_range_m <= range_m):
            raise ValueError(
                f"CellContact.self_range_m={self_range_m!r}: must be from 0 to range_m "
                f"({range_m!r}; the bins reach no farther)"
            )
        size = [float(s) for s in size_m]
        if len(size) != 2 or not all(s > 0 and math.isfinite(s) for s in size):
            raise ValueError(f"CellContact.size_m={size_m!r}: must be two finite lengths > 0")
        self.cells = cells
        lay = cells.layout
        membrane = np.flatnonzero(lay.is_membrane.astype(bool))
        ring = lay.segment_links
        longest = float(lay.rest_length_m[ring].max()) if ring.any() else 0.0
        self.range_m = float(range_m)
        self.self_range_m = float(self_range_m)
        self.skin_m = checked_skin(skin_m, self.range_m)
        self.reach_m = self.range_m + 2.0 * longest
        self.periodic = tuple(bool(p) for p in periodic)
        bins, spans = [], []
        for length, wraps in zip(size, self.periodic, strict=True):
            n = max(1, int(length // self.reach_m))
            if wraps and n < 3:  # fewer than three bins around a period: one holds everything
                n = 1
            bins.append(n)
            spans.append(0 if n == 1 else 1)
        self.bins, self.spans = tuple(bins), tuple(spans)
        self.n_members = len(membrane)
        self.capacity = min(BIN_CAPACITY, max(self.n_members, 1))
        self.serial = self.n_members < PARALLEL_FROM
        real = runtime.real()
        self._nearest = ti.types.struct(dist=real, j=ti.i32, t=real, r=ti.types.vector(2, real))
        self._pushed = ti.types.struct(force=ti.types.vector(2, real), gap=real, pairs=ti.i32)
        self.members = ti.field(ti.i32, shape=max(self.n_members, 1))
        self.bin_count = ti.field(ti.i32, shape=self.bins)
        self.bin_items = ti.field(ti.i32, shape=(*self.bins, self.capacity))
        self.overflow = ti.field(ti.i32, shape=())
        self.pair_count = ti.field(ti.i32, shape=())
        self.min_gap = ti.field(real, shape=())
        self.min_gap_since = ti.field(real, shape=())
        self.range = ti.field(real, shape=())
        self.self_range = ti.field(real, shape=())
        self.stiffness = ti.field(real, shape=())
        self.origin = ti.Vector.field(2, real, shape=())
        self.size = ti.Vector.field(2, real, shape=())
        self.pair_list = ti.Vector.field(
            2, ti.i32, shape=max(1, LISTED_PER_PARTICLE * self.n_members)
        )
        self.listed = ti.field(ti.i32, shape=())
        self.members.from_numpy(np.asarray(membrane if len(membrane) else [0], dtype=np.int32))
        self.range[None] = self.range_m
        self.self_range[None] = self.self_range_m
        self.self_reach = ti.field(real, shape=())
        self.self_reach[None] = self.self_range_m + longest  # from a segment's middle
        self.stiffness[None] = float(stiffness_n_m)
        self.origin[None] = [float(o) for o in origin_m]
        self.size[None] = size
        self.min_gap[None] = self.reach_m
        self.min_gap_since[None] = self.reach_m
        self._make_lists(real)

    def _offsets(self) -> list[tuple[int, int]]:
        """The bins tried around a particle's own, as offsets (each bin once)."""
        sx, sy = self.spans
        return [(ox, oy) for ox in range(-sx, sx + 1) for oy in range(-sy, sy + 1)]

    # ------------------------------------------------------------------ kernels
    @ti.func
    def _bin_of(self, p):
        index = ti.Vector([0, 0])
        for a in ti.static(range(2)):
            u = (p[a] - self.origin[None][a]) / self.size[None][a]
            if ti.static(self.periodic[a]):
                u -= ti.floor(u)
            index[a] = ti.max(0, ti.min(ti.cast(u * self.bins[a], ti.i32), self.bins[a] - 1))
        return index

    @ti.func
    def sort_func(self):
        """Sort the membrane particles into the bins."""
        self._sort(False)

    @ti.func
    def _sort(self, when_needed: ti.template()):
        """:meth:`sort_func`; with ``when_needed``, only where the lists are built or searched
        through the bins this step (on the CPU then in one thread: most steps skip it, and a
        parallel loop that does nothing costs a thread pool's hand-over)."""
        if ti.static(when_needed and not runtime.info().is_gpu):
            if self._bins_needed():
                for b in range(self.bins[0] * self.bins[1]):
                    self._clear_bin(b)
                for k in range(self.n_members):
                    self._bin_member(k)
        else:
            ti.loop_config(serialize=self.serial)
            for b in range(self.bins[0] * self.bins[1]):
                if ti.static(not when_needed) or self._bins_needed():
                    self._clear_bin(b)
            ti.loop_config(serialize=self.serial)
            for k in range(self.n_members):
                if ti.static(not when_needed) or self._bins_needed():
                    self._bin_member(k)

    @ti.func
    def _bins_needed(self):
        return self.build[None] != 0 or self.full_search[None] != 0

    @ti.func
    def _clear_bin(self, b):
        self.bin_count[b // self.bins[1], b % self.bins[1]] = 0

    @ti.func
    def _bin_member(self, k):
        i = self.members[k]
        b = self._bin_of(self.cells.position[i])
        slot = ti.atomic_add(self.bin_count[b], 1)
        if slot < self.capacity:
            self.bin_items[b, slot] = i
        else:
            ti.atomic_add(self.overflow[None], 1)

    @ti.func
    def _wrapped(self, d):
        """The vector d [m] to its nearest image along the periodic axes."""
        out = d
        for a in ti.static(range(2)):
            if ti.static(self.periodic[a]):
                out[a] -= self.size[None][a] * ti.round(out[a] / self.size[None][a])
        return out

    @ti.func
    def _around(self, home, ox, oy):
        """The bin at offset (ox, oy) from bin ``home`` (wrapped along a periodic axis), and
        whether it exists."""
        b = home + ti.Vector([ox, oy])
        inside = True
        for a in ti.static(range(2)):
            if ti.static(self.periodic[a]):
                b[a] = (b[a] + self.bins[a]) % self.bins[a]
            elif b[a] < 0 or b[a] >= self.bins[a]:
                inside = False
        return b, inside

    @ti.func
    def _to_segment(self, p, j):
        """From the segment that starts at ring particle j to the point p [m]: (t, r), t the
        fraction along the segment of its point nearest p and r the vector from that point to
        p (the nearest image along a periodic axis)."""
        cells = self.cells
        a0 = cells.position[j]
        e = cells.position[cells.ring_next[j]] - a0
        d = self._wrapped(p - a0)
        t = ti.min(ti.max(d.dot(e) / ti.max(e.dot(e), COINCIDENT_M**2), 0.0), 1.0)
        return t, d - t * e

    @ti.func
    def _fold_near(self, i, visit: ti.template(), acc):
        """``acc = visit(acc, i, j, t, r)`` for each membrane segment j of another cell in the
        bins around particle i (the bins must be sorted this step), (t, r) as
        :meth:`_to_segment` gives them; the last ``acc``."""
        cells = self.cells
        p = cells.position[i]
        own = cells.cell_of[i]
        home = self._bin_of(p)
        out = acc
        for ox, oy in ti.static(self._offsets()):
            b, inside = self._around(home, ox, oy)
            if inside:
                for s in range(ti.min(self.bin_count[b], self.capacity)):
                    j = self.bin_items[b, s]
                    if cells.cell_of[j] != own:
                        t, r = self._to_segment(p, j)
                        out = visit(out, i, j, t, r)
        return out

    @ti.func
    def _fold_ring(self, i, middle_reach, visit: ti.template(), acc):
        """``acc = visit(acc, i, j, t, r)`` for each segment j of particle i's own ring that does
        not end at it and whose middle lies within ``middle_reach`` of it [m], (t, r) as
        :meth:`_to_segment` gives them, by the ring (a cell's membrane particles lie together,
        and never a period apart); the last ``acc``. A segment is at most 2 L long, so one within
        d of the particle has its middle within d + L: most of a ring's are skipped before their
        distance is taken."""
        cells = self.cells
        p = cells.position[i]
        c = cells.cell_of[i]
        out = acc
        for j in range(cells.particle_start[c], cells.particle_start[c] + cells.membrane_count[c]):
            k = cells.ring_next[j]
            if j != i and k != i:
                d = p - 0.5 * (cells.position[j] + cells.position[k])
                if d.dot(d) < middle_reach**2:
                    t, r = self._to_segment(p, j)
                    out = visit(out, i, j, t, r)
        return out

    @ti.func
    def _push_self(self, force, i, j, t, r):
        """``force`` plus the self-repulsion on particle i from its own ring's segment j, its
        opposite given to the segment; neither counted nor a gap."""
        out = force
        dist = r.norm()
        if dist < self.self_range[None] and dist > COINCIDENT_M:
            out += self._repel(self.self_range[None], dist, r, j, t)
        return out

    @ti.func
    def _fold_own(self, i, force):
        """``force`` plus the self-repulsion on particle i from each segment of its own ring that
        does not end at it (:meth:`_fold_ring`, from R_s + L)."""
        return self._fold_ring(i, self.self_reach[None], self._push_self, force)

    @ti.func
    def _nearer(self, best, i, j, t, r):
        out = best
        dist = r.norm()
        if dist < best.dist:
            out = self._nearest(dist=dist, j=j, t=t, r=r)
        return out

    @ti.func
    def nearest_segment(self, i):
        """The membrane segment of another cell nearest particle i, among those the bins reach
        (the bins must be sorted this step): (distance [m], the segment's first particle j or -1,
        t, r) as :meth:`_to_segment` gives them; the bins' reach and j = -1 when none is in
        reach."""
        none = self._nearest(dist=self.reach_m, j=-1, t=0.0, r=ti.Vector([0.0, 0.0]))
        best = self._fold_near(i, self._nearer, none)
        return best.dist, best.j, best.t, best.r

    @ti.func
    def _acts(self, dist):
        """Whether a pair at distance ``dist`` [m] repels (within R, not coincident)."""
        return dist < self.range[None] and dist > COINCIDENT_M

    @ti.func
    def _repel(self, reach, dist, r, j, t):
        """The force k (reach − d) r̂ on a particle at ``r`` (distance ``dist``) from its nearest
        point on segment j; its opposite given to the segment, (1 − t) on j and t on the next."""
        f = self.stiffness[None] * (reach - dist) / dist * r
        cells = self.cells
        ti.atomic_sub(cells.external_force[j], (1.0 - t) * f)
        ti.atomic_sub(cells.external_force[cells.ring_next[j]], t * f)
        return f

    @ti.func
    def _push(self, acc, i, j, t, r):
        """The pair's force on particle i added to ``acc``, with the least gap and the count of
        pairs that act, so that the shared counters take one atomic update a particle, not one
        a pair; its opposite given to segment j."""
        dist = r.norm()
        force, gap, pairs = acc.force, ti.min(acc.gap, dist), acc.pairs
        if self._acts(dist):
            force += self._repel(self.range[None], dist, r, j, t)
            pairs += 1
        return self._pushed(force=force, gap=gap, pairs=pairs)

    @ti.func
    def _record(self, listed, i, j, t, r):
        dist = r.norm()
        ti.atomic_min(self.min_gap[None], dist)
        if self._acts(dist):
            ti.atomic_add(self.pair_count[None], 1)
            slot = ti.atomic_add(self.listed[None], 1)
            if slot < self.pair_list.shape[0]:
                self.pair_list[slot] = ti.Vector([i, j])
        return listed

    @ti.func
    def _sweep(self, record: ti.template()):
        """Every (particle, segment) pair of different cells within reach: through the bins,
        the list of pairs within R (``record`` True); or the forces, with the self-repulsion's,
        from each particle's list (built first where asked), or through the bins for a particle
        whose list is full."""
        cells = self.cells
        self.pair_count[None] = 0
        self.min_gap[None] = self.reach_m
        ti.loop_config(serialize=self.serial)
        for m in range(self.n_members):
            i = self.members[m]
            if ti.static(record):
                self._fold_near(i, self._record, 0)
            else:
                if self.build[None] != 0:
                    self._collect(m, i)
                zero = ti.Vector([0.0, 0.0], dt=cells.position.dtype)
                acc = self._pushed(force=zero, gap=self.reach_m, pairs=0)
                if self.near_count[m] >= 0:
                    acc = self._fold_listed(m, i, acc)
                else:
                    acc = self._fold_near(i, self._push, acc)
                    if ti.static(self.self_range_m > 0.0):
                        acc.force = self._fold_own(i, acc.force)
                ti.atomic_add(cells.external_force[i], acc.force)
                if acc.gap < self.reach_m:
                    ti.atomic_min(self.min_gap[None], acc.gap)
                if acc.pairs > 0:
                    ti.atomic_add(self.pair_count[None], acc.pairs)
        if ti.static(not record):
            self.build[None] = 0
        ti.atomic_min(self.min_gap_since[None], self.min_gap[None])

    @ti.func
    def add_func(self):
        if ti.static(self.n_members > 0):
            self._check_lists()
            self._sort(True)
            self._sweep(False)

    @ti.kernel
    def _list(self):
        self.listed[None] = 0
        self.sort_func()
        self._sweep(True)

    # ------------------------------------------------------------------ numpy side
    def pairs(self) -> set[tuple[int, int]]:
        """The (particle, segment's first particle) pairs now within R, found through the bins
        (the same search the force uses), as global particle indices."""
        self._list()
        n = int(self.listed[None])
        if n > self.pair_list.shape[0]:
            raise RuntimeError(f"CellContact.pairs: {n} pairs, more than the list holds")
        return {(int(i), int(j)) for i, j in self.pair_list.to_numpy()[:n]}

    def check_time_step(self, dt_s: float) -> None:
        """ValueError when k is beyond :func:`stiffness_limit` for the membrane particles' least
        drag at the step ``dt_s`` (the lattice's: the force is held over the cell substeps)."""
        drag = self.cells.least_membrane_drag()
        limit = stiffness_limit(drag, dt_s)
        k = float(self.stiffness[None])
        if k > limit:
            raise ValueError(
                f"CellContact.stiffness_n_m={k:.3g}: beyond the explicit step's limit {limit:.3g} "
                f"N/m (drag {drag:.3g} N s/m, dt {dt_s:.3g} s)"
            )

    def problems(self) -> list[str]:
        """What went wrong since the start (for the simulation's health check)."""
        over = int(self.overflow[None])
        if over:
            return [
                f"cell contact: {over} membrane particle(s) found no room in a bin of "
                f"{self.capacity} (membranes far closer than the repulsion range allows)"
            ]
        return []

    def min_gap_m(self) -> float:
        """The membranes' smallest gap at the last apply [m]: exact below R; farther, the least
        among the pairs listed (:mod:`tirbc.cell.contact_lists`), at most the bins' reach."""
        return float(self.min_gap[None])

    def min_gap_since_m(self) -> float:
        """The smallest gap since the start or :meth:`reset_min_gap` [m]."""
        return float(self.min_gap_since[None])

    def reset_min_gap(self) -> None:
        self.min_gap_since[None] = self.reach_m
