"""Units: SI and paper units at the edges, lattice units inside kernels.

Lattice units (suffix ``_lu``): the node spacing dx, the time step dt and the reference density rho0
are 1. A quantity converts to SI by the powers of (dx, dt, rho) in its dimension:

    length    x_si = x_lu * dx                  [m]
    time      t_si = t_lu * dt                  [s]
    velocity  u_si = u_lu * dx / dt             [m/s]
    viscosity nu_si = nu_lu * dx**2 / dt        [m^2/s]     (kinematic)
    pressure  p_si = p_lu * rho * dx**2 / dt**2 [Pa]        (a pressure *difference*: p_lu = cs^2 d(rho_lu))
    force     F_si = F_lu * rho * dx**4 / dt**2 [N]         (2D lattice, a slab one dx deep)

The D2Q9 BGK viscosity is nu_lu = cs^2 (tau - 1/2) with cs^2 = 1/3 (the seed's eq. 21 omits the 1/2).

Similarity (Stokes flow): the cell's response depends on dimensionless groups only -- a capillary
number (viscous stress over link stiffness) and the cell's relaxation time over the flow time. Scaling
the viscosity, the link stiffness Ks and the link damping Av all down by one factor ``s`` keeps both and
raises only the Reynolds number, by ``s``. :func:`similar_flow` picks dx, dt and ``s`` from a
resolution, a lattice velocity and tau; the result is valid while the scaled Re stays small.

Paper units (suffix ``_paper``): the seed's Ks "[N]" and Av "[N s]" are not SI (a 1e5 N spring against a
1e-11 N drag). :class:`PaperUnits` maps them to SI with one force scale, a calibration constant; both
Ks and Av use it, so the relaxation time Av/Ks is the same in both systems.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

CS2 = 1.0 / 3.0
"""Lattice speed of sound squared, D2Q9 [lu^2/ts^2]."""
CS = math.sqrt(CS2)

MAX_MACH = 0.3
"""Refusal limit on |u|/cs. Beyond it the BGK compressibility error (~Ma^2) is about 10% and the
collision loses stability; tirbc refuses such inputs."""
ACCURATE_MACH = 0.1
"""Mach number below which compressibility errors stay near 1% (the model brief's advice)."""

TAU_MIN = 0.5
"""BGK relaxation time must exceed this (zero viscosity); tau close to it is accurate but fragile."""

PLASMA_NU_M2_S = 1.2e-6
"""Kinematic viscosity of plasma at 37 C [m^2/s] (eta ~ 1.2 mPa s, rho ~ 1025 kg/m^3)."""
PLASMA_RHO_KG_M3 = 1025.0
"""Density of plasma [kg/m^3]."""


def nu_from_tau(tau: float) -> float:
    """Lattice kinematic viscosity of BGK: nu_lu = cs^2 (tau - 1/2)."""
    return CS2 * (tau - 0.5)


def tau_from_nu(nu_lu: float) -> float:
    """BGK relaxation time for a lattice viscosity: tau = nu_lu / cs^2 + 1/2."""
    return nu_lu / CS2 + 0.5


def reynolds(velocity: float, length: float, nu: float) -> float:
    """Re = U L / nu (any consistent units)."""
    return velocity * length / nu


def mach(velocity_lu: float) -> float:
    """Ma = |u_lu| / cs."""
    return abs(velocity_lu) / CS


def check_tau(tau: float, name: str = "tau") -> None:
    """Raise ValueError unless tau > 1/2."""
    if not (tau > TAU_MIN) or not math.isfinite(tau):
        raise ValueError(
            f"{name}={tau!r}: the BGK relaxation time must be > {TAU_MIN} (viscosity cs^2 (tau-1/2) > 0)"
        )


def check_mach(velocity_lu: float, name: str, limit: float = MAX_MACH) -> None:
    """Raise ValueError when a lattice velocity's Mach number exceeds ``limit``."""
    ma = mach(velocity_lu)
    if not math.isfinite(ma) or ma > limit:
        raise ValueError(
            f"{name}={velocity_lu!r} lattice units is Mach {ma:.3g}, above the limit {limit} "
            f"(|u| <= {limit * CS:.4g}); lower the lattice velocity or refine dt"
        )


@dataclass(frozen=True)
class LatticeUnits:
    """Conversion between lattice and SI units.

    Attributes:
        dx_m: node spacing [m].
        dt_s: time step [s].
        rho_kg_m3: density that lattice density 1 stands for [kg/m^3].
    """

    dx_m: float
    dt_s: float
    rho_kg_m3: float = PLASMA_RHO_KG_M3

    def __post_init__(self):
        for name in ("dx_m", "dt_s", "rho_kg_m3"):
            value = getattr(self, name)
            if not (value > 0.0) or not math.isfinite(value):
                raise ValueError(f"{name}={value!r}: must be a finite number > 0")

    @classmethod
    def from_viscosity(
        cls, dx_m: float, tau: float, nu_m2_s: float, rho_kg_m3: float = PLASMA_RHO_KG_M3
    ) -> LatticeUnits:
        """Units where the fluid of viscosity ``nu_m2_s`` runs at relaxation time ``tau``:
        dt = nu_lu dx^2 / nu_si with nu_lu = cs^2 (tau - 1/2)."""
        check_tau(tau)
        if not nu_m2_s > 0:
            raise ValueError(f"nu_m2_s={nu_m2_s!r}: must be > 0")
        return cls(dx_m, nu_from_tau(tau) * dx_m**2 / nu_m2_s, rho_kg_m3)

    @classmethod
    def from_velocity(
        cls,
        dx_m: float,
        velocity_m_s: float,
        velocity_lu: float,
        rho_kg_m3: float = PLASMA_RHO_KG_M3,
    ) -> LatticeUnits:
        """Units where a speed ``velocity_m_s`` is ``velocity_lu`` on the lattice:
        dt = velocity_lu dx / velocity_si."""
        if not velocity_m_s > 0 or not velocity_lu > 0:
            raise ValueError(
                f"velocity_m_s={velocity_m_s!r}, velocity_lu={velocity_lu!r}: both must be > 0"
            )
        return cls(dx_m, velocity_lu * dx_m / velocity_m_s, rho_kg_m3)

    # lattice -> SI
    def length_to_si(self, x_lu):
        return x_lu * self.dx_m

    def time_to_si(self, t_lu):
        return t_lu * self.dt_s

    def velocity_to_si(self, u_lu):
        return u_lu * self.dx_m / self.dt_s

    def viscosity_to_si(self, nu_lu):
        return nu_lu * self.dx_m**2 / self.dt_s

    def pressure_to_si(self, p_lu):
        return p_lu * self.rho_kg_m3 * self.dx_m**2 / self.dt_s**2

    def force_to_si(self, f_lu):
        """Force on a 2D body, taken as a slab one dx deep [N]."""
        return f_lu * self.rho_kg_m3 * self.dx_m**4 / self.dt_s**2

    def force_per_depth_to_si(self, f_lu):
        """Force per unit depth of a 2D body [N/m]."""
        return f_lu * self.rho_kg_m3 * self.dx_m**3 / self.dt_s**2

    def acceleration_to_si(self, a_lu):
        return a_lu * self.dx_m / self.dt_s**2

    # SI -> lattice
    def length_to_lattice(self, x_m):
        return x_m / self.dx_m

    def time_to_lattice(self, t_s):
        return t_s / self.dt_s

    def velocity_to_lattice(self, u_m_s):
        return u_m_s * self.dt_s / self.dx_m

    def viscosity_to_lattice(self, nu_m2_s):
        return nu_m2_s * self.dt_s / self.dx_m**2

    def pressure_to_lattice(self, p_pa):
        return p_pa * self.dt_s**2 / (self.rho_kg_m3 * self.dx_m**2)

    def force_to_lattice(self, f_n):
        return f_n * self.dt_s**2 / (self.rho_kg_m3 * self.dx_m**4)

    def acceleration_to_lattice(self, a_m_s2):
        return a_m_s2 * self.dt_s**2 / self.dx_m

    def tau_for_viscosity(self, nu_m2_s: float) -> float:
        """BGK tau that gives viscosity ``nu_m2_s`` in these units."""
        return tau_from_nu(self.viscosity_to_lattice(nu_m2_s))


@dataclass(frozen=True)
class SimilarityScaling:
    """Dynamic similarity in the Stokes limit.

    The model runs with viscosity nu/s, link stiffness Ks/s and link damping Av/s (``s`` =
    ``factor`` >= 1). Capillary number and the relaxation-time ratio are unchanged; Re is multiplied
    by s. Forces in the model are 1/s of the physical ones; velocities, lengths, times and strains are
    the same.
    """

    factor: float

    def __post_init__(self):
        if not (self.factor > 0) or not math.isfinite(self.factor):
            raise ValueError(f"factor={self.factor!r}: the similarity factor must be > 0")

    def viscosity(self, physical):
        """Model viscosity (kinematic or dynamic) for a physical one."""
        return physical / self.factor

    def stiffness(self, ks_physical):
        return ks_physical / self.factor

    def damping(self, av_physical):
        return av_physical / self.factor

    def force_to_physical(self, f_model):
        return f_model * self.factor

    def reynolds(self, re_physical: float) -> float:
        """Reynolds number the model runs at."""
        return re_physical * self.factor


CAPILLARY_NUMBER_DEFINITION = (
    "Ca = eta U d_p / Ks_membrane: plasma viscosity, drive velocity, the membrane particle's drag "
    "diameter, over the membrane link's force per unit strain (dimensionless)"
)


def capillary_number(
    viscosity_pa_s: float, velocity_m_s: float, stiffness_n: float, length_m: float
) -> float:
    """Ca = eta U L / Ks, dimensionless: the viscous force eta U L on a body of size L [m] over the
    force Ks [N] a link of the network exerts per unit strain. The scenes take L = d_p, the
    membrane particle's drag diameter (the seed's drag is 3 pi eta d_p times the slip velocity).
    Invariant under :class:`SimilarityScaling` (eta and Ks are divided by the same factor)."""
    return viscosity_pa_s * velocity_m_s * length_m / stiffness_n


def relaxation_ratio(
    stiffness: float, damping: float, length_m: float, velocity_m_s: float
) -> float:
    """(Av/Ks) / (L/U): the link relaxation time over the flow time. Invariant under scaling."""
    return (damping / stiffness) / (length_m / velocity_m_s)


@dataclass(frozen=True)
class FlowScaling:
    """A lattice set up for a physical flow by :func:`similar_flow`.

    Attributes:
        units: lattice <-> SI conversion (dx from the resolution, dt from the lattice velocity).
        similarity: the factor by which viscosity, Ks and Av are scaled down.
        tau: BGK relaxation time of the model.
        velocity_lu: the reference velocity on the lattice.
        reynolds_physical: Re of the real flow.
        reynolds_model: Re the model runs at (= s * reynolds_physical).
    """

    units: LatticeUnits
    similarity: SimilarityScaling
    tau: float
    velocity_lu: float
    reynolds_physical: float
    reynolds_model: float


def similar_flow(
    length_m: float,
    velocity_m_s: float,
    nodes_per_length: float,
    velocity_lu: float,
    tau: float,
    nu_m2_s: float = PLASMA_NU_M2_S,
    rho_kg_m3: float = PLASMA_RHO_KG_M3,
    max_reynolds: float | None = None,
) -> FlowScaling:
    """Choose lattice units and a similarity factor for a slow viscous flow.

    dx = length / nodes_per_length; dt = velocity_lu dx / velocity (so the reference speed is
    ``velocity_lu`` on the lattice); the model viscosity nu_lu = cs^2 (tau - 1/2) is then nu/s in SI, so
    s = nu_si / (nu_lu dx^2/dt). When s < 1 the lattice already resolves the real viscosity, and s = 1
    is not reachable at that tau: an error says so.

    Raises:
        ValueError: tau <= 1/2, Mach above :data:`MAX_MACH`, a non-positive size, s < 1, or a model
            Reynolds number above ``max_reynolds``.
    """
    check_tau(tau)
    check_mach(velocity_lu, "velocity_lu")
    for name, value in (
        ("length_m", length_m),
        ("velocity_m_s", velocity_m_s),
        ("nodes_per_length", nodes_per_length),
        ("nu_m2_s", nu_m2_s),
    ):
        if not (value > 0) or not math.isfinite(value):
            raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    dx = length_m / nodes_per_length
    units = LatticeUnits.from_velocity(dx, velocity_m_s, velocity_lu, rho_kg_m3)
    nu_model_si = units.viscosity_to_si(nu_from_tau(tau))
    factor = nu_m2_s / nu_model_si
    if factor < 1.0:
        raise ValueError(
            f"tau={tau}: with {nodes_per_length} nodes per length and velocity_lu={velocity_lu} the "
            f"lattice viscosity is {1 / factor:.3g} times the physical one; lower tau to "
            f"{tau_from_nu(nu_from_tau(tau) * factor):.4g} or below, or raise velocity_lu"
        )
    re_phys = reynolds(velocity_m_s, length_m, nu_m2_s)
    re_model = re_phys * factor
    if max_reynolds is not None and re_model > max_reynolds:
        raise ValueError(
            f"model Reynolds number {re_model:.3g} (similarity factor {factor:.3g}) exceeds "
            f"max_reynolds={max_reynolds}: lower velocity_lu or raise tau or the resolution"
        )
    return FlowScaling(units, SimilarityScaling(factor), tau, velocity_lu, re_phys, re_model)


@dataclass(frozen=True)
class PaperUnits:
    """The seed's scaled force unit.

    The seed gives link stiffness Ks "[N]" and damping Av "[N s]" in its authors' own scaled units.
    ``newton_per_paper_force`` says how many newtons one paper force unit is; it is a calibration
    constant, fitted to one observable. Both Ks and Av convert with it.
    """

    newton_per_paper_force: float

    def __post_init__(self):
        if not (self.newton_per_paper_force > 0) or not math.isfinite(self.newton_per_paper_force):
            raise ValueError(
                f"newton_per_paper_force={self.newton_per_paper_force!r}: must be a finite number > 0"
            )

    def stiffness_to_si(self, ks_paper):
        """Link stiffness: paper units -> N (force per unit strain)."""
        return ks_paper * self.newton_per_paper_force

    def damping_to_si(self, av_paper):
        """Link damping: paper units -> N s (force per unit strain rate)."""
        return av_paper * self.newton_per_paper_force

    def stiffness_to_paper(self, ks_n):
        return ks_n / self.newton_per_paper_force
