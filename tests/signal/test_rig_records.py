"""From rig records to modal data (issue 23), on records of an independent generator.

The generator shares no code with beltid: the pinned-pinned tensioned beam in closed form
(modes sin(k pi x / L), frequencies f_k^2 = F k^2/(4 rho L^2) + EI pi^2 k^4/(4 rho L^4),
modal mass rho L / 2, damping xi_k = alpha/(2 w_k) + beta w_b,k^2/(2 w_k) with
w_b,k^2 = EI (k pi / L)^4 / rho: Rayleigh damping on the bending stiffness), a Gaussian random
force band-limited by zeroing FFT bins, the response by FFT multiplication over the whole
(periodic) record, and response noise. Welch segments of that record are not periodic, so H1
has the realistic leakage of a measurement; with 9-12 s segments the first mode (half-power band
0.46 Hz) has 4-5 lines, the regime where its circle was rejected as "noise" before issue 23.
Sensors at L/4 (node of mode 4) and L/2 (node of modes 2 and 4) from the right end: modes
missing at a sensor.
"""

from __future__ import annotations

import numpy as np
import pytest

from beltid.signal.circle_fit import circle_fit
from beltid.signal.h1 import estimate_frf

L, RHO, EI, ALPHA, BETA = 0.515, 0.096, 0.048, 2.8, 1.8e-4
SENSORS = {"quarter": 0.12875, "mid": 0.2575}           # from the right end
X_FORCE = 0.0258                                       # from the left end


def span_modes(F, n=14):
    k = np.arange(1, n + 1)
    w2 = F * (k * np.pi / L) ** 2 / RHO + EI * (k * np.pi / L) ** 4 / RHO
    w = np.sqrt(w2)
    wb2 = EI * (k * np.pi / L) ** 4 / RHO
    xi = ALPHA / (2 * w) + BETA * wb2 / (2 * w)
    return k, w / (2 * np.pi), xi


def receptance(f, F, x_s_from_right):
    k, fk, xi = span_modes(F)
    w, wk = 2 * np.pi * np.asarray(f)[:, None], 2 * np.pi * fk[None, :]
    phi_f = np.sin(k * np.pi * X_FORCE / L)
    phi_s = np.sin(k * np.pi * (L - x_s_from_right) / L)
    return ((phi_f * phi_s / (RHO * L / 2))[None, :]
            / (wk**2 - w**2 + 2j * xi[None, :] * wk * w)).sum(axis=1)


def record(F=396.0, T=100.0, fs=1000.0, band=250.0, noise=0.02, seed=0):
    rng = np.random.default_rng(seed)
    n = int(T * fs)
    f = np.fft.rfftfreq(n, 1 / fs)
    X = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    X[(f <= 0) | (f > band)] = 0.0
    force = np.fft.irfft(X, n)
    force *= 0.1 / force.std()
    Ff = np.fft.rfft(force)
    out = {}
    for name, xs in SENSORS.items():
        H = np.zeros(f.size, complex)
        H[1:] = receptance(f[1:], F, xs)
        y = np.fft.irfft(Ff * H, n)
        out[name] = y + noise * y.std() * rng.standard_normal(n)
    return force, out, fs


def h1s(seg=11.0, **kw):
    force, resp, fs = record(**kw)
    return [estimate_frf(force, y, fs, segment_s=seg, tension_N=396.0, sensor=nm,
                         f_max_Hz=450.0) for nm, y in resp.items()]


def test_force_band_recorded():
    frfs = h1s(seed=1)
    for fr in frfs:
        lo, hi = fr.force_band_Hz
        assert lo < 1.0 and 249.0 < hi < 251.0


@pytest.mark.parametrize("numbering", ["harmonic", "model"])
def test_physical_mode_numbers_with_a_node_at_the_sensor(numbering):
    frfs = h1s(seed=2)
    _, fk, _ = span_modes(396.0)
    kw = {"predict": lambda F, fmax: fk} if numbering == "model" else {}
    fits = circle_fit(frfs, numbering=numbering, **kw)
    got = {s: [ft.mode for ft in fits if ft.sensor == s] for s in SENSORS}
    # force band 250 Hz: modes 1-3 (mode 4 at 258 Hz outside); mid-span: node of mode 2
    assert got["quarter"] == [1, 2, 3], got
    assert got["mid"] == [1, 3], got
    for ft in fits:
        assert ft.frequency_Hz == pytest.approx(fk[ft.mode - 1], rel=2e-3)
    # the same frequency, the same number at both sensors
    f3 = [ft.frequency_Hz for ft in fits if ft.mode == 3]
    assert abs(f3[0] - f3[1]) < 0.05
    # rank: mid-span's 190.8 Hz would be "mode 2" -- asked for, it is said so
    ranked = circle_fit(frfs, numbering="rank")
    assert any("rank" in w for w in ranked.warnings)


