"""Time integrators (beltid.ancf.integrate) against independent references.

References: the matrix exponential of the first-order form (linear systems, also with harmonic
forcing), exact energies, a static equilibrium known in closed form, and a tight-tolerance
DOP853 solution (nonlinear Duffing oscillator). Observed orders of accuracy are measured under
step refinement and compared with theory: RK4 -> 4, generalised-alpha -> 2 (every rho_inf).
"""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import expm

from beltid.ancf.integrate import (IntegrationResult, generalized_alpha,
                                   generalized_alpha_parameters, lsoda, rk4)
from beltid.errors import ConvergenceError, InputError


# ------------------------------------------------------------------------------------------------
# test systems (the protocol: n_dof, mass_matrix, forces, force_jacobians)
# ------------------------------------------------------------------------------------------------

class LinearSystem:
    """M a = -K q - C v + F0 cos(Om t)."""

    def __init__(self, M, K, C, F0=None, Om=0.0):
        self.M, self.K, self.C = sp.csr_matrix(M), sp.csr_matrix(K), sp.csr_matrix(C)
        self.n_dof = self.M.shape[0]
        self.F0 = np.zeros(self.n_dof) if F0 is None else np.asarray(F0, dtype=float)
        self.Om = Om

    def mass_matrix(self):
        return self.M

    def forces(self, q, v, t):
        return -(self.K @ q) - (self.C @ v) + self.F0 * np.cos(self.Om * t)

    def force_jacobians(self, q, v, t):
        return self.K, self.C

    def exact(self, q0, v0, t):
        """Matrix exponential of [q, v, c, s] with c' = -Om s, s' = Om c (c = cos, s = sin)."""
        n = self.n_dof
        Minv = np.linalg.inv(self.M.toarray())
        A = np.zeros((2 * n + 2, 2 * n + 2))
        A[:n, n:2 * n] = np.eye(n)
        A[n:2 * n, :n] = -Minv @ self.K.toarray()
        A[n:2 * n, n:2 * n] = -Minv @ self.C.toarray()
        A[n:2 * n, 2 * n] = Minv @ self.F0
        A[2 * n, 2 * n + 1] = -self.Om
        A[2 * n + 1, 2 * n] = self.Om
        y = np.concatenate([q0, v0, [1.0, 0.0]])
        Y, t_prev, cache = [], 0.0, {}
        for ti in np.atleast_1d(t):      # increasing times: propagate interval by interval
            dt = float(ti - t_prev)
            key = round(dt, 15)
            if key not in cache:
                cache[key] = expm(A * dt)
            y = cache[key] @ y
            Y.append(y)
            t_prev = ti
        Y = np.array(Y)
        return Y[:, :n], Y[:, n:2 * n]

    def energy(self, q, v):
        M, K = self.M.toarray(), self.K.toarray()
        return 0.5 * np.einsum("ij,jk,ik->i", v, M, v) + 0.5 * np.einsum("ij,jk,ik->i", q, K, q)


def chain(n=4, damped=True):
    """Fixed-fixed chain of n masses: distinct masses and springs, Rayleigh damping."""
    m = np.linspace(1.0, 2.0, n)
    k = np.linspace(100.0, 300.0, n + 1)
    K = np.diag(k[:-1] + k[1:]) - np.diag(k[1:-1], 1) - np.diag(k[1:-1], -1)
    M = np.diag(m)
    C = (0.05 * M + 2e-4 * K) if damped else np.zeros_like(K)
    return M, K, C


Q0 = np.array([0.01, -0.02, 0.0, 0.03])
V0 = np.array([0.0, 0.1, 0.0, 0.0])


class Bounce:
    """1-D mass under gravity on a stiff unilateral penalty spring (docs/model.md eq. 9 in 1-D)."""

    def __init__(self, m=1.0, k=1e6, c=0.0, g=9.81):
        self.m, self.k, self.c, self.g = m, k, c, g
        self.n_dof = 1

    def mass_matrix(self):
        return sp.csr_matrix([[self.m]])

    def forces(self, q, v, t):
        pen = -q[0]
        fc = max(0.0, self.k * pen - self.c * v[0]) if pen > 0 else 0.0
        return np.array([-self.m * self.g + fc])

    def force_jacobians(self, q, v, t):
        if -q[0] > 0 and -self.k * q[0] - self.c * v[0] > 0:
            return sp.csr_matrix([[self.k]]), sp.csr_matrix([[self.c]])
        return sp.csr_matrix((1, 1)), sp.csr_matrix((1, 1))


