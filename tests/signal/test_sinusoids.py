"""Damped-sinusoid estimation (beltid.signal): spectrum, ESPRIT, nonlinear least squares
and the extraction of span natural frequencies (docs/model.md §4.2).

Tolerances come from the noise: the Cramer-Rao bound (CRB) of every parameter is computed here from
an independent implementation of the signal model (finite-difference Fisher information
J^T J / sigma^2), and estimates must fall within a few CRB standard deviations; the reported 1-sigma
must match the CRB (an efficient estimator) and cover the truth about 68 % of the time.
All noise is seeded.
"""

import numpy as np
import pytest

from beltid.errors import InputError
from beltid.signal import (amplitude_spectrum, damped_sinusoids, detection_threshold,
                                       esprit, extract_frequencies, first_estimates,
                                       fit_damped_sinusoids, interpolate_peaks, model_order,
                                       noise_floor)

TWO_PI = 2 * np.pi

# the 5PK1200 span at 198 N (published f_1..f_3), damping 0.7 to 1.7 % as measured
SPAN_F = np.array([45.3, 90.5, 135.7])
SPAN_Z = np.array([0.007, 0.017, 0.015])
SPAN_A = np.array([2e-3, 1e-3, 6e-4])      # m
SPAN_PH = np.array([0.1, 1.0, -2.0])


# ------------------------------------------------------------------------------------------------
# an independent model and its Cramer-Rao bound

def model(t, theta):
    """c + sum A exp(-z w t) cos(w sqrt(1 - z^2) t + phi); theta = [f, z, A, phi]*K + [c]."""
    theta = np.asarray(theta, dtype=float)
    K = (theta.size - 1) // 4
    y = np.full(t.shape, theta[-1])
    for k in range(K):
        f, z, A, ph = theta[4 * k:4 * k + 4]
        w = TWO_PI * f
        y = y + A * np.exp(-z * w * t) * np.cos(w * np.sqrt(1 - z * z) * t + ph)
    return y


def crb(t, theta, sigma):
    """1-sigma Cramer-Rao bounds of theta for white Gaussian noise of std sigma."""
    theta = np.asarray(theta, dtype=float)
    J = np.empty((t.size, theta.size))
    for i in range(theta.size):
        h = 1e-6 * max(abs(theta[i]), 1e-3)
        e = np.zeros_like(theta)
        e[i] = h
        J[:, i] = (model(t, theta + e) - model(t, theta - e)) / (2 * h)
    return sigma * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))


def theta_of(F, Z, A, PH, c):
    return [v for k in range(len(F)) for v in (F[k], Z[k], A[k], PH[k])] + [c]


def span_record(T, fs, sigma, seed, *, F=SPAN_F, Z=SPAN_Z, A=SPAN_A, PH=SPAN_PH, c=1e-4):
    t = np.arange(int(round(T * fs))) / fs
    th = theta_of(F, Z, A, PH, c)
    rng = np.random.default_rng(seed)
    return t, model(t, th) + sigma * rng.standard_normal(t.size), th


# ------------------------------------------------------------------------------------------------
# spectrum, peaks, floor

@pytest.mark.parametrize("window", ["hann", "half-hann", "boxcar"])
def test_amplitude_spectrum_reads_the_amplitude_of_a_sinusoid(window):
    fs, n = 1000.0, 4000
    t = np.arange(n) / fs
    f_true, A = 123.4567, 2.5e-3
    f, amp = amplitude_spectrum(A * np.cos(TWO_PI * f_true * t + 0.3) + 0.1, fs, window=window, pad=8)
    k = int(np.argmax(amp))
    fp, ap = interpolate_peaks(f, amp, [k])
    # pad 8: the peak is within 1/16 bin, and its height within 0.5 % (boxcar: 2 %, the
    # parabola on log|X| suits tapered windows best)
    assert abs(fp[0] - f_true) < 1e-3 * fs / n
    assert ap[0] == pytest.approx(A, rel=0.02 if window == "boxcar" else 0.005)


