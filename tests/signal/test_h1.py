"""H1/H2 estimation (beltid.signal.h1) on a simulated 2-DOF system driven by random force.

The system is discretised exactly (zero-order hold) and run through scipy.signal.lfilter, so the
exact FRF an estimator should return is the discrete system's, freqz(b, a). Tolerances come from
the estimator's statistics (Bendat & Piersol): with coherence gamma^2 and n_d independent averages
the normalised random error of |H1| is eps = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d)), and the
same in phase (rad), so |H1 - H| / (|H| eps) is Rayleigh distributed with sigma = 1 (median 1.18,
99th percentile 3.03) where eps is small (gamma^2 >= 0.5).
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from beltid.errors import InputError
from beltid.signal.h1 import (estimate_frf, frf_from_timeseries, random_error, resolution_bias,
                              welch_settings)
from beltid.io.types import TimeSeries


def two_dof(m=(0.05, 0.04), k=(4e3, 6e3), alpha=2.0, beta=3e-5):
    """Spring-mass chain ground-k1-m1-k2-m2, Rayleigh damping C = alpha M + beta K, force on m1.

    Natural frequencies 31.24 and 88.82 Hz, damping ratios 0.00804 and 0.01016.
    """
    M = np.diag(m)
    K = np.array([[k[0] + k[1], -k[1]], [-k[1], k[1]]])
    C = alpha * M + beta * K
    w2, phi = scipy.linalg.eigh(K, M)  # mass-normalised modes
    wn = np.sqrt(w2)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ C]])
    B = np.vstack([np.zeros((2, 1)), Minv @ np.array([[1.0], [0.0]])])
    Cm = np.hstack([np.eye(2), np.zeros((2, 2))])
    return dict(M=M, K=K, C=C, A=A, B=B, Cm=Cm, fn=wn / (2 * np.pi),
                xi=alpha / (2 * wn) + beta * wn / 2, phi=phi)


def simulate(sys_, fs, T, *, output_noise=0.0, input_noise=0.0, seed=0):
    """White random force (std 1 N) -> displacements of both masses (m), sampled at fs for T s.

    Returns force (as measured, with ``input_noise`` * std added), responses (with
    ``output_noise`` * their std added) and the exact discrete transfer functions (b, a).
    """
    rng = np.random.default_rng(seed)
    n = int(T * fs)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(
        (sys_["A"], sys_["B"], sys_["Cm"], np.zeros((2, 1))), 1 / fs, method="zoh")
    force = rng.standard_normal(n)
    xs, tfs = [], []
    for i in range(2):
        b, a = scipy.signal.ss2tf(Ad, Bd, Cd[i:i + 1], Dd[i:i + 1])
        x = scipy.signal.lfilter(b[0], a, force)
        if output_noise:
            x = x + output_noise * np.std(x) * rng.standard_normal(n)
        xs.append(x)
        tfs.append((b[0], a))
    f_meas = force + input_noise * rng.standard_normal(n) if input_noise else force
    return f_meas, xs, tfs


def exact_continuous(sys_, freq):
    """Receptance of both masses to the force on m1 (m/N), continuous time."""
    w = 2 * np.pi * np.asarray(freq)
    out = np.array([np.linalg.solve(sys_["K"] - wi**2 * sys_["M"] + 1j * wi * sys_["C"], [1.0, 0.0])
                    for wi in w])
    return out[:, 0], out[:, 1]


FS = 512.0


@pytest.fixture(scope="module")
def sim():
    s = two_dof()
    force, xs, tfs = simulate(s, FS, 300.0, output_noise=0.05, seed=1)
    return s, force, xs, tfs


def test_h1_matches_exact_frf_within_random_error(sim):
    s, force, xs, tfs = sim
    st = welch_settings(len(force), FS, segment_s=20.0)
    assert st.n_segments == 29 and abs(st.df_Hz - 0.05) < 1e-12
    for i in range(2):
        frf = estimate_frf(force, xs[i], FS, settings=st, sensor=f"m{i + 1}")
        _, h = scipy.signal.freqz(*tfs[i], worN=frf.frequency_Hz, fs=FS)
        eps = random_error(frf.coherence, st.n_effective)
        ok = frf.coherence >= 0.5
        assert ok.sum() > 2000
        r = np.abs(frf.H - h)[ok] / (np.abs(h)[ok] * eps[ok])
        # Rayleigh(1): median 1.18, 99 % quantile 3.03
        assert 1.0 < np.median(r) < 1.4, np.median(r)
        assert np.quantile(r, 0.99) < 4.0, np.quantile(r, 0.99)


def test_h1_near_resonance_within_bias_and_variance(sim):
    """At the peaks the leakage (resolution) bias adds to the random error: check |H1| there."""
    s, force, xs, tfs = sim
    st = welch_settings(len(force), FS, segment_s=20.0)
    frf = estimate_frf(force, xs[0], FS, settings=st)
    _, h = scipy.signal.freqz(*tfs[0], worN=frf.frequency_Hz, fs=FS)
    for fn, xi in zip(s["fn"], s["xi"]):
        k = int(np.argmin(np.abs(frf.frequency_Hz - fn)))
        bias = -float(resolution_bias(2 * xi * fn, st.df_Hz))  # magnitude bias of the Hann kernel
        eps = random_error(frf.coherence[k], st.n_effective)
        rel = abs(frf.H[k]) / abs(h[k]) - 1
        assert -1.25 * bias - 4 * eps < rel < 4 * eps, (fn, rel, bias, eps)


def test_h1_h2_coherence_identity_and_noise_bias():
    """H1/H2 = gamma^2 exactly; noise on the force biases H1 low by S_nn/S_ff, not H2."""
    s = two_dof()
    r = 0.25  # force-noise power over force power
    force, xs, tfs = simulate(s, FS, 200.0, input_noise=np.sqrt(r), seed=2)
    h1 = estimate_frf(force, xs[0], FS, segment_s=10.0, estimator="h1")
    h2 = estimate_frf(force, xs[0], FS, segment_s=10.0, estimator="h2")
    np.testing.assert_allclose(h1.H / h2.H, h1.coherence, rtol=1e-9, atol=1e-12)
    _, h = scipy.signal.freqz(*tfs[0], worN=h1.frequency_Hz, fs=FS)
    band = (h1.frequency_Hz > 5) & (h1.frequency_Hz < 150)
    ratio1 = np.median(np.abs(h1.H[band] / h[band]))
    ratio2 = np.median(np.abs(h2.H[band] / h[band]))
    assert abs(ratio1 - 1 / (1 + r)) < 0.02, ratio1
    assert abs(ratio2 - 1) < 0.03, ratio2


def test_frf_from_timeseries_channels_and_labels():
    s = two_dof()
    force, xs, _ = simulate(s, FS, 60.0, seed=3)
    t = np.arange(len(force)) / FS
    dt = 1 / FS
    vel = np.gradient(xs[1], dt)
    ts = TimeSeries(t, {"force_N": force, "disp_mid_m": xs[0], "vel_tip_m_s": vel},
                    source="rec.csv", tension_N=396.0)
    frfs = frf_from_timeseries(ts, segment_s=5.0)
    assert [(f.sensor, f.kind) for f in frfs] == [("mid", "receptance"), ("tip", "mobility")]
    assert all(f.tension_N == 396.0 and f.source == "rec.csv" for f in frfs)
    assert all(f.coherence is not None and f.frequency_Hz[0] > 0 for f in frfs)
    only = frf_from_timeseries(ts, sensors=["tip"], tension_N=200.0, segment_s=5.0)
    assert len(only) == 1 and only[0].tension_N == 200.0


def test_default_settings_and_effective_averages():
    st = welch_settings(100_000, 1000.0)
    assert 9 <= st.n_segments <= 11 and st.window == "hann"
    assert abs(st.enbw_bins - 1.5) < 1e-3
    # no overlap: segments independent, n_eff = n_segments exactly
    st0 = welch_settings(10_000, 1000.0, segment_s=1.0, overlap=0.0, window="boxcar")
    assert st0.n_segments == 10 and st0.n_effective == pytest.approx(10.0)
    # Hann at 50 %: Welch's correlation 1/6 -> n_eff ~ K / (1 + 2 (1/6)^2)
    st5 = welch_settings(100_000, 1000.0, segment_s=1.0, overlap=0.5)
    assert st5.n_effective == pytest.approx(st5.n_segments / (1 + 2 * (1 / 6) ** 2), rel=0.01)


@pytest.mark.parametrize("kw, match", [
    (dict(segment_s=100.0), "longer than the record"),
    (dict(overlap=1.0), "overlap"),
    (dict(segment_s=-1.0), "must be positive"),
    (dict(estimator="h3"), "unknown estimator"),
    (dict(segment_s=8.0), "only 1 segment"),
])
def test_bad_settings_are_input_errors(kw, match):
    rng = np.random.default_rng(0)
    f = rng.standard_normal(5000)
    with pytest.raises(InputError, match=match):
        estimate_frf(f, f, 500.0, source="rec.csv", **kw)


def test_bad_signals_are_input_errors():
    f = np.random.default_rng(0).standard_normal(4000)
    x = f.copy()
    x[100] = np.nan
    with pytest.raises(InputError, match="rec.csv.*non-finite value at sample 100"):
        estimate_frf(f, x, 500.0, source="rec.csv")
    with pytest.raises(InputError, match="force is constant"):
        estimate_frf(np.ones(4000), f, 500.0, source="rec.csv")
    with pytest.raises(InputError, match="equally long"):
        estimate_frf(f, f[:-1], 500.0)
    ts = TimeSeries(np.arange(4000) / 500.0, {"force_N": f}, source="rec.csv")
    with pytest.raises(InputError, match="no response column"):
        frf_from_timeseries(ts)
    ts = TimeSeries(np.arange(4000) / 500.0, {"disp_a_m": f}, source="rec.csv")
    with pytest.raises(InputError, match="force_N"):
        frf_from_timeseries(ts)
