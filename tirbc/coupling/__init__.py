"""Two-way coupling of cells and lattice: the membrane as a moving interpolated bounce-back
boundary, refill of uncovered nodes, and the fluid force on the membrane particles."""

from tirbc.coupling.config import CellForce, CouplingConfig, Refill
from tirbc.coupling.membrane import MembraneBoundary

__all__ = ["CellForce", "CouplingConfig", "MembraneBoundary", "Refill"]
