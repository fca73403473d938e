"""The cell membranes as moving boundaries of the lattice (lattice units inside the kernels).

Every step, for each cell, inside its region (its bounding box grown by one node):

1. ``poly`` = membrane particle positions / dx (unwrapped: a cell that crosses a periodic side keeps
   growing coordinates; a node is lifted to the image nearest the cell's region);
2. nodes inside a membrane polygon become SOLID; fluid nodes with a link into a cell become
   MOVING_BOUNDARY and get one row in the link list, with, per incoming direction i, the fraction q
   of the link x -> x - e_i that lies in the fluid, the membrane velocity where the link crosses
   the membrane, the two particles of the crossed segment and the fraction t along it;
3. nodes the membrane has left are refilled (:class:`~tirbc.coupling.config.Refill`); the
   momentum of a node covered or refilled goes to (or comes from) the nearest membrane segment.

The fluid step then streams and collides the link list with interpolated bounce-back (Bouzidi,
Firdaouss & Lallemand 2001) and the moving-wall term of Lallemand & Luo (2003), and adds the
momentum given to each link (Wen et al. 2014) to the segment's two particles, weights 1 - t and t.

A node is never both wall and cell: wall links stay with the wall's rule (the raster's), and only
links whose upstream node is inside a cell get the membrane's rule. Nodes inside both a cell and an
obstacle, a cell that reaches an inlet or outlet column or crosses a wall line, and cells that
overlap are counted as errors and reported by :meth:`MembraneBoundary.errors`.
"""

import math

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.coupling.config import CouplingConfig, Refill
from tirbc.coupling.geometry import following
from tirbc.coupling.membrane_errors import ERROR_TEXT, FAST, LOST, WALL, WINDOW
from tirbc.coupling.membrane_links import (
    AFTER_BULK,
    BEFORE_BULK,
    INV_DX,
    TO_LATTICE,
    MembraneLinks,
)
from tirbc.coupling.membrane_nodes import (
    BIN_CAPACITY,
    MARK_CELL,
    MARK_SHIFT,
    MembraneNodes,
    bin_side,
    placed_spans,
    region_nodes,
)
from tirbc.fieldcopy import read_field, write_fields
from tirbc.fluid.boundaries import Interpolation
from tirbc.fluid.kernels import EX, EY, OP, WT
from tirbc.fluid.rasterize import SOLID
from tirbc.fluid.solver import RHO0, FluidSolver
from tirbc.oriented import data_oriented

LOST_NODES = 1e7
"""A membrane coordinate beyond this many nodes (or not finite) means the cell model diverged: the
cell is left out of the classification (its integer region would overflow)."""


