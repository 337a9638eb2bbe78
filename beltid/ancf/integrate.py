"""Time integrators for second-order mechanical systems ``M a = f(q, v, t)`` (docs/model.md section 3).

The system protocol (duck-typed; the ANCF belt drive implements it)::

    n_dof: int
    mass_matrix() -> scipy.sparse matrix        constant, symmetric positive definite
    forces(q, v, t) -> (n_dof,) array           f in M a = f(q, v, t)
    force_jacobians(q, v, t) -> (K, C)          sparse, K = -df/dq, C = -df/dv (implicit methods)
    update_state(q, v, t)                       optional: commit history variables (e.g. the
                                                stick anchors of penalty-stick friction) after
                                                every accepted step

Integrators
-----------
- :func:`rk4`: classical explicit 4th-order Runge--Kutta, fixed step. ``M`` is factorised once
  (``splu``); every stage costs one force evaluation and one sparse triangular solve pair.
- :func:`lsoda`: scipy's variable-step solvers on the first-order form ``y = [q, v]``: LSODA
  (Adams/BDF switching, the variable-order multistep family the reference used), BDF (stiff),
  DOP853 (explicit 8th order), RK45, Radau. The implicit ones get the analytic Jacobian
  ``[[0, I], [-M^-1 K, -M^-1 C]]``.
- :func:`generalized_alpha`: the Chung--Hulbert (1993) generalised-alpha method with the spectral
  radius at infinity ``rho_inf`` as its one parameter, in the form of Arnold & Bruls (2007,
  "Convergence of the generalized-alpha scheme for constrained mechanical systems"): equilibrium
  ``M qdd_{n+1} = f(q_{n+1}, v_{n+1}, t_{n+1})`` is enforced at the step end and the
  ``alpha_m/alpha_f`` weighting acts on an auxiliary acceleration ``a``::

      (1 - alpha_m) a_{n+1} + alpha_m a_n = (1 - alpha_f) qdd_{n+1} + alpha_f qdd_n
      q_{n+1} = q_n + h v_n + h^2 (1/2 - beta) a_n + h^2 beta a_{n+1}
      v_{n+1} = v_n + h (1 - gamma) a_n + h gamma a_{n+1}
      alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1),
      gamma = 1/2 + alpha_f - alpha_m, beta = (gamma + 1/2)^2 / 4

  For linear systems it reproduces the original Chung--Hulbert recursion (force balance at the
  alpha-weighted intermediate point) to round-off (tests/ancf/test_integrate.py); for nonlinear
  forces it keeps second order without evaluating forces at intermediate states, which is why it
  was chosen. ``rho_inf = 1`` is the trapezoidal rule (no numerical dissipation, exact energy
  conservation for linear undamped systems); ``rho_inf < 1`` damps the high-frequency content
  that stiff penalty contact excites, while keeping second order.

  Newton iterations on ``q_{n+1}`` with the effective (iteration) matrix::

      S = K + gamma'/(beta' h) C + M/(beta' h^2),
      beta' = beta (1 - alpha_f)/(1 - alpha_m),  gamma' = gamma (1 - alpha_f)/(1 - alpha_m)

  factorised by ``scipy.sparse.linalg.splu`` (the belt matrices are banded). The factorisation is
  reused across iterations and steps while Newton contracts fast (``jacobian="adaptive"``,
  default), i.e. modified Newton, and rebuilt from fresh ``K, C`` when the contraction rate
  exceeds ``theta_refresh`` or the iteration stalls; ``"step"`` rebuilds it once per step and
  ``"newton"`` at every iteration (full Newton). Newton uses Deuflhard's natural monotonicity test
  with step halving, because penalty contact makes the residual only piecewise smooth. A step
  whose Newton iteration fails is retried as two half steps (recursively, ``max_subdivisions``);
  if it still fails, :class:`~beltid.errors.ConvergenceError` is raised (or ``success=False``).

All integrators return an :class:`IntegrationResult`. Loops run over time steps only; every
operation on the state is a whole-vector numpy/scipy operation -- or, for a system that offers
``kernel_args(t)`` (the ANCF MechanicalSystem), one compiled call (kernels.py): RK4's
accelerations M^-1 f, generalised-alpha's Newton evaluations, and the whole generalised-alpha step
while it keeps the factorisation and takes full corrections. The compiled path follows the same
equations and branches; tests/ancf/test_kernels.py compares whole runs with the numpy path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from beltid.errors import ConvergenceError, InputError

from . import kernels

__all__ = [
    "IntegrationResult",
    "rk4",
    "lsoda",
    "generalized_alpha",
    "generalized_alpha_parameters",
]


@dataclass
class IntegrationResult:
    """Outcome of a time integration.

    ``t`` (n_out,), ``q`` and ``v`` (n_out, n_dof): the output points (the initial state first).
    ``n_steps``: time steps taken; ``n_force_evals``: calls of ``system.forces``;
    ``n_jacobian_evals``: calls of ``system.force_jacobians``; ``n_factorizations``: sparse LU
    factorisations (the mass matrix counts once); ``n_newton_iterations``: total Newton iterations
    (generalised-alpha), ``max_newton_per_step`` their maximum in one step, ``n_subdivided`` the
    failed steps retried as two half steps, ``n_redone`` the steps whose compiled attempt
    (kernels.ga_step) handed over to the Python Newton driver (a new factorisation or a damped
    correction was needed; its evaluations are counted too); ``dt``: the fixed step used;
    ``wall_time`` in s.
    ``success``/``message`` as in ``scipy.optimize.OptimizeResult``; on failure the arrays hold the
    output up to the failure.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    n_steps: int
    n_force_evals: int
    wall_time: float
    success: bool
    message: str
    method: str = ""
    dt: float | None = None
    n_jacobian_evals: int = 0
    n_factorizations: int = 0
    n_newton_iterations: int = 0
    max_newton_per_step: int = 0
    n_subdivided: int = 0
    n_redone: int = 0

    def __repr__(self):  # compact: the arrays can be large
        return (f"IntegrationResult(method={self.method!r}, success={self.success}, "
                f"n_out={len(self.t)}, n_steps={self.n_steps}, "
                f"n_force_evals={self.n_force_evals}, wall_time={self.wall_time:.3g} s, "
                f"message={self.message!r})")


