"""Lemke's algorithm (beltid.ancf.lcp) against LCPs with known solutions and brute force."""

import itertools

import numpy as np
import pytest

from beltid.ancf.lcp import LCPResult, lcp_violation, lemke
from beltid.errors import ConvergenceError, InputError

TOL = 1e-10


def brute_force(A, b):
    """All solutions of LCP(A, b) by enumerating the 2^n complementary bases (n <= 6)."""
    n = len(b)
    sols = []
    for mask in itertools.product([False, True], repeat=n):
        J = np.flatnonzero(mask)
        x = np.zeros(n)
        if J.size:
            try:
                x[J] = np.linalg.solve(A[np.ix_(J, J)], -b[J])
            except np.linalg.LinAlgError:
                continue
        y = A @ x + b
        if x.min() >= -1e-12 and y.min() >= -1e-12:
            sols.append(x)
    return sols


def assert_solution(A, b, res):
    assert isinstance(res, LCPResult)
    assert res.success, res.message
    x, y = res.x, res.y
    scale = 1.0 + np.abs(b).max() + np.abs(A).max() * np.abs(x).max()
    assert x.min() >= 0.0 and y.min() >= 0.0
    assert np.abs(x * y).max() <= TOL * scale
    assert np.abs(y - (A @ x + b)).max() <= TOL * scale
    assert lcp_violation(A, b, x, y) <= TOL * scale
    assert res.violation <= TOL * scale


def test_b_nonnegative_gives_zero():
    A = np.array([[2.0, -1.0], [3.0, -4.0]])
    b = np.array([0.5, 0.0])
    res = lemke(A, b)
    assert res.iterations == 0 and np.all(res.x == 0) and np.all(res.y == b)
    assert_solution(A, b, res)


def test_one_dimensional():
    res = lemke([[2.0]], [-4.0])
    assert res.x[0] == pytest.approx(2.0, abs=1e-15) and res.y[0] == 0.0


@pytest.mark.parametrize("seed", range(40))
def test_positive_definite_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    B = rng.standard_normal((n, n))
    A = B @ B.T + 0.1 * np.eye(n)          # symmetric positive definite: unique solution
    if seed % 2:
        S = rng.standard_normal((n, n))
        A = A + (S - S.T)                   # positive definite, non-symmetric
    b = rng.standard_normal(n) * 3
    res = lemke(A, b)
    assert_solution(A, b, res)
    sols = brute_force(A, b)
    assert len(sols) == 1
    np.testing.assert_allclose(res.x, sols[0], atol=1e-10)


def test_p_matrix_murty_all_rhs():
    # upper triangular, unit diagonal, 2 above: a P-matrix (unique solution for every b), the
    # classical example on which complementary pivoting needs many pivots
    n = 6
    rng = np.random.default_rng(7)
    for A, b in itertools.product(
            [np.eye(n) + 2 * np.triu(np.ones((n, n)), 1), np.eye(n) + 2 * np.tril(np.ones((n, n)), -1)],
            [-np.ones(n), *rng.standard_normal((20, n))]):
        res = lemke(A, b)
        assert_solution(A, b, res)
        sols = brute_force(A, b)
        assert len(sols) == 1
        np.testing.assert_allclose(res.x, sols[0], atol=1e-10)


def test_degenerate_rhs_with_zeros_and_ties():
    A = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 2.0]])
    for b in ([0.0, -1.0, 0.0], [-1.0, -1.0, -1.0], [0.0, 0.0, -1.0], [-1.0, 0.0, -1.0],
              [-2.0, -1.0, 0.0]):
        b = np.array(b)
        res = lemke(A, b)
        assert_solution(A, b, res)
        np.testing.assert_allclose(res.x, brute_force(A, b)[0], atol=1e-12)


def test_degenerate_singular_psd_many_solutions():
    # y = x1 + x2 - 1 (twice): every x on the segment x1 + x2 = 1 solves it
    A = np.ones((2, 2))
    b = -np.ones(2)
    res = lemke(A, b)
    assert_solution(A, b, res)
    assert res.x.sum() == pytest.approx(1.0, abs=1e-12)
    # a fully degenerate problem: b = 0 with ties everywhere; x = 0 is returned at once
    res = lemke(np.zeros((3, 3)), np.zeros(3))
    assert res.success and np.all(res.x == 0)