def test_noise_floor_is_the_rayleigh_median_and_threshold_controls_false_alarms():
    rng = np.random.default_rng(1)
    fs, n, sigma = 1000.0, 5000, 1e-4
    y = sigma * rng.standard_normal(n)
    f, amp = amplitude_spectrum(y, fs, window="hann")
    floor = noise_floor(f, amp, record_s=n / fs)
    # white noise: |X| 2/sum(w) is Rayleigh with scale sigma sqrt(2 sum w^2)/sum(w), median x sqrt(2 ln 2)
    w = np.hanning(n + 1)[:-1]
    expected = sigma * np.sqrt(2 * (w**2).sum()) / w.sum() * np.sqrt(2 * np.log(2))
    assert np.median(floor) == pytest.approx(expected, rel=0.05)
    # P(|X| > k median) = 2^-(k^2)
    k = detection_threshold(1000, 0.01)
    assert 2.0 ** (-(k**2)) == pytest.approx(0.01 / 3000)


def test_pure_noise_reports_no_mode():
    fs, n = 2000.0, 2000
    t = np.arange(n) / fs
    false = 0
    for seed in range(20):
        y = 1e-5 * np.random.default_rng(seed).standard_normal(n)
        ex = extract_frequencies(t, {"mid": y}, source="noise.csv")
        false += len(ex) > 0
        if len(ex) == 0:
            assert any("no peak above the noise floor" in w for w in ex.warnings)
    assert false <= 1   # 1 % false alarms asked for: 0.2 expected in 20 records


# ------------------------------------------------------------------------------------------------
# ESPRIT

def test_esprit_recovers_poles_and_model_order_of_noise_free_data():
    fs = 2000.0
    t = np.arange(400) / fs
    y = damped_sinusoids(t, SPAN_F, SPAN_Z, SPAN_A, SPAN_PH, offset=1e-4)
    es = esprit(y, fs)
    assert es.order == 7            # 3 modes x 2 exponentials + the offset, from the singular values
    assert np.allclose(es.frequencies_Hz, SPAN_F, rtol=1e-9)
    assert np.allclose(es.damping_ratios, SPAN_Z, rtol=1e-6)


def test_esprit_in_noise_and_model_order_from_noise_level():
    fs, sigma = 2000.0, 1e-5
    t, y, _ = span_record(0.2, fs, sigma, seed=3)
    es = esprit(y, fs, noise_sigma=sigma)
    assert es.order == 7
    assert np.allclose(es.frequencies_Hz, SPAN_F, atol=0.05)
    assert np.allclose(es.damping_ratios, SPAN_Z, atol=0.002)
    assert model_order([10, 9, 1e-3, 1e-3 * 0.9]) == 2


def test_esprit_decimates_long_records():
    fs = 20000.0
    t, y, _ = span_record(1.0, fs, 1e-5, seed=4)
    es = esprit(y, fs, order=7, fmax=200.0)
    assert es.decimation > 1 and es.fs_Hz < fs
    assert np.allclose(es.frequencies_Hz[:3], SPAN_F, atol=0.05)


# ------------------------------------------------------------------------------------------------
# damped-sinusoid fit: one mode (the belt-weight decay, docs/model.md §4.1)

DECAY = dict(f=16.9, z=0.007, A=1e-3, ph=0.4, c=0.3)   # L = 0.2 m specimen of docs/model.md §4.1


def decay_record(seed, *, sigma=5e-5, fs=1000.0, T=2.0):
    t = np.arange(int(T * fs)) / fs
    th = [DECAY["f"], DECAY["z"], DECAY["A"], DECAY["ph"], DECAY["c"]]
    y = model(t, th) + sigma * np.random.default_rng(seed).standard_normal(t.size)
    return t, y, np.array(th), crb(t, th, sigma)


def _estimates(r):
    return (np.array([r.frequencies_Hz[0], r.damping_ratios[0], r.amplitudes[0], r.phases_rad[0], r.offset]),
            np.array([r.frequencies_Hz_std[0], r.damping_ratios_std[0], r.amplitudes_std[0],
                      r.phases_rad_std[0], r.offset_std]))


