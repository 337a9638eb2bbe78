"""The diagnosis' three verdicts against independent synthetic data: closed forms written out here
(string, equation (11), a span whose length grows with tension) and the exact frequency equation
of data/hidden-effect/make.py (end springs, point masses), never beltid's own fit code path."""

import importlib.util

import numpy as np
import pytest

from beltid.identify.diagnose import candidates_for, noise_model, rank_effects
from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config, read_frequencies
from tests.conftest import DATA

CFG = load_config()
L, RHO, RIBS = 0.515, 0.096, 5
EI_RIB = 9.6e-3
TENSIONS = np.repeat([198.0, 297, 396, 495, 594, 693], 3)
MODES = np.tile([1, 2, 3], 6)
ROOT = DATA.parent.parent


def load_make():
    spec = importlib.util.spec_from_file_location("hidden_make", ROOT / "data/hidden-effect/make.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def string_f(F, i, L_=L):
    return i / (2 * L_) * np.sqrt(F / RHO)


def eq11_f(F, i, EI_whole, L_=L):
    return np.sqrt(EI_whole / RHO * (np.pi * i**2 / (2 * L_**2)) ** 2 + F / RHO * (i / (2 * L_)) ** 2)


def noisy(f, rel, rng, with_sigma=True):
    s = rel * f
    return FrequencyTable(TENSIONS.copy(), MODES.copy(), f + s * rng.standard_normal(f.size), None,
                          s if with_sigma else None)


def diagnose(tb, model, base=None):
    base = dict(base or {})
    b = fit_ei(tb, model, CFG, base)
    return rank_effects(lambda e: fit_ei(tb, model, CFG, e), b, base,
                        candidates_for(model, ("hysteretic-damping",)), len(tb)), b


@pytest.mark.parametrize("with_sigma", [True, False])
def test_false_discovery_rate_on_pure_noise_is_below_5_percent(with_sigma):
    """Pure string data + noise, string model: over 120 seeds the verdict is 'adequate' in more
    than 95 % of 120 (chi-square with the uncertainty column; without it, the smooth-surrogate F test)."""
    rng = np.random.default_rng(11)
    f = string_f(TENSIONS, MODES)
    n, bad = 120, 0
    for _ in range(n):
        d, _ = diagnose(noisy(f, 3e-4, rng, with_sigma), "string")
        bad += d["verdict"] != "adequate"
    assert bad / n < 0.05, bad
    d, _ = diagnose(noisy(f, 3e-4, rng, with_sigma), "string")
    assert d["noise"]["method"] == ("uncertainty" if with_sigma else "smooth-surrogate")


def test_two_hidden_effects_found_in_two_rounds():
    """Equation (11) data (bending stiffness) with a tension calibration error of -4 %, string
    model: no single candidate reaches the noise, only the right pair does; after adding the one
    the diagnosis names first, the second round names the other; with both the model is adequate
    and EI comes back within its uncertainty."""
    rng = np.random.default_rng(2)
    f = eq11_f(0.96 * TENSIONS, MODES, EI_RIB * RIBS)
    tb = noisy(f, 2e-4, rng)
    d1, b1 = diagnose(tb, "string")
    assert d1["verdict"] == "missing-effect"
    assert set(d1["candidates"][0]["effects"]) == {"bending-stiffness", "tension-offset"}
    assert d1["best"] == d1["candidates"][0]["effect"]
    assert not any(r["explains"] for r in d1["candidates"] if len(r["effects"]) == 1)
    (step,) = d1["add"]
    first = step["effect"]
    assert f"add '{first}' first" in d1["summary"]
    d2, _ = diagnose(tb, "string", {first: step["given"]})
    second = ({"bending-stiffness", "tension-offset"} - {first}).pop()
    assert d2["verdict"] == "missing-effect" and d2["best"] == second
    best = next(r for r in d2["candidates"] if r["effect"] == second and r["explains"])
    d3, b3 = diagnose(tb, "string", {first: step["given"], second: d2["add"][0]["given"]})
    assert d3["verdict"] == "adequate"
    ei = b3.parameters["EI"]
    assert abs(ei.value - EI_RIB) < 3 * ei.std
    assert abs(b3.parameters["tension-offset.scale"].value - 0.96) < 3 * b3.parameters["tension-offset.scale"].std


def test_effect_outside_the_catalogue_is_unexplained():
    """A span whose supports give way, L_eff = L + 2 F/k_s (not in the catalogue): 'unexplained',
    with the remaining tension pattern and the partial improvements listed."""
    rng = np.random.default_rng(4)
    k_s = 4e5  # N/m
    f = eq11_f(TENSIONS, MODES, EI_RIB * RIBS, L + 2 * TENSIONS / k_s)
    d, _ = diagnose(noisy(f, 2e-4, rng), "string", {"bending-stiffness": {}})
    assert d["verdict"] == "unexplained"
    assert any(p["pattern"] == "tension" for p in d["patterns"])
    assert "unexplained" in d["summary"]


def test_published_span_table_is_not_adequate():
    """Frequencies written to 0.1 Hz, RMS residual 1.2 Hz: the diagnosis must not call the span
    model adequate (noise taken from the resolution of the table, since it has no uncertainty)."""
    tb = read_frequencies(DATA / "span_frequencies.csv")
    b = fit_ei(tb, "span", CFG, {})
    nm = noise_model(b)
    assert nm["method"] == "resolution" and nm["sigma_rms"] == pytest.approx(0.1)
    d = rank_effects(lambda e: fit_ei(tb, "span", CFG, e), b, {},
                     [("tension-offset", {}), ("tension-offset", {"dF_N": 0.0})], len(tb))
    assert d["verdict"] != "adequate"
    assert d["baseline"]["test"]["p_value"] < 1e-6


def test_exact_frequency_equation_agrees_with_equation_11_and_the_fe_span():
    """The independent reference of make.py: equation (11) without springs or masses (to 1e-12),
    and beltid's FE span with them (to its discretisation error)."""
    from beltid.models import span

    mk = load_make()
    EI = EI_RIB * RIBS
    for F in (198.0, 693.0):
        ex = mk.frequencies(F, EI, RHO, L)
        assert ex == pytest.approx(eq11_f(F, np.arange(1, 4), EI), rel=1e-12)
        ex = mk.frequencies(F, EI, RHO, L, 1.5, [(0.02, 0.05)])
        fe = span.frequencies_fe(np.full(3, F), [1, 2, 3], L, RHO, EI, k_theta=1.5,
                                 masses=[(0.02, 0.05)])
        assert fe == pytest.approx(ex, rel=1e-4)


def test_hidden_end_restraint_is_named_and_EI_recovered():
    """Exact-equation data with end springs of 1.5 N m/rad: 'missing-effect' end-restraint, and
    with it EI and k_theta come back within 3 sigma."""
    mk = load_make()
    rng = np.random.default_rng(8)
    f = np.array([r[2] for r in mk.frequency_table(np.unique(TENSIONS), EI_RIB * RIBS, 1.5)])
    tb = noisy(f, 2e-4, rng)
    d, _ = diagnose(tb, "span")
    assert d["verdict"] == "missing-effect" and d["best"] == "end-restraint"
    r = fit_ei(tb, "span", CFG, {"end-restraint": {}})
    for name, truth in (("EI", EI_RIB), ("end-restraint.k_theta_Nm_per_rad", 1.5)):
        p = r.parameters[name]
        assert abs(p.value - truth) < 3 * p.std, (name, p)


def test_hidden_added_mass_at_the_transducer_is_named():
    """Exact-equation data with 20 g where the config puts the transducer (0.1 m): the
    diagnosis names added-mass (held there) and the mass comes back within 3 sigma."""
    mk = load_make()
    cfg = load_config(overrides=["rig.excitation_position_m=0.1"])
    rng = np.random.default_rng(9)
    f = np.array([r[2] for r in mk.frequency_table(np.unique(TENSIONS), EI_RIB * RIBS,
                                                   masses=[(0.02, 0.1)])])
    tb = noisy(f, 2e-4, rng)
    b = fit_ei(tb, "span", cfg, {})
    d = rank_effects(lambda e: fit_ei(tb, "span", cfg, e), b, {},
                     candidates_for("span", ("hysteretic-damping",)), len(tb))
    assert d["verdict"] == "missing-effect" and d["best"] == "added-mass"
    r = fit_ei(tb, "span", cfg, {"added-mass": {}})
    assert r.parameters["added-mass.position_m"].value == 0.1
    m = r.parameters["added-mass.mass_kg"]
    assert abs(m.value - 0.02) < 3 * m.std and abs(r.parameters["EI"].value - EI_RIB) < 3 * r.parameters["EI"].std


def test_hidden_clamp_compliance_is_named_for_belt_weight_specimens():
    """Equation (10) with the specimens 2 cm longer than measured, decay-fit uncertainties given:
    'missing-effect' clamp-compliance; with it EA and dL come back within 3 sigma."""
    from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal

    rng = np.random.default_rng(5)
    EA, cA, m, dL = 30400.0 * 5, 4.1 * 5, 66.4, 0.02
    specs = []
    for k, Lk in enumerate((0.2, 0.3, 0.39, 0.5, 0.6)):
        w = np.sqrt(EA / (m * (Lk + dL)))
        z = cA / (2 * np.sqrt(EA * m * (Lk + dL)))
        sw, sz = 2e-4 * w, 2e-3 * z
        specs.append(SpecimenObs(f"s{k}", Lk, m, w + sw * rng.standard_normal(),
                                 z + sz * rng.standard_normal(), sw, sz))
    base = fit_longitudinal(specs, 5, {})
    d = rank_effects(lambda e: fit_longitudinal(specs, 5, e), base, {}, candidates_for("belt-weight"),
                     base.n_points)
    assert d["noise"]["method"] == "uncertainty"
    assert d["verdict"] == "missing-effect" and d["best"] == "clamp-compliance"
    r = fit_longitudinal(specs, 5, {"clamp-compliance": {}})
    p = r.parameters["clamp-compliance.dL_m"]
    assert abs(p.value - dL) < 3 * p.std
    assert abs(r.parameters["EA"].whole_belt - EA) < 3 * r.parameters["EA"].whole_belt_std
    again = rank_effects(lambda e: fit_longitudinal(specs, 5, e), r, {"clamp-compliance": {}},
                         candidates_for("belt-weight"), r.n_points)
    assert again["verdict"] == "adequate"
