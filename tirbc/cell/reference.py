"""Plain numpy versions of the link mechanics: the reference the Taichi kernels are tested against,
and the linearised matrices the stability analysis uses. SI units.

A link i—j with rest length L0, stiffness Ks and damping Av has

    ê = (x_j − x_i) / |x_j − x_i|,   ε = (|x_j − x_i| − L0) / L0,
    F = Ks ε + Av dε/dt   (seed eq. 15),   force +F ê on i and −F ê on j (a stretched link pulls
    its ends together),

with dε/dt = ê·(v_j − v_i)/L0 (exact) or (ε − ε_prev)/dt (seed eq. 16, lagged). Its elastic
energy is ½ Ks L0 ε² (F = dU/dL with dL = L0 dε).
"""

from __future__ import annotations

import numpy as np

from tirbc.cell.geometry import polygon_area
from tirbc.cell.laws import RingLaw, energy, tension


def link_geometry(positions, links, rest_length):
    """Unit vectors ê (m, 2), lengths L (m,) and strains ε (m,) of the links."""
    x = np.asarray(positions, dtype=float)
    d = x[links[:, 1]] - x[links[:, 0]]
    length = np.linalg.norm(d, axis=1)
    return d / length[:, None], length, (length - rest_length) / rest_length


def strain_rates(positions, velocities, links, rest_length):
    """Exact strain rates ê·(v_j − v_i)/L0, (m,) [1/s]."""
    e, _, _ = link_geometry(positions, links, rest_length)
    v = np.asarray(velocities, dtype=float)
    return np.einsum("md,md->m", e, v[links[:, 1]] - v[links[:, 0]]) / rest_length


def link_forces(
    positions, links, rest_length, ks, av, rates, ring=None, law=RingLaw.LINEAR,
    max_strain=np.inf,
):  # fmt: skip
    """Kelvin–Voigt forces on the particles, (n, 2) [N], for given strain rates (m,); the links
    flagged in ``ring`` (m,) bool follow ``law`` (:mod:`tirbc.cell.laws`), the others are
    linear."""
    e, _, eps = link_geometry(positions, links, rest_length)
    spring = eps if ring is None else np.where(ring, tension(law, eps, max_strain), eps)
    f = (ks * spring + av * np.asarray(rates, dtype=float))[:, None] * e
    out = np.zeros_like(np.asarray(positions, dtype=float))
    np.add.at(out, links[:, 0], f)
    np.add.at(out, links[:, 1], -f)
    return out


def elastic_energy(
    positions, links, rest_length, ks, ring=None, law=RingLaw.LINEAR, max_strain=np.inf
) -> float:
    """Σ Ks L0 ∫₀^ε f dε over the links [J]: ½ Ks L0 ε² for linear links; the links flagged in
    ``ring`` follow ``law``."""
    _, _, eps = link_geometry(positions, links, rest_length)
    per_link = 0.5 * eps**2 if ring is None else np.where(
        ring, energy(law, eps, max_strain), 0.5 * eps**2
    )  # fmt: skip
    return float(np.sum(ks * rest_length * per_link))


def link_matrix(positions, links, rest_length, coefficient):
    """Σ_links (c/L0) ê êᵀ assembled as a Laplacian, (2n, 2n).

    With c = Ks it is the material stiffness matrix K (restoring force −K δx for small displacements
    from an unstrained state); with c = Av it is the damping matrix C (damper forces −C v).
    Coordinates are interleaved: row 2i is x of particle i, 2i+1 its y.
    """
    x = np.asarray(positions, dtype=float)
    n = len(x)
    e, _, _ = link_geometry(x, links, rest_length)
    w = np.asarray(coefficient, dtype=float) / rest_length
    mat = np.zeros((2 * n, 2 * n))
    for (i, j), ek, wk in zip(links, e, w, strict=True):
        block = wk * np.outer(ek, ek)
        si, sj = slice(2 * i, 2 * i + 2), slice(2 * j, 2 * j + 2)
        mat[si, si] += block
        mat[sj, sj] += block
        mat[si, sj] -= block
        mat[sj, si] -= block
    return mat


def network_matrices(network):
    """(K, C, drag, mass) of a :class:`tirbc.cell.network.Network` linearised at its initial
    positions (material stiffness only: no prestress term): K (links, bending and area terms) and
    C are (2n, 2n), drag and mass the per-coordinate diagonals (2n,)."""
    k = link_matrix(network.positions_m, network.links, network.rest_length_m, network.ks_n)
    k += shape_stiffness(network)
    c = link_matrix(network.positions_m, network.links, network.rest_length_m, network.av_n_s)
    return k, c, np.repeat(network.drag_n_s_m, 2), np.repeat(network.mass_kg, 2)