def test_degenerate_random_psd_terminates():
    # rank-deficient PSD + skew part with b built from a degenerate solution (x_i = y_i = 0 for
    # some i): solvable, highly degenerate; the lexicographic rule must terminate
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(50):
        n = int(rng.integers(2, 25))
        B = rng.standard_normal((n, max(1, n // 2)))
        S = rng.standard_normal((n, n))
        A = B @ B.T + (S - S.T)
        x = np.where(rng.random(n) < 0.4, rng.random(n), 0.0)
        y = np.where((x == 0) & (rng.random(n) < 0.5), rng.random(n), 0.0)
        b = y - A @ x
        b = np.round(b, 3)  # round so that exact ties and zeros appear
        res = lemke(A, b, raise_on_failure=False)
        if res.success:
            assert_solution(A, b, res)
            solved += 1
        else:
            # the rounding of b may make a problem infeasible; for a PSD (copositive-plus) A
            # Lemke's ray termination proves exactly that: no x >= 0 with A x + b >= 0 (LP here)
            assert "ray" in res.message
            assert not _feasible(A, b), "ray termination on a feasible PSD problem"
    assert solved >= 40


def _feasible(A, b) -> bool:
    """Is {x >= 0 : A x + b >= 0} non-empty? (scipy's HiGHS LP, zero objective)."""
    from scipy.optimize import linprog

    r = linprog(np.zeros(len(b)), A_ub=-A, b_ub=b, bounds=[(0, None)] * len(b), method="highs")
    return r.status == 0


def test_known_solution_feasible_psd_always_solved():
    # PSD and feasible => Lemke is guaranteed to find a solution
    rng = np.random.default_rng(11)
    for _ in range(30):
        n = int(rng.integers(2, 40))
        B = rng.standard_normal((n, n))
        S = rng.standard_normal((n, n))
        A = B @ B.T + (S - S.T)
        x = np.where(rng.random(n) < 0.5, rng.random(n), 0.0)
        y = np.where(x == 0, rng.random(n), 0.0)
        b = y - A @ x
        assert_solution(A, b, lemke(A, b))


def test_ray_termination_raises():
    # first column negative: y1 = -x1 - 1 < 0 for every x1 >= 0 -> no solution
    A = np.array([[-1.0, 0.0], [-1.0, 1.0]])
    b = np.array([-1.0, -1.0])
    assert brute_force(A, b) == []
    with pytest.raises(ConvergenceError, match="ray termination") as exc:
        lemke(A, b)
    assert isinstance(exc.value.result, LCPResult) and not exc.value.result.success
    res = lemke(A, b, raise_on_failure=False)
    assert not res.success and "ray termination" in res.message


def test_ray_termination_psd_infeasible():
    # PSD: y1 + y2 = -2 for every x, so infeasible; Lemke must end on a ray
    A = np.array([[1.0, -1.0], [-1.0, 1.0]])
    b = np.array([-1.0, -1.0])
    res = lemke(A, b, raise_on_failure=False)
    assert not res.success and "ray" in res.message


def test_pivot_limit():
    # Murty's lower-triangular P-matrix: Lemke with d = 1 visits 2^n bases for b = -1
    n = 6
    A = np.eye(n) + 2 * np.tril(np.ones((n, n)), -1)
    b = -np.ones(n)
    full = lemke(A, b)
    assert full.iterations >= 2**n - 1
    assert_solution(A, b, full)
    res = lemke(A, b, max_pivots=2, raise_on_failure=False)
    assert not res.success and "pivot limit" in res.message
    with pytest.raises(ConvergenceError, match="pivot limit"):
        lemke(A, b, max_pivots=2)


def test_custom_covering_vector():
    rng = np.random.default_rng(5)
    B = rng.standard_normal((5, 5))
    A = B @ B.T + np.eye(5)
    b = rng.standard_normal(5)
    r1 = lemke(A, b)
    r2 = lemke(A, b, d=rng.random(5) + 0.1)
    np.testing.assert_allclose(r1.x, r2.x, atol=1e-10)


def test_bad_input():
    with pytest.raises(InputError):
        lemke(np.ones((2, 3)), np.ones(2))
    with pytest.raises(InputError):
        lemke(np.eye(2), np.ones(3))
    with pytest.raises(InputError):
        lemke(np.eye(2), [np.nan, 1.0])
    with pytest.raises(InputError):
        lemke(np.eye(2), [-1.0, 1.0], d=[1.0, 0.0])


def test_sparse_input():
    import scipy.sparse as sp
    A = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 2.0]]))
    res = lemke(A, [-1.0, -1.0])
    np.testing.assert_allclose(res.x, [1 / 3, 1 / 3], atol=1e-14)


