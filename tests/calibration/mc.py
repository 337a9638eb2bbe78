"""Monte-Carlo bookkeeping of the calibration tests: the reported 1-sigma against the scatter of
the estimates over many noise draws, and the coverage of +-2 sigma.

The reference is the linear-regression theory of a least-squares estimate with Gaussian noise of
1-sigma sigma: the estimate x is normal about the truth with std sigma_x; the residual
chi-square X (in units of the true sigma) is chi2(dof), independent of x. A fit reports

- with the noise stated as c sigma (c = 1 honest, 1/3 understated) and the Birge-ratio inflation
  (docs/model.md §4.1): s^2 = sigma_x^2 max(c^2, X/dof);
- with the noise not stated (estimated from the residuals): s^2 = sigma_x^2 X/dof (c = 0).

So E[s^2]/sigma_x^2 = E[max(c^2, X/dof)] and the coverage of +-2 s is
E[P(|Z| < 2 sqrt(max(c^2, X/dof)))]: :func:`expected` integrates both over the chi-square
density (c = 0 gives the Student-t coverage P(|t_dof| < 2), e.g. 0.816 for 2 dof; c = 1 gives a
little more than 0.9545, the floor never narrows the interval).

Checked per test (N draws, estimates x_i with reported s_i):

- ``std_ratio`` = sqrt(mean s_i^2) / std(x_i, ddof=1) against sqrt(E[max(c^2, X/dof)]). Its
  sampling 1-sigma, relative: 1/sqrt(2 (N - 1)) from the sample std, plus Var(max(c^2, X/dof)) /
  (4 N E[.]^2) from the reported sigmas (:func:`expected` returns the combination);
- ``coverage2`` = fraction with |x_i - truth| < 2 s_i against the expected coverage, binomial
  1-sigma sqrt(p (1 - p)/N).

Tolerances are stated in multiples of these sampling sigmas (``tol_sd``, 4 by default: a
calibrated fit fails with probability < 1e-4 per check, for any seed).
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, stats


def std_ratio(est, std) -> float:
    est, std = np.asarray(est, float), np.asarray(std, float)
    return float(np.sqrt(np.mean(std**2)) / np.std(est, ddof=1))


def coverage2(est, std, truth) -> float:
    est, std = np.asarray(est, float), np.asarray(std, float)
    return float(np.mean(np.abs(est - truth) < 2.0 * std))


def expected(dof: float | None, c: float = 0.0, n_draws: int = 1) -> dict:
    """{'ratio', 'ratio_sd', 'cover', 'cover_sd'} of a calibrated fit (module docstring):
    ``dof`` residual degrees of freedom (None: the noise is known exactly and used as is),
    ``c`` the stated noise over the true one (0: not stated)."""
    if dof is None:
        m1, var, cov = c**2, 0.0, float(stats.norm.cdf(2 * c) - stats.norm.cdf(-2 * c))
    else:
        pdf = stats.chi2(dof).pdf

        def g(x):
            return max(c**2, x / dof)

        lim = stats.chi2(dof).ppf(1 - 1e-12)
        pts = [c**2 * dof] if 0 < c**2 * dof < lim else None
        m1 = integrate.quad(lambda x: g(x) * pdf(x), 0, lim, points=pts, limit=200)[0]
        m2 = integrate.quad(lambda x: g(x) ** 2 * pdf(x), 0, lim, points=pts, limit=200)[0]
        var = m2 - m1**2
        cov = integrate.quad(lambda x: (2 * stats.norm.cdf(2 * np.sqrt(g(x))) - 1) * pdf(x),
                             0, lim, points=pts, limit=200)[0]
    r = float(np.sqrt(m1))
    rsd = r * float(np.sqrt(1.0 / (2.0 * max(n_draws - 1, 1)) + var / (4.0 * n_draws * m1**2)))
    return {"ratio": r, "ratio_sd": rsd, "cover": float(cov),
            "cover_sd": float(np.sqrt(cov * (1 - cov) / n_draws))}


def check(est, std, truth, *, dof=None, c=0.0, tol_sd=4.0, label="") -> dict:
    """Assert the std ratio and the +-2 sigma coverage of the draws against :func:`expected`
    within ``tol_sd`` sampling sigmas each. Returns the figures (for messages and reports)."""
    n = len(est)
    e = expected(dof, c, n)
    r, cv = std_ratio(est, std), coverage2(est, std, truth)
    assert abs(r - e["ratio"]) < tol_sd * e["ratio_sd"], (
        f"{label}: reported/scatter = {r:.3f}, expected {e['ratio']:.3f} +- "
        f"{tol_sd * e['ratio_sd']:.3f} ({n} draws)")
    assert abs(cv - e["cover"]) < tol_sd * e["cover_sd"], (
        f"{label}: +-2 sigma coverage {cv:.3f}, expected {e['cover']:.3f} +- "
        f"{tol_sd * e['cover_sd']:.3f} ({n} draws)")
    return {"ratio": r, "coverage": cv, **{f"expected_{k}": v for k, v in e.items()}}
