"""Weighted nonlinear least squares with honest 1-sigma uncertainties, shared by the fits.

Thin layer over :func:`scipy.optimize.least_squares` that adds what every fit here needs:
parameter names, bounds, the covariance cov = (J_w^T J_w)^-1 s^2, where s^2 is the reduced
chi-square (RSS/(n - p) when no measurement uncertainties are given; with given uncertainties
s^2 = max(1, chi2_red), the Birge ratio, so scatter beyond the stated uncertainties widens the
error bars instead of being ignored), and the information criteria used to rank model effects.

*Success* means a stationary point, not only that scipy stopped (docs/model.md §4.2): scipy's
own test must be met (relative cost change ``ftol``, step ``xtol`` or gradient ``gtol``) *and*
the Gauss–Newton step to the optimum of the local linear model, taken on the parameters that are
not held by an active bound (a bound the gradient pushes against) and clipped to the bounds,
must be shorter than ``STATIONARY_SIGMA`` standard deviations (the Mahalanobis length
sqrt(dchi2 / s^2), dchi2 the step's predicted fall of chi^2 and s^2 the covariance scale below),
or below ``ROUND_OFF_STEP`` of every parameter's scale (a fit to noise-free data, whose residual
scatter is the model's own round-off, has standard deviations of that order).
Why both: least squares stops on a small step or a small relative cost change far from the
optimum when the scaling is poor (measured: a fit of EI, a point mass and a tension offset stopped
at chi^2 = 1437 with gradient [1.07e4, -2.66e4, 827]; the optimum of the same model is at chi^2
24). A fit that is not stationary is restarted from where it stopped (``RESTARTS`` times); if it
still is not, the result says so (``success`` False, the distance and the gradient in the message).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize


def aicc(neg2_log_likelihood: float, n: int, k: int) -> float:
    """The corrected Akaike information criterion AICc = -2 ln L + 2 k + 2 k (k + 1)/(n - k - 1)
    of a fit with ``k`` estimated parameters (the error variances included) to ``n`` points; +inf
    when n - k - 1 <= 0 (too few points to rank the model). The one place the criterion is
    computed: every fit and the diagnosis compare models with it (docs/model.md §5)."""
    if n - k - 1 <= 0:
        return float("inf")
    return float(neg2_log_likelihood + 2 * k + 2 * k * (k + 1) / (n - k - 1))


@dataclass
class LsqResult:
    names: list
    x: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    model: np.ndarray          # model at the optimum, at the data points
    residual: np.ndarray       # data - model
    chi2: float                # sum of squared weighted residuals
    dof: int
    success: bool
    message: str
    nfev: int
    grad: np.ndarray           # gradient of 0.5*chi2 at the optimum (should be ~0 inside bounds)
    at_bound: np.ndarray       # parameters that ended on a bound
    distance_sigma: float = 0.0  # Gauss-Newton distance to the local optimum (stationarity)
    jac: np.ndarray | None = None      # d r_w/dx at the optimum, r_w the weighted residuals
    weights: np.ndarray | None = None  # residual weights 1/sigma (ones when unknown)

    @property
    def rss(self) -> float:
        return float(self.residual @ self.residual)

    def aic(self, n=None) -> float:
        """Akaike information criterion (AICc-corrected) for Gaussian errors of unknown scale
        with the fit's own weights: -2 ln L = n ln(chi2/n), chi2 the weighted sum of squares the
        fit minimises (the plain RSS where no uncertainties are given). Why not the unweighted
        RSS: with relative uncertainties the fit and the criterion would judge different
        residuals (measured: an elastic foundation that took chi^2 from 80.5 to 25.9 moved the
        unweighted RSS by so little that its dAICc came out -0.4)."""
        n = len(self.residual) if n is None else n
        return aicc(n * np.log(max(self.chi2, 1e-300) / n), n, len(self.x) + 1)

    def bic(self, n=None) -> float:
        n = len(self.residual) if n is None else n
        k = len(self.x) + 1
        return float(n * np.log(max(self.chi2, 1e-300) / n) + k * np.log(n))


#: Largest Gauss–Newton distance (in standard deviations) to the local optimum at which a result
#: counts as stationary: its values are then within 0.1 sigma of the optimum and its chi^2
#: within 0.01 of the optimum's, far below what ranks models (dAICc of 4).
STATIONARY_SIGMA = 0.1
#: Restarts of a least-squares fit that stopped short of a stationary point.
RESTARTS = 2
#: A Gauss–Newton step below this fraction of every parameter's scale also counts as stationary:
#: below what the models resolve (the drive's exact solves: ~5e-9 relative), as in a fit to
#: noise-free data, whose residual scatter is the models' own round-off.
ROUND_OFF_STEP = 1e-7


def stationarity(J, r_w, x, lower, upper, s2, scale=None) -> dict:
    """How far (in standard deviations) the least-squares point ``x`` is from the optimum of the
    local linear model r_w + J dx (module docstring). ``J`` = d r_w/dx (n, p), ``r_w`` the weighted
    residuals, ``s2`` the covariance scale. Returns {"distance_sigma", "gradient", "active"}:
    the Mahalanobis length of the clipped Gauss–Newton step, the gradient J^T r_w of
    0.5 chi^2, and the parameters held by an active bound."""
    J = np.asarray(J, dtype=float)
    r_w = np.asarray(r_w, dtype=float)
    g = J.T @ r_w
    span = np.maximum(np.abs(upper - lower), 1.0)
    at_lo = np.isfinite(lower) & (x - lower <= 1e-9 * span)
    at_hi = np.isfinite(upper) & (upper - x <= 1e-9 * span)
    # a bound is active when the cost rises into the feasible side (KKT): d(0.5 chi2)/dx >= 0 at
    # a lower bound, <= 0 at an upper one
    active = (at_lo & (g >= 0)) | (at_hi & (g <= 0))
    free = ~active
    dx = np.zeros_like(x)
    if free.any() and J.size:
        dx[free] = -np.linalg.lstsq(J[:, free], r_w, rcond=None)[0]
        dx = np.clip(x + dx, lower, upper) - x
    chi2 = float(r_w @ r_w)
    r_new = r_w + J @ dx
    drop = max(chi2 - float(r_new @ r_new), 0.0)
    s2_ = s2 if np.isfinite(s2) and s2 > 0 else max(chi2 / max(len(r_w), 1), 1e-300)
    ref = np.maximum(np.abs(x), np.abs(np.asarray(scale, dtype=float))) if scale is not None \
        else np.abs(x)
    rel = float(np.max(np.abs(dx) / np.maximum(ref, 1e-300))) if dx.size else 0.0
    return {"distance_sigma": float(np.sqrt(drop / s2_)), "gradient": g, "active": active,
            "relative_step": rel}


def _tolerances(tol) -> dict:
    if isinstance(tol, dict):
        unknown = set(tol) - {"xtol", "ftol", "gtol"}
        if unknown:
            raise ValueError(f"unknown tolerance(s) {sorted(unknown)}")
        return {k: float(tol.get(k, 1e-12)) for k in ("xtol", "ftol", "gtol")}
    return {"xtol": tol, "ftol": tol, "gtol": tol}


def weights(sigma, n: int):
    """(known, w): the residual weights 1/sigma of :func:`fit` when every 1-sigma is finite and
    positive (known), else ones (the scale then comes from the residuals)."""
    known = sigma is not None and bool(np.all(np.isfinite(sigma))) and bool(np.all(np.asarray(sigma) > 0))
    return known, (1.0 / np.asarray(sigma, dtype=float) if known else np.ones(n))


def fit(predict, x0, data, *, names, sigma=None, lower=None, upper=None, x_scale=None,
        max_nfev=200, diff_step=None, jac=None, tol=1e-12, method="trf") -> LsqResult:
    """Minimise sum(((data - predict(x)) / sigma)^2) over x within [lower, upper].

    ``predict(x)`` returns the model at the data points. ``sigma`` the 1-sigma measurement
    uncertainties (None: unknown, estimated from the residuals). Returns an :class:`LsqResult`;
    success is False if the optimiser stopped without meeting its tolerances. ``jac``: optional
    x -> d predict/dx (n_points, n_params), e.g. analytic sensitivities (default: differences).
    ``tol``: xtol = ftol = gtol of :func:`scipy.optimize.least_squares`, or a dict of them
    (``{"xtol": ..., "ftol": ..., "gtol": ...}``; missing ones 1e-12). ``method``: ``trf``
    (default) or ``dogbox`` of :func:`scipy.optimize.least_squares`.
    """
    data = np.asarray(data, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    known, w = weights(sigma, len(data))
    lower = np.full(len(x0), -np.inf) if lower is None else np.asarray(lower, dtype=float)
    upper = np.full(len(x0), np.inf) if upper is None else np.asarray(upper, dtype=float)

    def fun(x):
        return (data - predict(x)) * w

    kw = dict(bounds=(lower, upper), x_scale=x_scale if x_scale is not None else "jac",
              **_tolerances(tol), max_nfev=max_nfev, diff_step=diff_step, method=method,
              jac="2-point" if jac is None else (lambda x: -jac(x) * w[:, None]))
    n, p = len(data), len(x0)
    try:
        res = _least_squares(fun, x0, kw, names)
    except ValueError as exc:
        if "not finite in the initial point" not in str(exc):
            raise
        # the model has no value at the start (e.g. a held tension offset that makes a span
        # force negative): bad input, not a failed fit
        from beltid.errors import InputError

        start = ", ".join(f"{nm} = {v:.4g}" for nm, v in zip(names, x0))
        raise InputError(f"the model gives no finite prediction at the start values ({start}) "
                         "for some data points: a value held fixed (an effect's --set value, a "
                         "config value) makes the model meaningless there, e.g. a span force "
                         "F + dF <= 0 at the lowest tension") from None
    nfev = int(res.nfev)

    typ = None if isinstance(kw["x_scale"], str) else kw["x_scale"]

    def where(r):
        return stationarity(r.jac, r.fun, r.x, lower, upper,
                            covariance_scale(float(r.fun @ r.fun), n - p, known), typ)

    def still(st):
        return st["distance_sigma"] > STATIONARY_SIGMA and st["relative_step"] > ROUND_OFF_STEP

    st, restarts = where(res), 0
    while still(st) and restarts < RESTARTS:
        # why restart rather than tighten: the trust region has shrunk in a badly scaled valley;
        # a fresh start from the point reached, with the other scaling (the Jacobian's own, then
        # the given one), re-opens it
        restarts += 1
        scaling = "jac" if restarts % 2 else kw["x_scale"]
        again = _least_squares(fun, res.x, {**kw, "x_scale": scaling}, names)
        nfev += int(again.nfev)
        if float(again.fun @ again.fun) <= float(res.fun @ res.fun):
            res = again
            st = where(res)
    J = res.jac
    r_w = res.fun
    dof = n - p
    chi2 = float(r_w @ r_w)
    s2 = covariance_scale(chi2, dof, known)
    cov = covariance(J, s2)
    std = np.sqrt(np.abs(np.diag(cov)))
    x = res.x
    model = predict(x)
    span = np.maximum(np.abs(upper - lower), 1.0)
    at_bound = (np.isfinite(lower) & (np.abs(x - lower) < 1e-9 * span)) | (
        np.isfinite(upper) & (np.abs(x - upper) < 1e-9 * span))
    stationary = not still(st)
    ok = bool(res.success) and res.status > 0 and stationary
    msg = res.message
    if bool(res.success) and not stationary:
        msg = (f"least squares stopped {st['distance_sigma']:.3g} sigma from the optimum of its "
               f"local model after {RESTARTS} restarts (not a stationary point: more than "
               f"{STATIONARY_SIGMA:g} sigma); gradient of chi^2/2 "
               + "[" + ", ".join(f"{nm} {g:.3g}" for nm, g in zip(names, st["gradient"])) + "]")
    return LsqResult(list(names), x, std, cov, model, data - model, chi2, dof, ok, msg,
                     nfev, J.T @ r_w, at_bound, float(st["distance_sigma"]), J, w)


def _least_squares(fun, x0, kw, names):
    """:func:`scipy.optimize.least_squares`, with a model that becomes undefined on the way (a
    step or a difference into a region without a prediction: non-finite values in the
    Jacobian) reported as a fit that did not converge (ConvergenceError, exit 3) instead of
    scipy's ValueError."""
    try:
        return optimize.least_squares(fun, x0, **kw)
    except ValueError as exc:
        if "infs or NaNs" not in str(exc):
            raise
        from beltid.errors import ConvergenceError

        raise ConvergenceError("least squares left the region where the model is defined (the "
                               "model gave non-finite values near " + ", ".join(
                                   f"{n} = {v:.4g}" for n, v in zip(names, x0)) + ")") from None


