"""D2Q9 tables and the equilibrium, in numpy and in the Taichi kernel function."""

import numpy as np
import pytest
import taichi as ti

from tirbc.fluid.kernels import feq
from tirbc.lattice import OPP, E, Q, W, equilibrium, moments
from tirbc.units import CS2


def test_weights_sum_to_one_and_are_isotropic():
    assert W.sum() == pytest.approx(1.0, abs=1e-15)
    # second moment: sum w e_a e_b = cs^2 delta_ab; odd moments vanish
    m2 = np.einsum("q,qa,qb->ab", W, E, E)
    np.testing.assert_allclose(m2, CS2 * np.eye(2), atol=1e-15)
    np.testing.assert_allclose(np.einsum("q,qa->a", W, E), 0.0, atol=1e-15)
    # fourth moment of a lattice that recovers Navier-Stokes: cs^4 (d_ab d_cd + d_ac d_bd + d_ad d_bc)
    m4 = np.einsum("q,qa,qb,qc,qd->abcd", W, E, E, E, E)
    d = np.eye(2)
    iso = CS2**2 * (
        np.einsum("ab,cd->abcd", d, d)
        + np.einsum("ac,bd->abcd", d, d)
        + np.einsum("ad,bc->abcd", d, d)
    )
    np.testing.assert_allclose(m4, iso, atol=1e-15)


def test_opposite_is_derived_and_an_involution():
    assert len(OPP) == Q
    np.testing.assert_array_equal(E[OPP], -E)
    np.testing.assert_array_equal(OPP[OPP], np.arange(Q))


@pytest.mark.parametrize("u", [(0.0, 0.0), (0.05, -0.02), (-0.1, 0.08)])
def test_equilibrium_moments(u):
    rho = 1.07
    f = equilibrium(np.array(rho), np.array(u))
    r, v = moments(f)
    assert r == pytest.approx(rho, rel=1e-14)
    np.testing.assert_allclose(v, u, atol=1e-15)
    flux = np.einsum("qa,qb,q->ab", E, E, f)
    np.testing.assert_allclose(flux, rho * (CS2 * np.eye(2) + np.outer(u, u)), atol=1e-14)


def test_taichi_equilibrium_matches_numpy():
    out = ti.Vector.field(9, ti.f64, shape=4)
    cases = np.array([[1.0, 0.0, 0.0], [1.1, 0.05, -0.02], [0.9, -0.1, 0.08], [1.0, 0.2, 0.1]])
    inp = ti.Vector.field(3, ti.f64, shape=4)
    inp.from_numpy(cases)

    @ti.kernel
    def fill():
        for k in range(4):
            out[k] = feq(inp[k][0], inp[k][1], inp[k][2])

    fill()
    got = out.to_numpy()
    for k, (rho, ux, uy) in enumerate(cases):
        np.testing.assert_allclose(
            got[k], equilibrium(np.array(rho), np.array([ux, uy])), rtol=1e-6
        )