class PreloadedContact:
    """Collinear 2-DOF: a light base mass on a stiff unilateral penalty spring (ground contact),
    a heavy top mass on a soft spring above it, gravity preloading the contact (belt on pulley in
    miniature: a slow mode of interest, an unresolved stiff contact mode)."""

    def __init__(self, m_t=1.0, m_b=0.01, k_s=1000.0, k_p=1e8, g=9.81):
        self.m_t, self.m_b, self.k_s, self.k_p, self.g = m_t, m_b, k_s, k_p, g
        self.n_dof = 2  # [x_base, x_top]

    def mass_matrix(self):
        return sp.diags([self.m_b, self.m_t]).tocsr()

    def forces(self, q, v, t):
        xb, xt = q
        fs = self.k_s * (xt - xb)
        fc = self.k_p * max(0.0, -xb)
        return np.array([-self.m_b * self.g + fs + fc, -self.m_t * self.g - fs])

    def force_jacobians(self, q, v, t):
        kc = self.k_p if q[0] < 0 else 0.0
        K = np.array([[self.k_s + kc, -self.k_s], [-self.k_s, self.k_s]])
        return sp.csr_matrix(K), None

    def linear(self):
        """The same system with the contact closed (valid while x_base < 0)."""
        K = np.array([[self.k_s + self.k_p, -self.k_s], [-self.k_s, self.k_s]])
        M = np.diag([self.m_b, self.m_t])
        F0 = np.array([-self.m_b, -self.m_t]) * self.g
        return LinearSystem(M, K, np.zeros((2, 2)), F0=F0, Om=0.0)

    def equilibrium(self):
        xb = -(self.m_t + self.m_b) * self.g / self.k_p
        return np.array([xb, xb - self.m_t * self.g / self.k_s])


class Duffing:
    """m x'' + c x' + k x + k3 x^3 = F cos(Om t): a strongly nonlinear (hardening) force."""

    def __init__(self, m=1.0, c=0.1, k=40.0, k3=4000.0, F=2.0, Om=5.0):
        self.m, self.c, self.k, self.k3, self.F, self.Om = m, c, k, k3, F, Om
        self.n_dof = 1

    def mass_matrix(self):
        return sp.csr_matrix([[self.m]])

    def forces(self, q, v, t):
        return -self.c * v - self.k * q - self.k3 * q**3 + self.F * np.cos(self.Om * t)

    def force_jacobians(self, q, v, t):
        return sp.csr_matrix([[self.k + 3 * self.k3 * q[0] ** 2]]), sp.csr_matrix([[self.c]])


class Pendulum:
    def __init__(self, g=9.81, L=0.5):
        self.w2 = g / L
        self.n_dof = 1

    def mass_matrix(self):
        return sp.identity(1, format="csr")

    def forces(self, q, v, t):
        return -self.w2 * np.sin(q)

    def force_jacobians(self, q, v, t):
        return sp.csr_matrix([[self.w2 * np.cos(q[0])]]), None

    def energy(self, q, v):
        return 0.5 * v[:, 0] ** 2 + self.w2 * (1.0 - np.cos(q[:, 0]))


def observed_orders(errors):
    errors = np.asarray(errors)
    return np.log2(errors[:-1] / errors[1:])


# ------------------------------------------------------------------------------------------------
# accuracy against the matrix exponential and orders of accuracy
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def forced_chain():
    M, K, C = chain(4)
    s = LinearSystem(M, K, C, F0=np.array([1.0, 0.0, 0.0, -2.0]), Om=7.0)
    T = 1.0
    q_ex, v_ex = s.exact(Q0, V0, [T])
    return s, T, q_ex[0], v_ex[0]


def test_rk4_matches_matrix_exponential_and_is_fourth_order(forced_chain):
    s, T, q_ex, v_ex = forced_chain
    hs = [1e-2 / 2**k for k in range(4)]
    res = [rk4(s, Q0, V0, T, h) for h in hs]
    errs = [np.abs(r.q[-1] - q_ex).max() for r in res]
    errs_v = [np.abs(r.v[-1] - v_ex).max() for r in res]
    p, pv = observed_orders(errs), observed_orders(errs_v)
    # measured: p = 4.20, 4.11, 4.06 (q); the asymptotic value is 4
    assert np.all(np.abs(p - 4.0) < 0.3) and abs(p[-1] - 4.0) < 0.1, p
    assert np.all(np.abs(pv - 4.0) < 0.3), pv
    assert errs[-1] < 1e-8
    r = res[-1]
    assert r.success and r.n_steps == 800 and r.n_force_evals == 4 * 800
    assert r.t[0] == 0.0 and r.t[-1] == T and r.q.shape == (801, 4)


