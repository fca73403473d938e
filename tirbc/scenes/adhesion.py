"""The detachment's adhesion: the bonds of the cell's lower membrane to the wall (which particles,
their stiffness, damper and breaking stretch by --bond-law and --bond-break), in the
similarity-scaled model's SI units."""

import math

import numpy as np

from tirbc.cell.wall import Bond
from tirbc.scenes.building import cell_params
from tirbc.scenes.params import COMMON, SceneInputError

UM, NM = 1e-6, 1e-9
REFERENCE_KS_MEMBRANE = next(p.default for p in COMMON if p.name == "ks_membrane")
"""Table 1's row 0 membrane Ks [paper units]: the reference of ``--bond-law membrane``."""
MAX_DAMPER_OVER_DRAG = 0.5
"""An explicit bond damper c_b on a particle of drag γ is stable for c_b / γ < 1; kept at half."""


def adhesion_patch(v, cells, wall_y_m: float, k_b: float, c_b: float, stretch_m: float) -> list:
    """Put cell 0's lowest membrane point --gap-nm above the wall line ``wall_y_m`` (the
    positions of ``cells`` are set) and bond every membrane particle within --bond-reach-um of
    that height to the point of the wall below it: :class:`~tirbc.cell.wall.Bond` s, upstream
    first, of stiffness ``k_b``, damper ``c_b`` and breaking stretch ``stretch_m`` (from
    :func:`bond_constants` and :func:`breaking_stretch`)."""
    s = cells.slices[0]
    pos = cells.positions()
    gap = v["gap_nm"] * NM
    pos += np.array([0.0, wall_y_m + gap - pos[s.membrane][:, 1].min()])
    cells.set_positions(pos)
    ring = pos[s.membrane]
    reach = v["bond_reach_um"] * UM + 1e-3 * gap
    bonded = np.flatnonzero(ring[:, 1] - ring[:, 1].min() < reach) + s.membrane.start
    bonded = bonded[np.argsort(pos[bonded, 0])]  # upstream first
    return [
        Bond(
            particle=int(i),
            anchor_m=(float(pos[i, 0]), wall_y_m),
            rest_length_m=float(pos[i, 1] - wall_y_m),
            break_length_m=float(pos[i, 1] - wall_y_m) + stretch_m,
            stiffness_n_m=k_b,
            damping_n_s_m=c_b,
        )
        for i in bonded
    ]


def check_damper(v, c_b: float, gamma: float) -> None:
    """SceneInputError when the bond's damper ``c_b`` exceeds MAX_DAMPER_OVER_DRAG of the least
    membrane drag ``gamma`` [N s/m]."""
    if c_b > MAX_DAMPER_OVER_DRAG * gamma:
        raise SceneInputError(
            f"--bond-law={v['bond_law']}: the bond's damper {c_b:.3g} N s/m exceeds "
            f"{MAX_DAMPER_OVER_DRAG} of the least membrane drag {gamma:.3g} N s/m, the most "
            "an explicit damper takes; lower --bond-stiffness or --av-membrane"
        )


def bond_constants(v, flow, params) -> tuple[float, float]:
    """(k_b [N/m], c_b [N s/m]) of each bond in the similarity-scaled model, by --bond-law:
    spring, k_b = --bond-stiffness for every cell and no damper; membrane, k_b = --bond-stiffness
    Ks / Ks_ref, the bond a membrane link to the wall (Ks the membrane link's stiffness, Ks_ref
    that of the model's reference membrane: Table 1's row 0, or the red cell's fitted modulus);
    kelvin-voigt, the membrane's k_b and c_b = k_b Av / Ks, a damper of the membrane's own
    relaxation time."""
    k_b = flow.similarity.stiffness(v["bond_stiffness"])
    if v["bond_law"] == "spring":
        return k_b, 0.0
    reference = cell_params(
        {**v, "ks_membrane": REFERENCE_KS_MEMBRANE, "membrane_modulus": None}, flow
    )
    k_b *= params.ks_membrane_paper / reference.ks_membrane_paper
    if v["bond_law"] == "membrane":
        return k_b, 0.0
    return k_b, k_b * params.av_membrane_paper / params.ks_membrane_paper


def breaking_stretch(v, flow, k_b: float) -> float:
    """L_gr - L0 of each bond [m] by --bond-break: length, (--break-nm - --gap-nm); energy, the
    stretch at which the spring holds the energy of a --bond-stiffness bond at that length,
    (--break-nm - --gap-nm) sqrt(k_ref / k_b)."""
    stretch = (v["break_nm"] - v["gap_nm"]) * NM
    if v["bond_break"] == "length":
        return stretch
    return stretch * math.sqrt(flow.similarity.stiffness(v["bond_stiffness"]) / k_b)
