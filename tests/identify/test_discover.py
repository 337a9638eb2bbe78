"""beltid discover (beltid/identify/discover.py) against references that share no code with it:
the library's first-order sensitivities against the closed-form derivatives of the pinned
tensioned beam on an elastic foundation; selection on tables made by independent exact
generators (data/unlisted-effect/make.py: closed form; data/hidden-effect/make.py: the frequency
determinant with point masses), each effect selected first with its true value within 2 sigma;
pure noise selects nothing, and the false-selection rate is measured over many seeds."""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import beltid
from beltid.api import load_config
from beltid.effects.terms import frequency_library
from beltid.errors import InputError
from beltid.identify import discover as disc
from beltid.identify.span_ei import effect_context, make_predictor, parameter_specs

ROOT = Path(__file__).resolve().parents[2]


def _module(rel):
    spec = importlib.util.spec_from_file_location(rel.replace("/", "_"), ROOT / rel)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _module("data/unlisted-effect/make.py")
HIDDEN = _module("data/hidden-effect/make.py")
CFG = load_config()
L, RHO, EI = GEN.L_SPAN, GEN.RHO, GEN.EI_PER_RIB * GEN.RIBS


def _frame(F, m, f, s):
    return pd.DataFrame({"tension_N": F, "mode": m, "frequency_Hz": f, "uncertainty_Hz": s})


def _discover(df):
    return beltid.api.discover(beltid.fit_ei(df, model="span"))


def test_first_order_sensitivities_are_the_closed_form_derivatives():
    """d f/d theta of every term but the point masses and end springs against the derivatives of
    omega^2 = [EI(F) q^4 + F q^2 + k_f]/rho (q = k pi/L) in closed form; the end springs and one
    grid point mass against central differences of the span FE's exact eigenvalues."""
    lib = frequency_library(L)
    F = np.repeat([198.0, 450.0, 693.0], 4)
    mode = np.tile([1, 2, 3, 4], 3)
    ctx = effect_context(CFG, "span")
    S, f = disc.library_sensitivities(lib, {"EI": GEN.EI_PER_RIB}, F, mode, ctx=ctx,
                                      effects={}, fixed={}, model="span")
    q = mode * np.pi / L
    w2 = (EI * q**4 + F * q**2) / RHO
    fe = np.sqrt(w2) / (2 * np.pi)
    assert f == pytest.approx(fe, rel=2e-5)
    d_w2 = {"foundation": np.ones_like(F) / RHO, "EI-tension": EI * F * q**4 / RHO,
            "EI-mode": EI * q**6 / RHO, "mass-per-length": -w2 / RHO,
            "span-length": -(4 * EI * q**4 + 2 * F * q**2) / (RHO * L),
            "tension-scale": F * q**2 / RHO, "tension-shift": q**2 / RHO}
    col = {t.label: j for j, t in enumerate(lib)}
    for name, dw2 in d_w2.items():
        ref = dw2 / (8 * np.pi**2 * fe)
        assert S[:, col[name]] == pytest.approx(ref, rel=2e-4), name

    from beltid.models.span import frequencies_fe

    for label, h, kw in (("end-springs", 1e-3, lambda a: {"k_theta": a}),
                         ("point-mass@0.103m", 1e-6, lambda a: {"masses": [(a, 0.2 * L)]})):
        fp = frequencies_fe(F, mode, L, RHO, EI, **kw(h))      # both on the same mesh
        fm = frequencies_fe(F, mode, L, RHO, EI, **kw(-h))
        assert S[:, col[label]] == pytest.approx((fp - fm) / (2 * h), rel=2e-3), label


def test_each_unlisted_effect_and_a_catalogue_control_is_selected_first_within_2_sigma():
    rng = np.random.default_rng(GEN.SEED)
    cases = [("foundation", "k_f_N_m2", GEN.K_F, GEN.table(rng, k_f=GEN.K_F)),
             ("EI-tension", "inv_F0_1_N", 1 / GEN.F0_N, GEN.table(rng, F0=GEN.F0_N))]
    # the control: a 20 g point mass at 0.1 m, exact frequencies of the determinant generator
    rows = HIDDEN.frequency_table(GEN.TENSIONS, EI, masses=[(0.02, 0.1)], modes=GEN.MODES)
    F, m, f0 = (np.array([r[k] for r in rows]) for k in range(3))
    s = GEN.SIGMA_REL * f0
    cases.append(("point-mass", "mass_kg", 0.02, (F, m, f0 + s * rng.standard_normal(f0.size), s)))
    for name, par, truth, table in cases:
        d = _discover(_frame(*table))
        assert d["verdict"] == "adequate", (name, d["summary"])
        top = d["selected"][0]
        assert top["name"] == name and top["stability"] >= disc.STABLE, (name, d["summary"])
        assert len(d["selected"]) == 1, (name, d["summary"])
        assert abs(top["value"] - truth) < 2 * top["std"], (name, top)
        ei = d["refit"]["parameters"]["EI"]
        assert abs(ei["value"] - GEN.EI_PER_RIB) < 2 * ei["std"], (name, ei)
        if name == "point-mass":
            x = top["position_m"]
            assert abs(x["value"] - 0.1) < 2 * x["std"] + 1e-4, x
            assert "mirror" in top["reading"] and "added-mass" in top["reading"]
    # the baseline alone is biased (the reason the effects matter)
    assert beltid.fit_ei(_frame(*cases[0][3]), model="span").parameters["EI"].value > 1.01 * GEN.EI_PER_RIB


