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
        # each true mode by its nearest row: 3 of 100 such records also show a spurious peak
        # (measured, e.g. 72.6 Hz at SNR 5.4), which with --modes 3 takes a true mode's number
        rows = {}
        for r in ex.records():
            k = int(np.argmin(np.abs(FN - r["frequency_Hz"])))
            if abs(r["frequency_Hz"] - FN[k]) < 1.0:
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
