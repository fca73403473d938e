"""Whether a broken run was torn by sound: the spread of the fluid's density over its nodes.

A weakly compressible lattice carries sound, and a soft cell in it can feed standing waves until
they tear the cell (docs/accuracy.md, "A soft cell against the lattice's sound"). A run that
fails then reads as a link stretched too far, and the usual remedy, a finer lattice, makes it
worse. :class:`SoundWatch` keeps the spread at the first healthy check and, when a later check
fails, says whether the spread has grown far beyond it.
"""

import numpy as np

from tirbc.fluid.rasterize import SOLID

SOUND_SPREAD = 1e-2
"""Relative spread of the fluid's density (standard deviation over its open nodes over their mean)
above which a failed check names sound waves. The channel's red cell at 40 nodes per diameter
tore at 2.5e-2 (1600 µm/s) and 7.2e-2 (700 µm/s), from 3e-5. Healthy default runs: the channel
1e-5 to 1e-4, the suspension 2e-4 to 4e-4, the detachment 1e-15 (a slow flow from rest), the
impact 3e-3 ten steps into its launch, rising to 5.5e-2 at step 600 and decaying after."""
SOUND_GROWTH = 100.0
"""... and the spread must be at least this many times its value at the first healthy check: the
impact's launch raises it 17-fold, a transient of the flow's own, not waves that grow."""


def density_spread(fluid) -> float:
    """Standard deviation over mean of the density over ``fluid``'s open nodes (NaN when none or
    when the state is broken)."""
    rho = fluid.density()
    open_nodes = rho[fluid.flag.to_numpy() != SOLID]
    if open_nodes.size == 0 or not np.all(np.isfinite(open_nodes)):
        return float("nan")
    return float(np.std(open_nodes) / np.mean(open_nodes))


class SoundWatch:
    """The spread at the first healthy check, and the note a failure gains from it."""

    def __init__(self):
        self.first = None

    def healthy(self, fluid) -> None:
        """Call after a check that passed: the first one sets the reference spread."""
        if self.first is None:
            self.first = density_spread(fluid)

    def note(self, fluid) -> str:
        """What to add to a failed check's message: the spread's growth where sound waves grew,
        else ""."""
        if self.first is None:
            return ""
        now = density_spread(fluid)
        if not (now > SOUND_SPREAD and now > SOUND_GROWTH * self.first):
            return ""
        return (
            f"the fluid's density spread over its nodes grew from {self.first:.2g} at the first "
            f"check to {now:.2g}: sound waves grew in the lattice and tore the cell, which a finer "
            "lattice makes worse; let the cells' interior reference density follow their "
            "surroundings slowly (the channel's --reference-travel 1), or raise tau, the Reynolds "
            "number or the cell's area modulus, or lower the resolution (docs/accuracy.md, "
            '"A soft cell against the lattice\'s sound")'
        )