def test_foundation_and_tension_scale_are_both_selected():
    rng = np.random.default_rng(GEN.SEED + 1)
    d = _discover(_frame(*GEN.table(rng, k_f=GEN.K_F, scale=0.97)))
    got = {s["name"]: s for s in d["selected"]}
    assert set(got) == {"foundation", "tension-scale"}, d["summary"]
    assert abs(got["foundation"]["value"] - GEN.K_F) < 2 * got["foundation"]["std"]
    assert abs(got["tension-scale"]["value"] + 0.03) < 2 * got["tension-scale"]["std"]
    assert d["verdict"] == "adequate"
    # the tension scale stands for the mass-per-length and span-length errors it cannot be told from
    assert set(got["tension-scale"]["indistinguishable_from"]) == {"mass-per-length", "span-length"}


def test_two_pure_noise_tables_select_nothing():
    for seed in (GEN.SEED, GEN.SEED + 1):
        d = _discover(_frame(*GEN.table(np.random.default_rng(seed))))
        assert d["verdict"] == "nothing-found" and d["selected"] == [], d["summary"]
        assert d["refit"] is None and d["steps"][0]["result"].startswith("no term")


@pytest.mark.slow
def test_false_selection_rate_on_pure_noise_is_at_most_5_percent():
    """Pure noise (exact span frequencies, modes 1-4 at six tensions), 80 seeds with the
    uncertainty column and 20 without: a term is selected in at most 5 % of them (expected:
    about ALPHA = 1 %); the same code on the same design detects a foundation at 5 sigma of
    mode 1 in most tables (the test has power, so the low rate is not a test that never fires)."""
    false = 0
    n = 0
    for seed in range(100):
        F, m, f, s = GEN.table(np.random.default_rng(seed))
        df = _frame(F, m, f, s) if seed < 80 else _frame(F, m, f, s).drop(columns="uncertainty_Hz")
        false += bool(_discover(df)["selected"])
        n += 1
    assert false <= 0.05 * n, f"{false} of {n} pure-noise tables selected a term"
    hits = sum(_discover(_frame(*GEN.table(np.random.default_rng(500 + k), k_f=16.0)))
               ["selected"][:1] != [] for k in range(10))
    assert hits >= 7


def test_drive_and_non_converged_baselines_are_refused():
    rng = np.random.default_rng(3)
    fit = beltid.fit_ei(_frame(*GEN.table(rng)), model="span")
    table = beltid.io.read_frequencies(_frame(*GEN.table(rng)))
    with pytest.raises(InputError, match="drive"):
        disc.discover_frequencies(fit, table, CFG, model="drive", effects={})
    fit.success = False
    with pytest.raises(InputError, match="did not converge"):
        disc.discover_frequencies(fit, table, CFG, model="span", effects={})


def test_discovery_from_a_baseline_with_a_catalogue_effect():
    """A baseline that already holds the tension scale (a catalogue effect): discover projects
    its direction out and finds the foundation."""
    rng = np.random.default_rng(GEN.SEED + 2)
    df = _frame(*GEN.table(rng, k_f=GEN.K_F, scale=0.97))
    fit = beltid.fit_ei(df, model="span", set=['effects.tension-offset={dF_N=0.0}'])
    d = beltid.api.discover(fit, set=['effects.tension-offset={dF_N=0.0}'])
    assert [s["name"] for s in d["selected"]] == ["foundation"], d["summary"]
    p = d["refit"]["parameters"]
    assert abs(p["tension-offset.scale"]["value"] - 0.97) < 2 * p["tension-offset.scale"]["std"]
    lib = {r["term"]: r for r in d["library"]}
    assert not lib["tension-scale"]["separable"]          # the baseline has it
