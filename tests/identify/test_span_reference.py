"""Span effects and the model ranking against references written out here, not taken from the
code under test:

* end restraint: the exact frequency equation of the tensioned Euler-Bernoulli beam with
  rotational springs at both ends (derived below, solved with brentq) — the FE span must agree,
  and a fit to exact data must recover EI and k_theta;
* tension offset: equation (11) with the effective tension scale F + dF written out;
* the ranking of --diagnose: the AICc by its closed form, and the false-discovery rate over many
  noise seeds of data that need no effect.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from beltid.identify.diagnose import candidates_for, rank_effects
from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config
from beltid.models import span

CFG = load_config()
L, RHO, RIBS = 0.515, 0.096, 5          # the configured rig: span (m), kg/m, ribs
EI_RIB = 9.6e-3
TENSIONS = np.repeat([198.0, 297, 396, 495, 594, 693], 3)
MODES = np.tile([1, 2, 3], 6)


def table(f):
    return FrequencyTable(TENSIONS.copy(), MODES.copy(), np.asarray(f, dtype=float))


def eq11(F, i, EI):
    """Equation (11) written out: f_i = sqrt(EI/rho (pi i^2 / (2 L^2))^2 + F/rho (i / (2 L))^2)."""
    return np.sqrt(EI / RHO * (np.pi * i**2 / (2 * L**2)) ** 2 + F / RHO * (i / (2 * L)) ** 2)


# ------------------------------------------------------------- exact end-restraint equation
def _det(omega, F, EI, k):
    """Frequency determinant of EI w'''' - F w'' - rho omega^2 w = 0 on (0, L) with w = 0 at both
    ends and rotational springs: EI w''(0) = k w'(0), EI w''(L) = -k w'(L) (the natural boundary
    conditions of U = 1/2 int EI w''^2 + F w'^2 + 1/2 k (w'(0)^2 + w'(L)^2)).

    EI s^4 - F s^2 - rho omega^2 = 0 has roots s^2 = s1^2 > 0 and s^2 = -s2^2 < 0, so
    w = A e^{-s1 x} + B e^{-s1 (L - x)} + C cos(s2 x) + D sin(s2 x) (the decaying exponentials keep
    the 4x4 system well scaled for s1 L ~ 30)."""
    root = np.sqrt(F**2 + 4 * EI * RHO * omega**2)
    s1, s2 = np.sqrt((F + root) / (2 * EI)), np.sqrt((root - F) / (2 * EI))
    E = np.exp(-s1 * L)
    c, s = np.cos(s2 * L), np.sin(s2 * L)
    # columns A, B, C, D; value, slope and curvature of each basis function at 0 and L
    w0, w0p, w0pp = [1, E, 1, 0], [-s1, s1 * E, 0, s2], [s1**2, s1**2 * E, -s2**2, 0]
    wL, wLp = [E, 1, c, s], [-s1 * E, s1, -s2 * s, s2 * c]
    wLpp = [s1**2 * E, s1**2, -s2**2 * c, -s2**2 * s]
    M = np.array([w0,
                  [EI * a - k * b for a, b in zip(w0pp, w0p)],
                  wL,
                  [EI * a + k * b for a, b in zip(wLpp, wLp)]], dtype=float)
    # scale the moment rows so that the determinant stays O(1)
    M[1] /= EI * s1**2 + k * s1
    M[3] /= EI * s1**2 + k * s1
    return np.linalg.det(M)


def exact_frequencies(F, EI, k, n=3):
    """First n roots (Hz) of the determinant: a scan from 0.3 f_1(string) up to the clamped bound
    (below equation (11) of mode n + 1), bracketed sign changes refined by brentq."""
    f_lo, f_hi = 0.3 * eq11(F, 1, 0.0), eq11(F, n + 1, EI) * 1.02
    grid = np.linspace(f_lo, f_hi, 600) * 2 * np.pi
    d = np.array([_det(w, F, EI, k) for w in grid])
    idx = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    roots = [brentq(_det, grid[i], grid[i + 1], args=(F, EI, k), xtol=1e-12) for i in idx]
    assert len(roots) >= n, roots
    return np.array(roots[:n]) / (2 * np.pi)


def test_exact_equation_reduces_to_pinned_and_grows_with_the_springs():
    EI = EI_RIB * RIBS
    for F in (198.0, 693.0):
        np.testing.assert_allclose(exact_frequencies(F, EI, 0.0), eq11(F, np.arange(1, 4), EI),
                                   rtol=1e-9)
        f = [exact_frequencies(F, EI, k) for k in (0.0, 1.0, 1e6)]
        assert np.all(f[0] < f[1]) and np.all(f[1] < f[2])


@pytest.mark.parametrize("k", [0.3, 3.0, 30.0])
@pytest.mark.parametrize("F", [198.0, 693.0])
def test_fe_span_with_end_springs_converges_to_exact_equation(F, k):
    """The FE span against the exact roots: the 24-element span the fits use within 5e-4 (measured
    2e-6 .. 4.3e-4, largest for stiff springs at high tension, where the end boundary layer
    1/s1 ~ 8 mm is shorter than an element), converging like h^4 (96 elements: < 5e-6, measured
    1e-8 .. 2.7e-6). A spring doubled at one end would be 0.07-0.5 % off at any mesh."""
    EI = EI_RIB * RIBS
    exact = exact_frequencies(F, EI, k)
    err = [np.abs(span.frequencies_fe([F] * 3, [1, 2, 3], L, RHO, EI, k_theta=k, n_elements=n,
                                      ends=False) / exact - 1).max() for n in (24, 96)]
    assert err[0] < 5e-4 and err[1] < 5e-6, err
    assert err[0] / err[1] > 100, err  # h^4: 256 for 4x finer
    # the mesh the fits use with end springs: refined at both ends (the boundary layer), within
    # 2e-5 at 24 elements (measured 5e-7 .. 1.1e-5), several times better than the uniform one
    # (measured 7x at 198 N, 3 N m/rad .. 40x where the layer is thinnest)
    refined = np.abs(span.frequencies_fe([F] * 3, [1, 2, 3], L, RHO, EI, k_theta=k,
                                         n_elements=24) / exact - 1).max()
    assert refined < 2e-5, refined
    if k >= 3.0:
        assert refined < err[0] / 5, (refined, err[0])


def test_end_restraint_fit_recovers_exact_data():
    """Data from the exact equation (k = 1 N m/rad, EI = 9.6e-3 N m^2/rib): the fit with
    --effect end-restraint recovers both, to the FE's discretisation error."""
    EI, k = EI_RIB * RIBS, 1.0
    f = np.concatenate([exact_frequencies(F, EI, k) for F in np.unique(TENSIONS)])
    r = fit_ei(table(f), "span", CFG, {"end-restraint": {}})
    assert r.success
    assert r.parameters["EI"].value == pytest.approx(EI_RIB, rel=2e-3)
    assert r.parameters["end-restraint.k_theta_Nm_per_rad"].value == pytest.approx(k, rel=1e-2)
    assert r.rms_residual < 1e-4 * f.mean()


# ---------------------------------------------------------------------------- tension offset
@pytest.mark.parametrize("scale,dF", [(0.95, 20.0), (1.04, -15.0)])
def test_tension_offset_scale_with_fixed_offset_against_equation_11(scale, dF):
    """F_eff = scale F + dF (docs/model.md §5): data from (11) at F_eff, dF fixed, scale fitted.
    scale (F + dF) instead would leave a residual and miss scale by ~dF (1 - scale)/F."""
    EI = EI_RIB * RIBS
    f = eq11(scale * TENSIONS + dF, MODES, EI)
    r = fit_ei(table(f), "span", CFG, {"tension-offset": {"dF_N": dF}})
    assert r.success
    assert r.parameters["tension-offset.scale"].value == pytest.approx(scale, rel=1e-6)
    assert r.parameters["EI"].value == pytest.approx(EI_RIB, rel=1e-5)
    assert r.rms_residual < 1e-7 * f.mean()


def test_tension_offset_dF_against_equation_11():
    EI = EI_RIB * RIBS
    f = eq11(TENSIONS - 12.0, MODES, EI)
    r = fit_ei(table(f), "span", CFG, {"tension-offset": {}})
    assert r.parameters["tension-offset.dF_N"].value == pytest.approx(-12.0, abs=1e-5)
    assert r.parameters["EI"].value == pytest.approx(EI_RIB, rel=1e-5)


# -------------------------------------------------------------------------- AICc and ranking
@pytest.mark.parametrize("effects,p", [({}, 1), ({"tension-offset": {}}, 2)])
def test_aicc_is_the_closed_form(effects, p):
    """AICc = n ln(RSS/n) + 2k + 2k(k+1)/(n-k-1), k = fitted parameters + 1 (the variance)."""
    rng = np.random.default_rng(21)
    f = eq11(TENSIONS, MODES, EI_RIB * RIBS) + 0.05 * rng.standard_normal(TENSIONS.size)
    r = fit_ei(table(f), "span", CFG, effects)
    res = r.tables["frequency"].measured - r.tables["frequency"].model
    n, k = f.size, p + 1
    ref = n * np.log(res @ res / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1)
    assert r.extra["fit"]["aicc"] == pytest.approx(ref, rel=1e-9, abs=1e-9)


CANDS = [c for c in candidates_for("span", ("hysteretic-damping",)) if c[0] == "tension-offset"]


def _ranking(f):
    tb = table(f)
    base = fit_ei(tb, "span", CFG, {})
    return rank_effects(lambda e: fit_ei(tb, "span", CFG, e), base, {}, CANDS, len(f))


@pytest.mark.slow
def test_diagnose_false_discovery_rate_and_power_over_noise_seeds():
    """150 noise seeds of (11) data (0.05 Hz noise) that need no effect: an effect is called
    'clearly better' in at most 5 % of them (the AICc penalty's job; a halved penalty roughly
    doubles it); with a real offset dF = -8 N the same ranking finds it in at least 90 %."""
    f0 = eq11(TENSIONS, MODES, EI_RIB * RIBS)
    f1 = eq11(TENSIONS - 8.0, MODES, EI_RIB * RIBS)
    false, found = 0, 0
    n = 150
    for s in range(n):
        rng = np.random.default_rng(500 + s)
        noise = 0.05 * rng.standard_normal(f0.size)
        false += any(c.get("clearly_better") for c in _ranking(f0 + noise)["candidates"])
        if s < 40:
            best = _ranking(f1 + noise)["candidates"][0]
            found += best["effect"] == "tension-offset" and best["clearly_better"]
    assert false / n <= 0.05, false / n
    assert found / 40 >= 0.9, found / 40
