"""Element terms (docs/model.md (1)-(7)): rigid-body motion, exact integrals, analytic tangents vs finite differences."""

import numpy as np
import pytest

from beltid.ancf.element import ElementSet, shape_functions

def straight_element_nodes(L, lam=1.0, angle=0.0, shift=(0.0, 0.0)):
    """Nodal vectors (n_el, 4, 2) of straight elements of length L stretched by lam, rotated and moved."""
    t = np.array([np.cos(angle), np.sin(angle)])
    L = np.atleast_1d(L)
    E = np.zeros((L.size, 4, 2))
    E[:, 0] = shift
    E[:, 1] = lam * t
    E[:, 2] = np.asarray(shift) + lam * L[:, None] * t
    E[:, 3] = lam * t
    return E


def test_shape_functions_interpolate_and_partition_unity():
    xi = np.linspace(0, 1, 7)
    N, dN, ddN = shape_functions(xi, 0.3)
    assert np.allclose(N[:, 0] + N[:, 2], 1.0)            # translation reproduced
    assert np.allclose(N[0], [1, 0, 0, 0]) and np.allclose(N[-1], [0, 0, 1, 0])
    assert np.allclose(dN[0], [0, 1, 0, 0]) and np.allclose(dN[-1], [0, 0, 0, 1])
    # x = L xi is reproduced with slopes 1: N2 + N4 + L N3 = x
    assert np.allclose(0.3 * N[:, 2] + N[:, 1] + N[:, 3], 0.3 * xi)
    assert np.allclose(ddN[:, 0] + ddN[:, 2], 0.0)


def test_rigid_body_motion_gives_zero_elastic_force():
    es = ElementSet([0.1, 0.25], EA=1.5e5, cA=20.0, EI=0.05, rho=0.1)
    for angle in (0.0, 0.7, 2.5):
        E = straight_element_nodes(es.L, 1.0, angle, (0.3, -1.2))
        # rigid rotation rate: velocity = omega x (r - r0); slopes rotate too
        J = np.array([[0.0, -1.0], [1.0, 0.0]])
        Ed = np.einsum("kl,eal->eak", 0.8 * J, E - np.array([[0.3, -1.2], [0, 0], [0.3, -1.2], [0, 0]]))
        f = es.axial_forces(E, Ed, with_tangent=False)
        assert np.abs(f).max() < 1e-10
        fb = np.einsum("eij,ej->ei", es.bending_matrices(), E.reshape(2, 8))
        assert np.abs(fb).max() < 1e-12


def test_total_mass_and_stretched_axial_force():
    es = ElementSet([0.1, 0.25], EA=1.5e5, cA=0.0, EI=0.0, rho=0.096)
    u = np.tile([1.0, 0.0, 0.0, 0.0], 2)
    assert np.allclose(np.einsum("i,eij,j->e", u, es.mass_matrices(), u), 0.096 * es.L)
    lam = 1.002
    E = straight_element_nodes(es.L, lam)
    f = es.axial_forces(E, with_tangent=False)
    N = 1.5e5 * 0.5 * (lam**2 - 1) * lam
    # end forces: -N at the left node, +N at the right node (x), nothing on slopes
    assert np.allclose(f[:, 0], -N) and np.allclose(f[:, 4], N)
    assert np.allclose(es.axial_force_resultant(E, np.array([[0.2, 0.7]] * 2)), N)