def test_single_damped_sinusoid_with_offset_recovered_within_a_few_sigma():
    t, y, th, bound = decay_record(seed=0)
    f0, z0 = first_estimates(t, y, 1)
    r = fit_damped_sinusoids(t, y, f0, z0, offset=True)
    assert r.success, r.message
    est, std = _estimates(r)
    assert np.all(np.abs(est - th) < 4 * bound), (est - th) / bound
    # the reported 1-sigma is the CRB (efficient estimator, s^2 estimated from 2000 residuals)
    assert np.allclose(std, bound, rtol=0.1)
    assert r.noise_std == pytest.approx(5e-5, rel=0.05)
    assert np.allclose(r.fitted + r.residuals, y)
    assert r.cov.shape == (5, 5) and r.names == ["f_1", "zeta_1", "A_1", "phi_1", "c"]
    # undamped natural against damped frequency: w_d = w sqrt(1 - zeta^2)
    assert r.damped_frequencies_Hz[0] == pytest.approx(
        r.frequencies_Hz[0] * np.sqrt(1 - r.damping_ratios[0] ** 2), rel=1e-12)


def test_single_mode_one_sigma_coverage_is_about_68_percent():
    hits = []
    for seed in range(50):
        t, y, th, _ = decay_record(seed=100 + seed)
        f0, z0 = first_estimates(t, y, 1)
        est, std = _estimates(fit_damped_sinusoids(t, y, f0, z0))
        hits.append(np.abs(est - th) <= std)
    coverage = np.mean(hits, axis=0)
    # binomial: 0.68 +- 0.066 (1 sigma) for 50 trials; 0.48..0.86 is about 3 sigma
    assert np.all((coverage > 0.48) & (coverage < 0.86)), coverage


def test_single_mode_noise_free_is_exact_and_start_values_may_be_rough():
    t = np.arange(20000) / 2000.0   # 10 s at 2 kHz, the decay record of the belt-weight rig
    y = damped_sinusoids(t, 16.9, 0.007, 1e-3, 0.4, offset=0.3)
    r = fit_damped_sinusoids(t, y, 16.88, 0.02)   # 0.02 Hz and a factor 3 off
    assert r.success
    assert r.frequencies_Hz[0] == pytest.approx(16.9, rel=1e-10)
    assert r.damping_ratios[0] == pytest.approx(0.007, rel=1e-8)
    assert r.amplitudes[0] == pytest.approx(1e-3, rel=1e-8)
    assert r.offset == pytest.approx(0.3, rel=1e-10)


def test_fit_without_offset_and_time_origin():
    t = 5.0 + np.arange(3000) / 1000.0
    y = damped_sinusoids(t, 20.0, 0.01, 2.0, -1.0, t_ref=5.0)
    r = fit_damped_sinusoids(t, y, 20.01, 0.01, offset=False)
    assert r.t_ref == 5.0 and r.offset == 0.0 and len(r.names) == 4
    assert r.amplitudes[0] == pytest.approx(2.0, rel=1e-8)
    assert r.phases_rad[0] == pytest.approx(-1.0, abs=1e-8)


# ------------------------------------------------------------------------------------------------
# span free responses: three modes

def _check_against_crb(ex, t, th, sigma, sensor="s", k_sigma=4.0):
    b = crb(t, th, sigma)
    bf, bz = b[0:12:4], b[1:12:4]
    sel = ex.sensor == sensor
    assert list(ex.mode[sel]) == [1, 2, 3]
    f, u, z = ex.frequency_Hz[sel], ex.uncertainty_Hz[sel], ex.damping_ratio[sel]
    assert np.all(np.abs(f - SPAN_F) < k_sigma * bf), (f - SPAN_F) / bf
    assert np.all(np.abs(z - SPAN_Z) < k_sigma * bz), (z - SPAN_Z) / bz
    assert np.allclose(u, bf, rtol=0.15)
    return bf


@pytest.mark.parametrize("T,fs,sigma", [(1.0, 5000.0, 1e-5), (1.0, 5000.0, 1e-4), (2.0, 2000.0, 1e-4)])
def test_three_mode_span_response(T, fs, sigma):
    t, y, th = span_record(T, fs, sigma, seed=7)
    ex = extract_frequencies(t, {"s": y}, source="span_198N.csv")
    _check_against_crb(ex, t, th, sigma)
    assert ex.warnings == []
    assert np.all(ex.snr > 4)
    assert np.allclose(ex.amplitude, SPAN_A, rtol=0.05)


