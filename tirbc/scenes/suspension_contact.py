"""The suspension's repulsions: between two cells' membranes (and a membrane and a wall), and
between a membrane and itself. Ranges in metres; the flags' values in µm."""

from tirbc.cell.ring_checks import least_self_gap
from tirbc.scenes.base import CELL_DIAMETER_M
from tirbc.scenes.params import SceneInputError

UM = 1e-6

CONTACT_RANGE_NODES = 1.75
"""Shortest range of the cell–cell and cell–wall repulsion [nodes]: above the least gap the moving
boundary accepts (√2 nodes) by the penetration the contact allows."""
CONTACT_RANGE_M = CONTACT_RANGE_NODES * (CELL_DIAMETER_M / 12.0)
"""Default range of the repulsion [m], 1.14 µm: the shortest range at 12 nodes per diameter (the
default resolution), held fixed in metres so that a finer lattice does not change the cells'
reach; a coarser lattice raises it to CONTACT_RANGE_NODES."""
SELF_CONTACT_FRACTION = 0.75
"""Default range of each membrane's repulsion from its own ring, as a fraction of the rest ring's
least self gap (the red cell's waist, 0.81 µm: a range of 0.61 µm). Below 1 the rest shape feels
none of it, and a waist can narrow by a quarter in the flow before it does; the smaller the
fraction, the harder a pressed membrane can be pushed through itself (the force is at most k R_s).
At 0.4 µm the default suspension kept every membrane uncrossed but 32 cells at H_T 0.45 failed at
0.2 s through a cell creased across its waist; at 0.6 µm they settled with seeds 1 and 2
(docs/scenes.md)."""


def contact_range_m(v, dx_m: float) -> float:
    """The repulsion's range [m]: ``--contact-range-um`` or CONTACT_RANGE_M, and no shorter than
    CONTACT_RANGE_NODES nodes where the flag is left out; a given range below that is refused."""
    shortest = CONTACT_RANGE_NODES * dx_m
    if v["contact_range_um"] is None:
        return max(CONTACT_RANGE_M, shortest)
    reach = v["contact_range_um"] * UM
    if reach < shortest * (1.0 - 1e-12):
        raise SceneInputError(
            f"--contact-range-um={v['contact_range_um']:g}: below the {shortest / UM:.4g} µm "
            f"({CONTACT_RANGE_NODES:g} nodes) the moving boundary needs between two membranes at "
            f"--resolution={v['resolution']:g}; raise it or the resolution"
        )
    return reach


def self_contact_range_m(v, ring_m, contact_m: float) -> float:
    """The range of each membrane's repulsion from its own ring [m]: ``--self-contact-um``, or
    SELF_CONTACT_FRACTION of the least self gap of the rest ring ``ring_m`` ((n, 2) [m]); 0
    leaves it out. Refused at or beyond that gap (the rest cell would be pushed out of its shape)
    or beyond ``contact_m``, the cells' range (the contact's bins reach no farther)."""
    gap = least_self_gap(ring_m)
    if v["self_contact_um"] is None:
        return min(SELF_CONTACT_FRACTION * gap, contact_m)
    reach = v["self_contact_um"] * UM
    if reach >= gap or reach > contact_m * (1.0 + 1e-12):
        raise SceneInputError(
            f"--self-contact-um={v['self_contact_um']:g}: must be below the rest cell's least "
            f"self gap {gap / UM:.3g} µm (its waist) and at most the contact range "
            f"{contact_m / UM:.3g} µm; 0 leaves the self-repulsion out"
        )
    return reach