# --- shape terms of the membrane ring: bending and the enclosed-area penalty ------------------
#
# The ring x_0 .. x_{n-1} runs counter-clockwise. At vertex i, a = x_i − x_{i−1} and
# b = x_{i+1} − x_i; the turning angle θ_i = atan2(a × b, a · b) (> 0 where the ring is convex; the
# angles of a simple ring sum to 2π). The bending energy is Σ ½ k_i (θ_i − θ0_i)², the area energy
# ½ k_A (A − A0)² with A the polygon area (shoelace formula).


def _perp(v):
    """v rotated by +90°: (−v_y, v_x), for (..., 2) arrays."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


def _ring_edges(ring):
    x = np.asarray(ring, dtype=float)
    return x - np.roll(x, 1, axis=0), np.roll(x, -1, axis=0) - x


def wrap_angle(angle):
    """Angles mapped into [−π, π)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def turning_angles(ring) -> np.ndarray:
    """(n,) turning angle θ_i at each vertex of the ring (n, 2) [rad]."""
    a, b = _ring_edges(ring)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return np.arctan2(cross, np.einsum("nd,nd->n", a, b))


def angle_jacobian(ring) -> np.ndarray:
    """dθ_i/dx_j as an (n, 2n) matrix (coordinates interleaved as in :func:`link_matrix`).

    With perp(v) = (−v_y, v_x): dθ_i/dx_{i−1} = perp(a)/|a|², dθ_i/dx_{i+1} = perp(b)/|b|²,
    dθ_i/dx_i = −(both).
    """
    a, b = _ring_edges(ring)
    pa = _perp(a) / np.einsum("nd,nd->n", a, a)[:, None]
    pb = _perp(b) / np.einsum("nd,nd->n", b, b)[:, None]
    n = len(a)
    jac = np.zeros((n, n, 2))
    idx = np.arange(n)
    jac[idx, (idx - 1) % n] += pa
    jac[idx, idx] -= pa + pb
    jac[idx, (idx + 1) % n] += pb
    return jac.reshape(n, 2 * n)


def bending_energy(ring, stiffness_j, rest_angle_rad) -> float:
    """Σ ½ k_i (θ_i − θ0_i)² [J]; k_i (n,) [J per rad²]."""
    d = wrap_angle(turning_angles(ring) - rest_angle_rad)
    return float(0.5 * np.sum(np.asarray(stiffness_j) * d**2))


def bending_forces(ring, stiffness_j, rest_angle_rad) -> np.ndarray:
    """(n, 2) forces −∂E_bend/∂x on the ring's particles [N]."""
    d = wrap_angle(turning_angles(ring) - rest_angle_rad)
    g = -np.asarray(stiffness_j) * d
    return (g @ angle_jacobian(ring)).reshape(-1, 2)


def area_gradient(ring) -> np.ndarray:
    """(n, 2) dA/dx_i = ½ (y_{i+1} − y_{i−1}, x_{i−1} − x_{i+1}) [m]."""
    x = np.asarray(ring, dtype=float)
    d = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    return 0.5 * np.stack([d[:, 1], -d[:, 0]], axis=1)


def area_energy(ring, stiffness_n_m3: float, rest_area_m2: float) -> float:
    """½ k_A (A − A0)² [J]."""
    return 0.5 * stiffness_n_m3 * (polygon_area(ring) - rest_area_m2) ** 2


def area_forces(ring, stiffness_n_m3: float, rest_area_m2: float) -> np.ndarray:
    """(n, 2) forces −k_A (A − A0) dA/dx on the ring's particles [N]."""
    return -stiffness_n_m3 * (polygon_area(ring) - rest_area_m2) * area_gradient(ring)


