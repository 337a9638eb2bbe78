"""Weighted nonlinear least squares with honest 1-sigma uncertainties, shared by the fits.

Thin layer over :func:`scipy.optimize.least_squares` that adds what every fit here needs:
parameter names, bounds, the covariance cov = (J_w^T J_w)^-1 s^2, where s^2 is the reduced
chi-square (RSS/(n - p) when no measurement uncertainties are given; with given uncertainties
s^2 = max(1, chi2_red), the Birge ratio, so scatter beyond the stated uncertainties widens the
error bars instead of being ignored), and the information criteria used to rank model effects.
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

    @property
    def rss(self) -> float:
        return float(self.residual @ self.residual)

    def aic(self, n=None) -> float:
        """Akaike information criterion for Gaussian errors of unknown variance (AICc-corrected)."""
        n = len(self.residual) if n is None else n
        return aicc(n * np.log(max(self.rss, 1e-300) / n), n, len(self.x) + 1)

    def bic(self, n=None) -> float:
        n = len(self.residual) if n is None else n
        k = len(self.x) + 1
        return float(n * np.log(max(self.rss, 1e-300) / n) + k * np.log(n))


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

    try:
        res = optimize.least_squares(fun, x0, bounds=(lower, upper),
                                     x_scale=x_scale if x_scale is not None else "jac",
                                     **_tolerances(tol), max_nfev=max_nfev,
                                     diff_step=diff_step, method=method,
                                     jac="2-point" if jac is None else
                                     (lambda x: -jac(x) * w[:, None]))
    except ValueError as exc:
        if "not finite in the initial point" not in str(exc):
            raise
        # the model has no value at the start (e.g. a held tension offset that makes a span
        # force negative): bad input, not a failed fit
        from beltid.errors import InputError

        start = ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, x0))
        raise InputError(f"the model gives no finite prediction at the start values ({start}) "
                         "for some data points: a value held fixed (an effect's --set value, a "
                         "config value) makes the model meaningless there, e.g. a span force "
                         "F + dF <= 0 at the lowest tension") from None
    J = res.jac
    r_w = res.fun
    n, p = len(data), len(x0)
    dof = n - p
    chi2 = float(r_w @ r_w)
    if known:
        s2 = max(1.0, chi2 / dof) if dof > 0 else 1.0
    else:
        s2 = chi2 / dof if dof > 0 else np.nan
    try:
        cov = np.linalg.pinv(J.T @ J) * s2
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.nan)
    # an unidentifiable parameter (zero column of J) has no finite uncertainty
    dead = np.linalg.norm(J, axis=0) == 0
    cov[dead, :] = np.nan
    cov[:, dead] = np.nan
    std = np.sqrt(np.abs(np.diag(cov)))
    x = res.x
    model = predict(x)
    span = np.maximum(np.abs(upper - lower), 1.0)
    at_bound = (np.isfinite(lower) & (np.abs(x - lower) < 1e-9 * span)) | (
        np.isfinite(upper) & (np.abs(x - upper) < 1e-9 * span))
    ok = bool(res.success) and res.status > 0
    return LsqResult(list(names), x, std, cov, model, data - model, chi2, dof, ok, res.message,
                     int(res.nfev), J.T @ r_w, at_bound)