@pytest.mark.parametrize("fs,sigma", [(5000.0, 1e-5), (5000.0, 1e-4), (2000.0, 1e-4)])
def test_short_record_a_few_periods_of_mode_1(fs, sigma):
    # 0.1 s: 4.5 periods of mode 1, the spectral resolution 1/T = 10 Hz is a fifth of the mode spacing
    t, y, th = span_record(0.1, fs, sigma, seed=8)
    ex = extract_frequencies(t, {"s": y})
    bf = _check_against_crb(ex, t, th, sigma)
    # far better than the spectrum could do: a small fraction of the 10 Hz bin
    assert np.all(bf < 0.2)


def test_equal_amplitudes():
    A = np.full(3, 1e-3)
    t, y, th = span_record(0.5, 5000.0, 3e-5, seed=9, A=A)
    _check_against_crb(extract_frequencies(t, {"s": y}), t, th, 3e-5)


def test_extracted_uncertainty_is_honest_over_noise_realisations():
    hits, errs = [], []
    A = np.full(3, 1e-3)
    for seed in range(40):
        t, y, th = span_record(0.5, 5000.0, 3e-5, seed=200 + seed, A=A)
        ex = extract_frequencies(t, {"s": y})
        assert len(ex) == 3
        hits.append(np.abs(ex.frequency_Hz - SPAN_F) <= ex.uncertainty_Hz)
        errs.append(ex.frequency_Hz - SPAN_F)
    coverage = np.mean(hits, axis=0)
    assert np.all((coverage > 0.48) & (coverage < 0.88)), coverage
    bf = crb(t, th, 3e-5)[0:12:4]
    rms = np.sqrt(np.mean(np.square(errs), axis=0))
    assert np.all(rms < 1.4 * bf), rms / bf     # efficient: the scatter is the CRB


def test_mode_below_the_noise_floor_is_not_reported():
    F = np.r_[SPAN_F, 181.0]
    Z = np.r_[SPAN_Z, 0.01]
    PH = np.r_[SPAN_PH, 0.5]
    sigma = 1e-5
    # mode 4 at 3e-6 m: its own spectral peak is below the noise floor: not reported
    t, y, _ = span_record(0.5, 5000.0, sigma, seed=10, F=F, Z=Z, A=np.r_[SPAN_A, 3e-6], PH=PH)
    ex = extract_frequencies(t, {"s": y})
    assert list(ex.mode) == [1, 2, 3]
    assert np.allclose(ex.frequency_Hz, SPAN_F, atol=0.05)
    # the mode's own spectrum (same window) peaks under the detection threshold over the floor
    sp = ex.spectra["s"]
    f, own = amplitude_spectrum(damped_sinusoids(t, 181.0, 0.01, 3e-6, 0.5), 5000.0, window="half-hann")
    i = np.argmax(own)
    assert own[i] < sp.threshold * np.interp(f[i], sp.frequency_Hz, sp.noise_floor)
    # ten times larger it stands clear and is reported as mode 4
    t, y, _ = span_record(0.5, 5000.0, sigma, seed=10, F=F, Z=Z, A=np.r_[SPAN_A, 3e-5], PH=PH)
    ex = extract_frequencies(t, {"s": y})
    assert list(ex.mode) == [1, 2, 3, 4]
    assert ex.frequency_Hz[3] == pytest.approx(181.0, abs=0.5)


def test_noise_free_response_gives_exact_frequencies_and_no_spurious_modes():
    t = np.arange(500) / 5000.0
    y = damped_sinusoids(t, SPAN_F, SPAN_Z, SPAN_A, SPAN_PH, offset=1e-4)
    ex = extract_frequencies(t, {"s": y})
    assert list(ex.mode) == [1, 2, 3]
    assert np.allclose(ex.frequency_Hz, SPAN_F, rtol=1e-9)
    assert np.allclose(ex.damping_ratio, SPAN_Z, rtol=1e-7)


def test_mode_outside_the_band_is_fitted_but_not_reported():
    F = np.r_[SPAN_F, 181.0]
    t, y, _ = span_record(0.5, 5000.0, 1e-5, seed=11, F=F, Z=np.r_[SPAN_Z, 0.01],
                          A=np.r_[SPAN_A, 1e-3], PH=np.r_[SPAN_PH, 0.5])
    ex = extract_frequencies(t, {"s": y}, fmin=30.0, fmax=150.0)
    assert list(ex.mode) == [1, 2, 3]
    assert np.allclose(ex.frequency_Hz, SPAN_F, atol=0.02)
    assert ex.fits["s"].frequencies_Hz.size == 4       # 181 Hz modelled, so it does not leak in


