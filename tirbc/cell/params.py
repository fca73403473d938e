"""Cell parameters (per cell) and dynamics settings (per model): frozen dataclasses, checked when
built.

Link stiffness Ks and damping Av are given in the seed's paper units (suffix ``_paper``; the seed
prints them as "N" and "N s", which they are not, see :class:`tirbc.units.PaperUnits`) and are
converted to SI with one force scale, ``paper_units``. Ks is a force per unit strain and Av a force
per unit strain rate, so the relaxation time tau = Av / Ks is the same in both systems. Everything
else is SI.

The cell model computes in SI (m, s, kg, N); names carry the unit.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from tirbc.cell import red_cell_fit
from tirbc.cell.geometry import EvansFung, particle_spacing
from tirbc.cell.laws import RingLaw, check_law
from tirbc.units import PLASMA_NU_M2_S, PLASMA_RHO_KG_M3, PaperUnits, SimilarityScaling

N_CYTOSOL = 3
"""Cytosol particles per cell (left rim, centre, right rim)."""

RBC_MASS_KG = 27.2e-15
"""Mass of one red cell, 27.2 pg (Phillips et al. 2012, quoted by the seed) [kg]."""

PLASMA_ETA_PA_S = PLASMA_NU_M2_S * PLASMA_RHO_KG_M3
"""Dynamic viscosity of plasma, nu rho [Pa s]."""

MEMBRANE_SHEAR_MODULUS_N_M = 6.0e-6
"""Membrane shear modulus, the low end of the 6-10 µN/m the seed quotes (micropipette data)
[N/m]."""

SEED_KS_MEMBRANE_PAPER = 1.58e6
SEED_AV_MEMBRANE_PAPER = 52.6
SEED_KS_CYTOSOL_PAPER = 2.38e5
SEED_AV_CYTOSOL_PAPER = 11.3
"""The seed's channel calibration (its Table 1, row "0"), paper units."""

SHEAR_MODULUS_FORCE_SCALE = PaperUnits(
    newton_per_paper_force=MEMBRANE_SHEAR_MODULUS_N_M
    * particle_spacing(EvansFung(), 20)
    / SEED_KS_MEMBRANE_PAPER
)
"""Order-of-magnitude force scale, about 3.66e-18 N per paper force unit.

A membrane strip one particle diameter d_p deep (d_p = 0.964 µm, the depth the seed's 3D Stokes
drag on a particle of diameter d_p implies) carries a tension of about mu d_p per unit strain;
setting the seed's calibrated membrane Ks = 1.58e6 equal to mu d_p with mu = 6 µN/m gives this
scale. It is an estimate to start from; a scene fits the scale to one observable (e.g. the
deformation index at one flow rate) and reports the fitted value.
"""

SEED_PRINTED_AREA_MODULUS_N_M = 300e-6
"""300 µN/m, the area expansion modulus the seed prints (after Rawicz et al. 2000 and Evans 1983).
The measured membrane area modulus is about 0.3-0.5 N/m (Evans, Waugh & Melnik 1976), a thousand
times more: the seed's "µN/m" is a misprint, so this number is not a reading of any modulus of
the membrane [N/m]."""

SEED_FORCE_SCALE = PaperUnits(
    newton_per_paper_force=SEED_PRINTED_AREA_MODULUS_N_M
    * particle_spacing(EvansFung(), 20)
    / SEED_KS_MEMBRANE_PAPER
)
"""About 1.83e-16 N per paper force unit: the seed's calibrated membrane Ks = 1.58e6 set equal to
K d_p with the seed's printed K = 300 µN/m, i.e. 50 times :data:`SHEAR_MODULUS_FORCE_SCALE`. The
one scale of the seed's own models (``seed``, ``network``) in every scene: under it the force
that drives a cell at the seed's 1 mm/s does not crush the cells of its impact study flat
(docs/scenes.md gives the reasons for the choice)."""


RBC_BENDING_MODULUS_J = 1.8e-19
"""Bending modulus of the red-cell membrane, about 1.8e-19 J (Evans 1983; the seed prints
"1.8e-9 Nm", a misprint) [J]."""

MEMBRANE_AREA_PENALTY_PA = 1000.0
"""Modulus of the enclosed-area penalty [Pa]: stiff enough that the scenes' pressure differences
(a few Pa) change the area by well under 1% (each scene's ``max_area_change``) and that the
channel's cell survives the start of fast runs (at 300 Pa it tore at 1.8 mm/s, at 1000 Pa it
settled up to 2.2 mm/s); the cell's explicit step limit it sets (18 µs) is met by substeps where
the lattice step is longer (docs/cell_model.md, section 7a)."""


