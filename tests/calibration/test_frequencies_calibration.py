"""Calibration of ``beltid frequencies``: the 1-sigma of each natural frequency extracted from a
free-response record, over noise draws of records made here (three damped modes at the published
198 N span frequencies written out as sums of exp(-zeta omega t) cos(omega_d t + phi), two
sensors, white noise; no beltid code), and the inverse-variance consensus over the sensors.

50 draws x 2 sensors x 3 modes: each (sensor, mode) ratio has a sampling sigma of 10 %; their
mean over the 6 (independent noise per sensor, well-separated modes) 4.1 %, tolerance 4 of those
(16 %); the +-2 sigma coverage of the 300 estimates is checked against 95.45 % within 4 binomial
sigmas (4.8 %). Measured: ratios 0.97-1.04, coverage 95 %.
"""

import numpy as np
import pytest

from beltid.signal import extract_frequencies, frequencies_result
from tests.calibration import mc

FS, T = 1000.0, 1.0
FN = np.array([45.0, 89.0, 137.0])            # undamped natural frequencies (Hz)
ZETA = np.array([0.004, 0.005, 0.006])
SHAPES = {"mid": (1.0, 0.4, 0.6), "quarter": (0.7, 1.0, 0.7)}
NOISE = 0.02                                   # of the largest amplitude (1e-4 m)


def record(rng, noise=NOISE):
    t = np.arange(int(FS * T)) / FS
    ch = {}
    for name, shape in SHAPES.items():
        y = np.zeros_like(t)
        for k, (a, f, z) in enumerate(zip(shape, FN, ZETA)):
            w = 2 * np.pi * f
            y += a * 1e-4 * np.exp(-z * w * t) * np.cos(w * np.sqrt(1 - z * z) * t + 0.3 + k)
        ch[name] = y + noise * 1e-4 * rng.standard_normal(t.size)
    return t, ch


def _draws(n):
    out = []
    for s in range(n):
        t, ch = record(np.random.default_rng(120_000 + s))
        ex = extract_frequencies(t, ch)
        # each true mode by its nearest row (about 1 % of the sensors also show a noise peak, the
        # stated false-alarm rate: test_false_alarm_rate_is_the_stated_one); the true modes keep
        # their physical numbers whatever else is found
        rows = {}
        for r in ex.records():
            k = int(np.argmin(np.abs(FN - r["frequency_Hz"])))
            if abs(r["frequency_Hz"] - FN[k]) < 1.0:
                assert r["mode"] == k + 1, (s, r)
                rows[(r["sensor"], k + 1)] = (r["frequency_Hz"], r["uncertainty_Hz"])
        assert len(rows) == 6, rows                    # every mode found at every sensor
        out.append((t, ch, ex, rows))
    return out


@pytest.fixture(scope="module")
def draws():
    return _draws(50)


@pytest.mark.slow
def test_frequency_one_sigma_matches_the_scatter(draws):
    keys = sorted(draws[0][3])
    est = np.array([[d[3][k][0] for k in keys] for d in draws])
    std = np.array([[d[3][k][1] for k in keys] for d in draws])
    truth = np.array([FN[m - 1] for _, m in keys])
    ratios = [mc.std_ratio(est[:, j], std[:, j]) for j in range(len(keys))]
    e = mc.expected(None, 1.0, len(draws))
    assert abs(np.mean(ratios) - 1) < 4 * e["ratio_sd"] / np.sqrt(len(keys)), ratios
    assert np.all(np.abs(np.array(ratios) - 1) < 4 * e["ratio_sd"]), ratios
    cover = mc.coverage2(est.ravel(), std.ravel(), np.tile(truth, len(draws)))
    p, n = e["cover"], est.size
    assert abs(cover - p) < 4 * np.sqrt(p * (1 - p) / n), cover