# ------------------------------------------------------------------------------------------------
# shared helpers
# ------------------------------------------------------------------------------------------------

class _Counted:
    """Wraps a system and counts force / Jacobian evaluations."""

    def __init__(self, system):
        for name in ("n_dof", "mass_matrix", "forces"):
            if not hasattr(system, name):
                raise InputError(f"integrator: the system has no '{name}' (see the protocol in "
                                 "beltid.ancf.integrate)")
        self.system = system
        self.n = int(system.n_dof)
        self.nfev = 0
        self.njev = 0
        hook = getattr(system, "update_state", None)
        self.commit = hook if callable(hook) else (lambda q, v, t: None)
        # systems with compiled residual kernels (MechanicalSystem.kernel_args) get the fused
        # Newton evaluation of the implicit integrators; kernel_args(t) may still return None
        self.compiled = kernels.AVAILABLE and callable(getattr(system, "kernel_args", None))

    def kernel_args(self, t):
        return self.system.kernel_args(t)

    def forces(self, q, v, t):
        self.nfev += 1
        f = np.asarray(self.system.forces(q, v, t), dtype=float)
        if f.shape != (self.n,):
            raise InputError(f"integrator: system.forces returned shape {f.shape}, "
                             f"expected ({self.n},)")
        return f

    def jacobians(self, q, v, t):
        if not hasattr(self.system, "force_jacobians"):
            raise InputError("integrator: the system has no 'force_jacobians' (needed by the "
                             "implicit methods)")
        self.njev += 1
        K, C = self.system.force_jacobians(q, v, t)
        n = self.n
        K = sp.csc_matrix((n, n)) if K is None else sp.csc_matrix(K)
        C = sp.csc_matrix((n, n)) if C is None else sp.csc_matrix(C)
        if K.shape != (n, n) or C.shape != (n, n):
            raise InputError(f"integrator: force_jacobians returned shapes {K.shape}, {C.shape}, "
                             f"expected ({n}, {n})")
        return K, C

    def mass(self):
        M = sp.csc_matrix(self.system.mass_matrix(), dtype=float)
        if M.shape != (self.n, self.n):
            raise InputError(f"integrator: mass_matrix has shape {M.shape}, expected "
                             f"({self.n}, {self.n})")
        return M


