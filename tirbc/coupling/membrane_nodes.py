"""How the membranes classify the lattice's nodes each step, the part of
:class:`~tirbc.coupling.membrane.MembraneBoundary` that marks nodes (a mixin): each cell's
segments sorted into bins, the nodes inside a polygon found by a scan along x, each boundary
node's link-list row with its crossings, and the refill of the nodes a membrane has left."""

import math

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.cell.network import placed_size
from tirbc.coupling.geometry import (
    NO_SEGMENT,
    first_crossing,
    following,
    nearest_point,
    segment_hit,
)
from tirbc.coupling.membrane_errors import CELLS_OVERLAP, LIST_FULL, OBSTACLE, OPEN_BOUNDARY
from tirbc.fluid.kernels import EX, EY, density, feq
from tirbc.fluid.kernels import momentum as node_momentum
from tirbc.fluid.rasterize import (
    BOUNCE,
    BOUNDARY,
    FLUID,
    LINEAR,
    MOVING_BOUNDARY,
    MOVING_FLUID,
    PRESCRIBED,
    QUADRATIC,
    SOLID,
)
from tirbc.fluid.solver import RHO0
from tirbc.oriented import data_oriented

MARK_SHIFT = 24
"""A node's mark is (update << MARK_SHIFT) | cell: decoded by a shift and a mask, where update *
n_cells + cell took a floor division and a remainder of 64-bit integers by the cell count, about
ten of each a node each step (the order of marks, and so which cell stamps a node first, is the
same)."""
MARK_CELL = (1 << MARK_SHIFT) - 1
"""Mask of the cell in a mark; at most this many cells + 1."""
NOT_A_CELL_LINK = -1
"""Link-list code of a direction whose upstream node is not inside a cell."""
BIN_NODES = 4
"""The largest side of the square bins [nodes] into which each cell's membrane segments are
sorted, so that a link's crossing is sought among the few segments near it, not the whole
membrane. The side is the cells' mean membrane segment at rest, rounded down, from 1 to this
(:func:`bin_side`)."""
BIN_CAPACITY = 16
"""Segments a bin holds; a cell whose bin overflows is searched whole, with the same result."""


def bin_side(layout, inv_dx: float) -> int:
    """Side of the segment bins [nodes] for the cells of ``layout`` (a CellModel's) on a lattice
    of ``1 / inv_dx`` metres a node: their mean membrane segment at rest, rounded down, from 1 to
    BIN_NODES. A bin then holds a few segments whatever the resolution. At 12 nodes a diameter
    (segments of 1.5 nodes) bins of 4 held 6 segments on average, and the classification of 128
    packed cells took 1.56 ms, against 1.12 with bins of 2 and 0.93 with bins of 1 (f64, one
    thread). At 20 nodes a diameter bins of 2 and 4 took the same, and bins of 1 longer: clearing
    and sorting into more bins then cost more than the tests they save (docs/performance.md)."""
    ring = layout.segment_links
    if not ring.any():
        return BIN_NODES
    mean = float(np.mean(layout.rest_length_m[ring])) * inv_dx
    return int(min(BIN_NODES, max(1, math.floor(mean))))


def placed_spans(cells, inv_dx: float) -> np.ndarray:
    """The extent along x and y [nodes] of each membrane ring of ``cells`` (a CellModel) as
    placed, on a lattice of ``1 / inv_dx`` metres a node, at the rest size it grows to for a
    cell placed shrunk (``Placement.size`` < 1); shape (n_cells, 2)."""
    spans = []
    for c, net in enumerate(cells.networks):
        if net.n_membrane == 0:
            raise ValueError(f"body {c} has no membrane ring: it cannot bound the fluid")
        ring = net.positions_m[: net.n_membrane] * inv_dx
        spans.append(np.ptp(ring, axis=0) / min(placed_size(net), 1.0))
    return np.array(spans)


def region_nodes(spans: np.ndarray) -> int:
    """The nodes of the cells' regions for rings of ``spans`` (:func:`placed_spans`): each ring's
    bounding box grown by one node on each side, summed over the cells. The classification's
    work grows with it; the windows allow for any turn of a cell and hold several times as many
    nodes (at 20 nodes a diameter 1369 a window, about 250 a region)."""
    return int(np.sum(np.prod(np.ceil(spans) + 3.0, axis=1)))


