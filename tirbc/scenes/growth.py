"""Cells that start shrunk and grow to full size in the flow: the schedule of a packed start.

A suspension denser than its cells can be placed at rest shape starts them smaller about their
centres (:func:`~tirbc.scenes.suspension_geometry.packed_start`) and grows them in place while
the plasma spins up, the contact between them keeping them apart
(:meth:`CellModel.set_size_scale <tirbc.cell.model_host.CellHostSide.set_size_scale>`). The size
grows linearly in time, in ``increments`` equal steps, from the start's scale to 1.
"""

import math
from dataclasses import dataclass

from tirbc.cell.network import grown, placed_size
from tirbc.cell.stability import stability_limit

GROWTH_INCREMENTS = 50
"""Steps of the size from the start's to full: each 1% of the size or less from a start at half
size, small against the contact's range, so that no increment pushes two membranes closer than
the contact allows in one step."""


@dataclass(frozen=True)
class Growth:
    """Attributes:
    start_scale: the cells' size at the start, against the rest cell (0 < start_scale <= 1).
    steps: lattice steps over which they grow to full size (0: they start full size).
    increments: the size's steps (GROWTH_INCREMENTS)."""

    start_scale: float
    steps: int
    increments: int = GROWTH_INCREMENTS

    def __post_init__(self):
        if not (0.0 < self.start_scale <= 1.0):
            raise ValueError(f"start_scale={self.start_scale!r}: must be in (0, 1]")
        if self.steps < 0 or self.increments < 1:
            raise ValueError(
                f"steps={self.steps!r}, increments={self.increments!r}: need >= 0, >= 1"
            )

    @property
    def grows(self) -> bool:
        return self.start_scale < 1.0 and self.steps > 0

    def increment_at(self, step: int) -> int:
        """How many of the size's increments have been taken by ``step`` (0 .. increments)."""
        if not self.grows:
            return self.increments
        return min(self.increments, (step * self.increments) // self.steps)

    def size_at(self, step: int) -> float:
        """The cells' size at ``step``, against the rest cell."""
        k = self.increment_at(step)
        if k >= self.increments:
            return 1.0
        return self.start_scale + (1.0 - self.start_scale) * k / self.increments

    def next_step_after(self, step: int) -> int | None:
        """The first step after ``step`` at which the size changes, or None once grown."""
        k = self.increment_at(step)
        if k >= self.increments:
            return None
        return max(step + 1, math.ceil((k + 1) * self.steps / self.increments))


def shrunk_too_stiff(net, dynamics, substeps: int) -> str | None:
    """Why a shrunk start of ``net`` (:func:`~tirbc.cell.network.placed_size` < 1) cannot be stepped at
    ``dynamics``' time step (its links and shape terms stiffer by the shrinking,
    :func:`~tirbc.cell.network.grown`), or None: checked before the run, as the rest cell's own
    stability is."""
    scale = placed_size(net)
    if scale >= 1.0:
        return None
    limit = stability_limit(grown(net, scale), dynamics.integrator)
    if dynamics.dt_s <= limit:
        return None
    return (
        f"the cells start shrunk to {scale:g} of their size, where they are too stiff for the "
        f"cell's time step ({dynamics.dt_s:.3g} s, stable below {limit:.3g} s); raise "
        f"--cell-substeps to {math.ceil(substeps * dynamics.dt_s / limit)}"
    )