MEMBRANE_FORCE_SCALE = PaperUnits(newton_per_paper_force=2.88e-18)
"""Force scale of the membrane model, 2.88e-18 N per paper force unit: 0.788 times
:data:`SHEAR_MODULUS_FORCE_SCALE`, fitted to the cell lengths Hochmuth et al. (1970) measured in an
8.5 µm tube at cell velocities of 0.3 mm/s and more (``python scripts/calibrate.py --length-curve
../shared/reference/hochmuth1970_capillary_length.csv --tube-um 8.5 --check-tube-um 9.7``, in the
seed's 9.3 µm channel). The fit lies at the softest scale under which the model still covers the
data's top velocity without tearing: the 2D cell is shorter than the 3D one at every velocity, so
the data ask for a softer cell than the model can carry (docs/scenes.md)."""


@dataclass(frozen=True)
class ModelDefaults:
    """What a named cell model sets when a scene does not: force scale, bending, area penalty,
    ring law; for a model in physical units (``physical``), the membrane's modulus and viscosity
    instead of paper-unit Ks and Av and a force scale."""

    name: str
    force_scale: PaperUnits | None
    bending_modulus_j: float
    area_modulus_pa: float
    cytosol: bool
    description: str
    membrane_modulus_n_m: float | None = None
    membrane_viscosity_n_s_m: float | None = None
    ring_law: RingLaw = RingLaw.LINEAR
    max_strain: float = math.inf

    @property
    def physical(self) -> bool:
        """True: the ring's constants are the membrane's modulus [N/m] and surface viscosity
        [N s/m], per unit depth (Ks = modulus d_p, Av = viscosity d_p), not paper units."""
        return self.membrane_modulus_n_m is not None


MODELS = {
    "membrane": ModelDefaults(
        "membrane",
        MEMBRANE_FORCE_SCALE,
        RBC_BENDING_MODULUS_J,
        MEMBRANE_AREA_PENALTY_PA,
        False,
        "the seed's 20-particle membrane ring with its Kelvin-Voigt links, membrane bending and "
        "an enclosed-area penalty for the incompressible interior (no cytosol particles), at the "
        "force scale calibrated on capillary data",
    ),
    "red-cell": ModelDefaults(
        "red-cell",
        None,
        red_cell_fit.FIT["bending_modulus_j"],
        red_cell_fit.FIT["area_modulus_pa"],
        False,
        "a red cell in physical units: the 20-particle membrane ring with a strain-hardening "
        "(FENE) tension law, membrane bending and the enclosed-area penalty (no cytosol "
        "particles), its modulus and viscosity fitted on capillary data",
        membrane_modulus_n_m=red_cell_fit.FIT["membrane_modulus_n_m"],
        membrane_viscosity_n_s_m=red_cell_fit.FIT["membrane_viscosity_n_s_m"],
        ring_law=RingLaw(red_cell_fit.FIT["ring_law"]),
        max_strain=red_cell_fit.FIT["max_strain"],
    ),
    "network": ModelDefaults(
        "network",
        SEED_FORCE_SCALE,
        RBC_BENDING_MODULUS_J,
        MEMBRANE_AREA_PENALTY_PA,
        True,
        "the seed's pure 20 + 3 network at the seed's force scale, with membrane "
        "bending and the enclosed-area penalty added",
    ),
    "seed": ModelDefaults(
        "seed",
        SEED_FORCE_SCALE,
        0.0,
        0.0,
        True,
        "the seed's pure 20 + 3 Kelvin-Voigt network at the seed's force scale",
    ),
}
"""The cell models a scene can run (``--model``)."""


class Integrator(enum.Enum):
    """Time integration of the particles."""

    OVERDAMPED = "overdamped"
    """Massless particles: each step solves the force balance (drag + links + external = 0) for
    the velocities, the link dampers taken at those velocities, then moves the particles
    (explicit Euler)."""
    INERTIAL = "inertial"
    """Particles with mass: symplectic Euler, link forces explicit, Stokes drag implicit."""


class StrainRate(enum.Enum):
    """How the strain rate in the damper term Av dε/dt is computed."""

    EXACT = "exact"
    """dε/dt = ê·(v_j − v_i) / L0, from the particle velocities."""
    FINITE_DIFFERENCE = "finite_difference"
    """dε/dt = (ε_n − ε_{n−1}) / dt with the strain stored at the previous step (seed eq. 16)."""