def covariance(J, s2) -> np.ndarray:
    """s^2 (J^T J)^-1, with the parameters the data do not determine set to nan (rows and
    columns): a zero column of J, or a direction the columns cannot tell apart. Computed on the
    column-normalised J (D = column norms, cov = D^-1 (J_n^T J_n)^+ D^-1), so that a parameter
    with a tiny but nonzero sensitivity gets a large variance, not the zero that the
    pseudo-inverse of J^T J gives a direction below its cut-off (measured: a point mass fitted to
    0 kg at a pin had been reported as 1e-14 +- 0 kg, like a value held fixed)."""
    J = np.asarray(J, dtype=float)
    p = J.shape[1]
    d = np.linalg.norm(J, axis=0)
    dead = ~(d > 0)
    cov = np.full((p, p), np.nan)
    live = ~dead
    if live.any():
        Jn = J[:, live] / d[live]
        try:
            U, sv, Vt = np.linalg.svd(Jn, full_matrices=False)
        except np.linalg.LinAlgError:
            return cov
        cut = sv.max() * max(Jn.shape) * np.finfo(float).eps if sv.size else 0.0
        keep = sv > cut
        cn = (Vt[keep].T / sv[keep] ** 2) @ Vt[keep]
        # a parameter with a share in a direction the data do not see is undetermined
        unseen = (Vt[~keep] ** 2).sum(axis=0) > 1e-8 if (~keep).any() else np.zeros(live.sum(), bool)
        c = cn / np.outer(d[live], d[live]) * s2
        c[unseen, :] = np.nan
        c[:, unseen] = np.nan
        cov[np.ix_(live, live)] = c
    return cov


def covariance_scale(chi2: float, dof: int, known: bool) -> float:
    """The covariance scale s^2: the Birge ratio max(1, chi2/dof) with known uncertainties, the
    residual variance chi2/dof without (module docstring)."""
    if known:
        return max(1.0, chi2 / dof) if dof > 0 else 1.0
    return chi2 / dof if dof > 0 else np.nan