@data_oriented
class MembraneBoundary(MembraneNodes, MembraneLinks):
    """Moving-boundary state of the cells of a :class:`~tirbc.cell.model.CellModel` in a
    :class:`~tirbc.fluid.solver.FluidSolver`.

    Args:
        fluid: the lattice.
        cells: the cells (positions in m; lattice node (i, j) sits at (i dx, j dx)).
        dx_m, dt_s: the lattice spacing [m] and time step [s].
        config: the coupling settings.

    Fields (lattice units): ``poly``, ``poly_vel`` (n_particles,) vec2: particle positions and
    velocities; ``ids`` (2, nx, ny): cell covering each node or -1, two buffers (see
    :meth:`prepare_cell`); ``link_force`` (n_particles,)
    vec2: momentum exchanged with each particle's segments in the last fluid step (with
    ``cross_force``, see :meth:`MembraneLinks._pass_on`); ``transfer_force``: momentum of the
    nodes covered and refilled at the last update. The link list's rows come in one block of
    ``rows_per_cell`` per cell (:meth:`MembraneNodes._new_row`): a node's row is in the block of
    the cell its first link into a cell points into, in the block's lower half if that cell's own
    region classified the node, else in its upper half; ``cell_rows`` (n_cells, 2): the rows in
    use in each half.
    """

    RUN_STATE = ("parity", "update_count", "first")
    """The plain attributes a checkpoint holds beside the Taichi fields (the run's counters and
    what changes as it runs; never a switch the kernels compile with)."""
    STATE_VERSION = 5
    STATE_FIELDS = tuple(
        "bin_count bin_full bin_segment cell_rows count cross_force cross_ref error_count "
        "error_where ids last_link_force last_transfer_force last_used_force link_force poly "
        "poly_vel prev_hi "
        "prev_link_force prev_lo ref_links ref_rho ref_sum reg_hi reg_lo row_code row_ends "
        "row_of row_q row_t row_uw row_xy scales stamp start static_flag tally "
        "transfer_force weight".split()
    )
    """The Taichi fields a checkpoint holds."""
    REBUILT_FIELDS = ("dirs", "opposite", "row_in", "scan")
    """Fields a checkpoint leaves out: scratch, or constants made again at construction."""

    def __init__(self, fluid: FluidSolver, cells, dx_m: float, dt_s: float, config: CouplingConfig):
        self.fluid, self.cells, self.config = fluid, cells, config
        fluid.all_fluid = False  # the membranes change the flags: the bulk loop must test them
        self.nx, self.ny = fluid.nx, fluid.ny
        self.per_x, self.per_y = fluid.config.periodic_axes()
        self.inv_dx = 1.0 / dx_m
        self.velocity_to_lattice = dt_s / dx_m
        self.velocity_to_si = dx_m / dt_s
        self.quadratic = config.boundary is Interpolation.QUADRATIC
        self.halfway = config.boundary is Interpolation.HALFWAY
        self.extrapolate = config.refill is Refill.EXTRAPOLATION
        self.n_cells, self.n_particles = cells.n_cells, cells.n_particles
        if self.n_cells > MARK_CELL + 1:
            raise ValueError(f"cells.n_cells={self.n_cells}: at most {MARK_CELL + 1}")

        spans = placed_spans(cells, self.inv_dx)
        self.window = self._window_of(spans, config)
        self.region_nodes = region_nodes(spans)
        self.bin_nodes = bin_side(cells.layout, self.inv_dx)
        perimeter = sum(2 * w for w in self.window)
        self.rows_per_cell = 3 * perimeter  # even: two halves
        self.capacity = self.n_cells * self.rows_per_cell
        self._allocate()
        self._write_initial(cells.layout, fluid)
        self.first = True

    def _window_of(self, spans, config) -> tuple[int, int]:
        """The nodes (along x, y) of each cell's region: its bounding box grown by one node on
        each side, rounded outwards, for rings of ``spans`` (``placed_spans``). A cell may turn
        or fold, so along either axis it may reach its largest rest extent, but along a periodic
        axis never more than the domain (each node once); a cell that outgrows the window is
        stopped by the per-step check."""
        own, largest = np.max(spans, axis=0), float(np.max(spans))
        window = []
        for axis, (e, n, periodic) in enumerate(
            ((own[0], self.nx, self.per_x), (own[1], self.ny, self.per_y))
        ):
            needed = config.window_nodes(e)
            if periodic and needed > n:
                raise ValueError(
                    f"the cell needs a window of {needed} nodes along {'xy'[axis]} but the "
                    f"periodic domain has {n}: the cell would touch its own periodic image"
                )
            w = config.window_nodes(largest)
            window.append(min(w, n) if periodic else w)
        return tuple(window)

    def _allocate(self) -> None:
        """Declare every Taichi field (the class docstring names the main ones)."""
        real = runtime.real()
        n, cells_n, shape = self.n_particles, self.n_cells, (self.nx, self.ny)
        self.poly = ti.Vector.field(2, real, shape=n)
        self.poly_vel = ti.Vector.field(2, real, shape=n)
        self.link_force = ti.Vector.field(2, real, shape=n)
        self.transfer_force = ti.Vector.field(2, real, shape=n)
        self.cross_force = ti.Vector.field(2, real, shape=n)
        self.last_link_force = ti.Vector.field(2, real, shape=n)
        self.last_transfer_force = ti.Vector.field(2, real, shape=n)
        self.prev_link_force = ti.Vector.field(2, real, shape=n)
        self.last_used_force = ti.Vector.field(2, real, shape=n)
        self.start = ti.field(ti.i32, shape=cells_n)
        self.count = ti.field(ti.i32, shape=cells_n)
        self.reg_lo = ti.Vector.field(2, ti.i32, shape=cells_n)
        self.reg_hi = ti.Vector.field(2, ti.i32, shape=cells_n)
        self.prev_lo = ti.Vector.field(2, ti.i32, shape=cells_n)
        self.prev_hi = ti.Vector.field(2, ti.i32, shape=cells_n)
        self.static_flag = ti.field(ti.i32, shape=shape)
        self.ids = ti.field(ti.i64, shape=(2,) + shape)
        self.parity = 0
        self.scan = ti.field(ti.i32, shape=(cells_n, self.window[1], self.window[0] + 1))
        self.bins = tuple(w // self.bin_nodes + 1 for w in self.window)
        self.bin_count = ti.field(ti.i32, shape=(cells_n,) + self.bins)
        self.bin_segment = ti.field(ti.i32, shape=(cells_n,) + self.bins + (BIN_CAPACITY,))
        self.bin_full = ti.field(ti.i32, shape=cells_n)
        self.stamp = ti.field(ti.i32, shape=shape)
        self.update_count = 0

        cap = self.capacity
        self.cell_rows = ti.field(ti.i32, shape=(cells_n, 2))  # rows in use in each half-block
        self.row_of = ti.field(ti.i32, shape=shape)  # link-list row of a moving-boundary node
        self.row_xy = ti.Vector.field(2, ti.i32, shape=cap)  # the node of each row
        self.row_code = ti.field(ti.i32, shape=(cap, 9))
        self.row_q = ti.field(real, shape=(cap, 9))
        self.row_t = ti.field(real, shape=(cap, 9))
        self.row_uw = ti.Vector.field(2, real, shape=(cap, 9))
        self.row_ends = ti.Vector.field(2, ti.i32, shape=(cap, 9))
        # in place: each row's incoming populations across the membrane and its fixed links,
        # found before the step overwrites what their rules read
        self.row_in = ti.field(real, shape=(cap, 9) if self.fluid.in_place else (1, 1))

        self.error_count = ti.field(ti.i32, shape=len(ERROR_TEXT))
        self.error_where = ti.Vector.field(3, ti.i32, shape=len(ERROR_TEXT))  # cell, x, y
        self.tally = ti.field(ti.f64, shape=4)  # nodes covered, refilled; mass covered, refilled
        # the lattice's velocities, opposite directions and weights, for run-time loops over
        # the directions
        self.dirs = ti.Vector.field(2, ti.i32, shape=9)
        self.opposite = ti.field(ti.i32, shape=9)
        self.weight = ti.field(real, shape=9)
        # reference density of each cell's interior: the mean density at its membrane links,
        # summed during a fluid step and taken up by the next cell step
        self.ref_rho = ti.field(real, shape=cells_n)
        self.ref_sum = ti.field(ti.f64, shape=cells_n)
        self.ref_links = ti.field(ti.f64, shape=cells_n)
        self.cross_ref = ti.field(ti.f64, shape=(cells_n, 2))  # the same, by other cells' rows
        # the unit conversions the kernels use, read at run time (a new time step compiles
        # nothing): 1/dx [1/m], dt/dx [s/m] (velocity to lattice), dx/dt [m/s] (back to SI),
        # the newtons of a lattice force on a membrane particle (set by the Simulation), and the
        # share of a cell's reference density kept each step (take_reference_density)
        self.scales = ti.field(real, shape=5)

    def _write_initial(self, lay, fluid) -> None:
        """Fill the fields that start with values: each cell's particles, the raster's flags,
        the lattice's directions and weights, the reference densities and the unit scales."""
        shape, cells_n = (self.nx, self.ny), self.n_cells
        # written only now that every field is declared (one SNode tree, see FluidSolver), with
        # one copy kernel per element type (tirbc.fieldcopy)
        reals = runtime.numpy_real()
        n = self.config.reference_relaxation_steps
        keep = math.exp(-1.0 / n) if n > 0 else 0.0
        write_fields(
            [
                (self.start, lay.particle_start[:-1].astype(np.int32)),
                (self.count, lay.membrane_count.astype(np.int32)),
                (self.static_flag, fluid.raster.flag.astype(np.int32)),
                (self.ids, np.full((2,) + shape, -1, dtype=np.int64)),
                (self.dirs, np.array([EX, EY], dtype=np.int32).T.copy()),
                (self.opposite, np.array(OP, dtype=np.int32)),
                (self.weight, np.array(WT, dtype=reals)),
                (self.ref_rho, np.full(cells_n, RHO0, dtype=reals)),
                (
                    self.scales,
                    np.array(
                        [self.inv_dx, self.velocity_to_lattice, self.velocity_to_si, 0.0, keep],
                        dtype=reals,
                    ),
                ),
            ]
        )

    @property
    def serial(self) -> bool:
        """Whether the cell pass's loops and the link-list loop run on one thread: when the
        nodes of the cells' regions (``membrane_nodes.region_nodes``) are too few for threads
        to pay (``runtime.CELL_SERIAL_BELOW_NODES``), whether or not the lattice's loops do;
        read when the kernels compile."""
        return runtime.serial_below(self.region_nodes, runtime.CELL_SERIAL_BELOW_NODES)

    # ----------------------------------------------------------------- host side
    def errors(self) -> list[tuple[str, int, tuple[int, int, int]]]:
        """Errors since the start (each is fatal: :meth:`Simulation.check_health` raises on the
        first): (text, count, (cell, x, y) of one)."""
        counts = read_field(self, "error_count")
        where = read_field(self, "error_where")
        return [
            (ERROR_TEXT[k], int(counts[k]), tuple(int(v) for v in where[k]))
            for k in range(len(ERROR_TEXT))
            if counts[k]
        ]

    def tallies(self) -> dict:
        """Nodes covered and refilled, and the lattice mass they took and brought, since start."""
        t = read_field(self, "tally")
        return {
            "nodes_covered": int(t[0]),
            "nodes_refilled": int(t[1]),
            "mass_covered": float(t[2]),
            "mass_refilled": float(t[3]),
        }

    def link_rows(self) -> int:
        """Number of moving-boundary nodes at the last update."""
        half = self.rows_per_cell // 2
        return int(np.minimum(read_field(self, "cell_rows"), half).sum())

    def used_rows(self) -> np.ndarray:
        """The link list's rows in use at the last update, (n,) int."""
        half = self.rows_per_cell // 2
        used = np.minimum(read_field(self, "cell_rows"), half)
        return np.concatenate(
            [
                c * self.rows_per_cell + side * half + np.arange(used[c, side])
                for c in range(self.n_cells)
                for side in (0, 1)
            ]
        ).astype(int)

    def covered_mask(self) -> np.ndarray:
        """(nx, ny) bool: nodes inside a cell."""
        return self.covered_cells() >= 0

    def covered_cells(self) -> np.ndarray:
        """(nx, ny) int: the cell each node is inside, -1 outside every cell."""
        marks = self.ids.to_numpy()[self.parity]
        inside = marks >> MARK_SHIFT == self.update_count
        return np.where(inside, marks & MARK_CELL, -1)

    def update(self) -> None:
        """Classify the nodes for the cells' current positions (and refill uncovered nodes)."""
        self.update_count += 1
        self._update(self.fluid.cur, self.parity, self.update_count, self.first)
        self.flip()
        self.first = False

    def flip(self) -> None:
        """After an update: this update's marks become the old ones."""
        self.parity = 1 - self.parity

    @ti.kernel
    def shift_reference_density(self, delta: ti.f64):
        """Add ``delta`` to every cell's interior reference density (with the fluid's, when
        mass is restored)."""
        for c in range(self.n_cells):
            self.ref_rho[c] = self.ref_rho[c] + ti.cast(delta, self.ref_rho.dtype)

    # ----------------------------------------------------------------- helpers
    @ti.func
    def _error(self, kind: ti.template(), c, x, y):
        if ti.atomic_add(self.error_count[kind], 1) == 0:
            self.error_where[kind] = ti.Vector([c, x, y])

    @ti.func
    def _lattice_node(self, gx, gy):
        """Lattice indices of the unwrapped node (gx, gy) and whether it lies in the domain."""
        x, y = gx, gy
        ok = True
        if ti.static(self.per_x):
            x = gx % self.nx  # Taichi's % is Python's: the sign of the divisor
        elif gx < 0 or gx >= self.nx:
            ok = False
        if ti.static(self.per_y):
            y = gy % self.ny
        elif gy < 0 or gy >= self.ny:
            ok = False
        return x, y, ok

    @ti.func
    def _image(self, c, x, y):
        """Coordinates of lattice node (x, y) lifted to the periodic image nearest cell c's window."""
        gx, gy = x, y
        if ti.static(self.per_x):
            o = self.reg_lo[c][0]
            gx = x + self.nx * ((o - x + self.nx - 1) // self.nx)
        if ti.static(self.per_y):
            o = self.reg_lo[c][1]
            gy = y + self.ny * ((o - y + self.ny - 1) // self.ny)
        return ti.cast(gx, self.poly.dtype), ti.cast(gy, self.poly.dtype)

    @ti.func
    def _marked(self, buffer, update, x, y):
        """Cell that update ``update`` marked at (x, y) in ``buffer``, or -1."""
        mark = self.ids[buffer, x, y]
        c = -1
        if mark >> MARK_SHIFT == update:
            c = ti.cast(mark & MARK_CELL, ti.i32)
        return c

    @ti.func
    def _new(self, p, u, x, y):
        """Cell covering (x, y) at the update running now, or -1."""
        return self._marked(1 - p, u, x, y)

    @ti.func
    def _old(self, p, u, x, y):
        """Cell covering (x, y) at the previous update, or -1."""
        return self._marked(p, u - 1, x, y)

    @ti.func
    def _fluid_at(self, buffer, update, x, y):
        """Whether node (x, y) is in the domain, not solid and not marked by ``update``."""
        ok = False
        lx, ly, inside = self._lattice_node(x, y)
        if inside:
            if self.static_flag[lx, ly] != SOLID:
                ok = self._marked(buffer, update, lx, ly) < 0
        return ok

    @ti.func
    def _open(self, p, u, x, y):
        """Whether node (x, y) may be read as fluid by an interpolation now."""
        return self._fluid_at(1 - p, u, x, y)

    @ti.func
    def _was_fluid(self, p, u, x, y):
        """Whether node (x, y) held fluid populations before this update."""
        return self._fluid_at(p, u - 1, x, y)

    @ti.func
    def _segment_point(self, c, k, t):
        """Global particle indices of segment k of cell c and the membrane velocity at t."""
        a = self.start[c] + k
        b = self.start[c] + following(k, self.count[c])
        uw = (1.0 - t) * self.poly_vel[a] + t * self.poly_vel[b]
        return a, b, uw

    @ti.func
    def _give(self, field: ti.template(), a, b, t, m):
        ti.atomic_add(field[a], (1.0 - t) * m)
        ti.atomic_add(field[b], t * m)

    # ----------------------------------------------------------------- geometry
    # Two buffers of cell marks: ids[p] holds the marks of the previous update ("old"), ids[1 - p]
    # receives this update's ("new"). A mark is (update << MARK_SHIFT) | cell, so marks left from
    # earlier updates read as "no cell" and no buffer needs clearing. The
    # region of a cell is its bounding box grown by one node: every node inside the cell or with
    # a link into it lies in it.

    @ti.func
    def prepare_cell(self, c, p, u, first: ti.template()):
        """For cell c, serially: its polygon in lattice units and its region; the fixed flags
        back on the previous region; the new marks of the nodes inside it (scanlines); its
        segments sorted into bins."""
        cells = self.cells
        self.cell_rows[c, 0] = 0
        self.cell_rows[c, 1] = 0
        lo = ti.Vector([1e30, 1e30])
        hi = ti.Vector([-1e30, -1e30])
        fastest = 0.0
        lost = False
        for i in range(cells.particle_start[c], cells.particle_start[c + 1]):
            q = cells.position[i] * self.scales[INV_DX]
            v = cells.velocity[i] * self.scales[TO_LATTICE]
            self.poly[i] = q
            self.poly_vel[i] = v
            if cells.is_membrane[i]:
                # NaN fails both comparisons (and ti.min would drop it)
                if not (ti.abs(q[0]) < LOST_NODES and ti.abs(q[1]) < LOST_NODES):
                    lost = True
                lo = ti.min(lo, q)
                hi = ti.max(hi, q)
                fastest = ti.max(fastest, v.norm())
        r_lo = ti.Vector([0, 0])
        r_hi = ti.Vector([-1, -1])  # an empty region for a lost cell
        if lost:
            self._error(LOST, c, 0, 0)
        else:
            r_lo = ti.Vector([ti.cast(ti.floor(lo[0]), ti.i32), ti.cast(ti.floor(lo[1]), ti.i32)])
            r_hi = ti.Vector([ti.cast(ti.ceil(hi[0]), ti.i32), ti.cast(ti.ceil(hi[1]), ti.i32)])
            r_lo -= 1
            r_hi += 1
        if ti.static(first):
            self.prev_lo[c], self.prev_hi[c] = r_lo, r_hi
        else:
            self.prev_lo[c], self.prev_hi[c] = self.reg_lo[c], self.reg_hi[c]
        size = r_hi - r_lo + 1
        if size[0] > self.window[0] or size[1] > self.window[1]:
            self._error(WINDOW, c, r_lo[0], r_lo[1])
            r_hi = ti.min(r_hi, r_lo + ti.Vector([self.window[0], self.window[1]]) - 1)
        self.reg_lo[c], self.reg_hi[c] = r_lo, r_hi
        if fastest >= 1.0:
            self._error(FAST, c, r_lo[0], r_lo[1])
        if ti.static(not self.per_x):
            if lo[0] < -0.5 or hi[0] > self.nx - 0.5:
                self._error(WALL, c, r_lo[0], r_lo[1])
        if ti.static(not self.per_y):
            if lo[1] < -0.5 or hi[1] > self.ny - 0.5:
                self._error(WALL, c, r_lo[0], r_lo[1])
        if ti.static(not first):
            for gx in range(self.prev_lo[c][0], self.prev_hi[c][0] + 1):
                for gy in range(self.prev_lo[c][1], self.prev_hi[c][1] + 1):
                    x, y, ok = self._lattice_node(gx, gy)
                    if ok:
                        self.fluid.flag[x, y] = self.static_flag[x, y]
        self._scan_inside(c, p, u, r_lo, r_hi)
        if not lost:
            self._sort_segments(c)

    @ti.kernel
    def _update(self, s: ti.i32, p: ti.i32, u: ti.i32, first: ti.template()):
        src, _next = ti.static(self.fluid.buffers.pair(s))
        for c in range(self.n_cells):
            self.prepare_cell(c, p, u, first)
        self.classify(src, p, u, first)

    @ti.kernel
    def fluid_step(self, s: ti.i32):
        """One lattice step, from buffer ``s`` of the fluid's populations to the other, with the
        membranes as moving boundaries: the membrane links (by the link-list rows), the bulk
        rows (with the nodes by a membrane that have no fixed links), the nodes by a membrane
        that have fixed links, the fixed boundary nodes the cells left alone and the prescribed
        nodes."""
        fluid = self.fluid
        src, dst = ti.static(fluid.buffers.pair(s))
        fluid.clear_owner_forces()
        # every rule reads the state before the step, which the bulk then overwrites in place
        self.each_row(src, dst, BEFORE_BULK)
        if ti.static(fluid.in_place):
            fluid.before_in_place(src)
            fluid.in_place_rows(s)
        else:
            fluid.bulk_rows(src, dst)
        self.each_row(src, dst, AFTER_BULK)
        if ti.static(fluid.n_boundary > 0):
            fluid.boundary_nodes(src, dst, True)
        if ti.static(fluid.n_prescribed > 0):
            fluid.prescribed_nodes(src, dst)