def _check_positive(obj, names, allow_zero=False):
    for name in names:
        value = getattr(obj, name)
        ok = value >= 0 if allow_zero else value > 0
        if isinstance(value, bool) or not ok or not math.isfinite(value):
            limit = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name}={value!r}: must be a finite number {limit}")


@dataclass(frozen=True)
class CellParams:
    """One red cell.

    Attributes:
        shape: the Evans–Fung rest contour.
        n_membrane: membrane particles, evenly spaced in arc length (the seed: 20).
        ks_membrane_paper, av_membrane_paper: Ks, Av of the membrane ring links [paper units].
        ks_cytosol_paper, av_cytosol_paper: Ks, Av of the cytosol–membrane and cytosol–cytosol links
            [paper units].
        paper_units: force scale from paper units to newtons (Ks_si = Ks_paper * scale [N],
            Av_si = Av_paper * scale [N s]).
        viscosity_pa_s: dynamic viscosity eta of the surrounding fluid in the Stokes drag
            3 pi eta d_p (u − v) on each membrane particle [Pa s].
        cell_mass_kg: mass of the cell, shared evenly by all its particles (inertial integrator)
            [kg].
        drag_sample_offset: where the fluid velocity for the drag is sampled, as a distance along
            the outward membrane normal in units of d_p (0: at the particle).
        bending_modulus_j: bending modulus kappa of the membrane [J] (red cell: about 1.8e-19,
            Evans 1983); 0: no bending energy (the seed's network). Mapped onto the ring per unit
            depth d_p: vertex i stores kappa d_p / l_i (l_i: the mean rest length of its two ring
            links) times the square of its turning-angle change (docs/cell_model.md).
        area_modulus_pa: modulus K of the enclosed-area penalty [Pa], standing for the
            incompressible cytosol; energy d_p K (A - A0)^2 / (2 A0), so a pressure difference p
            across the membrane changes the area by p / K. 0: no penalty (the seed's network).
        cytosol: True: the seed's 3 cytosol particles and their links (the cytosol Ks, Av); False:
            the membrane ring alone (its interior then needs the area penalty).
        ring_law: tension law of the membrane ring links (:mod:`tirbc.cell.laws`; the seed's:
            LINEAR).
        max_strain: the FENE law's largest strain ε_m (ignored by the other laws).
    """

    shape: EvansFung = EvansFung()
    n_membrane: int = 20
    ks_membrane_paper: float = SEED_KS_MEMBRANE_PAPER
    av_membrane_paper: float = SEED_AV_MEMBRANE_PAPER
    ks_cytosol_paper: float = SEED_KS_CYTOSOL_PAPER
    av_cytosol_paper: float = SEED_AV_CYTOSOL_PAPER
    paper_units: PaperUnits = SHEAR_MODULUS_FORCE_SCALE
    viscosity_pa_s: float = PLASMA_ETA_PA_S
    cell_mass_kg: float = RBC_MASS_KG
    drag_sample_offset: float = 1.0
    bending_modulus_j: float = 0.0
    area_modulus_pa: float = 0.0
    cytosol: bool = True
    ring_law: RingLaw = RingLaw.LINEAR
    max_strain: float = math.inf

    def __post_init__(self):
        check_law(self.ring_law, self.max_strain)
        n = self.n_membrane
        if not isinstance(n, int) or isinstance(n, bool) or n < 8:
            raise ValueError(f"n_membrane={n!r}: must be an integer >= 8 (limit 8)")
        _check_positive(self, ("ks_membrane_paper", "ks_cytosol_paper", "cell_mass_kg"))
        _check_positive(
            self,
            (
                "av_membrane_paper",
                "av_cytosol_paper",
                "viscosity_pa_s",
                "drag_sample_offset",
                "bending_modulus_j",
                "area_modulus_pa",
            ),
            allow_zero=True,
        )
        if not isinstance(self.cytosol, bool):
            raise ValueError(f"cytosol={self.cytosol!r}: must be True or False")
        if not self.cytosol and self.area_modulus_pa <= 0:
            raise ValueError(
                "cytosol=False with area_modulus_pa=0: a ring without cytosol links or an area "
                "penalty has nothing holding its interior (give area_modulus_pa > 0)"
            )
        if not isinstance(self.paper_units, PaperUnits):
            raise ValueError(f"paper_units={self.paper_units!r}: must be a tirbc.units.PaperUnits")

    # --- SI values -----------------------------------------------------------------------
    @property
    def ks_membrane_n(self) -> float:
        return self.paper_units.stiffness_to_si(self.ks_membrane_paper)

    @property
    def av_membrane_n_s(self) -> float:
        return self.paper_units.damping_to_si(self.av_membrane_paper)

    @property
    def ks_cytosol_n(self) -> float:
        return self.paper_units.stiffness_to_si(self.ks_cytosol_paper)

    @property
    def av_cytosol_n_s(self) -> float:
        return self.paper_units.damping_to_si(self.av_cytosol_paper)

    @property
    def tau_membrane_s(self) -> float:
        """Relaxation time Av/Ks of a membrane link [s]."""
        return self.av_membrane_paper / self.ks_membrane_paper

    @property
    def tau_cytosol_s(self) -> float:
        return self.av_cytosol_paper / self.ks_cytosol_paper

    @property
    def n_particles(self) -> int:
        return self.n_membrane + (N_CYTOSOL if self.cytosol else 0)

    @property
    def particle_diameter_m(self) -> float:
        """d_p = contour length / n_membrane (the seed's drag diameter) [m]."""
        return particle_spacing(self.shape, self.n_membrane)

    @property
    def drag_coefficient_n_s_m(self) -> float:
        """gamma = 3 pi eta d_p, the Stokes drag per unit slip velocity of a membrane particle
        [N s/m]."""
        return 3.0 * math.pi * self.viscosity_pa_s * self.particle_diameter_m

    @property
    def particle_mass_kg(self) -> float:
        return self.cell_mass_kg / self.n_particles

    @property
    def depth_m(self) -> float:
        """Depth of the 2D cell that turns the 3D bending and area moduli into ring terms: d_p, the
        depth the seed's drag (and :data:`SHEAR_MODULUS_FORCE_SCALE`) implies [m]."""
        return self.particle_diameter_m


