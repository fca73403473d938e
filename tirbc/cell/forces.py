"""Force terms on the cells beyond their own links: each a small object, listed by the scene that
needs it, summed into the cell model's ``external_force`` before every cell step.

A force term is a ``@data_oriented`` (tirbc.oriented) object with

- ``NAME``: a short name (the checkpoint files its fields under it);
- ``cells``: the :class:`~tirbc.cell.model.CellModel` it acts on;
- ``add_func()``: a ``@ti.func`` that *adds* its force on every particle it touches to
  ``cells.external_force`` [N] (SI, like the cell model), and, for a term that made the model
  take resistances (``cells.use_resistance()``), its implicit resistance to ``cells.resistance``
  [N s/m] (a force −R v that the velocity solve takes at the new velocities).

:class:`ForceSet` holds a model's terms: it clears ``external_force`` and lets each term add to it,
in the listed order, inside the coupled step's cell kernel (or alone, :meth:`ForceSet.apply`).
The terms so far: :class:`~tirbc.cell.wall.WallForces` (contact with a flat wall, bonds, a
constant drive), :class:`~tirbc.cell.wall.ChannelWalls` (contact with both walls of a channel),
:class:`Drive` (a constant force per particle) and :class:`~tirbc.cell.contact.CellContact`
(repulsion between the membranes of different cells). Each term says in its docstring how stiff it may be for an explicit step.
"""

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.oriented import data_oriented


@data_oriented
class ForceSet:
    """The force terms of one cell model, applied together.

    Args:
        cells: the cell model.
        terms: the force terms (see the module docstring); their names must differ.

    With no term, ``external_force`` is left alone (a caller may set it with
    ``CellModel.set_external_forces``); with terms, they own it.
    """

    def __init__(self, cells, terms=()):
        self.cells = cells
        self.terms = []
        for term in terms:
            self.add(term)

    def add(self, term) -> None:
        """Append ``term`` (before the kernels that apply the set are first compiled)."""
        if getattr(term, "cells", None) is not self.cells:
            raise ValueError(
                f"force term {getattr(term, 'NAME', term)!r}: built for another cell model"
            )
        if any(t.NAME == term.NAME for t in self.terms):
            raise ValueError(f"force term {term.NAME!r}: listed twice")
        self.terms.append(term)

    def __len__(self) -> int:
        return len(self.terms)

    def __iter__(self):
        return iter(self.terms)

    def named(self, name: str):
        """The term called ``name``, or None."""
        return next((t for t in self.terms if t.NAME == name), None)

    @ti.func
    def apply_func(self):
        cells = self.cells
        ti.loop_config(serialize=True)  # tens to hundreds of particles: a parallel loop costs more
        for i in range(cells.n_particles):
            cells.external_force[i] = ti.Vector([0.0, 0.0], dt=cells.external_force.dtype)
            if ti.static(cells.has_resistance):
                cells.resistance[i] = ti.Matrix.zero(cells.external_force.dtype, 2, 2)
        for term in ti.static(self.terms):
            term.add_func()

    @ti.kernel
    def apply(self):
        """Clear ``external_force`` and add every term's force (outside the coupled step: tests,
        a cell model run without fluid)."""
        self.apply_func()


@data_oriented
class Drive:
    """A constant force on each particle [N], (n, 2): a force term (e.g. the pressure gradient's
    push on the fluid a cell encloses, which a body force on the lattice's fluid nodes misses).
    Does no harm to stability: it does not depend on the positions."""

    NAME = "drive"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("force",)
    """The Taichi fields a checkpoint holds."""

    def __init__(self, cells, force_n):
        self.cells = cells
        self.force = ti.Vector.field(2, runtime.real(), shape=cells.n_particles)
        self.set(force_n)

    def set(self, force_n) -> None:
        """Replace the force on each particle (n, 2) [N]."""
        force = np.asarray(force_n, dtype=float)
        if force.shape != (self.cells.n_particles, 2) or not np.all(np.isfinite(force)):
            raise ValueError(
                f"Drive.force_n: must be a finite ({self.cells.n_particles}, 2) array, got "
                f"shape {force.shape}"
            )
        self.force.from_numpy(force.astype(runtime.numpy_real()))

    @ti.func
    def add_func(self):
        ti.loop_config(serialize=True)
        for i in range(self.cells.n_particles):
            self.cells.external_force[i] += self.force[i]


