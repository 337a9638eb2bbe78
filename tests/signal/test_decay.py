"""Damped-sinusoid decay fit: parameters recovered within the reported uncertainty, and the
reported uncertainty honest (coverage over noise realisations)."""

import numpy as np
import pytest

from beltid.signal.decay import fit_decay, logarithmic_decrement
from tests.conftest import synth_decay


@pytest.mark.parametrize("fs,T", [(500.0, 4.0), (2000.0, 10.0), (10000.0, 2.0)])
@pytest.mark.parametrize("zeta", [0.005, 0.02])
def test_recovers_frequency_and_damping(fs, T, zeta):
    w0 = 2 * np.pi * 13.7
    t, y = synth_decay(w0, zeta, fs=fs, T=T, noise=2e-5, seed=1)
    fit = fit_decay(t, y)
    assert fit.success
    assert abs(fit.omega0 - w0) < 4 * fit.omega0_std
    assert abs(fit.delta - zeta) < 4 * fit.delta_std
    # and in absolute terms the noise (SNR ~ 30 dB) allows sub-permille frequency error
    assert abs(fit.omega0 / w0 - 1) < 1e-3
    assert abs(fit.offset - 2e-4) < 1e-5


def test_noise_free_is_exact():
    w0, zeta = 2 * np.pi * 16.9, 0.007
    t, y = synth_decay(w0, zeta)
    fit = fit_decay(t, y)
    assert fit.omega0 == pytest.approx(w0, rel=1e-9)
    assert fit.delta == pytest.approx(zeta, rel=1e-7)
    assert fit.logdec_delta == pytest.approx(zeta, rel=0.02)
    assert fit.hilbert_delta == pytest.approx(zeta, rel=0.05)
    assert not fit.warnings


def test_reported_std_has_nominal_coverage():
    """Over 60 noise realisations about 68 % of the errors fall inside the 1-sigma interval."""
    w0, zeta = 2 * np.pi * 12.5, 0.005
    hits_w, hits_z = 0, 0
    n = 60
    for seed in range(n):
        t, y = synth_decay(w0, zeta, fs=500.0, T=4.0, noise=1e-4, seed=100 + seed)
        fit = fit_decay(t, y)
        hits_w += abs(fit.omega0 - w0) < fit.omega0_std
        hits_z += abs(fit.delta - zeta) < fit.delta_std
    # binomial(60, 0.68): mean 41, std 3.6 -> 4-sigma band [26, 55]
    assert 26 <= hits_w <= 55, hits_w
    assert 26 <= hits_z <= 55, hits_z


def test_velocity_record_gives_same_modal_parameters():
    w0, zeta = 2 * np.pi * 13.7, 0.0065
    t, y = synth_decay(w0, zeta, offset=0.0)
    v = np.gradient(y, t, edge_order=2)
    fit = fit_decay(t[5:-5], v[5:-5])
    assert fit.omega0 == pytest.approx(w0, rel=1e-4)
    assert fit.delta == pytest.approx(zeta, rel=2e-3)


def test_checks_warn_on_beating_record():
    """A second mode close by makes the envelope non-exponential: the checks must say so."""
    w0, zeta = 2 * np.pi * 13.7, 0.005
    t, y = synth_decay(w0, zeta)
    y = y + 0.6e-3 * np.exp(-0.002 * 2 * np.pi * 14.6 * t) * np.cos(2 * np.pi * 14.6 * t)
    fit = fit_decay(t, y, source="beat.csv")
    assert any("disagrees" in w and "beat.csv" in w for w in fit.warnings)


def test_logdec_independent_estimate():
    w0, zeta = 2 * np.pi * 20.0, 0.01
    t, y = synth_decay(w0, zeta, offset=0.0)
    assert logarithmic_decrement(t, y, 20.0) == pytest.approx(zeta, rel=0.01)
