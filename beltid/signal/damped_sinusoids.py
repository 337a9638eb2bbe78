"""Sums of exponentially damped sinusoids, equation (S1) of :mod:`beltid.signal.frequencies`: the
model, its joint nonlinear least-squares fit with 1-sigma uncertainties, first estimates.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from beltid.errors import InputError
from beltid.signal.spectrum import TWO_PI, _MIN_SAMPLES, _as_signal, _check_not_constant, _one_blas_thread

# ---------------------------------------------------------------------------------------------------
# damped sinusoids: model and nonlinear least squares


def damped_sinusoids(t, frequencies_Hz, damping_ratios, amplitudes, phases_rad, offset=0.0, t_ref=None):
    """Evaluate (S1): c + sum_k A_k exp(-zeta_k w_k tau) cos(w_dk tau + phi_k), tau = t - t_ref.

    ``frequencies_Hz`` undamped natural (w_k = 2 pi f_k, w_dk = w_k sqrt(1 - zeta_k^2)); ``t_ref``
    defaults to t[0]. Scalars or arrays of equal length K; returns an array like ``t``.
    """
    t = np.asarray(t, dtype=float)
    f, z, A, ph = (np.atleast_1d(np.asarray(v, dtype=float))
                   for v in (frequencies_Hz, damping_ratios, amplitudes, phases_rad))
    tau = t - (t.flat[0] if t_ref is None else t_ref)
    wn = TWO_PI * f
    wd = wn * np.sqrt(1.0 - z**2)
    arg = np.multiply.outer(tau, wd) + ph
    return offset + (A * np.exp(-np.multiply.outer(tau, z * wn)) * np.cos(arg)).sum(axis=-1)


class DampedSinusoidFit(OptimizeResult):
    """Result of :func:`fit_damped_sinusoids` (an ``OptimizeResult``: a dict with attribute access).

    Per mode k (arrays of length K, sorted as the start values were given):

    ``frequencies_Hz`` / ``frequencies_Hz_std``   undamped natural frequency f_k (Hz) and 1-sigma
    ``damped_frequencies_Hz``                     omega_dk / (2 pi)
    ``damping_ratios`` / ``damping_ratios_std``   zeta_k (1), may come out negative for a growing signal
    ``decay_rates`` / ``decay_rates_std``         sigma_k = zeta_k omega_k (1/s)
    ``amplitudes`` / ``amplitudes_std``           A_k at ``t_ref``, unit of y
    ``phases_rad`` / ``phases_rad_std``           phi_k at ``t_ref`` (rad, in (-pi, pi])

    and ``offset`` / ``offset_std`` (c, unit of y; 0 when not fitted), ``residuals`` y - model,
    ``fitted`` the model at t, ``noise_std`` s = sqrt(RSS / (N - p)), ``cov`` the covariance of
    ``names`` = [f_1, zeta_1, A_1, phi_1, ..., c] (the 1-sigma values are its square-rooted diagonal),
    ``x`` / ``x_cov`` the internal parameters (omega_d, sigma, a, b per mode, c) and their
    covariance, ``t_ref``, ``success``, ``status``, ``message``, ``nfev``, ``at_bound`` (per mode: a
    frequency or decay bound is active, so its std is not meaningful).
    """


def _design(tau, wd, sig):
    """E cos, E sin blocks (N x K) of the linear part of (S1) in the a, b parametrisation."""
    arg = np.multiply.outer(tau, wd)
    E = np.exp(-np.multiply.outer(tau, sig))
    return E * np.cos(arg), E * np.sin(arg)


def _unpack(x, K, offset):
    p = x[: 4 * K].reshape(K, 4)
    return p[:, 0], p[:, 1], p[:, 2], p[:, 3], (x[4 * K] if offset else 0.0)


@_one_blas_thread
def fit_damped_sinusoids(t, y, f0, zeta0=0.01, offset=True, *, t_ref=None, max_shift_Hz=None,
                         max_nfev=None, source="", name=""):
    """Nonlinear least-squares fit of (S1) to ``y(t)``: frequencies, damping ratios, amplitudes, phases.

    ``f0`` (Hz, undamped natural) and ``zeta0`` (scalar or per mode) are the start values; the
    frequencies must be within about 1/(2 T_eff) of the optimum, T_eff = min(T, 1/sigma), as a
    zero-padded spectrum peak or :func:`esprit` gives them (:func:`first_estimates` does both).
    Amplitudes and phases need no start: they are solved linearly for the start frequencies.

    Internally each mode is y_k = exp(-sigma tau) (a cos(omega_d tau) + b sin(omega_d tau)), with
    A = hypot(a, b), phi = atan2(-b, a), omega = hypot(omega_d, sigma), zeta = sigma/omega; this is
    well conditioned (no phase wrap, no singularity at A = 0) and its Jacobian is analytic. The
    problem is solved by scipy.optimize.least_squares (Levenberg-Marquardt, or the trust-region
    reflective method when ``max_shift_Hz`` bounds each damped frequency to start +- shift), scaled by
    the Jacobian's column norms. The covariance is s^2 (J^T J)^-1 with s^2 = RSS/(N - p), computed by
    an SVD of the column-scaled Jacobian and carried to (f, zeta, A, phi) by the delta method: honest
    for white noise; coloured (e.g. low-pass filtered) noise makes it optimistic.

    Does not need uniform sampling. Returns a :class:`DampedSinusoidFit`. Raises
    :class:`~beltid.errors.InputError` for NaN, mismatched lengths, too few samples or a constant y.
    """
    t = np.asarray(t, dtype=float)
    y = _as_signal(y, source=source, name=name)
    if t.shape != y.shape:
        raise InputError(f"time axis ({t.size} samples) and signal ({y.size}) differ in length",
                         path=source or None)
    f0 = np.atleast_1d(np.asarray(f0, dtype=float))
    K = f0.size
    zeta0 = np.broadcast_to(np.asarray(zeta0, dtype=float), (K,)).copy()
    p = 4 * K + int(bool(offset))
    if t.size < max(_MIN_SAMPLES, p + 2):
        raise InputError(f"record too short: {t.size} samples for {p} parameters", path=source or None)
    if not np.all(np.isfinite(t)):
        raise InputError("time axis: non-finite value", path=source or None, column="time_s")
    _check_not_constant(y, source=source, name=name)
    if np.any(f0 <= 0) or not np.all(np.isfinite(f0)):
        raise InputError(f"start frequencies must be positive and finite, got {f0}")

    tr = float(t[0] if t_ref is None else t_ref)
    tau = t - tr
    ys = float(np.max(np.abs(y - np.mean(y)))) or 1.0  # work on y/ys: amplitudes O(1)
    yn = y / ys

    wn0 = TWO_PI * f0
    wd0 = wn0 * np.sqrt(np.clip(1.0 - zeta0**2, 1e-6, None))
    sg0 = zeta0 * wn0
    C, S = _design(tau, wd0, sg0)
    B = np.hstack([C, S] + ([np.ones((tau.size, 1))] if offset else []))
    lin, *_ = np.linalg.lstsq(B, yn, rcond=None)
    x0 = np.empty(p)
    x0[0:4 * K:4], x0[1:4 * K:4], x0[2:4 * K:4], x0[3:4 * K:4] = wd0, sg0, lin[:K], lin[K:2 * K]
    if offset:
        x0[-1] = lin[-1]

    def model_parts(x):
        wd, sg, a, b, c = _unpack(x, K, offset)
        C, S = _design(tau, wd, sg)
        return wd, sg, a, b, c, C, S

    def fun(x):
        _, _, a, b, c, C, S = model_parts(x)
        return C @ a + S @ b + c - yn

    def jac(x):
        wd, sg, a, b, _, C, S = model_parts(x)
        m = C * a + S * b                       # N x K: each mode's contribution
        J = np.empty((tau.size, p))
        J[:, 0:4 * K:4] = tau[:, None] * (S * (-a) + C * b)   # d/d omega_d
        J[:, 1:4 * K:4] = -tau[:, None] * m                    # d/d sigma
        J[:, 2:4 * K:4] = C                                    # d/d a
        J[:, 3:4 * K:4] = S                                    # d/d b
        if offset:
            J[:, -1] = 1.0
        return J

    if max_shift_Hz is not None:
        shift = TWO_PI * np.broadcast_to(np.asarray(max_shift_Hz, dtype=float), (K,))
        lo = np.full(p, -np.inf)
        hi = np.full(p, np.inf)
        lo[0:4 * K:4], hi[0:4 * K:4] = np.maximum(wd0 - shift, 1e-9 * wd0), wd0 + shift
        lo[1:4 * K:4], hi[1:4 * K:4] = -0.1 * wd0, 0.7 * wd0
        span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
        x0 = np.clip(x0, lo + 1e-9 * span, hi - 1e-9 * span)
        res = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac",
                            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev or 200 * p)
        tol = 1e-6 * (hi - lo)
        act = (np.abs(res.x - lo) < tol) | (np.abs(hi - res.x) < tol)
        at_bound = (act[0:4 * K:4] | act[1:4 * K:4])
    else:
        res = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac",
                            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_nfev or 100 * (p + 1))
        at_bound = np.zeros(K, bool)

    x = res.x
    r = res.fun
    J = jac(x)
    dof = max(tau.size - p, 1)
    s2 = float(r @ r) / dof
    # covariance of x via an SVD of the column-scaled Jacobian (the scales differ by many decades)
    cn = np.linalg.norm(J, axis=0)
    cn[cn == 0] = 1.0
    _, sv, Vt = np.linalg.svd(J / cn, full_matrices=False)
    sv = np.maximum(sv, sv[0] * 1e-12)
    cov_x = s2 * ((Vt.T / sv**2) @ Vt) / np.outer(cn, cn)

    wd, sg, a, b, c = _unpack(x, K, offset)
    wn = np.hypot(wd, sg)
    A = np.hypot(a, b)
    Asafe = np.where(A > 0, A, np.finfo(float).tiny)
    # delta method: G = d(f, zeta, A, phi, c) / d(omega_d, sigma, a, b, c), block diagonal per mode
    G = np.zeros((p, p))
    for k in range(K):  # loop over modes (a handful), not samples
        i = 4 * k
        G[i, i], G[i, i + 1] = wd[k] / (TWO_PI * wn[k]), sg[k] / (TWO_PI * wn[k])
        G[i + 1, i], G[i + 1, i + 1] = -sg[k] * wd[k] / wn[k] ** 3, wd[k] ** 2 / wn[k] ** 3
        G[i + 2, i + 2], G[i + 2, i + 3] = a[k] / Asafe[k], b[k] / Asafe[k]
        G[i + 3, i + 2], G[i + 3, i + 3] = b[k] / Asafe[k] ** 2, -a[k] / Asafe[k] ** 2
    if offset:
        G[-1, -1] = 1.0
    cov = G @ cov_x @ G.T
    unit = np.ones(p)
    unit[2:4 * K:4] = ys
    if offset:
        unit[-1] = ys
    cov = cov * np.outer(unit, unit)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    unit_x = np.ones(p)
    unit_x[2:4 * K:4] = unit_x[3:4 * K:4] = ys
    if offset:
        unit_x[-1] = ys
    names = [f"{q}_{k + 1}" for k in range(K) for q in ("f", "zeta", "A", "phi")] + (["c"] if offset else [])

    ok = bool(res.success) and np.all(np.isfinite(std))
    return DampedSinusoidFit(
        frequencies_Hz=wn / TWO_PI, frequencies_Hz_std=std[0:4 * K:4],
        damped_frequencies_Hz=wd / TWO_PI,
        damping_ratios=sg / wn, damping_ratios_std=std[1:4 * K:4],
        decay_rates=sg.copy(), decay_rates_std=np.sqrt(np.clip(np.diag(cov_x)[1:4 * K:4], 0, None)),
        amplitudes=A * ys, amplitudes_std=std[2:4 * K:4],
        phases_rad=np.arctan2(-b, a), phases_rad_std=std[3:4 * K:4],
        offset=float(c) * ys if offset else 0.0, offset_std=float(std[-1]) if offset else 0.0,
        residuals=-r * ys, fitted=(yn + r) * ys, noise_std=np.sqrt(s2) * ys,
        cov=cov, names=names, x=x * unit_x, x_cov=cov_x * np.outer(unit_x, unit_x), t_ref=tr,
        at_bound=at_bound,
        success=ok, status=res.status, nfev=res.nfev,
        message=f"{res.message} (covariance not finite)" if res.success and not ok else res.message,
    )
