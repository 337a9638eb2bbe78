"""Calibration of ``fit-frf --model span``: the 1-sigma of EI, alpha and beta over noise draws of a
receptance made here by the modal sum of the pinned tensioned beam with classical Rayleigh
damping (docs/model.md (7): modal damping alpha + beta EI k^4/rho),

    H(omega) = sum_k (2/(rho L)) sin(k x_s) sin(k x_f) / (omega_k^2 - omega^2 + i omega (alpha + beta EI k^4/rho)),

300 modes, k = i pi/L (no beltid code; the fit's FE span reproduces it to 3e-5 in EI).

The noise is multiplicative and complex-log normal, H_m = H exp(n_1 + i n_2), with a line-wise
1-sigma sigma_0 sqrt((1 - gamma^2)/gamma^2) set by a coherence gamma^2 that varies from 0.5 to
0.99 over the band (the Welch random error of H1, Bendat & Piersol) and is written in the FRF's
coherence column: the fit's weights sqrt(gamma^2/(1 - gamma^2)) are then exactly the inverse
noise, and the std from the residual scatter (dof = 2 x 80 lines - 3) must match the scatter.
40 draws (0.3 s each): the std ratio's sampling sigma is 11 % per parameter, tolerance 4 of those
(45 %); the pooled +-2 sigma coverage of the 120 estimates within 4 binomial sigmas (7.6 %).
The weights themselves are checked exactly: the fit's chi^2 equals sum w^2 |log(H_m/H)|^2 with
w computed here from the coherence.
"""

import numpy as np
import pytest

from beltid.identify.frf_fit import fit_frf
from beltid.io import load_config
from beltid.io.types import FRF
from tests.calibration import mc

CFG = load_config()
RHO, L_SP, EI, ALPHA, BETA = 0.096, 0.515, 5 * 9.6e-3, 2.8, 1.8e-4
X_F, X_S = 0.0258, 0.515 - 0.12875        # force from the left pin, sensor 'quarter'
TENSION = 396.0
F_LINES = np.linspace(30.0, 220.0, 80)
GAMMA2 = 0.5 + 0.49 * (0.5 + 0.5 * np.cos(F_LINES / 13.0))
SIGMA0 = 0.004


def receptance(f, F=TENSION):
    w = 2 * np.pi * np.asarray(f)[:, None]
    k = np.arange(1, 301)[None, :] * np.pi / L_SP
    wk2 = (EI * k**4 + F * k**2) / RHO
    c = ALPHA + BETA * EI * k**4 / RHO
    return np.sum(2 / (RHO * L_SP) * np.sin(k * X_S) * np.sin(k * X_F) / (wk2 - w**2 + 1j * w * c),
                  axis=1)


H0 = receptance(F_LINES)
SIG = SIGMA0 * np.sqrt((1 - GAMMA2) / GAMMA2)


def _noisy(seed):
    rng = np.random.default_rng(seed)
    n = SIG * (rng.standard_normal(F_LINES.size) + 1j * rng.standard_normal(F_LINES.size))
    return FRF(F_LINES, H0 * np.exp(n), tension_N=TENSION, sensor="quarter", coherence=GAMMA2)


@pytest.mark.slow
def test_span_fit_frf_one_sigma_matches_the_scatter():
    out = {n: ([], []) for n in ("EI", "alpha", "beta")}
    for s in range(40):
        r = fit_frf([_noisy(130_000 + s)], CFG)
        assert r.success
        for n in out:
            out[n][0].append(r.parameters[n].value)
            out[n][1].append(r.parameters[n].std)
    e = mc.expected(None, 1.0, 40)
    est, std, truth = [], [], []
    for n, t in (("EI", EI / 5), ("alpha", ALPHA), ("beta", BETA)):
        rt = mc.std_ratio(*out[n])
        assert abs(rt - 1) < 4 * e["ratio_sd"], (n, rt)
        est += out[n][0]
        std += out[n][1]
        truth += [t] * 40
    cv = mc.coverage2(est, std, np.array(truth))
    assert abs(cv - e["cover"]) < 4 * np.sqrt(e["cover"] * (1 - e["cover"]) / 120), cv


def test_fit_frf_chi2_uses_the_coherence_weights():
    """chi^2 = sum over lines of w^2 (ln|H_m/H|^2 + angle(H_m/H)^2), w = sqrt(g/(1 - g)) divided
    by its median (the documented weight), H the fitted model FRF of the result."""
    frf = _noisy(7)
    r = fit_frf([frf], CFG)
    Hm = r.series["frf_1"]["H_model"]
    w = np.sqrt(GAMMA2 / (1 - GAMMA2))
    w = w / np.median(w)
    z = np.log(frf.H / Hm)
    chi2 = float(np.sum(w**2 * (z.real**2 + z.imag**2)))
    assert r.extra["fit"]["chi2"] == pytest.approx(chi2, rel=1e-6)
    # a weight of g/(1 - g) (or none) would give another chi^2 by more than that
    w2 = GAMMA2 / (1 - GAMMA2)
    w2 = w2 / np.median(w2)
    assert abs(np.sum(w2**2 * np.abs(z) ** 2) / chi2 - 1) > 0.05
