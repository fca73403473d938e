"""Tension laws of the membrane ring links: the spring part of a Kelvin–Voigt link as a function
of its strain, F_spring = Ks f(ε). Every law has f(0) = 0 and f'(0) = 1, so Ks is the stiffness
at rest whatever the law, and the stability limits at rest (:mod:`tirbc.cell.stability`) are
those of the linear law.

LINEAR (the seed's eq. 15)
    f(ε) = ε.  Energy per link Ks L0 ε² / 2.
EVANS (the seed's eq. 8, T = (μ/2)(λ² − λ⁻²), with λ = 1 + ε, scaled to f'(0) = 1)
    f(ε) = (λ² − λ⁻²) / 4.  Energy Ks L0 (λ³/3 + 1/λ − 4/3) / 4.
    It stiffens in compression (f → −∞ as λ → 0) but in extension it is slightly softer than
    linear up to λ ≈ 1.9 (f'(ε) = (λ + λ⁻³)/2 has its least value 0.88 at λ = 3^(1/4)).
FENE (finitely extensible, in extension only; linear in compression)
    f(ε) = ε / (1 − (ε/ε_m)²) for ε > 0, f(ε) = ε for ε ≤ 0, with ε_m the largest strain.
    Energy Ks L0 (−ε_m²/2) ln(1 − (ε/ε_m)²) for ε > 0.  f'(ε) = (1 + s²)/(1 − s²)², s = ε/ε_m:
    the link stiffens without bound as it nears ε_m, as the spectrin network of a red cell does
    once stretched towards its contour length (strain-hardening 2D models use such laws, e.g.
    worm-like-chain springs in Ye et al. 2014).

A hardening link is stiffer when stretched, so the cell's explicit step is checked at the
tangent stiffness of the strain :func:`checked_strain` (the stability module scales Ks by
:func:`tangent` there), and a run whose link goes beyond that strain stops with a message.
"""

import enum
import math

import numpy as np
import taichi as ti

FENE_CHECKED_FRACTION = 0.9
"""A FENE link's time step is checked at the tangent stiffness at this fraction of its largest
strain ε_m (50 times its stiffness at rest); a run past that strain stops (the explicit step is
no longer known to be stable)."""

LINEAR_CHECKED_STRAIN = 1.0
"""The linear and Evans laws: the strain at which a ring link counts as torn (a link twice its
rest length; the prestress it carries is then of the order of its material stiffness, beyond the
margin of the stability check)."""


class RingLaw(enum.Enum):
    """Tension law of the membrane ring links (the cytosol links stay linear)."""

    LINEAR = "linear"
    EVANS = "evans"
    FENE = "fene"

    @property
    def code(self) -> int:
        """The integer the kernels branch on."""
        return {RingLaw.LINEAR: 0, RingLaw.EVANS: 1, RingLaw.FENE: 2}[self]


def tension(law: RingLaw, strain, max_strain: float = math.inf) -> np.ndarray:
    """f(ε), the spring force over Ks (dimensionless), of strains ``strain`` (any shape)."""
    eps = np.asarray(strain, dtype=float)
    if law is RingLaw.LINEAR:
        return eps.copy()
    if law is RingLaw.EVANS:
        lam = 1.0 + eps
        return 0.25 * (lam**2 - lam**-2)
    s2 = np.where(eps > 0, (eps / max_strain) ** 2, 0.0)
    return eps / (1.0 - s2)


def tangent(law: RingLaw, strain, max_strain: float = math.inf) -> np.ndarray:
    """f'(ε), the tangent stiffness over Ks."""
    eps = np.asarray(strain, dtype=float)
    if law is RingLaw.LINEAR:
        return np.ones_like(eps)
    if law is RingLaw.EVANS:
        lam = 1.0 + eps
        return 0.5 * (lam + lam**-3)
    s2 = np.where(eps > 0, (eps / max_strain) ** 2, 0.0)
    return (1.0 + s2) / (1.0 - s2) ** 2


def energy(law: RingLaw, strain, max_strain: float = math.inf) -> np.ndarray:
    """∫₀^ε f dε, the spring energy over Ks L0 (dimensionless)."""
    eps = np.asarray(strain, dtype=float)
    if law is RingLaw.LINEAR:
        return 0.5 * eps**2
    if law is RingLaw.EVANS:
        lam = 1.0 + eps
        return 0.25 * (lam**3 / 3.0 + 1.0 / lam - 4.0 / 3.0)
    s2 = np.where(eps > 0, (eps / max_strain) ** 2, 0.0)
    return np.where(eps > 0, -0.5 * max_strain**2 * np.log1p(-s2), 0.5 * eps**2)


def checked_strain(law: RingLaw, max_strain: float = math.inf) -> float:
    """The largest ring-link strain a run may reach: the time step is checked at the tangent
    stiffness there, and a link beyond it stops the run."""
    if law is RingLaw.FENE:
        return FENE_CHECKED_FRACTION * max_strain
    return LINEAR_CHECKED_STRAIN


def stiffening(law: RingLaw, max_strain: float = math.inf) -> float:
    """Tangent over rest stiffness at :func:`checked_strain` (1 for the linear and Evans laws,
    whose tangent stays within 6% of 1 up to strain 1)."""
    if law is not RingLaw.FENE:
        return 1.0
    return float(tangent(law, checked_strain(law, max_strain), max_strain))


def check_law(law, max_strain: float) -> None:
    """ValueError unless ``law`` is a RingLaw and, for FENE, 0 < max_strain <= 2."""
    if not isinstance(law, RingLaw):
        raise ValueError(f"ring_law={law!r}: must be a RingLaw ({[x.value for x in RingLaw]})")
    if law is RingLaw.FENE and not (0.0 < max_strain <= 2.0):
        raise ValueError(
            f"max_strain={max_strain!r}: the FENE law needs a largest strain in (0, 2]"
        )


@ti.func
def law_tension(code: ti.template(), eps, max_strain):
    """f(ε) in a kernel; ``code`` is RingLaw.code (compile-time)."""
    f = eps
    if ti.static(code == 1):
        lam = 1.0 + eps
        f = 0.25 * (lam * lam - 1.0 / (lam * lam))
    elif ti.static(code == 2):
        if eps > 0.0:
            s = eps / max_strain
            f = eps / (1.0 - s * s)
    return f


@ti.func
def kelvin_voigt_force(ks, av, strain, rate):
    """Tension of a Kelvin–Voigt link, F = Ks ε + Av dε/dt (seed eq. 15; ``strain`` is f(ε) for a
    hardening ring link, :mod:`tirbc.cell.laws`); > 0 pulls the ends together."""
    return ks * strain + av * rate


@ti.func
def link_frame(xi, xj, rest_length):
    """Unit vector from particle i to j and the strain (|x_j − x_i| − L0)/L0."""
    d = xj - xi
    length = d.norm()
    return d / length, (length - rest_length) / rest_length