def test_consensus_is_the_inverse_variance_mean_over_the_sensors():
    """The 'model' column of the frequency table: sum(f/s^2)/sum(1/s^2) over the sensors of a
    record and mode, computed here from the per-sensor rows."""
    sensitive = 0
    for t, ch, ex, rows in _draws(5):
        res = frequencies_result([(198.0, "rec.csv", ex)])
        tab = res.tables["frequency"]
        if len(tab.measured) != 6:
            continue                                 # a draw with a spurious peak
        for i in range(len(tab.measured)):
            m = int(tab.keys["mode"][i])
            f = np.array([rows[(s, m)][0] for s in SHAPES])
            u = np.array([rows[(s, m)][1] for s in SHAPES])
            ref = np.sum(f / u**2) / np.sum(1 / u**2)
            assert tab.model[i] == pytest.approx(ref, rel=1e-12, abs=0)
            # 1/s weights would differ from 1/s^2 by more than that tolerance here
            sensitive += abs(np.sum(f / u) / np.sum(1 / u) - ref) > 1e-10 * ref
    assert sensitive >= 10


# ------------------------------------------------------------------------- false alarms
P_FA = 0.01          # extract_frequencies' default false-alarm probability per sensor record


def _noise_only(rng):
    t = np.arange(int(FS * T)) / FS
    return t, {k: NOISE * 1e-4 * rng.standard_normal(t.size) for k in SHAPES}


def test_residual_noise_floor_is_that_of_the_noise():
    """The floor a fit's residual is judged by (the detection threshold is k times it, and the
    false-alarm rate goes as 2^(-k^2): 2 % on the floor is a factor 1.7 at k = 4.4) against the
    floor of the same noise draw without the modes, on every segment length: the mean ratio over
    60 records within 0.7 % of 1 (measured 0.1-0.3 %; before the fitted modes' notches and the
    lines below 1.5/T were left out of it, 1.3-2.5 % low)."""
    from beltid.signal import frequencies as F
    from beltid.signal.damped_sinusoids import fit_damped_sinusoids

    t = np.arange(int(FS * T)) / FS
    segs = F._segments(t.size, FS, 1.5 / T, 0.45 * FS, "half-hann", P_FA)
    ratios = []
    for s in range(60):
        rng = np.random.default_rng(130_000 + s)
        noise = NOISE * 1e-4 * rng.standard_normal(t.size)
        y = record(np.random.default_rng(0), noise=0.0)[1]["mid"] + noise
        fit = fit_damped_sinusoids(t, y, FN * np.sqrt(1 - ZETA**2), ZETA, offset=True,
                                   max_shift_Hz=np.full(3, 1.5))
        row = []
        for seg in segs:
            f, _, fl_res = F._segment_spectrum(fit.residuals, FS, seg, window="half-hann", pad=8,
                                               fitted_Hz=fit.frequencies_Hz)
            _, _, fl_noise = F._segment_spectrum(noise, FS, seg, window="half-hann", pad=8)
            band = (f > 1.5 / seg.T) & (f < 0.45 * FS)
            row.append(np.median(fl_res[band] / fl_noise[band]))
        ratios.append(row)
    mean = np.mean(ratios, axis=0)
    assert np.all(np.abs(mean - 1) < 0.007), mean


@pytest.mark.slow
def test_false_alarm_rate_is_the_stated_one():
    """Peaks reported where there is no mode, per sensor record, against the stated 1 %: 1000
    noise-only records and 300 three-mode records (modes at 45, 89, 137 Hz; a row farther than
    1 Hz from every one is a false alarm), 2 sensors each, 2600 sensor records: the count within
    4 binomial sigmas of 26 (6 to 46). Measured 1.05 % on noise alone (4000 sensor records) and
    1.1 % with the modes (2000); before, the residual's low floor made it 1.75 % with the modes.
    A true mode is always found and always keeps its number (no noise peak shifts it)."""
    false, looks, shifted = 0, 0, 0
    for s in range(1300):
        rng = np.random.default_rng(140_000 + s)
        modes = s >= 1000
        t, ch = record(rng) if modes else _noise_only(rng)
        ex = extract_frequencies(t, ch)
        looks += len(ch)
        for r in ex.records():
            k = int(np.argmin(np.abs(FN - r["frequency_Hz"])))
            if modes and abs(r["frequency_Hz"] - FN[k]) < 1.0:
                shifted += r["mode"] != k + 1
            else:
                false += 1
        if modes:
            assert len([r for r in ex.records() if np.min(np.abs(FN - r["frequency_Hz"])) < 1.0]) == 6
    expected = P_FA * looks
    sd = np.sqrt(looks * P_FA * (1 - P_FA))
    assert abs(false - expected) < 4 * sd, (false, expected, sd)
    assert shifted == 0