def _factorize(A, what):
    try:
        return spla.splu(sp.csc_matrix(A))
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise ConvergenceError(f"{what} is singular and cannot be factorised: {exc}") from exc


def _initial_state(sysw, q0, v0):
    q0 = np.array(q0, dtype=float).ravel()
    v0 = np.array(v0, dtype=float).ravel()
    if q0.shape != (sysw.n,) or v0.shape != (sysw.n,):
        raise InputError(f"integrator: q0 and v0 must have n_dof = {sysw.n} entries, got "
                         f"{q0.shape} and {v0.shape}")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(v0))):
        raise InputError("integrator: q0 and v0 must be finite")
    return q0, v0


def _step_grid(t0, t_end, dt):
    """Number of uniform steps and the step size: the largest h <= dt that divides the interval."""
    if not (np.isfinite(t0) and np.isfinite(t_end) and t_end > t0):
        raise InputError(f"integrator: need finite t_end > t0, got t0={t0}, t_end={t_end}")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"integrator: dt must be finite and > 0, got {dt}")
    n = max(1, math.ceil((t_end - t0) / dt * (1.0 - 1e-12)))
    return n, (t_end - t0) / n


def _check_output_every(output_every):
    if int(output_every) != output_every or output_every < 1:
        raise InputError(f"integrator: output_every must be a positive integer, got {output_every}")
    return int(output_every)


class _Output:
    def __init__(self, n_store, n_dof):
        self.t = np.empty(n_store)
        self.q = np.empty((n_store, n_dof))
        self.v = np.empty((n_store, n_dof))
        self.k = 0

    def add(self, t, q, v):
        self.t[self.k] = t
        self.q[self.k] = q
        self.v[self.k] = v
        self.k += 1

    def arrays(self):
        return self.t[:self.k].copy(), self.q[:self.k].copy(), self.v[:self.k].copy()


def _finish(result, raise_on_failure):
    if not result.success and raise_on_failure:
        raise ConvergenceError(f"{result.method}: {result.message}", result=result)
    return result


# ------------------------------------------------------------------------------------------------
# explicit Runge-Kutta 4
# ------------------------------------------------------------------------------------------------

def rk4(system, q0, v0, t_end, dt, output_every=1, *, t0=0.0, raise_on_failure=True):
    """Classical 4th-order Runge--Kutta with fixed step on ``M a = f(q, v, t)``.

    Parameters
    ----------
    system : the mechanical system (see the module docstring)
    q0, v0 : (n_dof,) initial state at ``t0``
    t_end : end time
    dt : step size; the largest ``h <= dt`` that divides ``t_end - t0`` into equal steps is used
        (``result.dt``)
    output_every : store every k-th step (the initial and the final state are always stored)
    t0 : start time
    raise_on_failure : raise :class:`~beltid.errors.ConvergenceError` if the state becomes
        non-finite (the usual symptom of a step above the stability limit); otherwise return
        ``success=False``

    Returns
    -------
    IntegrationResult
    """
    start = time.perf_counter()
    sysw = _Counted(system)
    q, v = _initial_state(sysw, q0, v0)
    n_steps, h = _step_grid(float(t0), float(t_end), float(dt))
    every = _check_output_every(output_every)
    lu = _factorize(sysw.mass(), "the mass matrix")
    lu_m = kernels.lu_arrays(lu) if sysw.compiled else None

    def acc(qq, vv, tt):
        args = sysw.kernel_args(tt) if lu_m is not None else None
        if args is None:
            return lu.solve(sysw.forces(qq, vv, tt))
        a = np.empty(qq.size)        # forces and M^-1 in one compiled call
        sysw.nfev += 1
        kernels.free_accel(a, qq, vv, *lu_m, *args)
        return a

    out = _Output(n_steps // every + 2, sysw.n)
    out.add(t0, q, v)
    success, message, done = True, f"reached t_end = {t_end} in {n_steps} steps", 0
    h2, h6 = 0.5 * h, h / 6.0
    with np.errstate(over="ignore", invalid="ignore"):  # blow-up is detected and reported
        for i in range(n_steps):
            t = t0 + i * h
            a1 = acc(q, v, t)
            q2, v2 = q + h2 * v, v + h2 * a1
            a2 = acc(q2, v2, t + h2)
            q3, v3 = q + h2 * v2, v + h2 * a2
            a3 = acc(q3, v3, t + h2)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4, t + h)
            q = q + h6 * (v + 2.0 * (v2 + v3) + v4)
            v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
            done = i + 1
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                success = False
                message = (f"non-finite state at t = {t + h:.6g} after {done} steps "
                           f"(h = {h:.3g} s is probably above the stability limit)")
                out.add(t + h, q, v)
                break
            sysw.commit(q, v, t + h)
            if done % every == 0 or done == n_steps:
                out.add(t0 + done * h if done < n_steps else t_end, q, v)
    tt, qq, vv = out.arrays()
    res = IntegrationResult(t=tt, q=qq, v=vv, n_steps=done, n_force_evals=sysw.nfev,
                            wall_time=time.perf_counter() - start, success=success,
                            message=message, method="rk4", dt=h, n_factorizations=1)
    return _finish(res, raise_on_failure)