@pytest.mark.parametrize("rho_inf", [1.0, 0.8, 0.5, 0.0])
def test_generalized_alpha_matches_matrix_exponential_and_is_second_order(forced_chain, rho_inf):
    s, T, q_ex, v_ex = forced_chain
    hs = [1e-2 / 2**k for k in range(4)]
    res = [generalized_alpha(s, Q0, V0, T, h, rho_inf=rho_inf) for h in hs]
    p = observed_orders([np.abs(r.q[-1] - q_ex).max() for r in res])
    pv = observed_orders([np.abs(r.v[-1] - v_ex).max() for r in res])
    # measured (q): rho 1: 2.05 2.01 2.00; rho 0.8: 2.05 2.01 2.00; rho 0: 2.21 2.13 2.07
    assert np.all(np.abs(p - 2.0) < 0.25) and abs(p[-1] - 2.0) < 0.1, p
    assert np.all(pv > 1.6) and abs(pv[-1] - 2.0) < 0.1, pv   # rho 0 (v): 1.66 1.90 1.97
    r = res[-1]
    # linear: K and C are constant, so one factorisation serves the whole run (plus M's)
    assert r.n_factorizations == 2 and r.n_jacobian_evals == 1
    assert r.n_force_evals == 1 + 2 * r.n_steps  # initial acceleration + 2 residuals per step


def test_generalized_alpha_jacobian_modes_agree(forced_chain):
    s, T, q_ex, _ = forced_chain
    out = {m: generalized_alpha(s, Q0, V0, T, 2e-3, jacobian=m) for m in ("adaptive", "step", "newton")}
    for m in ("step", "newton"):
        np.testing.assert_allclose(out[m].q, out["adaptive"].q, atol=1e-12)
    assert out["step"].n_factorizations == 1 + out["step"].n_steps
    assert out["adaptive"].n_factorizations == 2


@pytest.mark.parametrize("method,rtol,tol", [("LSODA", 1e-10, 1e-8), ("BDF", 1e-10, 1e-7),
                                              ("DOP853", 1e-10, 1e-9), ("Radau", 1e-8, 1e-7)])
def test_scipy_solvers_match_matrix_exponential(forced_chain, method, rtol, tol):
    s, T, q_ex, v_ex = forced_chain
    t_eval = np.linspace(0.0, T, 11)
    r = lsoda(s, Q0, V0, T, rtol=rtol, atol=1e-12, t_eval=t_eval, method=method)
    assert r.success and r.q.shape == (11, 4)
    np.testing.assert_array_equal(r.t, t_eval)
    q_all, _ = s.exact(Q0, V0, t_eval)
    assert np.abs(r.q - q_all).max() < tol
    assert np.abs(r.v[-1] - v_ex).max() < 50 * tol
    if method in ("BDF", "Radau"):
        assert r.n_jacobian_evals >= 1


def test_lsoda_uses_jacobian_when_stiff():
    s = PreloadedContact().linear()
    q0 = PreloadedContact().equilibrium()
    v0 = np.array([0.0, 0.05])
    r = lsoda(s, q0, v0, 0.02, rtol=1e-6, atol=1e-10, t_eval=[0.01, 0.02])
    q_ex, _ = s.exact(q0, v0, [0.01, 0.02])
    assert r.n_jacobian_evals >= 1  # LSODA switched to BDF with the analytic Jacobian
    assert np.abs(r.q[:, 1] - q_ex[:, 1]).max() < 1e-7
    r_all = lsoda(s, q0, v0, 0.01, rtol=1e-6, method="DOP853")
    assert r_all.n_steps == len(r_all.t) - 1 and r_all.t[-1] == 0.01


# ------------------------------------------------------------------------------------------------
# energy
# ------------------------------------------------------------------------------------------------