def pressure_gradient_forces(ring, gradient_pa_m: float, depth_m: float, direction) -> np.ndarray:
    """Forces (n, 2) [N] of the linear pressure p(x) = −G ĝ·(x − c) on a closed ring (n, 2)
    [m], counter-clockwise, c its area centroid, per depth ``depth_m``: the exact gradient
    F_i = G d ∂(ĝ·M)/∂x_i of the polygon's first moment M = ∫∫ (x − c) dA about c held fixed,

        ∂(ĝ·M)/∂x_i = [ĝ (c_i + c_{i−1}) + ĝ·(r_i + r_{i+1}) ⊥r_{i+1}
                       − ĝ·(r_{i−1} + r_i) ⊥r_{i−1}] / 6,

    r_i = x_i − c, c_i = r_i × r_{i+1}, ⊥(a, b) = (b, −a). They sum to G d A ĝ exactly, with no
    torque about c (M about c vanishes, so a rotation about c does no work)."""
    x = np.asarray(ring, dtype=float)
    g = np.asarray(direction, dtype=float)
    g = g / np.linalg.norm(g)
    rel = x - x[0]  # the centroid from coordinates near the ring (round-off)
    nxt = np.roll(rel, -1, axis=0)
    cross = rel[:, 0] * nxt[:, 1] - rel[:, 1] * nxt[:, 0]
    area = 0.5 * cross.sum()
    centre = ((rel + nxt) * cross[:, None]).sum(axis=0) / (6.0 * area)
    r = rel - centre
    r_next, r_prev = np.roll(r, -1, axis=0), np.roll(r, 1, axis=0)
    c_here = r[:, 0] * r_next[:, 1] - r[:, 1] * r_next[:, 0]
    c_prev = np.roll(c_here, 1)
    grad = (
        g[None, :] * (c_here + c_prev)[:, None]
        - ((r + r_next) @ g)[:, None] * _perp(r_next)
        + ((r_prev + r) @ g)[:, None] * _perp(r_prev)
    ) / 6.0  # _perp is +90°, the opposite of ⊥
    return gradient_pa_m * depth_m * grad


def shape_stiffness(network) -> np.ndarray:
    """Stiffness (2n, 2n) of the bending and area terms of a network at its initial positions: the
    Gauss–Newton part Jᵀ diag(k) J + k_A ∇A ∇Aᵀ, exact where the ring is at its rest angles and
    area (the network's rest shape, however placed)."""
    n, nm = network.n_particles, network.n_membrane
    mat = np.zeros((2 * n, 2 * n))
    if nm == 0:
        return mat
    ring = network.positions_m[:nm]
    jac = angle_jacobian(ring)
    ring_block = jac.T @ (network.bending_stiffness_j[:, None] * jac)
    g = area_gradient(ring).reshape(-1)
    ring_block += network.area_stiffness_n_m3 * np.outer(g, g)
    mat[: 2 * nm, : 2 * nm] = ring_block
    return mat


def contact_pairs(
    positions, ring_next, cell_of, membrane, range_m, period_m=(None, None), own=False
):
    """Every (particle, segment) pair of different cells closer than ``range_m``, by brute force:
    a list of (i, j, t, r) with i the particle, j the segment's first particle (the segment runs
    to ``ring_next[j]``), t the nearest point's fraction along it and r (2,) the vector from that
    point to particle i [m]. ``period_m``: the period along x and y (None: not periodic).
    ``own``: the pairs of a particle and a segment of its own cell's ring that does not end at
    it instead (the self-repulsion's)."""
    x = np.asarray(positions, dtype=float)
    members = np.flatnonzero(np.asarray(membrane, dtype=bool))
    out = []
    for i in members:
        for j in members:
            if own:
                if cell_of[i] != cell_of[j] or i in (j, ring_next[j]):
                    continue
            elif cell_of[i] == cell_of[j]:
                continue
            a, e = x[j], x[ring_next[j]] - x[j]
            d = x[i] - a
            for axis, period in enumerate(period_m):
                if period is not None:
                    d[axis] -= period * np.round(d[axis] / period)
            t = float(np.clip(d @ e / (e @ e), 0.0, 1.0))
            r = d - t * e
            if np.linalg.norm(r) < range_m:
                out.append((int(i), int(j), t, r))
    return out


def contact_energy(
    positions, ring_next, cell_of, membrane, range_m, stiffness_n_m, period_m=(None, None)
):
    """Σ ½ k (R − d)² over the pairs of :func:`contact_pairs` [J]."""
    pairs = contact_pairs(positions, ring_next, cell_of, membrane, range_m, period_m)
    return sum(0.5 * stiffness_n_m * (range_m - np.linalg.norm(r)) ** 2 for *_, r in pairs)


def contact_forces(
    positions,
    ring_next,
    cell_of,
    membrane,
    range_m,
    stiffness_n_m,
    period_m=(None, None),
    self_range_m=0.0,
):
    """(n, 2) forces of the repulsion between cells [N]: k (R − d) r̂ on the particle, minus that
    on the segment's ends with weights 1 − t and t; with ``self_range_m`` > 0 also between each
    particle and its own ring's segments that do not end at it, at that range."""
    f = np.zeros_like(np.asarray(positions, dtype=float))
    for reach, own in ((range_m, False), (self_range_m, True)):
        if reach <= 0.0:
            continue
        for i, j, t, r in contact_pairs(
            positions, ring_next, cell_of, membrane, reach, period_m, own
        ):
            d = np.linalg.norm(r)
            push = stiffness_n_m * (reach - d) * r / d
            f[i] += push
            f[j] -= (1.0 - t) * push
            f[ring_next[j]] -= t * push
    return f
