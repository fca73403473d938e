"""How a cell and the lattice are coupled: frozen settings, checked when built."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from tirbc.fluid.boundaries import Interpolation


class Refill(enum.Enum):
    """How a node that the membrane uncovers gets its populations."""

    EXTRAPOLATION = "extrapolation"
    """Second-order extrapolation f(x) = 3 f(x+e) - 3 f(x+2e) + f(x+3e) of all nine populations
    along the lattice direction e that is closest to the membrane's outward normal (the seed;
    Lallemand & Luo 2003). Falls back to 2 f(x+e) - f(x+2e), then f(x+e), then EQUILIBRIUM when
    those nodes are not fluid."""
    EQUILIBRIUM = "equilibrium"
    """f = f_eq(rho_mean, u_wall): the mean density of the fluid neighbours and the local membrane
    velocity."""


class CellForce(enum.Enum):
    """Which force the fluid exerts on the membrane particles."""

    DRAG = "drag"
    """The seed's Stokes drag 3 pi eta d_p (u_f - U) per membrane particle, u_f interpolated
    (bilinear, fluid nodes only) at the particle's drag point, ``drag_sample_offset`` d_p out along
    the outward normal. The fluid feels the cell only through the moving boundary."""
    MOMENTUM_EXCHANGE = "momentum_exchange"
    """The momentum the fluid gives the membrane's boundary links (and the nodes it covers and
    uncovers), shared by the two particles of the membrane segment each link crosses: exactly
    what the fluid loses."""


@dataclass(frozen=True)
class CouplingConfig:
    """Settings of the two-way coupling.

    Attributes:
        boundary: interpolation of the bounce-back on membrane links (HALFWAY, LINEAR = Bouzidi
            linear, QUADRATIC); the moving-wall term uses the membrane velocity where the link
            crosses the membrane.
        refill: how uncovered nodes are filled (:class:`Refill`).
        force: fluid force on the cell (:class:`CellForce`). Momentum exchange by default: it
            keeps the fluid mass and the cell's area (docs/coupling.md); the seed's drag with an
            interpolated bounce-back lets the cell shrink and the fluid lose mass.
        depth_m: depth of the 2D cell when a lattice force per unit depth becomes a force in
            newtons (momentum exchange); None: the cell's particle diameter d_p, the depth the
            seed's 3D drag on a particle of diameter d_p implies [m].
        cell_substeps: cell steps per fluid step (the cell's dt is the fluid's dt over this).
        window_growth: the largest bounding box a cell may reach along either axis, as a multiple
            of the largest extent of its rest ring (a cell may turn or fold)
            (room to deform; loops over the nodes near a cell are sized by it; checked every
            step).
        conserve_mass: every ``RESTORE_MASS_EVERY`` (100) steps, give the fluid back the mass that
            covering and refilling nodes took or added, spread evenly as a density change at rest. None: do it
            when the domain is closed (walls and periodic sides only), where the fluid's mass is
            otherwise conserved exactly (docs/coupling.md).
        reference_relaxation_steps: how each cell's interior reference density follows the
            mean density at its membrane links [lattice steps]: 0, it takes the last step's mean;
            n > 0, it relaxes towards it over n steps. The instant reference lets a cell's area
            and the lattice's sound drive each other (a ring without cytosol at 18 nodes per
            diameter, docs/accuracy.md); a reference that follows only what is slower than sound
            does not.
    """

    boundary: Interpolation = Interpolation.LINEAR
    refill: Refill = Refill.EXTRAPOLATION
    force: CellForce = CellForce.MOMENTUM_EXCHANGE
    depth_m: float | None = None
    cell_substeps: int = 1
    window_growth: float = 1.6
    conserve_mass: bool | None = None
    reference_relaxation_steps: float = 0.0

    def window_nodes(self, extent_nodes: float) -> int:
        """Nodes along one axis of the moving boundary's loops around a cell whose rest ring
        spans ``extent_nodes`` along it: room to grow by ``window_growth``, and two nodes of
        margin on each side."""
        return int(math.ceil(extent_nodes * self.window_growth)) + 4

    def __post_init__(self):
        for name, kind in (
            ("boundary", Interpolation),
            ("refill", Refill),
            ("force", CellForce),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a {kind.__name__}")
        if self.force is CellForce.MOMENTUM_EXCHANGE and self.boundary is Interpolation.HALFWAY:
            raise ValueError(
                "force=MOMENTUM_EXCHANGE with boundary=HALFWAY: unstable (in a 96 x 24 channel the "
                "membrane's deformation modes grew until the run diverged within 150 steps); use "
                "Interpolation.LINEAR or QUADRATIC, or force=DRAG"
            )
        if self.depth_m is not None and not (self.depth_m > 0 and math.isfinite(self.depth_m)):
            raise ValueError(f"depth_m={self.depth_m!r}: must be None or a finite number > 0")
        n = self.cell_substeps
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f"cell_substeps={n!r}: must be an integer >= 1")
        if not (self.window_growth >= 1.0 and math.isfinite(self.window_growth)):
            raise ValueError(f"window_growth={self.window_growth!r}: must be >= 1")
        n = self.reference_relaxation_steps
        if not (isinstance(n, int | float) and n >= 0 and math.isfinite(n)):
            raise ValueError(f"reference_relaxation_steps={n!r}: must be a finite number >= 0")
        if self.conserve_mass not in (None, True, False):
            raise ValueError(f"conserve_mass={self.conserve_mass!r}: must be None, True or False")