@pytest.mark.parametrize("with_velocity", [False, True])
def test_axial_tangents_match_central_differences(with_velocity):
    es = ElementSet([0.07, 0.12, 0.2], EA=1.5e5, cA=20.5, EI=0.05, rho=0.1)
    rng = np.random.default_rng(1 + int(with_velocity))  # per test: order-independent draws
    E = straight_element_nodes(es.L, 1.003, 0.4) + 1e-2 * rng.standard_normal((3, 4, 2))
    Ed = rng.standard_normal((3, 4, 2)) if with_velocity else np.zeros((3, 4, 2))
    f, K, C = es.axial_forces(E, Ed)
    h = 1e-7
    Kfd = np.zeros_like(K)
    Cfd = np.zeros_like(C)
    for j in range(8):
        d = np.zeros((3, 8))
        d[:, j] = h
        d = d.reshape(3, 4, 2)
        Kfd[:, :, j] = (es.axial_forces(E + d, Ed, with_tangent=False) - es.axial_forces(E - d, Ed, with_tangent=False)) / (2 * h)
        Cfd[:, :, j] = (es.axial_forces(E, Ed + d, with_tangent=False) - es.axial_forces(E, Ed - d, with_tangent=False)) / (2 * h)
    scale = np.abs(K).max()
    assert np.abs(K - Kfd).max() < 1e-6 * scale
    assert np.abs(C - Cfd).max() < 1e-6 * max(np.abs(C).max(), 1.0)


def test_bending_energy_of_circular_arc():
    """K_M applied to a (well-resolved) circular arc gives the bending energy EI/(2R^2) * length."""
    R, n = 0.05, 40
    phi = np.linspace(0, np.pi / 2, n + 1)
    L = np.full(n, R * np.pi / 2 / n)
    es = ElementSet(L, EA=1.0, cA=0.0, EI=0.02, rho=1.0)
    pos = R * np.stack([np.cos(phi), np.sin(phi)], 1)
    tan = np.stack([-np.sin(phi), np.cos(phi)], 1)
    E = np.stack([pos[:-1], tan[:-1], pos[1:], tan[1:]], 1).reshape(n, 8)
    energy = 0.5 * np.einsum("ei,eij,ej->", E, es.bending_matrices(), E)
    assert energy == pytest.approx(0.02 / (2 * R**2) * R * np.pi / 2, rel=1e-4)


def test_csr_assembly_with_cached_patterns_equals_scipy():
    """Triplets.to_csr sums duplicates through a cache of sparsity patterns: a repeated
    structure, a structure of the same size but other positions (must not reuse the cached map),
    fixed DOFs dropped, and more structures than the cache holds all give scipy's COO sum."""
    import scipy.sparse as sp

    from beltid.ancf.assembly import _PATTERNS, Triplets

    rng = np.random.default_rng(4)
    n_full = 40
    free_index = np.arange(n_full)
    free_index[[3, 17]] = -1                      # two fixed DOFs
    free_index[free_index >= 0] = np.arange(n_full - 2)
    n = n_full - 2

    def check(rows, cols, vals):
        t = Triplets().add(rows, cols, vals)
        A = t.to_csr(free_index, n)
        fr, fc = free_index[rows], free_index[cols]
        keep = (fr >= 0) & (fc >= 0)
        ref = sp.coo_matrix((vals[keep], (fr[keep], fc[keep])), shape=(n, n)).toarray()
        np.testing.assert_allclose(A.toarray(), ref, rtol=0, atol=1e-13)
        assert A.has_canonical_format and A.shape == (n, n)

    free = np.flatnonzero(free_index >= 0)
    rows, cols = free[rng.integers(0, n, 500)], free[rng.integers(0, n, 500)]
    for _ in range(2):                                          # the same pattern, new values
        check(rows, cols, rng.standard_normal(500))
    # as many entries (the cache's key), other positions: the cached map must not be reused
    check(free[(np.searchsorted(free, rows) + 1) % n], cols, rng.standard_normal(500))
    check(np.r_[rows, 3, 17], np.r_[cols, 5, 17], rng.standard_normal(502))   # fixed DOFs dropped
    for _ in range(_PATTERNS.SIZE + 2):                         # past the cache's size
        r, c = rng.integers(0, n_full, 300), rng.integers(0, n_full, 300)
        check(r, c, rng.standard_normal(300))
    check(rows, cols, rng.standard_normal(500))                  # evicted: built again