@data_oriented
class PressureGradient:
    """The push of a uniform pressure gradient on the fluid each cell encloses: a force term.

    A lattice driven by a body force has a periodic pressure, so the fall of the real pressure
    along the flow never reaches a membrane whose interior is not lattice fluid. This term puts
    it back: the linear pressure p(x) = −G ĝ·(x − c) (zero at each cell's area centroid c) acts
    on the cell's ring, per depth d, as F_i = G d ∂(ĝ·M)/∂x_i, M the ring polygon's first moment
    about c (:func:`tirbc.cell.reference.pressure_gradient_forces` gives the formula). The forces
    sum to G d A ĝ, the gradient's push on the enclosed area A, with no net cross force and no
    torque about c; a cell without a ring gets none.

    Args:
        cells: the cell model.
        gradient_pa_m: G = −dp/ds along ``direction`` [Pa/m] (> 0 pushes along it); the body force
            that drives the lattice's fluid is ρ g = G.
        depth_m: the 2D cell's depth d [m] (``CellParams.depth_m``).
        direction: ĝ, the flow direction (normalised here).

    Stability: the forces are linear in the positions with coefficients of order G d L ~ G A d / L
    per unit displacement, far below the links' (at the scenes' drives G A d is a few pN against
    pN per unit strain per link).
    """

    NAME = "pressure_gradient"
    RUN_STATE = ("gradient_pa_m",)
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("gradient", "unit")
    """The Taichi fields a checkpoint holds."""

    def __init__(self, cells, gradient_pa_m: float, depth_m: float, direction=(1.0, 0.0)):
        direction = np.asarray(direction, dtype=float)
        norm = float(np.linalg.norm(direction))
        if direction.shape != (2,) or not (np.isfinite(norm) and norm > 0):
            raise ValueError(f"PressureGradient.direction={direction!r}: a nonzero 2-vector")
        if not (np.isfinite(depth_m) and depth_m > 0):
            raise ValueError(f"PressureGradient.depth_m={depth_m!r}: must be > 0")
        self.cells = cells
        self.direction = direction / norm
        self.depth_m = float(depth_m)
        self.gradient = ti.field(runtime.real(), shape=())
        self.unit = ti.Vector.field(2, runtime.real(), shape=())
        self.unit[None] = self.direction.tolist()
        self.set(gradient_pa_m)

    def set(self, gradient_pa_m: float) -> None:
        """Replace G [Pa/m] (a drive scaled at run time; compiles nothing)."""
        gradient = float(gradient_pa_m)
        if not np.isfinite(gradient):
            raise ValueError(f"PressureGradient.gradient_pa_m={gradient_pa_m!r}: must be finite")
        self.gradient_pa_m = gradient
        self.gradient[None] = gradient * self.depth_m

    def push_n(self) -> np.ndarray:
        """(n_cells, 2) the net force on each cell now, G d A ĝ [N] (numpy, from the positions)."""
        cells = self.cells
        pos = cells.positions()
        out = np.zeros((cells.n_cells, 2))
        for c, s in enumerate(cells.slices):
            ring = pos[s.membrane]
            if len(ring) >= 3:
                x, y = ring[:, 0], ring[:, 1]
                area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
                out[c] = self.gradient_pa_m * self.depth_m * area * self.direction
        return out

    @ti.func
    def add_func(self):
        cells = self.cells
        gd = self.gradient[None]
        g = self.unit[None]
        ti.loop_config(serialize=True)  # a few cells: a parallel loop's dispatch costs more
        for c in range(cells.n_cells):
            nm = cells.membrane_count[c]
            p0 = cells.particle_start[c]
            if nm >= 3:
                x0 = cells.position[p0]
                area2 = 0.0
                first = ti.Vector([0.0, 0.0], dt=cells.position.dtype)
                for k in range(nm):
                    i = p0 + k
                    a = cells.position[i] - x0
                    b = cells.position[cells.ring_next[i]] - x0
                    cr = a.cross(b)
                    area2 += cr
                    first += (a + b) * cr
                centre = x0 + first / (3.0 * area2)  # first / (6 A), with area2 = 2 A
                for k in range(nm):
                    i = p0 + k
                    r = cells.position[i] - centre
                    rn = cells.position[cells.ring_next[i]] - centre
                    rp = cells.position[cells.ring_prev[i]] - centre
                    grad = g * (r.cross(rn) + rp.cross(r))
                    grad += g.dot(r + rn) * ti.Vector([rn[1], -rn[0]])
                    grad -= g.dot(rp + r) * ti.Vector([rp[1], -rp[0]])
                    cells.external_force[i] += (gd / 6.0) * grad