def test_light_first_mode_fitted_with_honest_error_over_seeds():
    """Mode 1: xi = 0.0037, half-power band 0.46 Hz, 11 s segments: 5 lines. Fitted at every
    seed (not dropped as noise), its damping within 2.5 sigma at 5 of 5 seeds, and no peak
    outside the force band reported (false alarms: 0)."""
    _, fk, xi = span_modes(396.0)
    z = []
    for seed in range(5):
        fits = circle_fit(h1s(seed=10 + seed))
        m1 = [ft for ft in fits if ft.mode == 1]
        assert len(m1) == 2, [ft.mode for ft in fits]
        assert all(ft.frequency_Hz < 251.0 for ft in fits)       # nothing above the force band
        assert not any("noise, not a mode" in w and "62." in w for w in fits.warnings)
        for ft in m1:
            z.append((ft.damping_ratio - xi[0]) / ft.damping_ratio_std)
    z = np.abs(z)
    assert np.all(z < 2.5), z
    assert np.mean(z < 1.0) >= 0.5, z


def test_leakage_correction_removes_the_bias_of_coarse_segments():
    """4.6 s segments (2.1 lines per half-power band of mode 1, 4.1 of mode 2): uncorrected the
    damping of mode 2 comes out ~15 % high; corrected it is within its 1-sigma on average."""
    _, fk, xi = span_modes(396.0)
    raw, fixed = [], []
    for seed in range(4):
        frfs = h1s(seg=4.6, seed=30 + seed)
        q = [fr for fr in frfs if fr.sensor == "quarter"]
        a = [ft for ft in circle_fit(q, enbw_bins=None) if ft.mode == 2][0]
        b = [ft for ft in circle_fit(q) if ft.mode == 2][0]
        raw.append(a.damping_ratio / xi[1] - 1)
        fixed.append((b.damping_ratio - xi[1]) / b.damping_ratio_std)
    assert np.mean(raw) > 0.08, raw
    assert abs(np.mean(fixed)) < 1.0 and np.all(np.abs(fixed) < 2.5), fixed


@pytest.mark.slow
def test_fit_frf_on_generated_h1_with_band_and_coherence(tmp_path):
    """fit-frf on the generator's H1 (two sensors of the config, quarter and sixth): the lines
    above the force band are left out by coherence, EI, alpha, beta within 2 sigma; --band keeps
    only what it names."""
    from beltid import api as beltid
    from beltid.io.types import FRF

    global SENSORS
    saved = SENSORS
    SENSORS = {"quarter": 0.12875, "sixth": 0.08583}
    try:
        frfs = h1s(seed=3, seg=6.0)
    finally:
        SENSORS = saved
    r = beltid.fit_frf(frfs, model="span")
    assert any("of coherence below 0.5" in w for w in r.warnings)
    for name, truth in (("EI", EI / 5), ("alpha", ALPHA), ("beta", BETA)):
        p = r.parameters[name]
        assert abs(p.value - truth) <= 2 * p.std, (name, p.value, p.std, truth)
    rb = beltid.fit_frf(frfs, model="span", bands=["40:70", "110:140"])
    used = rb.extra["lines_used"]
    f = frfs[0].frequency_Hz
    n_in = int(np.sum(((f >= 40) & (f <= 70)) | ((f >= 110) & (f <= 140))))
    assert all(u["used"] <= n_in for u in used) and all(u["used"] > 0.8 * n_in for u in used)
    # a band outside the force spectrum's band is warned about
    ro = beltid.fit_frf(frfs, model="span", bands=["240:300"], min_coherence=0)
    assert any("outside the force spectrum's band" in w for w in ro.warnings)
    with pytest.raises(ValueError, match="line"):
        beltid.fit_frf([FRF(f, fr.H, tension_N=396.0, sensor=fr.sensor, coherence=fr.coherence)
                        for fr in frfs], model="span", bands=["1000:1001"])