def test_rk4_energy_drift_shrinks_at_least_like_h4():
    M, K, C = chain(4, damped=False)
    s = LinearSystem(M, K, C)
    T = 5.0
    drift_lin = []
    for h in [8e-3, 4e-3, 2e-3]:
        r = rk4(s, Q0, V0, T, h)
        e = s.energy(r.q, r.v)
        drift_lin.append(abs(e[-1] - e[0]) / e[0])
    p_lin = observed_orders(drift_lin)
    # linear: RK4's |R(i w h)|^2 = 1 - (w h)^6/72 + ..., so the drift over T falls like h^5:
    # measured 5.00, 5.00
    assert np.all(p_lin > 4.7), p_lin
    pend = Pendulum()
    drift_nl = []
    for h in [8e-3, 4e-3, 2e-3]:
        r = rk4(pend, [2.0], [0.0], T, h)
        e = pend.energy(r.q, r.v)
        drift_nl.append(np.abs(e - e[0]).max() / e[0])
    p_nl = observed_orders(drift_nl)
    # nonlinear pendulum (amplitude 2 rad): measured 4.45, 4.29 -> 4
    assert np.all(p_nl > 3.8), p_nl


def test_generalized_alpha_rho1_conserves_energy_of_linear_system():
    M, K, C = chain(4, damped=False)
    s = LinearSystem(M, K, C)
    r = generalized_alpha(s, Q0, V0, 20.0, 1e-2, rho_inf=1.0)   # ~50 periods of the slowest mode
    e = s.energy(r.q, r.v)
    assert np.abs(e - e[0]).max() / e[0] < 1e-11
    # with rho_inf < 1 the energy decays (numerical dissipation, never above the initial one;
    # the energy of (q_n, v_n) alone is not monotone step by step). Measured: -3.2 % over 20 s
    r = generalized_alpha(s, Q0, V0, 20.0, 1e-2, rho_inf=0.6)
    e = s.energy(r.q, r.v)
    assert e.max() <= e[0] * (1 + 1e-12) and 0.9 < e[-1] / e[0] < 0.99


def test_generalized_alpha_parameters():
    am, af, g, b = generalized_alpha_parameters(1.0)
    assert (am, af, g, b) == (0.5, 0.5, 0.5, 0.25)      # trapezoidal rule
    am, af, g, b = generalized_alpha_parameters(0.0)
    assert (am, af, g, b) == (-1.0, 0.0, 1.5, 1.0)
    with pytest.raises(InputError):
        generalized_alpha_parameters(1.5)


# ------------------------------------------------------------------------------------------------
# stiff penalty contact
# ------------------------------------------------------------------------------------------------

def test_stiff_preloaded_contact_generalized_alpha_stable_rk4_not():
    sys_ = PreloadedContact()          # contact mode ~1e5 rad/s, soft mode ~31.6 rad/s
    q0 = sys_.equilibrium()
    v0 = np.array([0.0, 0.05])         # 1.6 mm amplitude: the contact stays closed
    h, T = 1e-3, 1.0                   # w_contact h ~ 100 >> 2.83 (RK4 limit); w_soft h = 0.03
    r = rk4(sys_, q0, v0, T, h, raise_on_failure=False)
    # RK4 throws the base off the stiff spring in the 3rd step (0.68 m; the true motion is
    # ~1e-7 m) and ends at |q| ~ 1e201: unstable
    assert np.nanmax(np.abs(r.q[:, 0])) > 1.0
    with pytest.raises(ConvergenceError, match="non-finite"):   # bilateral: overflows to inf
        rk4(sys_.linear(), q0, v0, T, h)
    q_ex, _ = sys_.linear().exact(q0, v0, np.linspace(0.0, T, 1001))
    amp = np.abs(q_ex[:, 1] - q0[1]).max()
    # soft-mode error / amplitude, measured: rho 0: 1.44e-2, 0.5: 3.9e-3, 0.9: 2.7e-3
    for rho, tol in ((0.0, 2e-2), (0.5, 6e-3), (0.9, 4e-3)):
        g = generalized_alpha(sys_, q0, v0, T, h, rho_inf=rho)
        assert g.success and np.all(g.q[:, 0] < 0)            # contact stayed closed
        err = np.abs(g.q[:, 1] - q_ex[:, 1]).max() / amp
        assert err < tol, (rho, err)
        assert g.n_force_evals <= 2 * g.n_steps + 1 + 4


