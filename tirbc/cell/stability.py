"""Time-step limits of the two integrators, from the network's linearised equations of motion.

Both integrators are linear maps z_{n+1} = A(dt) z_n for small displacements from the rest shape in
still fluid. With K the stiffness matrix, C the damping matrix (see
:func:`tirbc.cell.reference.link_matrix`), Γ the drag and M the mass (diagonal):

Overdamped (velocities from (Γ + C) v = −K x, then x += dt v):
    x_{n+1} = (I − dt (Γ + C)⁺ K) x_n, stable for dt < 2 / λ_max((Γ + C)⁺ K).
    Because K and C are sums over the same links of Ks/L0 ê êᵀ and Av/L0 ê êᵀ, the Rayleigh quotient
    gives λ_max ≤ max_link Ks/Av, so dt_max ≥ 2 τ_min with τ = Av/Ks: the implicit dampers alone
    make any step up to twice the shortest link relaxation time stable; drag raises the limit
    further (λ_max ≤ λ_max(K)/γ when every particle has drag γ).

Inertial (symplectic Euler, link forces explicit, drag implicit):
    v_{n+1} = S (v_n + dt M⁻¹ (−K x_n − C v_n)),  S = (I + dt M⁻¹ Γ)⁻¹,  x_{n+1} = x_n + dt v_{n+1}.
    For one mode with ω² = k/m, damping rate β = c/m and drag rate δ = γ/m, the Jury conditions of
    this 2×2 map give dt² ω² + 2 dt (β − δ) < 4 (and dt (β − δ) < 2), i.e. without drag
    dt < (sqrt(β² + 4 ω²) − β) / ω²: the explicit damper lowers the undamped limit 2/ω. For the
    network the modes of K, C and Γ differ, so the limit is found as the largest dt whose map has
    spectral radius <= 1 (bisection on the exact eigenvalues).

The limits hold at the rest shape. A strongly strained cell adds geometric stiffness of order
Ks ε / L per link, a fraction ε of the material one; leave that much margin. A hardening ring
law (:mod:`tirbc.cell.laws`) is checked at its tangent stiffness at the strain up to which a run
may go (:func:`tirbc.cell.laws.stiffening`), not at rest.
"""

from __future__ import annotations

import numpy as np

from tirbc.cell import laws
from tirbc.cell.params import Dynamics, Integrator
from tirbc.cell.reference import network_matrices

SPECTRAL_TOLERANCE = 1e-7
"""Spectral radius allowed above 1: neutral rigid-body modes give eigenvalues 1 that round-off (a
defective eigenvalue moves by ~sqrt(machine epsilon)) can push just above it."""

_BISECTION_STEPS = 60


def overdamped_limit(network) -> float:
    """Largest stable dt of the overdamped integrator, 2 / λ_max((Γ + C)⁺ K) [s]."""
    k, c, drag, _ = network_matrices(network)
    lam = np.linalg.eigvals(np.linalg.pinv(np.diag(drag) + c) @ k).real.max()
    return float("inf") if lam <= 0 else 2.0 / lam


def inertial_step_matrix(network, dt_s: float) -> np.ndarray:
    """Linearised inertial step acting on (x, dt·v) (the dt·v scaling keeps the matrix balanced),
    (4n, 4n)."""
    k, c, drag, mass = network_matrices(network)
    n2 = len(mass)
    s = 1.0 / (1.0 + dt_s * drag / mass)
    # w = dt v:  w' = S (w − dt² M⁻¹ K x − dt M⁻¹ C w);  x' = x + w'
    wx = -(s * dt_s**2 / mass)[:, None] * k
    ww = s[:, None] * (np.eye(n2) - (dt_s / mass)[:, None] * c)
    return np.block([[np.eye(n2) + wx, ww], [wx, ww]])


def inertial_radius(network, dt_s: float) -> float:
    """Spectral radius of the linearised inertial step."""
    return float(np.abs(np.linalg.eigvals(inertial_step_matrix(network, dt_s))).max())