def scaled_for_similarity(params: CellParams, similarity: SimilarityScaling) -> CellParams:
    """The same cell in a model scaled by :class:`tirbc.units.SimilarityScaling`: viscosity, Ks,
    Av, the bending and the area modulus divided by the factor s (every elastic force scales as
    1/s). The paper-unit numbers stay as given; the force scale carries the 1/s, so a reader still
    sees the seed's Ks and Av. Mass is unchanged (inertia is negligible in the Stokes limit the
    scaling assumes)."""
    scale = params.paper_units.newton_per_paper_force
    return replace(
        params,
        viscosity_pa_s=similarity.viscosity(params.viscosity_pa_s),
        paper_units=PaperUnits(newton_per_paper_force=similarity.stiffness(scale)),
        bending_modulus_j=similarity.stiffness(params.bending_modulus_j),
        area_modulus_pa=similarity.stiffness(params.area_modulus_pa),
    )


@dataclass(frozen=True)
class Dynamics:
    """How a :class:`tirbc.cell.model.CellModel` steps.

    Attributes:
        dt_s: time step [s]; checked against the integrator's stability limit when a model is built.
        integrator: OVERDAMPED or INERTIAL.
        strain_rate: EXACT or FINITE_DIFFERENCE (inertial only, see below).

    The overdamped integrator solves for the velocities with the dampers taken at those velocities.
    The seed's forward difference (ε(t+dt) − ε(t))/dt, with ε(t+dt) linearised in the step's
    displacement dt·v, is that same rate, so the two kinds coincide there; a lagged difference would
    leave the drag-free cytosol particles without an equation for their velocity. Only EXACT is
    therefore accepted with OVERDAMPED.
    """

    dt_s: float
    integrator: Integrator = Integrator.OVERDAMPED
    strain_rate: StrainRate = StrainRate.EXACT

    def __post_init__(self):
        _check_positive(self, ("dt_s",))
        if not isinstance(self.integrator, Integrator):
            raise ValueError(f"integrator={self.integrator!r}: must be an Integrator")
        if not isinstance(self.strain_rate, StrainRate):
            raise ValueError(f"strain_rate={self.strain_rate!r}: must be a StrainRate")
        if (
            self.integrator is Integrator.OVERDAMPED
            and self.strain_rate is StrainRate.FINITE_DIFFERENCE
        ):
            raise ValueError(
                "strain_rate=FINITE_DIFFERENCE with integrator=OVERDAMPED: the overdamped step "
                "takes the damper at the solved velocities (the seed's forward difference "
                "linearised in the step); a lagged difference leaves the drag-free cytosol "
                "particles without an equation for their velocity. Use StrainRate.EXACT, or "
                "Integrator.INERTIAL"
            )
