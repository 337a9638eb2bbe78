"""Static equilibrium: Newton with the analytic tangent, backtracking line search and load stepping.

The residual is ``f(q, v=0, t)`` of the system protocol (external + contact - elastic forces).
Load stepping is a Newton homotopy: step ``k`` solves ``f(q) = (1 - lam_k) f(q_init)``, lam from 0 to 1,
so the initial guess solves step 0 exactly; a step that fails is halved (down to 1/1024).

Regularisation of the drive statics
-----------------------------------
With pulleys that may rotate, or with fixed pulleys and frictionless contact, the closed belt can slide
round the pulleys as a rigid body: the static tangent is singular. With friction in the static
solve the span tension would depend on the load path (measured with Exudyn on this rig). A builder
therefore stores a *static regularisation* in ``system.info["static"]``: DOFs fixed during the solve
(the pulley angles when they are free), DOFs released, and the friction law used (``"none"``:
frictionless contact); and it adds a static-only grounded spring (``add_point_spring``) on the
tangential displacement of one belt material point (the belt point at the far side of pulley 1,
where by the top-bottom symmetry of the drive its tangential coordinate y is exactly 0 at
equilibrium, whatever the slider position). The spring removes the rigid sliding mode, and by
symmetry carries no load (its force is reported in ``StaticState.info["constraint_reaction"]``),
so the slider force 2F sets the span tension exactly. After the solve the
equilibrium becomes the system's reference configuration and every stick anchor is put there, so
the sticking (penalty-stick) contact of the dynamic model starts with zero tangential force.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla

from ..errors import ConvergenceError


@dataclass
class StaticState:
    """Equilibrium of a system: ``q_full`` (full coordinates), ``q`` (free DOFs of the system passed
    in), residual norm (N), Newton iterations, and builder-specific results in ``info`` (e.g. the
    realised span tensions in N)."""

    q_full: np.ndarray
    q: np.ndarray
    residual_norm: float
    iterations: int
    info: dict = field(default_factory=dict)


def static_variant(system):
    """The system with its static regularisation applied (see module docstring)."""
    reg = system.info.get("static")
    if not reg:
        return system
    return system.with_fixed(reg.get("fix", ()), release=reg.get("release", ()),
                             friction=reg.get("friction"), static_springs=True)


def newton(residual, jacobian, x0, *, atol, max_iter=50, line_search=True, what="static equilibrium",
           polish=0, chord=None, floor=0.0):
    """Damped Newton on ``residual(x) = 0`` with ``jacobian(x) = -d residual/dx`` (the K convention).

    ``polish``: after reaching ``atol``, up to this many further full Newton steps, each kept only
    while the residual still falls at least fourfold (quadratic convergence), i.e. down to the
    round-off floor. Used where the solution feeds a finite-difference derivative (the drive's
    frequencies vs EI in a fit).
    ``chord``: a factorised tangent near x0 (``splu`` object) to iterate with first (chord
    method: residual evaluations and back-substitutions only) while each step reduces the
    residual at least fourfold; the first step that does not falls back to Newton. A start
    already within ~1e-6 of the solution (a continuation predictor, a small change of the belt
    length) then costs no tangent at all. Returns (x, residual norm, iterations, the last
    factorisation). ``floor``: a residual (N) at the round-off level of the residual itself
    (:func:`roundoff_floor`); Newton that stalls (3 steps without halving the residual) at or
    below max(100 atol, floor) has converged. Raises ConvergenceError with the residual norm."""
    x = np.array(x0, dtype=float)
    r = residual(x)
    rn = np.linalg.norm(r, np.inf)
    lu = chord
    its = 0
    # chord steps while they contract fourfold, past atol down to the round-off floor
    while lu is not None and rn > 0.0 and its < max_iter:
        dx = lu.solve(r)
        x1 = x + dx
        r1 = residual(x1)
        rn1 = np.linalg.norm(r1, np.inf)
        its += 1
        # a step that meets the tolerance counts even without a fourfold contraction: the
        # tolerance sits near the round-off floor of the residual, where no step contracts
        # (measured: the belt-length re-solve of the drive fell to Newton and polish for 2
        # tangents it did not need)
        if not (np.isfinite(rn1) and (rn1 <= 0.25 * rn or rn1 <= min(rn, atol))):
            break
        x, r, rn = x1, r1, rn1
    if rn <= atol:
        return x, rn, its, lu
    lu = None
    best, stall = rn, 0
    for it in range(1, max_iter + 1):
        if not np.isfinite(rn):
            break
        if rn <= atol:
            return _polish(residual, jacobian, x, r, rn, it - 1 + its, polish, lu)
        K = jacobian(x).tocsc()
        try:
            lu = spla.splu(K)
            dx = lu.solve(r)
        except RuntimeError as exc:  # exactly singular
            raise ConvergenceError(f"{what}: singular tangent stiffness ({exc}); residual norm {rn:.3e} N")
        if not np.all(np.isfinite(dx)):
            break
        step, x_try, r_try, rn_try = _line_search(residual, x, r, rn, dx, line_search)
        x, r, rn = x_try, r_try, rn_try
        # stagnation at round-off level (penalty contact points toggling at g = 0)
        stall = stall + 1 if rn >= 0.5 * best else 0
        best = min(best, rn)
        if (stall >= 3 and rn <= max(100 * atol, floor)) or \
                (np.linalg.norm(step * dx, np.inf) <= 1e-15 * max(1.0, np.linalg.norm(x, np.inf)) and rn <= 1e3 * atol):
            return x, rn, it + its, lu
    raise ConvergenceError(f"{what} did not converge: residual norm {rn:.3e} N after {max_iter} Newton "
                           f"iterations (tolerance {atol:.3e} N"
                           + (f", round-off floor x {ROUNDOFF_FACTOR:g}: {floor:.3e} N" if floor else "")
                           + ")")


def _polish(residual, jacobian, x, r, rn, its, n, lu=None):
    # the first step reuses the last Newton factorisation (a chord step): one iteration away
    # from the solution its tangent error is second order, far below what the step must remove
    # at the round-off floor, so it polishes as well as a fresh tangent (one tangent assembly and
    # LU, ~6 ms at 96 elements, per static solve saved)
    for i in range(int(n)):
        if rn == 0.0:
            break
        try:
            if i > 0 or lu is None:
                lu = spla.splu(jacobian(x).tocsc())
            dx = lu.solve(r)
        except RuntimeError:
            break
        x1 = x + dx
        r1 = residual(x1)
        rn1 = np.linalg.norm(r1, np.inf)
        if not rn1 <= 0.25 * rn:
            break
        x, r, rn, its = x1, r1, rn1, its + 1
    return x, rn, its, lu


def _line_search(residual, x, r, rn, dx, enabled=True, max_evals=10):
    """Step length along the Newton direction dx: (step, x_new, r_new, |r_new|_inf).

    The statics are conservative (frictionless contact), so the residual is minus the gradient of
    the potential energy Pi and Newton's direction descends it where K is positive definite
    (slope s(a) = r(x + a dx) . dx = -dPi/da, s(0) = r K^-1 r > 0). The step is then searched on
    the slope (regula falsi on s, doubling while s > 0): accepted when |s| <= s(0)/2 or the
    residual has dropped tenfold. This takes long steps where the stiff penalty contact makes
    the residual norm a poor merit function (halving on |r| needed ~30 iterations from the
    drive's initial guess, the slope search 7-12). When s(0) <= 0 (indefinite tangent) it falls
    back to halving the step until |r|_inf decreases."""
    if not enabled:
        r1 = residual(x + dx)
        return 1.0, x + dx, r1, np.linalg.norm(r1, np.inf)
    s0 = float(r @ dx)
    if s0 > 0:
        a_lo, s_lo, a_hi, s_hi, a = 0.0, s0, None, None, 1.0
        best = None
        for _ in range(max_evals):
            r1 = residual(x + a * dx)
            rn1 = np.linalg.norm(r1, np.inf)
            if not np.isfinite(rn1):
                a_hi, s_hi = a, None
                a = 0.5 * (a_lo + a)
                continue
            s1 = float(r1 @ dx)
            if best is None or abs(s1) < best[0]:
                best = (abs(s1), a, r1, rn1)
            if abs(s1) <= 0.5 * s0 or rn1 <= 0.1 * rn:
                return a, x + a * dx, r1, rn1
            if s1 > 0:                       # still downhill
                a_lo, s_lo = a, s1
                if a_hi is None:
                    if a >= 4.0:
                        break
                    a = 2.0 * a
                    continue
            else:
                a_hi, s_hi = a, s1
            # regula falsi on the bracket [a_lo, a_hi] (bisection when the slope is unknown)
            a = a_lo + (a_hi - a_lo) * (s_lo / (s_lo - s_hi) if s_hi is not None else 0.5)
        if best is not None:
            _, a, r1, rn1 = best
            return a, x + a * dx, r1, rn1
    step = 1.0
    while True:
        x_try = x + step * dx
        r_try = residual(x_try)
        rn_try = np.linalg.norm(r_try, np.inf)
        if rn_try < rn or step < 1e-3:
            return step, x_try, r_try, rn_try
        step *= 0.5


#: The static tolerance is at least this many times the residual's round-off floor.
ROUNDOFF_FACTOR = 8.0


def roundoff_floor(K, x) -> float:
    """Round-off floor (N) of the static residual at coordinates ``x``: eps max_i sum_j |K_ij x_j|,
    the change of the residual when every coordinate moves by one unit in the last place. The
    coordinates are absolute (positions ~0.5 m, slopes ~1), and the bending stiffness of short
    elements is large (EI/L^3), so the floor grows with the mesh: measured on the 5PK1200 drive at
    198 N (free pulleys) 1.2e-8, 5.2e-8, 1.1e-6, 1.9e-5, 2.4e-4 N at 48, 96, 192, 384, 768
    elements, within a factor 0.7-1.2 of this estimate, against a fixed tolerance of
    1e-10 x the force scale (4e-8 to 4e-7 N): Newton stalled at the floor and 384 or 768 elements
    never converged (issue 23)."""
    return float(np.finfo(float).eps * np.max(abs(K) @ np.abs(x), initial=0.0))


def solve_static(system, q_full0=None, *, t=0.0, rtol=1e-10, max_iter=40, load_steps=1,
                 adopt=True, polish=0, chord=None) -> StaticState:
    """Static equilibrium of ``system`` (rates zero) under its static regularisation.

    ``q_full0``: initial guess (full coordinates; default the system's reference configuration).
    ``rtol``: residual tolerance relative to the force scale (largest of the applied loads and the
    initial internal forces, at least 1 N); on fine meshes, where the residual's round-off floor
    (:func:`roundoff_floor`) lies above it, Newton that stalls within :data:`ROUNDOFF_FACTOR`
    times the floor has converged (``info``: ``tolerance_N``, ``roundoff_floor_N``). ``load_steps``: initial number of homotopy steps.
    ``polish``: extra Newton steps down to the round-off floor once converged (see :func:`newton`).
    ``chord``: a factorised static tangent near the start to iterate with first (:func:`newton`);
    the last factorisation is returned in ``info["tangent_lu"]`` for the next solve nearby.
    With ``adopt`` the equilibrium becomes ``system``'s reference configuration and stick anchors
    are reset there. Raises ConvergenceError (with the residual norm) when Newton fails.
    """
    s = static_variant(system)
    base = (system.q_ref if q_full0 is None else np.asarray(q_full0, float)).copy()
    x0 = base[s.free]
    zero_v = np.zeros(s.n_dof)

    def f(x):
        return s.forces_full(s.expand(x, base), s.expand_v(zero_v), t)[s.free]

    def K(x):
        return s.force_jacobians_full_base(x, base, t)

    r0 = f(x0)
    scale = max(1.0, np.linalg.norm(s.Q0, np.inf), np.linalg.norm(r0, np.inf))
    floor = roundoff_floor(K(x0), x0)
    atol = rtol * scale
    x, rn, iters = x0, np.linalg.norm(r0, np.inf), 0
    lam, dlam = 0.0, 1.0 / max(1, int(load_steps))
    last_err = None
    while lam < 1.0:
        target = min(1.0, lam + dlam)
        shift = (1.0 - target) * r0
        try:
            x_new, rn, it, lu = newton(lambda z: f(z) - shift, K, x, atol=atol, max_iter=max_iter,
                                       floor=ROUNDOFF_FACTOR * floor,
                                       polish=polish if target >= 1.0 else 0,
                                       chord=chord if lam == 0.0 and target >= 1.0 else None)
        except ConvergenceError as err:
            last_err = err
            dlam *= 0.5
            if dlam < 1.0 / 1024:
                raise ConvergenceError(f"static equilibrium: load stepping failed at load factor {lam:.4f}; "
                                       f"{last_err}") from None
            continue
        x, lam, iters = x_new, target, iters + it
        dlam = min(2 * dlam, 1.0)
    q_full = s.expand(x, base)
    info = {"force_scale_N": scale, "tangent_lu": lu, "roundoff_floor_N": floor,
            "tolerance_N": max(atol, ROUNDOFF_FACTOR * floor)}
    # load carried by the regularisation (fixed-only-in-statics DOFs and static springs), ~0 N
    reg = system.info.get("static") or {}
    extra = [i for i in reg.get("fix", ()) if not system.fixed_mask[i]]
    if extra or s._spring_ops:
        zero = np.zeros(system.n_full)
        f_reg = s.forces_full(q_full, zero, t) - s.with_fixed(static_springs=False).forces_full(q_full, zero, t)
        react = [float(np.max(np.abs(f_reg)))] if s._spring_ops else []
        if extra:
            react.append(float(np.max(np.abs(s.forces_full(q_full, zero, t)[extra]))))
        info["constraint_reaction"] = max(react)
    if adopt:
        system.adopt_equilibrium(q_full)
    measure = system.info.get("measure_static")
    if measure is not None:
        info.update(measure(system, q_full))
    return StaticState(q_full, q_full[system.free].copy(), float(rn), iters, info)
