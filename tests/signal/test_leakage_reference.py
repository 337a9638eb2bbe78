"""The leakage (resolution) bias of Welch-averaged FRFs against a brute-force reference.

For a stationary white force, the expected cross spectrum of a Welch estimate at line f is the true
H smoothed by the segment window's spectral kernel, E[S_fx(f)] / E[S_ff(f)] =
sum_nu |W(nu)|^2 H(f - nu) / sum_nu |W(nu)|^2, W the DTFT of the Hann window of one segment. That
is evaluated here by direct summation for a single-degree-of-freedom system with known damping,
and compared with the library's bias formulas:

* ``damping_resolution_bias`` (the circle fit's tolerance) against the damping ratio that the
  circle fit recovers from the exact expected H1: brute force +7.0 % and +1.9 % at 5 and 10 lines
  per half-power band, formula +7.2 % and +1.8 %.
* ``resolution_bias`` against the exact peak-magnitude bias of the Hann kernel (second-moment
  limit -4 sigma^2 / B_r^2 with sigma^2 = df^2/3 for Hann, i.e. -(4/3)(df/B_r)^2). The earlier
  formula, Schmidt's for an ideal rectangular window, was 1.5-1.8 times too small
  (-0.75 % against the exact -1.28 % at 10 lines); this test found it.
"""

import numpy as np
import pytest
import scipy.signal

from beltid.io.types import FRF
from beltid.signal.circle_fit import circle_fit
from beltid.signal.h1 import damping_resolution_bias, resolution_bias

FS, FN, NPER = 1024.0, 100.0, 1024
DF = FS / NPER


def expected_h1(f_lines, xi, m=1.0):
    """Brute-force expected H1 (receptance, m/N) of an SDOF (fn = FN, damping ratio xi) at the
    given lines for Hann segments of NPER samples at FS: the kernel |W(nu)|^2 on +-60 lines at
    1/32 line, its tails beyond carry < 1e-9 of its weight."""
    w = scipy.signal.get_window("hann", NPER)
    nu = np.arange(-60 * DF, 60 * DF, DF / 32)
    W2 = np.abs(np.exp(-2j * np.pi * np.outer(nu, np.arange(NPER)) / FS) @ w) ** 2
    k = m * (2 * np.pi * FN) ** 2
    c = 2 * xi * np.sqrt(k * m)
    om = 2 * np.pi * (np.asarray(f_lines, dtype=float)[:, None] - nu[None, :])
    H = 1.0 / (k - m * om**2 + 1j * c * om)
    return (H * W2).sum(axis=1) / W2.sum()


def test_kernel_reproduces_the_exact_frf_far_from_leakage():
    """Sanity of the reference: with 80 lines per half-power band the smoothed FRF is the exact
    one to 1e-3 (second-moment estimate 2e-4)."""
    xi = 80 * DF / (2 * FN)
    f = np.array([FN - 20 * DF, FN, FN + 20 * DF])
    k, c = (2 * np.pi * FN) ** 2, 2 * xi * 2 * np.pi * FN
    exact = 1.0 / (k - (2 * np.pi * f) ** 2 + 1j * c * 2 * np.pi * f)
    np.testing.assert_allclose(expected_h1(f, xi), exact, rtol=1e-3)


@pytest.mark.parametrize("lines", [5.0, 10.0])
def test_damping_resolution_bias_against_circle_fit_of_expected_h1(lines):
    xi = lines * DF / (2 * FN)
    f = np.arange(40.0, 160.0, DF)
    frf = FRF(f, expected_h1(f, xi), coherence=np.ones_like(f))
    raw = circle_fit(frf, n_modes=1, damping="viscous", enbw_bins=None)   # no correction
    brute = raw[0].damping_ratio / xi - 1
    lib = float(damping_resolution_bias(2 * xi * FN, DF))
    assert brute > 0
    assert 0.85 * brute < lib < 1.15 * brute, (lines, brute, lib)
    # the default corrects it (issue 23): left within a fifth of the bias, and inside the 1-sigma
    fixed = circle_fit(frf, n_modes=1, damping="viscous")[0]
    assert abs(fixed.damping_ratio / xi - 1) < 0.2 * brute, (lines, fixed.damping_ratio / xi - 1)
    assert abs(fixed.damping_ratio - xi) < fixed.damping_ratio_std


@pytest.mark.parametrize("lines", [5.0, 10.0, 20.0])
def test_resolution_bias_against_exact_peak_magnitude_bias(lines):
    xi = lines * DF / (2 * FN)
    Hn = 1.0 / (1j * 2 * xi * (2 * np.pi * FN) ** 2)     # exact receptance at resonance
    brute = abs(expected_h1([FN], xi)[0]) / abs(Hn) - 1
    lib = float(resolution_bias(2 * xi * FN, DF))
    # second-moment limit of the Hann kernel, approached as the band widens
    assert brute == pytest.approx(-4.0 / 3.0 / lines**2, rel=0.15)
    # the library's formula is that limit: within 15 % of the exact bias from 5 lines on
    assert lib == pytest.approx(brute, rel=0.15), (lines, brute, lib)
