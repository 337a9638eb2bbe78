"""EI from span frequencies: models against closed forms, EI recovered from synthetic tables,
the published table's fit a true least-squares optimum, and effect recovery."""

import numpy as np
import pytest

from beltid.identify.diagnose import candidates_for, rank_effects
from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config, read_frequencies
from beltid.models import span, string
from beltid.models.beam_fe import SpanBeam
from tests.conftest import DATA

CFG = load_config()
L, RHO, RIBS = 0.515, 0.096, 5
TENSIONS = np.repeat([198.0, 297, 396, 495, 594, 693], 3)
MODES = np.tile([1, 2, 3], 6)


def table(f, sigma=None):
    return FrequencyTable(TENSIONS.copy(), MODES.copy(), np.asarray(f), None, sigma)


def test_fe_span_converges_to_equation_11_at_rate_4():
    """Cubic Hermite elements: eigenvalue error ~ h^(2(p+1-m)) = h^4 (p = 3, m = 2); observed
    rates on 6 -> 12 -> 24 elements lie between 3.8 and 4.6 (mode 1 reaches round-off beyond)."""
    EI, F = 5 * 9.6e-3, 198.0
    exact = span.frequencies_eq11(F, [1, 2, 3], L, RHO, EI)
    errs = []
    ns = [6, 12, 24]
    for n in ns:
        errs.append(np.abs(SpanBeam(L, n).frequencies(EI, F, RHO, 3) / exact - 1))
    errs = np.array(errs)
    rates = np.log2(errs[:-1] / errs[1:])
    assert np.all(rates > 3.8) and np.all(rates < 4.6), rates
    assert np.all(np.abs(SpanBeam(L, 24).frequencies(EI, F, RHO, 3) / exact - 1) < 5e-5)


def test_end_springs_bracket_pinned_and_clamped():
    """k_theta -> infinity gives the clamped tensioned beam: above pinned, and for EI -> 0 both
    reduce to the string."""
    EI, F = 0.01, 198.0
    b = SpanBeam(L, 48)
    pinned = b.frequencies(EI, F, RHO, 3)
    clamped = b.frequencies(EI, F, RHO, 3, k_theta=1e9)
    mid = b.frequencies(EI, F, RHO, 3, k_theta=1.0)
    assert np.all(pinned < mid) and np.all(mid < clamped)
    # clamped tensioned beam, boundary-layer asymptotics: the wavenumber of mode i is that of the
    # pinned beam of length L (1 - 2/(k L)), k = sqrt(F/EI), valid when k L >> 1 (here 72)
    kL = np.sqrt(F / EI) * L
    f_s = string.frequencies(F, np.array([1, 2, 3]), L, RHO)
    assert clamped == pytest.approx(span.frequencies_eq11(F, [1, 2, 3], L * (1 - 2 / kL), RHO, EI), rel=1e-3)
    assert np.all(clamped > f_s)


def test_point_mass_lowers_frequencies_by_rayleigh_quotient():
    EI, F, m = 5 * 9.6e-3, 396.0, 0.002
    b = SpanBeam(L, 24)
    f0 = b.frequencies(EI, F, RHO, 1)[0]
    f1 = b.frequencies(EI, F, RHO, 1, masses=[(m, L / 2)])[0]
    # first order: df/f = -m phi(x)^2 / (2 * modal mass), phi = sin(pi x/L), modal mass rho L/2
    assert f1 / f0 - 1 == pytest.approx(-m / (2 * RHO * L / 2), rel=0.05)


@pytest.mark.parametrize("model,effects", [("span", {}), ("string", {"bending-stiffness": {}})])
def test_recovers_EI_from_synthetic_table(model, effects):
    EI_rib = 9.6e-3
    f = span.frequencies_eq11(TENSIONS, MODES, L, RHO, EI_rib * RIBS)
    rng = np.random.default_rng(3)
    noise = 0.02
    r = fit_ei(table(f + noise * rng.standard_normal(f.size)), model, CFG, effects)
    p = r.parameters["EI"]
    assert abs(p.value - EI_rib) < 4 * p.std
    assert p.std < 0.2 * EI_rib
    assert r.rms_residual == pytest.approx(noise, rel=0.5)
    # the 1-sigma exactly: sqrt(RSS/(n - 1) / J^T J), J = d f/d EI of equation (11) by hand
    k = np.pi * MODES / L
    f_fit = np.sqrt((p.value * RIBS * k**4 + TENSIONS * k**2) / RHO) / (2 * np.pi)
    J = RIBS * k**4 / RHO / (8 * np.pi**2 * f_fit)
    res = r.main_table.residual
    assert p.std == pytest.approx(np.sqrt(res @ res / (f.size - 1) / (J @ J)), rel=1e-4)