def test_bouncing_mass_stiff_spring():
    # a mass dropped 5 cm onto a stiff damped penalty spring (w = 1000 rad/s, zeta = 0.3).
    # At h = 4 ms (w h = 4, beyond RK4's stability limit 2.83, the contact lasts < 1 step) RK4
    # gains energy at every bounce; generalised-alpha with rho_inf = 0 (asymptotic annihilation
    # of the unresolved contact mode) settles on the exact rest position -m g / k
    m, k = 1.0, 1e6
    b = Bounce(m=m, k=k, c=2 * 0.3 * np.sqrt(k * m))
    q0, v0, T, h = np.array([0.05]), np.array([0.0]), 2.0, 4e-3
    r = rk4(b, q0, v0, T, h, raise_on_failure=False)
    assert np.nanmax(np.abs(r.q)) > 2 * q0[0]                   # measured 0.237 (> drop height)
    g = generalized_alpha(b, q0, v0, T, h, rho_inf=0.0)
    assert g.q[:, 0].max() <= q0[0] + 1e-12                     # no rebound above the drop
    assert g.q[-1, 0] == pytest.approx(-m * 9.81 / k, rel=1e-8)
    # resolved contact (h = 1 ms, w h = 1): both methods settle, and agree with DOP853 at rest
    for res in (rk4(b, q0, v0, T, 1e-3), generalized_alpha(b, q0, v0, T, 1e-3, rho_inf=0.5)):
        assert res.q[-1, 0] == pytest.approx(-m * 9.81 / k, rel=1e-6)


# ------------------------------------------------------------------------------------------------
# nonlinear: Newton
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def duffing_ref():
    d = Duffing()
    T = 2.0
    t_eval = np.linspace(0.0, T, 201)
    ref = lsoda(d, [0.1], [0.0], T, rtol=1e-12, atol=1e-14, t_eval=t_eval, method="DOP853")
    return d, T, t_eval, ref


def test_duffing_generalized_alpha_second_order_and_newton(duffing_ref):
    d, T, t_eval, ref = duffing_ref
    errs = []
    for h in [5e-3, 2.5e-3, 1.25e-3, 6.25e-4]:
        r = generalized_alpha(d, [0.1], [0.0], T, h, rho_inf=0.8)
        every = round(0.01 / r.dt)
        np.testing.assert_allclose(r.t[::every], t_eval, atol=1e-12)
        errs.append(np.abs(r.q[::every, 0] - ref.q[:, 0]).max())
        assert r.max_newton_per_step <= 5
        assert r.n_newton_iterations / r.n_steps < 3.0
    p = observed_orders(errs)
    # measured: 2.00, 2.00, 2.00 (2-3 residual evaluations per step, one factorisation reused)
    assert np.all(np.abs(p - 2.0) < 0.2), p
    for mode in ("newton", "step"):
        r2 = generalized_alpha(d, [0.1], [0.0], T, 6.25e-4, rho_inf=0.8, jacobian=mode)
        np.testing.assert_allclose(r2.q, r.q, atol=1e-9)


def test_duffing_rk4_fourth_order(duffing_ref):
    d, T, t_eval, ref = duffing_ref
    errs = []
    for h in [5e-3, 2.5e-3, 1.25e-3]:
        r = rk4(d, [0.1], [0.0], T, h, output_every=round(0.01 / h))
        np.testing.assert_allclose(r.t, t_eval, atol=1e-12)
        errs.append(np.abs(r.q[:, 0] - ref.q[:, 0]).max())
    p = observed_orders(errs)
    assert np.all(np.abs(p - 4.0) < 0.3), p


def test_newton_failure_raises_convergence_error():
    d = Duffing(k3=4e6)   # very hard spring, huge step, one iteration allowed, no subdivision
    with pytest.raises(ConvergenceError, match="Newton did not converge") as exc:
        generalized_alpha(d, [0.1], [0.0], 1.0, 0.05, max_newton=1, max_subdivisions=0)
    res = exc.value.result
    assert isinstance(res, IntegrationResult) and not res.success and res.t[0] == 0.0
    res = generalized_alpha(d, [0.1], [0.0], 1.0, 0.05, max_newton=1, max_subdivisions=0,
                            raise_on_failure=False)
    assert not res.success and "Newton" in res.message
    # w h ~ 17 on the hard spring: 6 iterations are not enough at h = 0.05 s, but the failing
    # steps go through as halves (measured: 126 subdivisions)
    kw = dict(max_newton=6, raise_on_failure=False)
    assert not generalized_alpha(d, [0.1], [0.0], 0.2, 0.05, max_subdivisions=0, **kw).success
    res = generalized_alpha(d, [0.1], [0.0], 0.2, 0.05, max_subdivisions=6, **kw)
    assert res.success and res.n_subdivided > 0 and res.n_steps == 4