@data_oriented
class MembraneNodes:
    """The node-marking rules of the moving boundary (module docstring)."""

    @ti.func
    def _bin_of(self, c, v, axis: ti.template()):
        """Bin index along ``axis`` of lattice coordinate v in cell c's region (clamped)."""
        b = ti.cast(ti.floor((v - self.reg_lo[c][axis]) / self.bin_nodes), ti.i32)
        return ti.min(ti.max(b, 0), self.bins[axis] - 1)

    @ti.func
    def _sort_segments(self, c):
        """Sort cell c's membrane segments into the bins their bounding boxes, grown by one node,
        overlap: a segment that crosses a link one lattice step long meets the link within a
        node of its start, so the start's bin holds every segment the link may cross."""
        for bx, by in ti.ndrange(self.bins[0], self.bins[1]):
            self.bin_count[c, bx, by] = 0
        self.bin_full[c] = 0
        p0, m = self.start[c], self.count[c]
        for k in range(m):
            a = self.poly[p0 + k]
            b = self.poly[p0 + following(k, m)]
            for bx in range(self._bin_of(c, ti.min(a[0], b[0]) - 1.0, 0),
                            self._bin_of(c, ti.max(a[0], b[0]) + 1.0, 0) + 1):  # fmt: skip
                for by in range(self._bin_of(c, ti.min(a[1], b[1]) - 1.0, 1),
                                self._bin_of(c, ti.max(a[1], b[1]) + 1.0, 1) + 1):  # fmt: skip
                    n = self.bin_count[c, bx, by]
                    if n < BIN_CAPACITY:
                        self.bin_segment[c, bx, by, n] = k
                        self.bin_count[c, bx, by] = n + 1
                    else:
                        self.bin_full[c] = 1

    @ti.func
    def _crossing(self, c, bx, by, px, py, dx, dy):
        """:func:`~tirbc.coupling.geometry.first_crossing` of the link p + s d (|d| at most one
        node along each axis) with cell c's membrane, among the segments of bin (bx, by), p's
        (:meth:`_bin_of`), which are all the link may cross (:meth:`_sort_segments`), so the
        result is the whole search's. One bin instead of the two to four the link's own box
        overlaps: 0.87 against 1.0 ms for the classification of 128 cells at 20 nodes a
        diameter (f32, one thread). Testing each segment without branches or divisions was
        slower (1.13 ms): most segments fail the bounding-box test, which a branch skips
        cheaply."""
        p0, m = self.start[c], self.count[c]
        best_s = 2.0
        best_k = NO_SEGMENT
        best_t = 0.0
        if self.bin_full[c]:
            best_s, best_k, best_t = first_crossing(px, py, dx, dy, self.poly, p0, m)
        else:
            for n in range(self.bin_count[c, bx, by]):
                k = self.bin_segment[c, bx, by, n]
                hit, s, t = segment_hit(
                    px, py, dx, dy, self.poly[p0 + k], self.poly[p0 + following(k, m)]
                )
                # the lowest k of equal s, as the whole search finds it
                if hit and (s < best_s or (s == best_s and k < best_k)):
                    best_s, best_k, best_t = s, k, t
            if best_k == NO_SEGMENT:
                best_s = 0.5
        return best_s, best_k, best_t

    @ti.func
    def _scan_inside(self, c, p, u, r_lo, r_hi):
        """Mark the nodes of the region inside cell c: a node is inside if an odd number of the
        polygon's crossings of its row lie to its right (the rule of inside_polygon). Each
        edge is taken once, counting its crossing in the rows it spans (a row y is crossed by
        the edge a-b where a_y > y differs from b_y > y, that is min(a_y, b_y) <= y < max), not
        once a row: 20 edges in place of 20 a row."""
        width = r_hi[0] - r_lo[0] + 1
        height = r_hi[1] - r_lo[1] + 1
        p0, m = self.start[c], self.count[c]
        for j, k in ti.ndrange(height, width + 1):
            self.scan[c, j, k] = 0
        if height > 0:
            for e in range(m):
                a = self.poly[p0 + e]
                b = self.poly[p0 + following(e, m)]
                y_lo = ti.max(ti.cast(ti.ceil(ti.min(a[1], b[1])), ti.i32), r_lo[1])
                y_end = ti.min(ti.cast(ti.ceil(ti.max(a[1], b[1])), ti.i32), r_hi[1] + 1)
                for gy in range(y_lo, y_end):
                    row_y = ti.cast(gy, self.poly.dtype)
                    x_cross = a[0] + (row_y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
                    n = ti.min(ti.max(ti.cast(ti.ceil(x_cross - r_lo[0]), ti.i32), 0), width)
                    # not +=, which Taichi makes atomic in a parallel loop: the rows are c's
                    self.scan[c, gy - r_lo[1], n] = self.scan[c, gy - r_lo[1], n] + 1
        for j in range(height):
            crossings = 0
            for r in range(width):
                i = width - 1 - r
                crossings += self.scan[c, j, i + 1]
                if crossings % 2 == 1:
                    x, y, ok = self._lattice_node(r_lo[0] + i, r_lo[1] + j)
                    if ok:
                        self._mark_inside(p, u, c, x, y)

    @ti.func
    def _mark_inside(self, p, u, c, x, y):
        """Mark node (x, y) as inside cell c at update u; a node another cell marked at this
        update is an overlap. On the CPU a plain read and write: two threads write one node
        only where two cells overlap, which is an error in any case (and is seen at the nodes
        and steps the race spares), and a locked instruction at each node inside a cell was 5%
        of the preparation and classification (128 cells, two threads). The node keeps the
        highest cell's mark."""
        mark = (ti.cast(u, ti.i64) << MARK_SHIFT) | c
        before = ti.cast(0, ti.i64)
        if ti.static(runtime.info().is_gpu):
            before = ti.atomic_max(self.ids[1 - p, x, y], mark)
        else:
            before = self.ids[1 - p, x, y]
            self.ids[1 - p, x, y] = ti.max(before, mark)
        if before >> MARK_SHIFT == u:
            self._error(CELLS_OVERLAP, c, x, y)

    @ti.func
    def _mark(self, src: ti.template(), p, u, first: ti.template()):
        """Classify every node of every cell's region once. On the CPU a node in several regions
        by the region of the lowest cell (:meth:`_claim_regions`), in a loop over the cells,
        each cell's region node by node (by x, then y); on a GPU by the first thread to reach
        it, a thread per node of each cell's window (the largest region), most of which lie
        outside the region: on the CPU those idle iterations cost more than the work (128 cells
        at 20 nodes a diameter, two threads: 1.9 ms a step by windows, 1.4 ms by cells;
        docs/performance.md)."""
        if ti.static(not runtime.info().is_gpu):
            self._claim_regions()
            parts = ti.static(runtime.parallel_parts(self.n_cells, self.serial))
            ti.loop_config(serialize=self.serial)
            for part in range(parts):
                lo, hi = runtime.part_range(part, parts, self.n_cells)
                for c in range(lo, hi):
                    o, top = self.reg_lo[c], self.reg_hi[c]
                    for gx in range(o[0], top[0] + 1):
                        for gy in range(o[1], top[1] + 1):
                            x, y, ok = self._lattice_node(gx, gy)
                            if ok:
                                if self.stamp[x, y] == c:
                                    self._mark_node(src, p, u, c, x, y, first)
        else:
            for c, i, j in ti.ndrange(self.n_cells, self.window[0], self.window[1]):
                o, top = self.reg_lo[c], self.reg_hi[c]
                if o[0] + i <= top[0] and o[1] + j <= top[1]:
                    x, y, ok = self._lattice_node(o[0] + i, o[1] + j)
                    if ok:
                        if ti.atomic_max(self.stamp[x, y], u) < u:
                            self._mark_node(src, p, u, c, x, y, first)

    @ti.func
    def _claim_regions(self):
        """On the CPU, ``stamp`` at each node of a region: the lowest cell whose region holds
        it, written in one thread, the cells in reverse order, so the classification that
        follows needs no atomic. On a GPU ``stamp`` is instead the last update that classified
        the node, raised atomically. The atomic it replaces, a locked compare-and-exchange at
        every node of every region, was 15% of the classification's time on one thread (128
        cells at 20 nodes a diameter, f32): a locked instruction is a full barrier on x86, so
        no load of the next nodes could start before it."""
        ti.loop_config(serialize=True)
        for r in range(self.n_cells):
            c = self.n_cells - 1 - r
            o, top = self.reg_lo[c], self.reg_hi[c]
            for gx in range(o[0], top[0] + 1):
                for gy in range(o[1], top[1] + 1):
                    x, y, ok = self._lattice_node(gx, gy)
                    if ok:
                        self.stamp[x, y] = c

    @ti.func
    def _mark_node(self, src: ti.template(), p, u, region, x, y, first: ti.template()):
        """Classify node (x, y) for the update u, reached first by cell ``region``'s region;
        a link-list row it needs comes from :meth:`_new_row`."""
        s = self.static_flag[x, y]
        new = self._new(p, u, x, y)
        old = self._old(p, u, x, y)
        if new >= 0:
            if s == PRESCRIBED:
                self._error(OPEN_BOUNDARY, new, x, y)
            elif s == SOLID:
                self._error(OBSTACLE, new, x, y)
            else:
                self.fluid.flag[x, y] = SOLID
                if ti.static(not first):
                    if old < 0:
                        self._cover(src, new, x, y)
        else:
            inward = 0  # bit d: the upstream node x - e_d is inside a cell
            owner = -1  # the cell of the first such node
            for d in ti.static(range(1, 9)):
                lx, ly, inside = self._lattice_node(x - EX[d], y - EY[d])
                if inside:
                    into = self._new(p, u, lx, ly)
                    if into >= 0:
                        inward |= 1 << d
                        if owner < 0:
                            owner = into
            near = inward != 0
            if near and s == PRESCRIBED:
                self._error(OPEN_BOUNDARY, 0, x, y)
            elif s == FLUID or s == BOUNDARY:
                if old >= 0:
                    self._refill(src, p, u, old, x, y)
                if near:
                    row = self._new_row(region, owner)
                    if row >= 0:
                        self._fill_row(p, u, row, x, y, inward)
                        self.fluid.flag[x, y] = MOVING_FLUID if s == FLUID else MOVING_BOUNDARY
                    else:
                        self._error(LIST_FULL, 0, x, y)

    @ti.func
    def _new_row(self, region, owner):
        """A link-list row, in cell ``owner``'s block, for a node of cell ``region``'s region
        whose first link into a cell points into ``owner``; -1 when the half it belongs in is
        full. The block's lower half holds the rows that ``owner``'s own region found, counted
        plainly on the CPU (a region is one thread's, :meth:`_mark`); its upper half those that
        other regions found, counted atomically. So most links of a row point into its block's
        cell, whose thread adds their momentum without atomics (MembraneLinks._pass_on): in
        the default suspension, 11-19% of the links pointed into another cell's block when a
        row went to the region that found it, none to 1% now."""
        half = ti.static(self.rows_per_cell // 2)
        side = 0
        k = 0
        if owner != region:
            side = 1
            k = ti.atomic_add(self.cell_rows[owner, 1], 1)
        elif ti.static(runtime.info().is_gpu):
            k = ti.atomic_add(self.cell_rows[owner, 0], 1)
        else:
            k = self.cell_rows[owner, 0]
            self.cell_rows[owner, 0] = k + 1
        row = -1
        if k < half:
            row = owner * self.rows_per_cell + side * half + k
        return row

    @ti.func
    def _cover(self, src: ti.template(), c, x, y):
        """Node (x, y) has just been covered by cell c: its momentum passes to the membrane."""
        gx, gy = self._image(c, x, y)
        k, t, _nx, _ny = nearest_point(gx, gy, self.poly, self.start[c], self.count[c])
        a, b, _uw = self._segment_point(c, k, t)
        f = src[x, y]
        self._give(self.transfer_force, a, b, t, node_momentum(f))
        self.tally[0] += 1.0
        self.tally[2] += ti.cast(density(f), ti.f64)

    @ti.func
    def _fill_row(self, p, u, row, x, y, inward):
        """The link-list row of node (x, y); ``inward``: bit d set where x - e_d is inside a
        cell."""
        self.row_of[x, y] = row
        self.row_xy[row] = ti.Vector([x, y])
        for d in range(9):
            self.row_code[row, d] = NOT_A_CELL_LINK
        # a run-time loop over the set bits of ``inward``, highest first: unrolled over the
        # directions, this function was most of the kernel's compile time, and a test of each
        # direction's bit was a branch mispredicted often enough to cost 4-6% of the
        # classification (128 cells, f32, one thread)
        bits = inward
        # the node's image and bin in the cell of the last link: most nodes have all their
        # links into one cell
        seen = -1
        gx, gy = ti.cast(0, self.poly.dtype), ti.cast(0, self.poly.dtype)
        bx, by = 0, 0
        while bits != 0:
            d = 31 - ti.math.clz(bits)
            bits ^= 1 << d
            e = self.dirs[d]
            lx, ly, _ = self._lattice_node(x - e[0], y - e[1])
            c = self._new(p, u, lx, ly)
            if c != seen:
                seen = c
                gx, gy = self._image(c, x, y)
                bx, by = self._bin_of(c, gx, 0), self._bin_of(c, gy, 1)
            q, k, t = self._crossing(c, bx, by, gx, gy, -e[0], -e[1])
            if k == NO_SEGMENT:
                k, t, _nx, _ny = nearest_point(
                    gx - 0.5 * e[0], gy - 0.5 * e[1], self.poly, self.start[c], self.count[c]
                )
            a, b, uw = self._segment_point(c, k, t)
            code = BOUNCE
            if ti.static(not self.halfway):
                if self._open(p, u, x + e[0], y + e[1]):
                    code = LINEAR
                    if ti.static(self.quadratic):
                        if self._open(p, u, x + 2 * e[0], y + 2 * e[1]):
                            code = QUADRATIC
            self.row_code[row, d] = code
            self.row_q[row, d] = q
            self.row_t[row, d] = t
            self.row_uw[row, d] = uw
            self.row_ends[row, d] = ti.Vector([a, b])

    @ti.func
    def _refill(self, src: ti.template(), p, u, c, x, y):
        gx, gy = self._image(c, x, y)
        k, t, nx, ny = nearest_point(gx, gy, self.poly, self.start[c], self.count[c])
        a, b, uw = self._segment_point(c, k, t)
        f = ti.Vector([0.0] * 9)
        done = False
        if ti.static(self.extrapolate):
            best = -2.0
            ex, ey = 0, 0
            for d in range(1, 9):
                e = self.dirs[d]
                score = (e[0] * nx + e[1] * ny) / ti.sqrt(ti.cast(e.dot(e), self.poly.dtype))
                if score > best:
                    best, ex, ey = score, e[0], e[1]
            if self._was_fluid(p, u, x + ex, y + ey):
                x1, y1, _ = self._lattice_node(x + ex, y + ey)
                f1 = src[x1, y1]
                if self._was_fluid(p, u, x + 2 * ex, y + 2 * ey):
                    x2, y2, _ = self._lattice_node(x + 2 * ex, y + 2 * ey)
                    f2 = src[x2, y2]
                    if self._was_fluid(p, u, x + 3 * ex, y + 3 * ey):
                        x3, y3, _ = self._lattice_node(x + 3 * ex, y + 3 * ey)
                        f = 3.0 * f1 - 3.0 * f2 + src[x3, y3]
                    else:
                        f = 2.0 * f1 - f2
                else:
                    f = f1
                done = density(f) > 0.0
        if not done:
            rho_sum = 0.0
            n_sum = 0
            for d in range(1, 9):
                e = self.dirs[d]
                if self._was_fluid(p, u, x + e[0], y + e[1]):
                    lx, ly, _ = self._lattice_node(x + e[0], y + e[1])
                    rho_sum += density(src[lx, ly])
                    n_sum += 1
            rho_mean = rho_sum / n_sum if n_sum > 0 else RHO0
            f = feq(rho_mean, uw[0], uw[1])
        self.fluid.put(src, x, y, f)
        rho = density(f)
        m = node_momentum(f)
        # the fluid gains the refilled node's momentum; the membrane gives it
        self._give(self.transfer_force, a, b, t, -m)
        self.tally[1] += 1.0
        self.tally[3] += ti.cast(rho, ti.f64)

    @ti.func
    def classify(self, src: ti.template(), p, u, first: ti.template()):
        """Rebuild the flags and the link list and refill (after :meth:`prepare_cell` ran for
        every cell)."""
        self._mark(src, p, u, first)