def test_n_modes_limits_the_report():
    t, y, _ = span_record(0.5, 5000.0, 1e-5, seed=12)
    ex = extract_frequencies(t, {"s": y}, n_modes=2)
    assert list(ex.mode) == [1, 2]
    ex = extract_frequencies(t, {"s": y}, n_modes=4)
    assert list(ex.mode) == [1, 2, 3]
    assert any("mode(s) 4" in w for w in ex.warnings)


def test_two_sensors_and_mode_numbering():
    sigma = 1e-5
    # quarter span sees all three modes; mid-span sits on the node of mode 2
    t, yq, _ = span_record(0.5, 5000.0, sigma, seed=13, A=0.7 * SPAN_A)
    _, ym, _ = span_record(0.5, 5000.0, sigma, seed=14, F=SPAN_F[[0, 2]], Z=SPAN_Z[[0, 2]],
                           A=SPAN_A[[0, 2]], PH=SPAN_PH[[0, 2]])
    ex = extract_frequencies(t, {"quarter": yq, "mid": ym})
    q, m = ex.select("quarter"), ex.select("mid")
    assert list(q.mode) == [1, 2, 3]
    assert list(m.mode) == [1, 3]          # pooled with the quarter sensor: 135.7 Hz is mode 3
    assert np.allclose(m.frequency_Hz, SPAN_F[[0, 2]], atol=0.05)
    assert abs(q.frequency_Hz[0] - m.frequency_Hz[0]) < 4 * np.hypot(q.uncertainty_Hz[0], m.uncertainty_Hz[0])
    # the mid sensor alone: by rank its 135.7 Hz would be "mode 2" (said in a warning); by
    # harmonics (the default, issue 23) it is mode 3
    alone = extract_frequencies(t, {"mid": ym}, numbering="rank")
    assert list(alone.mode) == [1, 2]
    assert any("rank" in w for w in alone.warnings)
    harm = extract_frequencies(t, {"mid": ym})
    assert list(harm.mode) == [1, 3]
    assert any("mode(s) 2" in w for w in harm.warnings)
    tbl = ex.to_frequency_table(198.0, source="span.csv")
    assert len(tbl) == 5 and set(tbl.tension_N) == {198.0}
    assert set(tbl.sensor) == {"quarter", "mid"}


def test_a_peak_at_no_harmonic_order_is_left_out_without_shifting_the_others():
    """70 Hz between 45.3 and 135.7 Hz (modes 1 and 3) is no harmonic: not reported, named in a
    warning, and 135.7 Hz keeps its number 3 (by rank it would be 3 and 70 Hz 'mode 2')."""
    t, y, _ = span_record(0.5, 5000.0, 1e-5, seed=15, F=np.array([45.3, 70.0, 135.7]))
    ex = extract_frequencies(t, {"s": y}, numbering="harmonic")
    assert list(ex.mode) == [1, 3]
    assert np.allclose(ex.frequency_Hz, [45.3, 135.7], atol=0.1)
    assert any("70" in w and "no harmonic order" in w for w in ex.warnings), ex.warnings


def test_harmonic_numbering_falls_back_to_rank_with_a_warning():
    t, y, _ = span_record(0.5, 5000.0, 1e-5, seed=15, F=np.array([45.3, 58.0, 77.0, 135.7]),
                          Z=np.r_[SPAN_Z[:2], SPAN_Z[1:]], A=np.r_[SPAN_A[:2], SPAN_A[1:]],
                          PH=np.r_[SPAN_PH[:2], SPAN_PH[1:]])
    ex = extract_frequencies(t, {"s": y}, numbering="harmonic")
    assert list(ex.mode) == [1, 2, 3, 4]
    assert any("harmonic numbering not possible" in w for w in ex.warnings)


# ------------------------------------------------------------------------------------------------
# bad input: InputError naming the file and the sensor

