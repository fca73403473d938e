"""Red-cell structural model: Evans–Fung geometry, a 20 + 3 particle Kelvin–Voigt network, Stokes
drag, overdamped and inertial integrators, observables.

Modules: :mod:`~tirbc.cell.geometry` (contour, particle placement),
:mod:`~tirbc.cell.params` (CellParams, Dynamics, kinds), :mod:`~tirbc.cell.network` (links,
Network, cell_network), :mod:`~tirbc.cell.reference` (numpy link mechanics),
:mod:`~tirbc.cell.stability` (time-step limits), :mod:`~tirbc.cell.observables`,
:mod:`~tirbc.cell.model` (the Taichi CellModel).

Importing this package does not import Taichi; ``CellModel`` is loaded on first use.
"""

from tirbc.cell.geometry import EvansFung
from tirbc.cell.network import Network, Placement, cell_network
from tirbc.cell.params import CellParams, Dynamics, Integrator, StrainRate

__all__ = [
    "CellModel",
    "CellParams",
    "Dynamics",
    "EvansFung",
    "Integrator",
    "Network",
    "Placement",
    "StrainRate",
    "cell_network",
]


def __getattr__(name):
    if name == "CellModel":
        from tirbc.cell.model import CellModel

        return CellModel
    raise AttributeError(f"module 'tirbc.cell' has no attribute {name!r}")
