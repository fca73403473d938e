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


def link_forces(positions, links, rest_length, ks, av, rates):
    """Kelvin–Voigt forces on the particles, (n, 2) [N], for given strain rates (m,)."""
    e, _, eps = link_geometry(positions, links, rest_length)
    f = (ks * eps + av * np.asarray(rates, dtype=float))[:, None] * e
    out = np.zeros_like(np.asarray(positions, dtype=float))
    np.add.at(out, links[:, 0], f)
    np.add.at(out, links[:, 1], -f)
    return out


def elastic_energy(positions, links, rest_length, ks) -> float:
    """Σ ½ Ks L0 ε² over the links [J]."""
    _, _, eps = link_geometry(positions, links, rest_length)
    return float(0.5 * np.sum(ks * rest_length * eps**2))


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
    positions (material stiffness only: no prestress term): K and C are (2n, 2n), drag and mass the
    per-coordinate diagonals (2n,)."""
    k = link_matrix(network.positions_m, network.links, network.rest_length_m, network.ks_n)
    c = link_matrix(network.positions_m, network.links, network.rest_length_m, network.av_n_s)
    return k, c, np.repeat(network.drag_n_s_m, 2), np.repeat(network.mass_kg, 2)
