"""Extremes of one cell's shape, taken at every step: no output cadence can move them.

A scene that reports the largest or least value of a shape measure over a run (the impact's
E_max and E_min, its least height and largest spread) would otherwise read it from the rows it
samples, and a coarser cadence would miss the step the extreme falls on. :class:`ShapeExtremes`
is an observer of :class:`~tirbc.simulation.Simulation`: at the end of every step's cell pass (in
the same kernel, so at no launch's cost) it updates, for each measure, its least and largest value
and the step each was reached at. The measures are those of :mod:`tirbc.cell.observables` and the
impact's ``ring_shape``, in the same units.
"""

import taichi as ti

from tirbc import runtime
from tirbc.fieldcopy import read_field
from tirbc.oriented import data_oriented

MEASURES = ("area_m2", "height_m", "spread_m", "perimeter_m", "max_abs_strain")
"""What is tracked, in this order: the membrane polygon's signed area (shoelace, > 0
counter-clockwise) [m²], its extent across and along the x axis (max − min of y, of x) [m], its
perimeter [m], and the largest |L − L0| / L0 over the cell's links [-]."""


@data_oriented
class ShapeExtremes:
    """Least and largest value of each of :data:`MEASURES` of cell ``cell`` of ``cells`` (a
    CellModel), with the step of each, from the state it is built in (step ``step``) on.

    Registered with ``Simulation.add_observer`` (before the first step), it is updated after every
    step, and its fields are part of the simulation's checkpoints.
    """

    NAME = "shape_extremes"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("high", "high_step", "low", "low_step", "steps", "value")
    """The Taichi fields a checkpoint holds."""

    def __init__(self, cells, cell: int = 0, step: int = 0):
        cells._check_cell(cell)
        s = cells.slices[cell]
        self.n_membrane = int(cells.networks[cell].n_membrane)
        if self.n_membrane < 3:
            raise ValueError(f"cell {cell} has {self.n_membrane} membrane particles: no polygon")
        self.cells = cells
        self.particle0 = int(s.particles.start)
        self.links = (int(s.links.start), int(s.links.stop))
        real = runtime.real()
        k = len(MEASURES)
        self.value = ti.field(real, shape=k)
        self.low = ti.field(real, shape=k)
        self.high = ti.field(real, shape=k)
        self.low_step = ti.field(ti.i32, shape=k)
        self.high_step = ti.field(ti.i32, shape=k)
        self.steps = ti.field(ti.i32, shape=())
        self._start(int(step))

    @ti.kernel
    def _start(self, step: ti.i32):
        self.steps[None] = step
        self._take(1)

    @ti.func
    def observe_func(self):
        """After a step, inside the simulation's cell pass: count it and take in its state."""
        self.steps[None] += 1
        self._take(0)

    @ti.func
    def _take(self, first: ti.i32):
        cells = self.cells
        p0 = ti.static(self.particle0)
        nm = ti.static(self.n_membrane)
        lo = cells.position[p0]
        hi = cells.position[p0]
        twice_area = 0.0
        perimeter = 0.0
        ti.loop_config(serialize=True)  # tens of particles: a parallel loop costs more
        for k in range(nm):
            a = cells.position[p0 + k]
            b = cells.position[p0 + (k + 1) % nm]
            lo = ti.min(lo, a)
            hi = ti.max(hi, a)
            twice_area += a[0] * b[1] - b[0] * a[1]
            perimeter += (b - a).norm()
        strain = 0.0
        ti.loop_config(serialize=True)
        for link in range(ti.static(self.links[0]), ti.static(self.links[1])):
            ends = cells.link_ends[link]
            length = (cells.position[ends[1]] - cells.position[ends[0]]).norm()
            strain = ti.max(strain, ti.abs(length / cells.rest_length[link] - 1.0))
        self.value[0] = 0.5 * twice_area
        self.value[1] = hi[1] - lo[1]
        self.value[2] = hi[0] - lo[0]
        self.value[3] = perimeter
        self.value[4] = strain
        step = self.steps[None]
        for q in ti.static(range(len(MEASURES))):
            v = self.value[q]
            if first or v < self.low[q]:
                self.low[q] = v
                self.low_step[q] = step
            if first or v > self.high[q]:
                self.high[q] = v
                self.high_step[q] = step

    def extremes(self) -> dict:
        """``{measure: (least, step of least, largest, step of largest)}`` for each of
        :data:`MEASURES` (values in their units as floats, steps as ints)."""
        low, high = read_field(self, "low").astype(float), read_field(self, "high").astype(float)
        low_at, high_at = read_field(self, "low_step"), read_field(self, "high_step")
        return {
            name: (float(low[q]), int(low_at[q]), float(high[q]), int(high_at[q]))
            for q, name in enumerate(MEASURES)
        }
