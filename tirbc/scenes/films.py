"""The sub-grid squeeze films a channel of many cells may add (``--lubrication-nodes``): between
the membranes of two cells (:class:`~tirbc.cell.membrane_film.MembraneFilm`) and between a
membrane and either wall (:class:`~tirbc.cell.lubrication.WallLubrication`), both below the same
gap h_c, in nodes. Off by default: the films are the lattice's missing part of the plasma's
pressure where two surfaces come closer than it resolves (docs/cell_model.md)."""

from tirbc.cell.lubrication import WallLubrication
from tirbc.cell.membrane_film import MembraneFilm
from tirbc.scenes.building import cell_params
from tirbc.scenes.params import Param, SceneInputError

LUBRICATION = Param(
    "lubrication_nodes",
    0.0,
    "nodes",
    "add the sub-grid squeeze films between membranes and between a membrane and a wall below "
    "this gap (0: none; at most the contact range; tirbc.cell.membrane_film)",
    low=0.0,
    high=4.0,
    kind=float,
)
"""The films' flag: h_c in nodes."""


def check_film_range(v, dx_m: float, contact_range_m: float) -> None:
    """SceneInputError where h_c exceeds the contact's range, whose bins find the nearest
    membranes (before any work)."""
    h_c = v["lubrication_nodes"] * dx_m
    if h_c > contact_range_m:
        raise SceneInputError(
            f"--lubrication-nodes={v['lubrication_nodes']:g}: {h_c * 1e6:.3g} µm, beyond the "
            f"contact range {contact_range_m * 1e6:.3g} µm ({contact_range_m / dx_m:.3g} nodes) "
            "whose bins find the membranes' nearest neighbours; lower it or raise "
            "--contact-range-um"
        )


def add_films(v, sim, contact, walls, flow) -> float:
    """Add the films to ``sim`` where ``--lubrication-nodes`` is above 0; ``walls``: ((y_m,
    side), ...) as :class:`WallLubrication` takes them. Returns h_c [m] (0: no films)."""
    if v["lubrication_nodes"] <= 0:
        return 0.0
    h_c = v["lubrication_nodes"] * flow.units.dx_m
    viscosity = cell_params(v, flow).viscosity_pa_s
    sim.add_force(MembraneFilm(sim.cells, contact, viscosity, sim.depth_m, range_m=h_c))
    sim.add_force(WallLubrication(sim.cells, walls, viscosity, sim.depth_m, range_m=h_c))
    return h_c