# ------------------------------------------------------------------------------------------------
# scipy variable-step solvers (LSODA, BDF, DOP853, ...)
# ------------------------------------------------------------------------------------------------

_IVP_METHODS = {"LSODA", "BDF", "Radau", "DOP853", "RK45", "RK23"}
_IMPLICIT = {"LSODA", "BDF", "Radau"}


def lsoda(system, q0, v0, t_end, rtol=1e-6, atol=1e-9, t_eval=None, *, method="LSODA", t0=0.0,
          max_step=np.inf, first_step=None, use_jacobian=True, raise_on_failure=True):
    """Variable-step integration with scipy's ``solve_ivp`` solvers on ``y = [q, v]``.

    Parameters
    ----------
    system : the mechanical system
    q0, v0 : (n_dof,) initial state at ``t0``
    t_end : end time
    rtol, atol : tolerances of the solver (``atol`` scalar or (2 n_dof,) for ``[q, v]``)
    t_eval : output times in ``[t0, t_end]`` (increasing); ``None``: every accepted step
    method : "LSODA" (default), "BDF", "Radau", "DOP853", "RK45" or "RK23"
    max_step, first_step : passed to the solver
    use_jacobian : give the implicit methods the analytic Jacobian
        ``[[0, I], [-M^-1 K, -M^-1 C]]`` (dense: ``M^-1`` fills it in); otherwise they use finite
        differences
    raise_on_failure : raise :class:`~beltid.errors.ConvergenceError` when the solver fails

    Returns
    -------
    IntegrationResult (``n_steps``: accepted steps; ``n_factorizations`` counts the mass matrix
    and the solver's own LU decompositions where scipy reports them)

    Notes
    -----
    The solver is driven step by step and the output is interpolated with each step's dense
    output, as ``solve_ivp`` does, so nothing but the requested output is stored. A system's
    ``update_state`` is called after every accepted step (for the multistep methods the history
    then mixes states before and after the commit -- harmless for slowly moving stick anchors).
    """
    from scipy.integrate import DOP853, BDF, LSODA, RK23, RK45, Radau

    start = time.perf_counter()
    if method not in _IVP_METHODS:
        raise InputError(f"lsoda: unknown method {method!r}; choose one of {sorted(_IVP_METHODS)}")
    sysw = _Counted(system)
    q0, v0 = _initial_state(sysw, q0, v0)
    t0, t_end = float(t0), float(t_end)
    if not (np.isfinite(t0) and np.isfinite(t_end) and t_end > t0):
        raise InputError(f"lsoda: need finite t_end > t0, got t0={t0}, t_end={t_end}")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float).ravel()
        if t_eval.size == 0 or np.any(np.diff(t_eval) < 0) or t_eval[0] < t0 or t_eval[-1] > t_end:
            raise InputError("lsoda: t_eval must be increasing and inside [t0, t_end]")
    n = sysw.n
    lu = _factorize(sysw.mass(), "the mass matrix")

    def rhs(t, y):
        q, v = y[:n], y[n:]
        return np.concatenate([v, lu.solve(sysw.forces(q, v, t))])

    def jac(t, y):
        K, C = sysw.jacobians(y[:n], y[n:], t)
        J = np.zeros((2 * n, 2 * n))
        J[:n, n:] = np.eye(n)
        J[n:, :n] = -lu.solve(K.toarray())
        J[n:, n:] = -lu.solve(C.toarray())
        return J

    cls = {"LSODA": LSODA, "BDF": BDF, "Radau": Radau, "DOP853": DOP853, "RK45": RK45,
           "RK23": RK23}[method]
    options = dict(rtol=rtol, atol=atol, max_step=max_step)
    if first_step is not None:
        options["first_step"] = first_step
    if method in _IMPLICIT and use_jacobian and hasattr(system, "force_jacobians"):
        options["jac"] = jac
    y0 = np.concatenate([q0, v0])
    solver = cls(rhs, t0, y0, t_end, **options)

    ts, ys = [], []
    if t_eval is None:
        ts.append(t0)
        ys.append(y0)
        i_eval = 0
    else:
        i_eval = np.searchsorted(t_eval, t0, side="right")
        if i_eval:  # t_eval points equal to t0
            ts.extend(t_eval[:i_eval])
            ys.extend([y0] * i_eval)
    n_steps, success, message = 0, True, ""
    while solver.status == "running":
        msg = solver.step()
        if solver.status == "failed":
            success, message = False, f"{method} failed at t = {solver.t:.6g}: {msg}"
            break
        n_steps += 1
        if not np.all(np.isfinite(solver.y)):
            success, message = False, f"non-finite state at t = {solver.t:.6g}"
            break
        sysw.commit(solver.y[:n], solver.y[n:], solver.t)
        if t_eval is None:
            ts.append(solver.t)
            ys.append(solver.y.copy())
        else:
            j = np.searchsorted(t_eval, solver.t, side="right")
            if j > i_eval:
                sol = solver.dense_output()
                ts.extend(t_eval[i_eval:j])
                ys.extend(np.atleast_2d(sol(t_eval[i_eval:j]).T))
                i_eval = j
    if success:
        message = f"{method} reached t_end = {t_end} in {n_steps} steps"
    Y = np.array(ys).reshape(len(ys), 2 * n)
    nlu = getattr(solver, "nlu", 0) or 0
    res = IntegrationResult(t=np.asarray(ts, dtype=float), q=Y[:, :n].copy(), v=Y[:, n:].copy(),
                            n_steps=n_steps, n_force_evals=sysw.nfev,
                            wall_time=time.perf_counter() - start, success=success,
                            message=message, method=method.lower(),
                            n_jacobian_evals=sysw.njev, n_factorizations=1 + int(nlu))
    return _finish(res, raise_on_failure)


