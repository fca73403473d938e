"""Forces between cells and a straight wall, and a steady drive: frictionless contact, adhesive
bonds that break, and a constant force on every particle.

All in SI (m, N), like the cell model. The wall is the line y = ``wall_y_m`` with the fluid above it
(the lattice's bottom half-way wall sits half a node below the first row of nodes).

Contact: a membrane particle closer to the wall than ``contact_range_m`` is pushed away along the
wall normal with k_c (range - gap); nothing acts along the wall. The lattice cannot resolve a gap
below one node, so without it a cell driven at a wall would cross the wall line. The first apply
that finds a contact force is kept, as the breaks are (``first_contact_apply``).

Bonds (adhesion, the seed's cell-wall connections): a bond joins a membrane particle to an anchor on
the wall, a Kelvin-Voigt element of rest length L0, stiffness k_b and damping c_b (0 by default: a
linear spring), tension k_b (L - L0) + c_b dL/dt along it, dL/dt = ê·v of the particle's velocity
at the previous step (explicit). A bond longer than ``break_length_m`` breaks for good, at the
start of the step that finds it so; the number of applies before that one (the coupled step's
index) is kept as the bond's break step, so a break is dated to the step whatever the cadence at
which it is read.

Drive: a constant force on each particle (n, 2) [N], e.g. a uniform push on the whole cell.

:class:`WallForces` is a force term (:mod:`tirbc.cell.forces`): it adds the sum to the cell
model's ``external_force``, which the coupled step applies before every cell step.

Stiffness for an explicit step: a spring of stiffness k on a particle of drag γ relaxes in γ/k; the
overdamped update of a lattice step dt is stable for dt k / γ < 2 (the scenes keep the contact at
dt k / γ <= 1/8 and refuse bonds stiffer than that).
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from tirbc import runtime
from tirbc.fieldcopy import read_field
from tirbc.oriented import data_oriented


@dataclass(frozen=True)
class Contact:
    """Frictionless wall contact.

    Attributes:
        range_m: distance from the wall below which a membrane particle is pushed off [m].
        stiffness_n_m: k_c, force per unit of penetration into that range [N/m].
    """

    range_m: float
    stiffness_n_m: float

    def __post_init__(self):
        for name in ("range_m", "stiffness_n_m"):
            value = getattr(self, name)
            if not (value > 0) or not math.isfinite(value):
                raise ValueError(f"Contact.{name}={value!r}: must be a finite number > 0")


@dataclass(frozen=True)
class Bond:
    """One adhesive bond from membrane particle ``particle`` (global index) to a wall anchor.

    Attributes:
        particle: the particle's index in the cell model.
        anchor_m: (x, y) of the anchor [m].
        rest_length_m: L0 [m].
        break_length_m: L_gr; the bond breaks when longer [m].
        stiffness_n_m: k_b [N/m].
        damping_n_s_m: c_b, the damper beside the spring [N s/m] (0: a spring).
    """

    particle: int
    anchor_m: tuple[float, float]
    rest_length_m: float
    break_length_m: float
    stiffness_n_m: float
    damping_n_s_m: float = 0.0

    def __post_init__(self):
        for name in ("rest_length_m", "break_length_m", "stiffness_n_m"):
            value = getattr(self, name)
            if not (value > 0) or not math.isfinite(value):
                raise ValueError(f"Bond.{name}={value!r}: must be a finite number > 0")
        if self.break_length_m <= self.rest_length_m:
            raise ValueError(
                f"Bond.break_length_m={self.break_length_m!r}: must exceed rest_length_m="
                f"{self.rest_length_m!r}"
            )
        if not (self.damping_n_s_m >= 0) or not math.isfinite(self.damping_n_s_m):
            raise ValueError(
                f"Bond.damping_n_s_m={self.damping_n_s_m!r}: must be a finite number >= 0"
            )


@data_oriented
class WallForces:
    """Contact, bonds and drive for every particle of ``cells`` (a CellModel): a force term.

    Args:
        cells: the cell model to whose ``external_force`` this term adds.
        wall_y_m: height of the wall line [m].
        contact: a :class:`Contact`, or None for no contact force.
        bonds: :class:`Bond` s (may be empty).
        drive_n: (n_particles, 2) constant force [N], or None.
    """

    NAME = "wall_forces"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = tuple(
        "applies bond_anchor bond_break bond_broken_at bond_c bond_intact bond_k bond_length "
        "bond_particle bond_rest bond_tension contact_force contact_k contact_range drive "
        "first_contact_at wall_y".split()
    )
    """The Taichi fields a checkpoint holds."""

    def __init__(self, cells, wall_y_m: float, contact=None, bonds=(), drive_n=None):
        self.cells = cells
        self.wall_y_m = float(wall_y_m)
        self.contact = contact
        self.has_contact = contact is not None
        bonds = tuple(bonds)
        n = cells.n_particles
        for b in bonds:
            if not 0 <= b.particle < n or not cells.layout.is_membrane[b.particle]:
                raise ValueError(f"Bond.particle={b.particle!r}: not a membrane particle")
        self.bonds = bonds
        self.n_bonds = len(bonds)
        real = runtime.real()
        m = max(self.n_bonds, 1)
        self.drive = ti.Vector.field(2, real, shape=n)
        self.bond_particle = ti.field(ti.i32, shape=m)
        self.bond_anchor = ti.Vector.field(2, real, shape=m)
        self.bond_rest = ti.field(real, shape=m)
        self.bond_break = ti.field(real, shape=m)
        self.bond_k = ti.field(real, shape=m)
        self.bond_c = ti.field(real, shape=m)
        self.bond_intact = ti.field(ti.i32, shape=m)
        self.bond_length = ti.field(real, shape=m)
        self.bond_tension = ti.field(real, shape=m)
        self.bond_broken_at = ti.field(ti.i32, shape=m)
        self.applies = ti.field(ti.i32, shape=())
        self.first_contact_at = ti.field(ti.i32, shape=())
        self.contact_force = ti.field(real, shape=())
        self.contact_k = ti.field(real, shape=())
        self.contact_range = ti.field(real, shape=())
        self.wall_y = ti.field(real, shape=())  # wall_y_m, read by the kernels at run time
        drive = np.zeros((n, 2)) if drive_n is None else np.asarray(drive_n, dtype=float)
        if drive.shape != (n, 2) or not np.all(np.isfinite(drive)):
            raise ValueError(f"drive_n: must be a finite ({n}, 2) array, got shape {drive.shape}")
        self.drive.from_numpy(drive.astype(runtime.numpy_real()))
        if self.n_bonds:
            self.bond_particle.from_numpy(np.array([b.particle for b in bonds], dtype=np.int32))
            self.bond_anchor.from_numpy(
                np.array([b.anchor_m for b in bonds], dtype=runtime.numpy_real())
            )
            for field, name in (
                (self.bond_rest, "rest_length_m"),
                (self.bond_break, "break_length_m"),
                (self.bond_k, "stiffness_n_m"),
                (self.bond_c, "damping_n_s_m"),
            ):
                field.from_numpy(np.array([getattr(b, name) for b in bonds], runtime.numpy_real()))
            self.bond_intact.fill(1)
            self.bond_length.from_numpy(
                np.array([b.rest_length_m for b in bonds], runtime.numpy_real())
            )
        self.bond_broken_at.fill(-1)
        self.first_contact_at[None] = -1
        self.contact_range[None] = self.contact.range_m if self.contact is not None else 0.0
        self.contact_k[None] = self.contact.stiffness_n_m if self.contact is not None else 0.0
        self.wall_y[None] = self.wall_y_m

    @ti.func
    def add_func(self):
        cells = self.cells
        self.contact_force[None] = 0.0
        ti.loop_config(serialize=True)  # tens of particles: a parallel loop costs more
        for i in range(cells.n_particles):
            force = self.drive[i]
            if ti.static(self.has_contact):
                if cells.is_membrane[i]:
                    gap = cells.position[i][1] - self.wall_y[None]
                    if gap < self.contact_range[None]:
                        push = self.contact_k[None] * (self.contact_range[None] - gap)
                        force[1] += push
                        self.contact_force[None] += push
            cells.external_force[i] += force
        if ti.static(self.has_contact):
            if self.contact_force[None] > 0.0 and self.first_contact_at[None] < 0:
                self.first_contact_at[None] = self.applies[None]
        if ti.static(self.n_bonds > 0):
            ti.loop_config(serialize=True)  # tens of bonds: a parallel loop costs more
            for b in range(self.n_bonds):
                if self.bond_intact[b]:
                    p = self.bond_particle[b]
                    d = cells.position[p] - self.bond_anchor[b]
                    length = d.norm()
                    self.bond_length[b] = length
                    if length > self.bond_break[b]:
                        self.bond_intact[b] = 0
                        self.bond_broken_at[b] = self.applies[None]
                    else:
                        e = d / length
                        tension = self.bond_k[b] * (length - self.bond_rest[b])
                        tension += self.bond_c[b] * e.dot(cells.velocity[p])
                        self.bond_tension[b] = tension
                        cells.external_force[p] -= tension * e
        self.applies[None] += 1

    # --- state (numpy, SI) -------------------------------------------------------------------
    def set_drive(self, drive_n: np.ndarray) -> None:
        """Replace the constant force on each particle (n, 2) [N]."""
        drive = np.asarray(drive_n, dtype=float)
        if drive.shape != (self.cells.n_particles, 2):
            raise ValueError(f"drive_n: shape {drive.shape}, need ({self.cells.n_particles}, 2)")
        self.drive.from_numpy(drive.astype(runtime.numpy_real()))

    def set_contact_range(self, range_m: float) -> None:
        """Change the distance from the wall within which the contact acts [m] (> 0)."""
        if self.contact is None:
            raise ValueError("set_contact_range: these wall forces have no contact")
        if not (range_m > 0) or not math.isfinite(range_m):
            raise ValueError(f"range_m={range_m!r}: must be a finite number > 0")
        self.contact_range[None] = float(range_m)

    def set_contact_stiffness(self, stiffness_n_m: float) -> None:
        """Change k_c of the contact [N/m] (>= 0)."""
        if self.contact is None:
            raise ValueError("set_contact_stiffness: these wall forces have no contact")
        if not (stiffness_n_m >= 0) or not math.isfinite(stiffness_n_m):
            raise ValueError(f"stiffness_n_m={stiffness_n_m!r}: must be a finite number >= 0")
        self.contact_k[None] = float(stiffness_n_m)

    def intact(self) -> np.ndarray:
        """(n_bonds,) bool: bonds not yet broken."""
        return read_field(self, "bond_intact")[: self.n_bonds].astype(bool)

    def broken_at(self) -> np.ndarray:
        """(n_bonds,) int: the step at whose start each bond was found broken (the number of
        applies before it), -1 for an intact bond."""
        return read_field(self, "bond_broken_at")[: self.n_bonds].astype(int)

    def stretches_m(self) -> np.ndarray:
        """(n_bonds,) L − L0 at the last apply [m] (a broken bond keeps its last stretch)."""
        return self.lengths_m() - np.array([b.rest_length_m for b in self.bonds], dtype=float)

    def tensions_n(self) -> np.ndarray:
        """(n_bonds,) k_b (L − L0) + c_b dL/dt at the last apply [N] (0 for a broken bond and
        before the first apply)."""
        tension = read_field(self, "bond_tension")[: self.n_bonds].astype(float)
        return np.where(self.intact(), tension, 0.0)

    def lengths_m(self) -> np.ndarray:
        """(n_bonds,) bond lengths at the last apply [m] (a broken bond keeps its last length;
        before the first apply, the rest lengths)."""
        return read_field(self, "bond_length")[: self.n_bonds].astype(float)

    def anchors_m(self) -> np.ndarray:
        """(n_bonds, 2) anchor points [m]."""
        return np.array([b.anchor_m for b in self.bonds], dtype=float).reshape(-1, 2)

    def particles(self) -> np.ndarray:
        return np.array([b.particle for b in self.bonds], dtype=int)

    def first_contact_apply(self) -> int | None:
        """The number of applies before the first one that found a contact force > 0 (the step
        at whose start the cell was first found touching the wall), or None while none has."""
        at = int(self.first_contact_at[None])
        return at if at >= 0 else None

    def total_contact_force_n(self) -> float:
        """Sum of the wall-normal contact forces at the last apply [N]."""
        return float(self.contact_force[None])


@data_oriented
class ChannelWalls:
    """Frictionless contact with the two walls of a channel, the lines y = ``bottom_m`` (fluid
    above) and y = ``top_m`` (fluid below): a force term. A membrane particle closer to either
    than ``contact.range_m`` is pushed off along its normal with k_c (range − gap), the law of
    :class:`WallForces`' contact. Cells in a suspension are pushed towards the walls by their
    neighbours; without it one would cross a wall line.

    Args:
        cells: the cell model to whose ``external_force`` this term adds.
        bottom_m, top_m: the wall lines [m], bottom < top.
        contact: the :class:`Contact` (range and stiffness).
    """

    NAME = "channel_walls"
    RUN_STATE = ()
    """Plain attributes a checkpoint holds beside the fields."""
    STATE_VERSION = 1
    STATE_FIELDS = ("contact_force", "contact_k", "contact_range", "lines")
    """The Taichi fields a checkpoint holds."""

    def __init__(self, cells, bottom_m: float, top_m: float, contact: Contact):
        if not (math.isfinite(bottom_m) and math.isfinite(top_m) and bottom_m < top_m):
            raise ValueError(f"ChannelWalls: bottom_m={bottom_m!r} must lie below top_m={top_m!r}")
        self.cells = cells
        self.bottom_m, self.top_m, self.contact = float(bottom_m), float(top_m), contact
        real = runtime.real()
        self.lines = ti.field(real, shape=2)
        self.contact_k = ti.field(real, shape=())
        self.contact_range = ti.field(real, shape=())
        self.contact_force = ti.field(real, shape=2)  # summed push from the bottom, the top [N]
        self.lines.from_numpy(np.array([bottom_m, top_m], dtype=runtime.numpy_real()))
        self.contact_k[None] = contact.stiffness_n_m
        self.contact_range[None] = contact.range_m

    @ti.func
    def add_func(self):
        cells = self.cells
        self.contact_force[0] = 0.0
        self.contact_force[1] = 0.0
        R, k = self.contact_range[None], self.contact_k[None]
        ti.loop_config(serialize=True)
        for i in range(cells.n_particles):
            if cells.is_membrane[i]:
                y = cells.position[i][1]
                below = y - self.lines[0]
                above = self.lines[1] - y
                if below < R:
                    push = k * (R - below)
                    cells.external_force[i][1] += push
                    self.contact_force[0] += push
                if above < R:
                    push = k * (R - above)
                    cells.external_force[i][1] -= push
                    self.contact_force[1] += push

    def check_time_step(self, dt_s: float) -> None:
        """ValueError when k_c dt / γ > 1/2 for the least drag of a membrane particle (the
        overdamped step of a particle on its own is stable below 2; a particle may touch both
        walls only in a channel thinner than the range)."""
        gamma = self.cells.least_membrane_drag()
        limit = 0.5 * gamma / dt_s
        if self.contact_k[None] > limit:
            raise ValueError(
                f"ChannelWalls: contact stiffness {self.contact_k[None]:.3g} N/m beyond the "
                f"explicit step's limit {limit:.3g} N/m (drag {gamma:.3g} N s/m, dt {dt_s:.3g} s)"
            )

    def forces_n(self) -> tuple[float, float]:
        """The pushes of the bottom and the top wall at the last apply [N]."""
        f = read_field(self, "contact_force")
        return float(f[0]), float(f[1])
