"""The circle fit on records like real shaker tests (issue: band-limited random force, coarse lines).

Records are made by an independent modal-sum generator: the receptance of three viscous modes
H(f) = sum_r A_r / (w_r^2 - w^2 + 2 i xi_r w_r w), a Gaussian random force band-limited to
10-400 Hz, the response by FFT multiplication (circular, exact for the periodic record), then
noise on force and response over the whole band 0-1 kHz: below 10 Hz H1 is noise of low
coherence, which is where the old peak search took its "modes".
"""

import numpy as np
import pytest

from beltid.errors import ConvergenceError, InputError
from beltid.io.types import FRF
from beltid.signal.circle_fit import circle_fit, circle_fit_result
from beltid.signal.h1 import estimate_frf

TWO_PI = 2 * np.pi
MODES = [(62.0, 0.010, 1.0), (125.0, 0.008, -0.7), (189.0, 0.006, 0.5)]   # f_r, xi, A (1/kg)


def visc(f, modes):
    w = TWO_PI * np.asarray(f)
    return sum(A / ((TWO_PI * fr) ** 2 - w**2 + 2j * xi * (TWO_PI * fr) * w) for fr, xi, A in modes)


def shaker_record(fs=2000.0, T=60.0, band=(10.0, 400.0), noise=0.05, seed=0):
    rng = np.random.default_rng(seed)
    n = int(fs * T)
    f = np.fft.rfftfreq(n, 1 / fs)
    X = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    X[(f < band[0]) | (f > band[1])] = 0.0
    force = np.fft.irfft(X, n)
    force /= force.std()
    Hf = np.zeros(f.size, complex)
    Hf[1:] = visc(f[1:], MODES)
    resp = np.fft.irfft(np.fft.rfft(force) * Hf, n)
    fn = force + noise * rng.standard_normal(n)
    rn = resp + noise * resp.std() * rng.standard_normal(n)
    return fn, rn, fs


def test_band_limited_random_force_peaks_only_where_coherence_is_trusted():
    force, resp, fs = shaker_record()
    frf = estimate_frf(force, resp, fs, segment_s=5.0, f_max_Hz=500.0, tension_N=396.0,
                       sensor="quarter", source="shaker_396N.csv")
    assert np.median(frf.coherence[frf.frequency_Hz < 8]) < 0.5     # noise below the band
    for kw in ({}, {"min_coherence": 0.8}):
        fits = circle_fit(frf, n_modes=3, **kw)
        assert [ft.mode for ft in fits] == [1, 2, 3]
        for ft, (fr, xi, _) in zip(fits, MODES):
            assert ft.frequency_Hz == pytest.approx(fr, rel=2e-3)
            # H1 with 5 s segments: resolution bias (2/3)(1.5 df/B)^2 <= 5 %, plus the random error
            assert ft.damping_ratio == pytest.approx(xi, rel=0.12), (ft.mode, ft.damping_ratio)


def test_coarse_lines_resolution_limited_fit_with_honest_uncertainty():
    """0.5 Hz lines, damping ratios 0.2-0.3 %: the half-power band (0.25-0.4 Hz) holds one line
    or none. The fit works from the lines around the peak and says it is resolution-limited."""
    f = np.arange(5.0, 300.0, 0.5)
    for off in (0.0, 0.13, 0.37):
        modes = [(54.3 + off, 0.0025, 1.0), (109.1 + off, 0.003, -0.8), (165.2 + off, 0.002, 0.6)]
        frf = FRF(f, visc(f, modes), tension_N=198.0, sensor="quarter", source="coarse.csv")
        fits = circle_fit(frf, n_modes=3)
        assert [ft.mode for ft in fits] == [1, 2, 3]
        for ft, (fr, xi, _) in zip(fits, modes):
            # hysteretic circle of a viscous mode: exact to O(xi) across the band
            assert ft.damping_ratio == pytest.approx(xi, rel=3 * xi + 1e-3), (off, ft.mode)
            assert abs(ft.damping_ratio - xi) <= 3 * ft.damping_ratio_std + 3 * xi * xi
            assert any("resolution-limited" in w for w in ft.warnings), ft.warnings


def test_coarse_lines_from_time_series_carry_the_window_bias_in_their_uncertainty():
    force, resp, fs = shaker_record(T=40.0, noise=0.0, seed=2)
    frf = estimate_frf(force, resp, fs, segment_s=1.0, f_max_Hz=500.0)   # 1 Hz lines
    fits = circle_fit(frf, n_modes=3)
    for ft, (fr, xi, _) in zip(fits, MODES):
        assert any("resolution-limited" in w or "leakage" in w for w in ft.warnings)
        # the leakage bias (tens of %) is inside the stated uncertainty, not hidden
        assert abs(ft.damping_ratio - xi) <= 2 * ft.damping_ratio_std, (ft.mode, ft.damping_ratio,
                                                                        ft.damping_ratio_std)


def test_noise_peaks_of_a_table_without_coherence_are_skipped_with_a_warning():
    """The same record written as an FRF table without its coherence: the peak search sees the
    noise below the excitation band; those "peaks" are skipped as noise, each named."""
    force, resp, fs = shaker_record()
    h1 = estimate_frf(force, resp, fs, segment_s=5.0, f_max_Hz=500.0)
    frf = FRF(h1.frequency_Hz, h1.H, tension_N=396.0, sensor="quarter", source="nocoh.csv")
    fits = circle_fit(frf, n_modes=3)
    assert [round(ft.frequency_Hz) for ft in fits] == [62, 125, 189]
    assert fits.warnings and all("nocoh.csv" in w and "skipped the peak at" in w
                                 for w in fits.warnings), fits.warnings
    assert any("noise, not a mode" in w for w in fits.warnings)
    assert any("skipped the peak" in w for w in circle_fit_result(fits).warnings)
    # a band asked for explicitly is fitted or fails, never skipped
    with pytest.raises(InputError, match=r"mode 1: only \d point\(s\) in the band"):
        circle_fit(frf, bands=[(62.0, 62.3)])
    # nothing but noise: not converged (exit status 3)
    low = h1.frequency_Hz < 20.0
    with pytest.raises(ConvergenceError, match="no peak of the 1 FRF"):
        circle_fit(FRF(h1.frequency_Hz[low], h1.H[low], source="noise.csv"))
