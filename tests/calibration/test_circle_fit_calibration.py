"""The circle fit's loss-factor 1-sigma over many noise draws of a single-mode receptance made
here, H = A / ((2 pi)^2 (f_r^2 - f^2 + i eta f_r^2)) (the hysteretic mode of docs/model.md §4.3,
written out; no beltid code), with complex white noise of 1 % of the circle's diameter.

The 1-sigma is the first-order propagation of the FRF's noise through the whole estimate (circle,
angles, angle law, diagonal mean of (12); signal/circle_fit.py ``_noise_std``), with the noise
level the larger of the circle's residual variance (n - 3 degrees of freedom) and the FRF's local
noise (second differences of the single-mode residual over four band widths on each side): the
Birge-ratio rule of docs/model.md §4.1 with the local noise as the stated noise. So the expected
reported/scatter ratio and +-2 sigma coverage are those of ``mc.expected(n - 3, c=1)``: 1.035 and
96.0 % for the 64 points at 24 lines per half-power band, 1.074 and 96.4 % for 16 points at 6
lines, 1.127 and 96.6 % for 7 points at 2.4 lines. Checked within 4 sampling sigmas (150 draws:
about 6 % on the ratio, 1.6 % on the coverage; 600 draws of the cheap 7-point fits at 2.4 lines,
3.4 % and 0.74 %, so that the circle's 4 degrees of freedom alone, 88-91 %, would fail).

Measured on this branch: 0.93 / 93 %, 1.07 / 96 %, 1.16 / 96.5 % (400 other draws with the
circle's noise alone: ratios 1.04, 1.03, 0.97). Before: the spread of the diagonal values was the
1-sigma, 2.79x the scatter at 24 lines (the spread of single pair values, not the error of their
mean: the pairs share their points) and 1.48x at 6; at 2.4 lines (resolution-limited) it was
0.98x but +-2 sigma covered only 88 %: the spread of 4-5 pairs plus terms for the angle law's
disagreement and the natural frequency's place that are noise themselves, and a noise level of
4 degrees of freedom covers no more than Student's t (88.4 % for t_4).
"""

import numpy as np
import pytest

from beltid.io.types import FRF
from beltid.signal import circle_fit as cf
from tests.calibration import mc

FR, ETA = 60.0, 0.02
N_DRAWS = 150


def receptance(f):
    return 1.0 / ((2 * np.pi) ** 2 * (FR**2 - f**2 + 1j * ETA * FR**2))


def _draws(df, rel_noise, n_draws, seed0):
    f = np.arange(40.0, 80.0, df)
    H0 = receptance(f)
    D = 1.0 / ((2 * np.pi * FR) ** 2 * ETA)        # the circle's diameter
    est, std, npts = [], [], []
    for s in range(n_draws):
        rng = np.random.default_rng(seed0 + s)
        n = rel_noise * D / np.sqrt(2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
        ft = cf.circle_fit(FRF(f, H0 + n), n_modes=1)[0]
        est.append(ft.loss_factor)
        std.append(ft.loss_factor_std)
        npts.append(ft.n_points)
    return np.array(est), np.array(std), int(np.median(npts))


CASES = {"24-lines": (0.05, 0.01, N_DRAWS), "6-lines": (0.2, 0.01, N_DRAWS),
         "2.4-lines": (0.5, 0.01, 4 * N_DRAWS)}


_CACHE = {}


def _case(name):
    if name not in _CACHE:
        _CACHE[name] = _draws(*CASES[name], 100_000)
    return _CACHE[name]


@pytest.mark.parametrize("name", list(CASES))
def test_loss_factor_one_sigma_is_calibrated(name):
    """Reported 1-sigma against the scatter of the estimate and the +-2 sigma coverage, each
    within 4 sampling sigmas of the Birge rule's expectation (module docstring); the estimate
    itself unbiased within 4 standard errors (+ 0.5 %)."""
    est, std, n = _case(name)
    mc.check(est, std, ETA, dof=n - 3, c=1.0, label=name)
    assert abs(np.mean(est) / ETA - 1) < 4 * np.std(est) / np.sqrt(len(est)) + 0.005, name


# ------------------------------------------------------- the first-order propagation itself
def _steps(frf, band, damping):
    """Steps 1-4 of circle_fit_mode, for the gradient."""
    f, z, lo, hi = cf._band_points(frf, band, 1, damping, cf.MIN_POINTS, None)
    w = []
    centre, radius, rms, psi, dpsi, sgn = cf._circle_and_angles(frf, 1, f, z, lo, hi, "", w)
    nat = cf._natural_frequency(f, psi, dpsi, damping, "", w)
    surf = cf._damping_surface(frf, 1, f, psi, nat, damping, lo, hi, cf.MIN_ANGLE_DEG,
                               cf.MAX_ANGLE_DEG, cf.ALIKE_DEG, "", w)
    return f, z, centre, sgn, nat, surf


@pytest.mark.parametrize("damping, df", [("hysteretic", 0.1), ("hysteretic", 0.5),
                                         ("viscous", 0.1), ("viscous", 0.5)])
def test_loss_factor_gradient_is_that_of_the_whole_fit(damping, df):
    """The chain-rule gradient of the loss factor with respect to every point (circle, angles,
    angle law, diagonal mean) against central differences of the whole circle_fit_mode, point
    by point, at 12 and 2.4 lines per half-power band (the natural frequency's share between
    coarse lines included). Viscous: the mobility of a viscous mode (xi = 0.01), fitted in the
    viscous form. Noise 0.1 % of the diameter, tolerance 0.5 % of the gradient's norm: the
    Gauss-Newton step leaves out the angle law's residual curvature, of the order of the
    residuals (1.5 % of the norm at 1 % noise, measured)."""
    f = np.arange(40.0, 80.0, df)
    w, wr = 2 * np.pi * f, 2 * np.pi * FR
    if damping == "hysteretic":
        H0 = receptance(f)
    else:
        H0 = 1j * w / (wr**2 - w**2 + 2j * (ETA / 2) * wr * w)   # mobility, xi = ETA / 2
    D = np.max(np.abs(H0))
    rng = np.random.default_rng(7)
    H = H0 + 1e-3 * D / np.sqrt(2) * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    kind = "receptance" if damping == "hysteretic" else "mobility"
    frf = FRF(f, H, kind=kind)
    ft = cf.circle_fit(frf, n_modes=1, damping=damping)[0]
    band = ft.band_Hz
    fb, z, centre, sgn, nat, surf = _steps(frf, band, damping)
    g = cf._loss_factor_gradient(fb, z, centre, sgn, nat, surf, damping).mean(axis=0)
    idx = np.flatnonzero((f >= band[0]) & (f <= band[1]))
    h = 1e-6 * D
    fd = []
    for i in idx:
        for dz in (h, 1j * h):
            e = []
            for s in (1.0, -1.0):
                H2 = H.copy()
                H2[i] += s * dz
                e.append(cf.circle_fit_mode(FRF(f, H2, kind=kind), band, damping=damping)
                         .loss_factor)
            fd.append((e[0] - e[1]) / (2 * h))
    fd = np.array(fd)
    assert np.linalg.norm(fd) > 0
    assert np.linalg.norm(g - fd) < 0.005 * np.linalg.norm(fd), (np.linalg.norm(g - fd),
                                                                 np.linalg.norm(fd))
