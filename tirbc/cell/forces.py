"""Force terms on the cells beyond their own links: each a small object, listed by the scene that
needs it, summed into the cell model's ``external_force`` before every cell step.

A force term is a ``@ti.data_oriented`` object with

- ``NAME``: a short name (the checkpoint files its fields under it);
- ``cells``: the :class:`~tirbc.cell.model.CellModel` it acts on;
- ``add_func()``: a ``@ti.func`` that *adds* its force on every particle it touches to
  ``cells.external_force`` [N] (SI, like the cell model).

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


@ti.data_oriented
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
        for term in ti.static(self.terms):
            term.add_func()

    @ti.kernel
    def apply(self):
        """Clear ``external_force`` and add every term's force (outside the coupled step: tests,
        a cell model run without fluid)."""
        self.apply_func()


@ti.data_oriented
class Drive:
    """A constant force on each particle [N], (n, 2): a force term (e.g. the pressure gradient's
    push on the fluid a cell encloses, which a body force on the lattice's fluid nodes misses).
    Does no harm to stability: it does not depend on the positions."""

    NAME = "drive"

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