# ------------------------------------------------------------------------------------------------
# grid, output and input checks
# ------------------------------------------------------------------------------------------------

def test_output_grid_and_step_rounding():
    M, K, C = chain(4)
    s = LinearSystem(M, K, C)
    r = rk4(s, Q0, V0, 0.1, 0.003, output_every=5)       # 0.1/0.003 = 33.3 -> 34 steps
    assert r.n_steps == 34 and r.dt == pytest.approx(0.1 / 34)
    np.testing.assert_allclose(r.t, np.r_[np.arange(0, 34, 5) * r.dt, 0.1])
    g = generalized_alpha(s, Q0, V0, 0.6, 0.01, t0=0.5, output_every=3)
    assert g.t[0] == 0.5 and g.n_steps == 10 and len(g.t) == 5  # 0, 3, 6, 9, 10
    assert "IntegrationResult(" in repr(g)


def test_bad_input():
    M, K, C = chain(4)
    s = LinearSystem(M, K, C)
    with pytest.raises(InputError):
        rk4(s, Q0[:3], V0, 1.0, 0.01)
    with pytest.raises(InputError):
        rk4(s, Q0, V0, 1.0, -0.01)
    with pytest.raises(InputError):
        generalized_alpha(s, Q0, V0, 0.0, 0.01)
    with pytest.raises(InputError):
        generalized_alpha(s, Q0, V0, 1.0, 0.01, jacobian="sometimes")
    with pytest.raises(InputError):
        lsoda(s, Q0, V0, 1.0, method="Euler")
    with pytest.raises(InputError):
        lsoda(s, Q0, V0, 1.0, t_eval=[0.5, 0.2])
    with pytest.raises(InputError):
        rk4(object(), Q0, V0, 1.0, 0.01)


def test_update_state_hook_called_after_every_accepted_step():
    M, K, C = chain(4)

    class WithHistory(LinearSystem):
        def __init__(self, *a):
            super().__init__(*a)
            self.commits = []

        def update_state(self, q, v, t):
            self.commits.append(t)

    s = WithHistory(M, K, C)
    r = rk4(s, Q0, V0, 0.1, 0.01)
    np.testing.assert_allclose(s.commits, np.arange(1, 11) * 0.01)
    s.commits.clear()
    g = generalized_alpha(s, Q0, V0, 0.1, 0.01)
    assert len(s.commits) == g.n_steps == 10 and s.commits[-1] == pytest.approx(0.1)
    s.commits.clear()
    r = lsoda(s, Q0, V0, 0.1, method="DOP853")
    assert len(s.commits) == r.n_steps


@pytest.mark.parametrize("rho_inf", [1.0, 0.8, 0.3, 0.0])
def test_generalized_alpha_equals_chung_hulbert_recursion_for_linear_sdof(rho_inf):
    # independent reference: the original Chung-Hulbert (1993) recursion, force balance at the
    # alpha-weighted intermediate point, written out for m a + c v + k q = F0 cos(w t)
    m, c, k, F0, w = 1.0, 0.3, 100.0, 2.0, 7.0
    s = LinearSystem([[m]], [[k]], [[c]], F0=[F0], Om=w)
    am, af, g, b = generalized_alpha_parameters(rho_inf)
    h, N = 0.05, 40
    q, v = 0.1, 0.0
    a = (F0 - c * v - k * q) / m
    qs, vs = [q], [v]
    for n in range(N):
        A = (1 - am) * m + (1 - af) * (c * h * g + k * h * h * b)
        rhs = (F0 * ((1 - af) * np.cos(w * (n + 1) * h) + af * np.cos(w * n * h))
               - am * m * a
               - (1 - af) * (c * (v + h * (1 - g) * a) + k * (q + h * v + h * h * (0.5 - b) * a))
               - af * (c * v + k * q))
        a1 = rhs / A
        q, v, a = (q + h * v + h * h * ((0.5 - b) * a + b * a1), v + h * ((1 - g) * a + g * a1), a1)
        qs.append(q)
        vs.append(v)
    r = generalized_alpha(s, [0.1], [0.0], N * h, h, rho_inf=rho_inf)
    np.testing.assert_allclose(r.q[:, 0], qs, rtol=0, atol=1e-13)
    np.testing.assert_allclose(r.v[:, 0], vs, rtol=0, atol=1e-12)