# --------------------------------------------------------------------------------------------
# Coulomb sticking forces (beltid.ancf.friction_lcp)
# --------------------------------------------------------------------------------------------

from beltid.ancf.friction_lcp import stick_forces  # noqa: E402

GRAV = 9.81


def diag_minv(masses):
    inv = 1.0 / np.asarray(masses, dtype=float)
    return lambda X: inv[:, None] * np.asarray(X).reshape(len(inv), -1)


def incline(theta, mu, m=2.5, v=0.0):
    """Block on a rough incline; DOFs (s along the slope, n normal); contact normal force folded in."""
    a_free = np.array([-GRAV * np.sin(theta), 0.0])
    G = np.array([[1.0, 0.0]])
    F_N = np.array([m * GRAV * np.cos(theta)])
    return stick_forces(diag_minv([m, m]), G, a_free, F_N, mu, np.array([v]), 1e-8,
                        full_output=True)


def test_incline_below_friction_angle_sticks():
    m, mu, theta = 2.5, 0.5, np.radians(20.0)  # tan 20 deg = 0.364 < 0.5
    F_T, stick, info = incline(theta, mu, m)
    assert stick[0]
    assert F_T[0] == pytest.approx(m * GRAV * np.sin(theta), rel=1e-13)
    assert abs(info.accel[0]) < 1e-12


def test_incline_above_friction_angle_slides():
    m, mu, theta = 2.5, 0.5, np.radians(30.0)  # tan 30 deg = 0.577 > 0.5
    F_T, stick, info = incline(theta, mu, m)
    assert not stick[0]
    assert F_T[0] == pytest.approx(mu * m * GRAV * np.cos(theta), rel=1e-13)
    assert info.accel[0] == pytest.approx(-GRAV * (np.sin(theta) - mu * np.cos(theta)), rel=1e-12)


def test_incline_sliding_point_and_zero_normal_force():
    m, mu, theta = 1.0, 0.3, np.radians(10.0)
    F_T, stick, _ = incline(theta, mu, m, v=-0.2)  # already sliding down: kinetic friction up
    assert not stick[0] and F_T[0] == pytest.approx(mu * m * GRAV * np.cos(theta), rel=1e-14)
    F_T, stick, _ = incline(theta, mu, m, v=0.2)   # sliding up
    assert F_T[0] == pytest.approx(-mu * m * GRAV * np.cos(theta), rel=1e-14)
    F_T, stick, _ = stick_forces(diag_minv([1.0]), [[1.0]], [-1.0], [0.0], mu, [0.0], 1e-8,
                                 full_output=True)  # no normal force: no friction
    assert F_T[0] == 0.0 and not stick[0]


def two_blocks(P, m1=2.0, m2=1.0, mu1=0.4, mu2=0.3):
    """Block 2 on block 1 on the ground; push P on block 2. Contact 1: block 1 - ground, contact 2:
    block 2 relative to block 1. Returns forces, mask, info."""
    G = np.array([[1.0, 0.0], [-1.0, 1.0]])
    a_free = np.array([0.0, P / m2])
    F_N = np.array([(m1 + m2) * GRAV, m2 * GRAV])
    return stick_forces(diag_minv([m1, m2]), G, a_free, F_N, [mu1, mu2], [0.0, 0.0], 1e-9,
                        full_output=True)


def test_two_masses_both_stick():
    P = 2.0  # < mu2 m2 g = 2.943
    F_T, stick, info = two_blocks(P)
    assert stick.all() and info.lcp is None          # the all-stick fast path solved it
    np.testing.assert_allclose(F_T, [-P, -P], rtol=1e-13)
    np.testing.assert_allclose(info.accel, 0.0, atol=1e-12)


def test_two_masses_top_slips_bottom_sticks():
    m1, m2, mu1, mu2, P = 2.0, 1.0, 0.4, 0.3, 5.0  # top: 5 > 2.943 slips; ground: 2.943 < 11.77
    F_T, stick, info = two_blocks(P, m1, m2, mu1, mu2)
    assert stick[0] and not stick[1] and info.lcp.success   # needed Lemke
    np.testing.assert_allclose(F_T, [-mu2 * m2 * GRAV, -mu2 * m2 * GRAV], rtol=1e-13)
    assert info.accel[1] == pytest.approx((P - mu2 * m2 * GRAV) / m2, rel=1e-12)


