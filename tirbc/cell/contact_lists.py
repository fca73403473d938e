"""The lists of :class:`~tirbc.cell.contact.CellContact` (a mixin): each membrane particle's
segments within reach, kept between steps.

Each particle keeps the segments within R + s of it (s the skin, :data:`SKIN_FRACTION`
of R; R_s + s for its own ring's), found through the bins and sorted by segment, together with
where it stood then; the list is built again, for every particle, once some particle has moved
more than s / 2 since. A particle and a segment's two ends then each moved at most s / 2, so the
pair's distance changed by at most s, and every pair within R (or R_s) now was listed: the
forces are those of the whole search, summed in the same order (by segment) whenever the list
was built. In the packed suspension (128 cells at H_T 0.3, 12 nodes a diameter) the bins offer
a particle 30-40 segments, of which 0.06 lay within R, and 3.4 within R + one node (0.8 of other
cells, 2.6 of its own ring within R_s + one node). The least gap is exact wherever it is below R; above R it is
the least among the listed pairs (no pair is nearer than R).
"""

import math

import taichi as ti

from tirbc import runtime
from tirbc.oriented import data_oriented

SKIN_FRACTION = 0.5
"""The lists' skin s, as a fraction of the range R (module docstring)."""
LIST_CAPACITY = 32
"""Segments a particle's list holds; a particle with more is searched through the bins, with
the same result, until the next build (the packed suspension above listed at most 6)."""


def checked_skin(skin_m, range_m: float) -> float:
    """The skin [m]: ``skin_m``, or SKIN_FRACTION of ``range_m`` where it is None."""
    skin = SKIN_FRACTION * range_m if skin_m is None else float(skin_m)
    if not (0.0 <= skin < math.inf):
        raise ValueError(f"CellContact.skin_m={skin_m!r}: must be a finite length >= 0")
    return skin


@data_oriented
class ContactLists:
    """The lists' fields and passes (module docstring); the class that mixes them in gives
    ``cells``, ``members``, ``n_members``, ``skin_m``, ``range``, ``self_range``, ``self_reach``, the bins and
    their search (``_fold_near``, ``_fold_ring``), and the pair forces (``_push``,
    ``_push_self``)."""

    def _make_lists(self, real) -> None:
        rows = max(self.n_members, 1)
        self._listing = ti.types.struct(m=ti.i32, n=ti.i32, reach=real)
        self.near = ti.field(ti.i32, shape=(rows, LIST_CAPACITY))
        self.near_count = ti.field(ti.i32, shape=rows)
        self.built_at = ti.Vector.field(2, real, shape=rows)
        self.skin = ti.field(real, shape=())
        self.skin[None] = self.skin_m
        self.build = ti.field(ti.i32, shape=())
        self.build[None] = 1  # at the first apply
        self.full_search = ti.field(ti.i32, shape=())
        self.builds = ti.field(ti.i32, shape=())

    @ti.func
    def _check_lists(self):
        """Ask for the lists to be built this step if a particle has moved more than s / 2 since
        they were. The move is taken without the periodic wrap: a particle wrapped across the
        box has moved a period, and the lists are built again, which is never wrong. On the
        CPU in one thread: a few nanoseconds a particle, less than a parallel loop's start."""
        cells = self.cells
        ti.loop_config(serialize=ti.static(not runtime.info().is_gpu))
        for m in range(self.n_members):
            d = cells.position[self.members[m]] - self.built_at[m]
            if d.dot(d) > (0.5 * self.skin[None]) ** 2:
                self.build[None] = 1
        if self.build[None] != 0:
            self.full_search[None] = 0
            self.builds[None] += 1

    @ti.func
    def _insert(self, m, n, j):
        """Segment j into particle m's list of n segments, kept sorted; the new count (above
        LIST_CAPACITY once the list is full)."""
        out = n + 1
        if n < LIST_CAPACITY:
            k = n
            while k > 0:
                if self.near[m, k - 1] > j:
                    self.near[m, k] = self.near[m, k - 1]
                    k -= 1
                else:
                    break
            self.near[m, k] = j
        else:
            out = LIST_CAPACITY + 1
        return out

    @ti.func
    def _list_near(self, acc, i, j, t, r):
        """Segment j into the list ``acc`` describes where it lies within ``acc.reach``."""
        out = acc
        if r.norm() < acc.reach:
            out.n = self._insert(acc.m, acc.n, j)
        return out

    @ti.func
    def _collect(self, m, i):
        """Build member m's (particle i's) list: the other cells' segments within R + s, through
        the bins (sorted this step), and its own ring's within R_s + s."""
        s = self.skin[None]
        acc = self._listing(m=m, n=0, reach=self.range[None] + s)
        acc = self._fold_near(i, self._list_near, acc)
        if ti.static(self.self_range_m > 0.0):
            acc.reach = self.self_range[None] + s
            acc = self._fold_ring(i, self.self_reach[None] + s, self._list_near, acc)
        n = acc.n
        self.built_at[m] = self.cells.position[i]
        if n > LIST_CAPACITY:
            n = -1  # searched through the bins until the next build
            self.full_search[None] = 1
        self.near_count[m] = n

    @ti.func
    def _fold_listed(self, m, i, acc):
        """:meth:`_push` over particle i's listed segments of other cells, and the
        self-repulsion over those of its own ring, in the list's order (by segment)."""
        cells = self.cells
        p = cells.position[i]
        own = cells.cell_of[i]
        out = acc
        for n in range(self.near_count[m]):
            j = self.near[m, n]
            t, r = self._to_segment(p, j)
            if cells.cell_of[j] != own:
                out = self._push(out, i, j, t, r)
            else:
                out.force = self._push_self(out.force, i, j, t, r)
        return out