# ------------------------------------------------------------------------------------------------
# generalised-alpha
# ------------------------------------------------------------------------------------------------

def generalized_alpha_parameters(rho_inf):
    """``(alpha_m, alpha_f, gamma, beta)`` of Chung--Hulbert for spectral radius ``rho_inf``."""
    rho = float(rho_inf)
    if not (0.0 <= rho <= 1.0):
        raise InputError(f"generalized_alpha: rho_inf must be in [0, 1], got {rho_inf}")
    alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
    alpha_f = rho / (rho + 1.0)
    gamma = 0.5 + alpha_f - alpha_m
    beta = 0.25 * (gamma + 0.5) ** 2
    return alpha_m, alpha_f, gamma, beta


class _GAStepper:
    """One generalised-alpha step of size ``h`` with Newton iterations on ``q_{n+1}``.

    Holds the iteration-matrix factorisation for this ``h`` and the policy for reusing it.
    """

    def __init__(self, sysw, M, h, params, jacobian, newton_rtol, newton_atol, max_newton,
                 theta_refresh, counters):
        self.sysw, self.M, self.h = sysw, M, h
        self.alpha_m, self.alpha_f, self.gamma, self.beta = params
        am, af = self.alpha_m, self.alpha_f
        self.beta_p = self.beta * (1.0 - af) / (1.0 - am)
        self.gamma_p = self.gamma * (1.0 - af) / (1.0 - am)
        self.cM = 1.0 / (self.beta_p * h * h)            # d qdd_{n+1} / d q_{n+1}
        self.cC = self.gamma_p / (self.beta_p * h)       # d v_{n+1}   / d q_{n+1}
        self.jacobian = jacobian
        self.rtol, self.atol = newton_rtol, newton_atol
        self.max_newton, self.theta_refresh = max_newton, theta_refresh
        self.counters = counters
        self.lu = None

    def _factor(self, q, v, t):
        K, C = self.sysw.jacobians(q, v, t)
        self.lu = _factorize(K + self.cC * C + self.cM * self.M,
                             "the generalised-alpha iteration matrix")
        self.lu_arrays = kernels.lu_arrays(self.lu) if self.sysw.compiled else None
        self.counters["factorizations"] += 1

    def _primitives(self, q_hat, v_hat, weight, t1):
        """``evaluate(qq) -> (r, dq, err)`` (residual at ``qq``, correction ``-A^-1 r`` and its
        scaled size) and ``correct(r) -> (dq, err)`` with the current factorisation: one compiled
        call each when the system offers the kernels (kernels.ga_residual_correction), else numpy."""
        M, cM, cC, sysw = self.M, self.cM, self.cC, self.sysw
        args = sysw.kernel_args(t1) if sysw.compiled else None
        if args is None:
            def evaluate(qq):
                r = M @ (cM * (qq - q_hat)) - sysw.forces(qq, v_hat + cC * (qq - q_hat), t1)
                dq = -self.lu.solve(r)
                return r, dq, float(np.max(np.abs(dq) * weight))

            def correct(r):
                dq = -self.lu.solve(r)
                return dq, float(np.max(np.abs(dq) * weight))
            return evaluate, correct
        Mp, Mi, Mx = M.indptr, M.indices, M.data
        n = q_hat.size

        def evaluate(qq):
            r, dq = np.empty(n), np.empty(n)
            sysw.nfev += 1
            err = kernels.ga_residual_correction(qq, q_hat, v_hat, cM, cC, weight, r, dq, Mp, Mi, Mx,
                                                 *self.lu_arrays, *args)
            return r, dq, err

        def correct(r):
            dq = np.empty(n)
            return dq, kernels.newton_correction(r, weight, dq, *self.lu_arrays)
        return evaluate, correct


    def step(self, q, v, acc, a_aux, t1):
        """Advance ``(q, v, qdd, a)`` to ``t1``; returns ``(ok, q1, v1, acc1, a1, iterations, err)``.

        Newton with Deuflhard's natural monotonicity test: a trial ``q + lam dq`` is accepted when
        the next (simplified) correction, computed with the same factorisation, is smaller than
        ``(1 - lam/4)`` times this one. A stale matrix that fails the test is rebuilt at the
        current iterate; a fresh one has its step halved (down to 1/16: penalty contact
        switching makes the residual only piecewise smooth). ``iterations`` counts residual
        (force) evaluations.
        """
        h, am, af, beta, gamma = self.h, self.alpha_m, self.alpha_f, self.beta, self.gamma
        cM, cC = self.cM, self.cC
        if self.jacobian == "adaptive" and getattr(self, "lu_arrays", None) is not None:
            # the common case in one compiled call (kernels.ga_step: the branch below that keeps
            # the factorisation and takes full corrections); anything else is redone here
            args = self.sysw.kernel_args(t1)
            if args is not None:
                M = self.M
                out = np.empty((4, q.size))
                status, n_eval, err = kernels.ga_step(
                    q, v, acc, a_aux, h, am, af, beta, gamma, cM, cC, self.atol, self.rtol,
                    self.theta_refresh, self.max_newton, out[0], out[1], out[2], out[3],
                    M.indptr, M.indices, M.data, *self.lu_arrays, *args)
                self.sysw.nfev += n_eval
                self.counters["newton"] += n_eval
                if status == 1:
                    return True, out[0], out[1], out[2], out[3], n_eval, err
                self.counters["redone"] += 1
        # predictor qdd_{n+1} = qdd_n; one weight per DOF for the whole step, so that
        # corrections compare consistently
        w, q_hat, v_hat, q1, weight = kernels.ga_predict(q, v, acc, a_aux, h, am, af, beta, gamma, cM,
                                                         self.atol, self.rtol)

        def refactor(qq):
            self._factor(qq, v_hat + cC * (qq - q_hat), t1)

        if self.lu is None or self.jacobian in ("step", "newton"):
            refactor(q1)
            fresh = True                      # matrix built at the current iterate
        else:
            fresh = False
        evaluate, correct = self._primitives(q_hat, v_hat, weight, t1)
        r, dq, err = evaluate(q1)
        n_eval = 1
        converged = np.isfinite(err) and err <= 1.0
        while not converged and n_eval < self.max_newton and np.isfinite(err):
            lam, ok = 1.0, False
            while n_eval < self.max_newton:
                q_try = q1 + lam * dq
                r_try, dq_bar, err_bar = evaluate(q_try)
                n_eval += 1
                theta = err_bar / err if np.isfinite(err_bar) else np.inf
                if theta < 1.0 - lam / 4.0:
                    ok = True
                    break
                if not fresh or lam <= 1.0 / 16.0:
                    break
                lam *= 0.5
            if not ok and not fresh:
                refactor(q1)                  # stale matrix: rebuild here and retry the iterate
                fresh = True
                dq, err = correct(r)
                continue
            if not np.isfinite(err_bar):
                break
            q1, r, dq, err = q_try, r_try, dq_bar, err_bar   # accept (also a damped one)
            # after applying dq the error is about theta/(1 - theta) |dq| for a contracting
            # iteration (Hairer & Wanner, Solving ODEs II, IV.8, the stopping rule of RADAU5)
            if err <= 1.0 or (ok and lam == 1.0 and theta < 0.5
                              and theta / (1.0 - theta) * err <= 1.0):
                converged = True
                break
            if self.jacobian == "newton" or not ok or theta > self.theta_refresh:
                refactor(q1)
                fresh = True
                dq, err = correct(r)
                converged = np.isfinite(err) and err <= 1.0
            else:
                fresh = False
        self.counters["newton"] += n_eval
        if not converged:
            return False, None, None, None, None, n_eval, err
        # apply the last correction (converged: |dq| <= tol)
        ok, q1, v1, acc1, a1 = kernels.ga_finish(q1, dq, q_hat, v_hat, w, cM, cC, af, am)
        if not ok:
            return False, None, None, None, None, n_eval, np.inf
        return True, q1, v1, acc1, a1, n_eval, err