def inertial_estimate(network) -> float:
    """Single-mode estimate (sqrt(β² + 4ω²) − β)/ω² with ω² = λ_max(M⁻¹K), β = λ_max(M⁻¹C) and no
    drag [s]: the starting bracket of the exact search, and a closed form to compare with."""
    k, c, _, mass = network_matrices(network)
    w2 = np.linalg.eigvalsh(k / np.sqrt(np.outer(mass, mass))).max()
    beta = np.linalg.eigvalsh(c / np.sqrt(np.outer(mass, mass))).max()
    if w2 <= 0:  # no springs: the explicit damper alone, dt beta < 2
        return float("inf") if beta <= 0 else 2.0 / beta
    return float((np.sqrt(beta**2 + 4.0 * w2) - beta) / w2)


def inertial_limit(network) -> float:
    """Largest dt with spectral radius of the inertial step <= 1 + SPECTRAL_TOLERANCE [s]."""

    def stable(dt):
        return inertial_radius(network, dt) <= 1.0 + SPECTRAL_TOLERANCE

    lo, hi = 0.0, inertial_estimate(network)
    if not np.isfinite(hi):
        return hi
    for _ in range(_BISECTION_STEPS):  # bracket the limit
        if not stable(hi):
            break
        lo, hi = hi, 2.0 * hi
    else:
        return float("inf")
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


class _Stiffened:
    """A network as the analysis reads it, with other link stiffnesses ``ks_n`` (m,) [N]: a view,
    not a new network (no copy of the rest, no second validation)."""

    def __init__(self, network, ks_n: np.ndarray):
        self._network, self.ks_n = network, ks_n

    def __getattr__(self, name):
        return getattr(self._network, name)


def at_checked_strain(network):
    """``network`` with each ring link's Ks raised to its law's tangent stiffness at the
    strain the run may reach (:func:`tirbc.cell.laws.stiffening`; the network itself when 1),
    as a read-only view for the analysis."""
    factor = laws.stiffening(network.ring_law, network.max_strain)
    if factor == 1.0:
        return network
    return _Stiffened(network, np.where(network.ring_links, factor, 1.0) * network.ks_n)


def stability_limit(network, integrator: Integrator) -> float:
    """Largest stable time step of ``integrator`` for ``network`` at its rest shape, its ring
    links at their checked tangent stiffness [s]."""
    network = at_checked_strain(network)
    if integrator is Integrator.OVERDAMPED:
        return overdamped_limit(network)
    return inertial_limit(network)


def _is_stable(network, dynamics: Dynamics) -> bool:
    network = at_checked_strain(network)
    if dynamics.integrator is Integrator.OVERDAMPED:
        return dynamics.dt_s <= overdamped_limit(network)
    return inertial_radius(network, dynamics.dt_s) <= 1.0 + SPECTRAL_TOLERANCE


def check_time_step(networks, dynamics: Dynamics) -> None:
    """Raise ValueError if ``dynamics.dt_s`` is beyond the stability limit of any network.

    Networks with equal mechanics (same links, rest lengths, Ks, Av, drag, mass) are checked once.
    """
    seen = set()
    for index, net in enumerate(networks):
        key = _mechanics_key(net)
        if key in seen:
            continue
        seen.add(key)
        if _is_stable(net, dynamics):
            continue
        limit = stability_limit(net, dynamics.integrator)
        if dynamics.integrator is Integrator.OVERDAMPED:
            why = (
                "explicit Euler on the positions with velocities from (drag + dampers) v = "
                "-K x; limit 2/lambda_max((Gamma + C)^+ K), at least twice the shortest link "
                "relaxation time Av/Ks"
            )
        else:
            why = (
                "symplectic Euler with explicit link forces; limit from the spectral radius of the "
                "linearised step, set by the stiffest link modes and their dampers over the "
                "particle mass"
            )
        raise ValueError(
            f"dt_s={dynamics.dt_s:.6g} s exceeds the stability limit {limit:.6g} s of the "
            f"{dynamics.integrator.value} integrator for body {index} ({why}); choose dt_s below "
            f"{limit:.6g} s"
        )


def _mechanics_key(net) -> tuple:
    return (
        net.links.tobytes(),
        net.rest_length_m.tobytes(),
        net.ks_n.tobytes(),
        net.av_n_s.tobytes(),
        net.drag_n_s_m.tobytes(),
        net.mass_kg.tobytes(),
        net.bending_stiffness_j.tobytes(),
        net.area_stiffness_n_m3,
        net.ring_law,
        float(net.max_strain),
    )