def test_two_masses_ground_slips_top_sticks():
    # high top friction: both move together against ground friction
    m1, m2, mu1, mu2, P = 2.0, 1.0, 0.1, 0.9, 5.0  # mu1 (m1+m2) g = 2.943 < P
    F_T, stick, info = two_blocks(P, m1, m2, mu1, mu2)
    acc = (P - mu1 * (m1 + m2) * GRAV) / (m1 + m2)
    assert not stick[0] and stick[1]
    assert F_T[0] == pytest.approx(-mu1 * (m1 + m2) * GRAV, rel=1e-13)
    assert F_T[1] == pytest.approx(m2 * acc - P, rel=1e-12)       # force on the top block
    assert info.accel[0] == pytest.approx(acc, rel=1e-12)


def test_chain_one_of_several_points_slips():
    # three blocks on the ground in a line, springs between them stretched so that the middle
    # block is pulled hardest; only its contact exceeds the friction limit
    m = np.array([1.0, 1.0, 1.0])
    mu = 0.5
    F_N = m * GRAV
    f = np.array([2.0, -7.0, 3.0])  # spring forces on the blocks at this instant
    G = np.eye(3)
    F_T, stick, info = stick_forces(diag_minv(m), G, f / m, F_N, mu, np.zeros(3), 1e-9,
                                    full_output=True)
    lim = mu * GRAV
    np.testing.assert_array_equal(stick, [True, False, True])
    np.testing.assert_allclose(F_T, [-2.0, lim, -3.0], rtol=1e-13)
    assert info.accel[1] == pytest.approx(-7.0 + lim, rel=1e-12)


def _random_coupled_case(seed):
    import scipy.sparse as sp
    rng = np.random.default_rng(100 + seed)
    n_dof, n_c = 12, 7
    B = rng.standard_normal((n_dof, n_dof))
    M = B @ B.T + n_dof * np.eye(n_dof)
    Minv = np.linalg.inv(M)
    G = rng.standard_normal((n_c, n_dof))
    a_free = rng.standard_normal(n_dof) * 10 ** rng.uniform(-2, 0.7)  # from mostly stick to slip
    F_N = rng.random(n_c) * 3
    mu = rng.random(n_c)
    v = np.where(rng.random(n_c) < 0.3, rng.standard_normal(n_c), 0.0)
    F_T, stick, info = stick_forces(lambda X: Minv @ X, sp.csr_matrix(G), a_free, F_N, mu, v, 1e-9,
                                    full_output=True)
    acc = G @ (a_free + Minv @ G.T @ F_T)
    np.testing.assert_allclose(acc, info.accel, atol=1e-10)
    # W is positive definite here, so the solution is unique: Lemke alone gives the same forces
    F_lemke, stick_lemke = stick_forces(lambda X: Minv @ X, G, a_free, F_N, mu, v, 1e-9,
                                        try_all_stick=False)
    np.testing.assert_allclose(F_lemke, F_T, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(stick_lemke, stick)
    lim = mu * F_N
    tol = 1e-9
    n_stick = n_start = 0
    for k in range(n_c):
        assert abs(F_T[k]) <= lim[k] * (1 + 1e-12) + 1e-14
        if v[k] != 0.0:
            assert F_T[k] == pytest.approx(-lim[k] * np.sign(v[k]), rel=1e-14)
        elif stick[k]:
            assert abs(acc[k]) <= tol
            n_stick += 1
        else:  # starts sliding opposite to the friction force, at the limit
            assert abs(abs(F_T[k]) - lim[k]) <= 1e-10 * (1 + lim[k])
            assert acc[k] * F_T[k] < 0
            n_start += 1
    return n_stick, n_start


def test_random_coupled_contacts_satisfy_coulomb():
    counts = np.array([_random_coupled_case(seed) for seed in range(20)])
    assert counts[:, 0].sum() > 10 and counts[:, 1].sum() > 10  # both regimes exercised


def test_stick_forces_bad_input():
    with pytest.raises(InputError):
        stick_forces(lambda X: X, np.eye(2), np.zeros(3), [1, 1], 0.5, [0, 0], 1e-6)
    with pytest.raises(InputError):
        stick_forces(lambda X: X, np.eye(2), np.zeros(2), [-1, 1], 0.5, [0, 0], 1e-6)