def generalized_alpha(system, q0, v0, t_end, dt, rho_inf=0.8, *, t0=0.0, output_every=1,
                      newton_rtol=0.0, newton_atol=1e-10, max_newton=25,
                      jacobian="adaptive", theta_refresh=0.25, max_subdivisions=4,
                      raise_on_failure=True):
    """Generalised-alpha (Chung--Hulbert, Arnold--Bruls form) with Newton iterations; fixed step.

    Parameters
    ----------
    system : the mechanical system (needs ``force_jacobians``)
    q0, v0 : (n_dof,) initial state at ``t0``
    t_end : end time
    dt : step size (the largest ``h <= dt`` dividing ``t_end - t0``; ``result.dt``)
    rho_inf : spectral radius at infinite step, in [0, 1] (1: no numerical dissipation)
    t0 : start time
    output_every : store every k-th step (initial and final state always)
    newton_rtol, newton_atol : Newton has converged when the next correction satisfies
        ``|dq_i| <= newton_atol + newton_rtol |q_i|`` for every DOF (it is then applied). The
        default is absolute, 1e-10 (m for positions, 1 for ANCF slopes, rad for angles): the
        coordinates are absolute, so a relative tolerance would compare the correction with the
        belt's distance from the origin, not with its motion. Newton also stops once a
        contracting iteration's remaining error theta/(1 - theta) |dq| is below it (RADAU5's
        rule). Measured on the drive (10 um pluck, h = 1e-4 s, 0.5 s): the response differs from
        one with tolerance 1e-13 by 2e-7 (198 N) and 7e-7 (693 N) of its amplitude, with 2.0
        force evaluations per step (2.7-3.0 with the former 1e-12 + 1e-10 |q|)
    max_newton : residual (force) evaluations per step before the step counts as failed
    jacobian : "adaptive" (default: reuse the factorisation over iterations and steps while
        Newton contracts at least by ``theta_refresh`` per iteration, rebuild it otherwise),
        "step" (rebuild once per step, then as "adaptive") or "newton" (full Newton: rebuild at
        every iteration)
    theta_refresh : contraction rate (next correction / this one) above which the matrix is
        rebuilt at the new iterate
    max_subdivisions : a step whose Newton iteration fails is retried as two half steps,
        recursively, at most this many times (down to ``h / 2**max_subdivisions``); the output
        grid is unchanged. Penalty contact switching inside a step is the usual reason. 0: fail
        at once
    raise_on_failure : raise :class:`~beltid.errors.ConvergenceError` if a step fails even after
        the subdivisions (otherwise return ``success=False`` with the output so far)

    Returns
    -------
    IntegrationResult (``n_subdivided``: number of failed steps retried as two half steps)
    """
    start = time.perf_counter()
    if jacobian not in ("adaptive", "step", "newton"):
        raise InputError(f"generalized_alpha: jacobian must be 'adaptive', 'step' or 'newton', "
                         f"got {jacobian!r}")
    if int(max_newton) != max_newton or max_newton < 1:
        raise InputError(f"generalized_alpha: max_newton must be a positive integer, got {max_newton}")
    if int(max_subdivisions) != max_subdivisions or max_subdivisions < 0:
        raise InputError("generalized_alpha: max_subdivisions must be an integer >= 0")
    sysw = _Counted(system)
    q, v = _initial_state(sysw, q0, v0)
    t0 = float(t0)
    n_steps, h = _step_grid(t0, float(t_end), float(dt))
    every = _check_output_every(output_every)
    params = generalized_alpha_parameters(rho_inf)

    M = sysw.mass()
    lu_m = _factorize(M, "the mass matrix")
    counters = {"factorizations": 1, "newton": 0, "subdivisions": 0, "redone": 0}
    acc = lu_m.solve(sysw.forces(q, v, t0))   # true acceleration qdd_0
    a_aux = acc.copy()                         # auxiliary acceleration a_0 = qdd_0
    steppers = {}

    def stepper(level):
        if level not in steppers:
            steppers[level] = _GAStepper(sysw, M, h / 2**level, params, jacobian, newton_rtol,
                                         newton_atol, max_newton, theta_refresh, counters)
        return steppers[level]

    max_iter_step = [0]

    def advance(state, t_start, level):
        """One step of size ``h / 2**level`` from ``t_start``: ``(new_state, failure_info)``."""
        st = stepper(level)
        ok, q1, v1, acc1, a1, it, err = st.step(*state, t_start + st.h)
        max_iter_step[0] = max(max_iter_step[0], it)
        if ok:
            sysw.commit(q1, v1, t_start + st.h)
            return (q1, v1, acc1, a1), None
        if level >= max_subdivisions:
            return None, (it, err, st.h)
        counters["subdivisions"] += 1
        mid, fail = advance(state, t_start, level + 1)
        if mid is None:
            return None, fail
        return advance(mid, t_start + st.h / 2, level + 1)

    out = _Output(n_steps // every + 2, sysw.n)
    out.add(t0, q, v)
    success, message, done = True, "", 0
    state = (q, v, acc, a_aux)
    for i in range(n_steps):
        t_start = t0 + i * h
        new, fail = advance(state, t_start, 0)
        if new is None:
            success = False
            it, err, hmin = fail
            message = (f"Newton did not converge in step {i + 1} at t = {t_start + h:.6g} even "
                       f"with h = {hmin:.3g} s ({it} iterations, last scaled correction "
                       f"{err:.3g}; h = {h:.3g} s)")
            break
        state = new
        done = i + 1
        if done % every == 0 or done == n_steps:
            out.add(t_start + h if done < n_steps else float(t_end), state[0], state[1])
    if success:
        message = f"reached t_end = {t_end} in {n_steps} steps"
    tt, qq, vv = out.arrays()
    res = IntegrationResult(t=tt, q=qq, v=vv, n_steps=done, n_force_evals=sysw.nfev,
                            wall_time=time.perf_counter() - start, success=success,
                            message=message, method="generalized_alpha", dt=h,
                            n_jacobian_evals=sysw.njev, n_factorizations=counters["factorizations"],
                            n_newton_iterations=counters["newton"],
                            max_newton_per_step=max_iter_step[0],
                            n_subdivided=counters["subdivisions"], n_redone=counters["redone"])
    return _finish(res, raise_on_failure)