def test_bad_inputs_name_the_source_and_sensor():
    t, y, _ = span_record(0.1, 5000.0, 1e-5, seed=16)
    src = "span_198N.csv"
    with pytest.raises(InputError, match="span_198N.csv.*too short"):
        extract_frequencies(t[:20], {"mid": y[:20]}, source=src)
    with pytest.raises(InputError, match="span_198N.csv.*sensor 'mid'.*constant"):
        extract_frequencies(t, {"quarter": y, "mid": np.full(t.size, 1e-3)}, source=src)
    bad = y.copy()
    bad[17] = np.nan
    with pytest.raises(InputError, match="span_198N.csv.*sensor 'mid'.*sample 17"):
        extract_frequencies(t, {"mid": bad}, source=src)
    with pytest.raises(InputError, match="sensor 'mid'.*samples"):
        extract_frequencies(t, {"mid": y[:-1]}, source=src)
    with pytest.raises(InputError, match="not strictly increasing"):
        extract_frequencies(t[::-1], {"mid": y}, source=src)
    gap = t.copy()
    gap[250:] += 0.01
    with pytest.raises(InputError, match="gaps"):
        extract_frequencies(gap, {"mid": y}, source=src)
    with pytest.raises(InputError, match="Nyquist"):
        extract_frequencies(t, {"mid": y}, fmax=3000.0, source=src)
    with pytest.raises(InputError, match="fmin < fmax"):
        extract_frequencies(t, {"mid": y}, fmin=100.0, fmax=50.0, source=src)
    with pytest.raises(InputError, match="no sensor"):
        extract_frequencies(t, {}, source=src)
    with pytest.raises(InputError, match="constant"):
        fit_damped_sinusoids(t, np.zeros(t.size), 45.0)
    with pytest.raises(InputError, match="differ in length"):
        fit_damped_sinusoids(t, y[:-3], 45.0)


def test_library_prints_nothing(capsys):
    t, y, _ = span_record(0.1, 5000.0, 1e-4, seed=17)
    extract_frequencies(t, {"s": y})
    fit_damped_sinusoids(t, y, 45.3, 0.01)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


# ------------------------------------------------------------------------------------------------
# figure

def test_plot_spectrum_writes_a_png(tmp_path):
    from beltid.report.plot_spectrum import plot_spectrum

    t, yq, _ = span_record(0.5, 5000.0, 1e-5, seed=18)
    _, ym, _ = span_record(0.5, 5000.0, 1e-5, seed=19, A=0.5 * SPAN_A)
    ex = extract_frequencies(t, {"quarter": yq, "mid": ym}, fmax=300.0)
    out = plot_spectrum(ex, tmp_path / "spectrum.png", title="198 N")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10000
    sp = ex.spectra["mid"]
    assert list(sp.peak_mode) == [1, 2, 3] and sp.peak_frequency_Hz.size == 3


def test_uncertainty_stays_honest_in_coloured_noise():
    from scipy import signal

    # sensor noise low-passed at 300 Hz (fs 5 kHz): at the modes its density is ~9 times the
    # white-noise level of the same variance, so s^2 (J^T J)^-1 alone would be ~3 times too small
    b, a = signal.butter(4, 300 / 2500)
    hits, ex = [], None
    for seed in range(30):
        t, y0, _ = span_record(0.5, 5000.0, 0.0, seed=300 + seed)
        n = signal.lfilter(b, a, np.random.default_rng(seed).standard_normal(t.size + 2000))[2000:]
        ex = extract_frequencies(t, {"s": y0 + 3e-5 * n / n.std()})
        assert list(ex.mode) == [1, 2, 3]
        hits.append(np.abs(ex.frequency_Hz - SPAN_F) <= ex.uncertainty_Hz)
    coverage = np.mean(hits, axis=0)
    assert np.all((coverage > 0.45) & (coverage < 0.9)), coverage
    assert any("coloured noise" in w for w in ex.warnings)


def test_t_start_skips_a_pre_trigger():
    fs, t0 = 5000.0, 0.1
    t = np.arange(3000) / fs
    free = damped_sinusoids(t, SPAN_F, SPAN_Z, SPAN_A, SPAN_PH, t_ref=t0)
    y = np.where(t >= t0, free, 0.0) + 1e-5 * np.random.default_rng(20).standard_normal(t.size)
    ex = extract_frequencies(t, {"s": y}, t_start=t0)
    assert list(ex.mode) == [1, 2, 3]
    assert np.all(np.abs(ex.frequency_Hz - SPAN_F) < 4 * ex.uncertainty_Hz)
    with pytest.raises(InputError, match="after the end"):
        extract_frequencies(t, {"s": y}, t_start=10.0)