def test_recovers_end_restraint_from_synthetic_table():
    EI_rib, k = 9.6e-3, 2.0
    f = span.frequencies_fe(TENSIONS, MODES, L, RHO, EI_rib * RIBS, k_theta=k)
    r = fit_ei(table(f), "span", CFG, {"end-restraint": {}})
    assert r.parameters["EI"].value == pytest.approx(EI_rib, rel=1e-3)
    assert r.parameters["end-restraint.k_theta_Nm_per_rad"].value == pytest.approx(k, rel=1e-3)


def test_string_model_residual_is_exact_formula():
    r = fit_ei(read_frequencies(DATA / "span_frequencies.csv"), "string", CFG, {})
    t = r.tables["frequency"]
    np.testing.assert_allclose(t.model, t.keys["mode"] / (2 * L) * np.sqrt(t.keys["tension_N"] / RHO))
    assert not r.parameters


def test_published_table_fit_is_least_squares_optimum():
    tb = read_frequencies(DATA / "span_frequencies.csv")
    r = fit_ei(tb, "span", CFG, {})
    EI = r.parameters["EI"].whole_belt

    def ssr(EIw):
        return np.sum((tb.frequency_Hz - span.frequencies_eq11(tb.tension_N, tb.mode, L, RHO, EIw)) ** 2)

    h = 1e-3 * EI
    grad = (ssr(EI + h) - ssr(EI - h)) / (2 * h)
    curv = (ssr(EI + h) - 2 * ssr(EI) + ssr(EI - h)) / h**2
    assert abs(grad) < 1e-6 * curv * EI  # gradient zero to the curvature's scale
    assert ssr(EI) <= min(ssr(EI * 0.99), ssr(EI * 1.01))
    # independent closed-form solve: (11) squared is linear in EI, f^2 = a EI + b; the
    # least squares of f^2 weighted by 1/(2f)^2 has the same first-order optimum
    a = (np.pi * tb.mode**2 / (2 * L**2)) ** 2 / RHO
    b = tb.tension_N / RHO * (tb.mode / (2 * L)) ** 2
    w = 1 / (2 * tb.frequency_Hz) ** 2
    EI_closed = np.sum(w * a * (tb.frequency_Hz**2 - b)) / np.sum(w * a * a)
    assert EI == pytest.approx(EI_closed, rel=0.05)


def test_diagnosis_finds_missing_tension_scale():
    """Data made with a tension scale error: the ranking puts tension-offset (scale) first and
    calls it clearly better; pure-noise data get 'adequate'."""
    rng = np.random.default_rng(5)
    EI = 9.6e-3 * RIBS
    f_true = span.frequencies_eq11(0.95 * TENSIONS, MODES, L, RHO, EI)
    tb = table(f_true + 0.05 * rng.standard_normal(f_true.size))
    base = fit_ei(tb, "span", CFG, {})
    d = rank_effects(lambda e: fit_ei(tb, "span", CFG, e), base, {}, candidates_for("span", ("hysteretic-damping",)), 18)
    assert d["candidates"][0]["effect"] == "tension-offset" and d["candidates"][0]["clearly_better"]
    tb2 = table(span.frequencies_eq11(TENSIONS, MODES, L, RHO, EI) + 0.05 * rng.standard_normal(18))
    base2 = fit_ei(tb2, "span", CFG, {})
    d2 = rank_effects(lambda e: fit_ei(tb2, "span", CFG, e), base2, {}, candidates_for("span", ("hysteretic-damping",)), 18)
    assert "adequate" in d2["verdict"]
