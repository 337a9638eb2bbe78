"""The diagnosis's statistics against closed forms and scipy, through its public functions
(consistency, noise_model, rank_effects, residual_patterns, residual_structure, lsq.fit, lsq.aicc
and the fits' results), on constructed residuals and on simulated data:

- the chi-square and lack-of-fit F p-values against scipy.stats on constructed residuals;
- the residual patterns' z-scores (trend slopes against least squares written out here, the
  offset's mean over its standard error) at 2.5 and 3.5 sigma, either side of PATTERN_SIGMA;
- the AICc of every fit type and every candidate type recomputed from its RSS, n and k;
- the verdict rules (clearly better, determined, plausible, a pair's gain over its members) on
  fits constructed to sit either side of each threshold;
- the false-discovery rate on pure noise and the detection power at a stated effect size
  (noncentrality 40 of the chi-square), against scipy's central and noncentral chi-square.
"""

import numpy as np
import pytest
from scipy import stats

from beltid.identify import lsq
from beltid.identify.diagnose import (candidates_for, consistency, noise_model, rank_effects,
                                      residual_patterns, residual_structure)
from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
from beltid.identify.span_ei import fit_ei
from beltid.io import FrequencyTable, load_config
from beltid.result import FitResult, Parameter, Table
from tests.conftest import CA_TRUE, EA_TRUE, MASS_KG, RIBS, modal_of

CFG = load_config()
L, RHO = 0.515, 0.096
# the documented thresholds (docs/model.md §5), written out: the module's constants are what is
# tested, so they are not imported
ALPHA = 0.01            # level of the noise-consistency test
CLEARLY_BETTER = -4.0   # dAICc below which a candidate is clearly better
F18 = np.repeat([198.0, 297.0, 396.0, 495.0, 594.0, 693.0], 3)
M18 = np.tile([1, 2, 3], 6)


def string_f(F, i):
    return i / (2 * L) * np.sqrt(F / RHO)


def _result(measured, model, *, sigma=None, keys=None, params=None, aicc=0.0, n_free=1,
            success=True, name="frequency"):
    n = len(measured)
    keys = keys if keys is not None else {"tension_N": np.resize(F18, n), "mode": np.resize(M18, n)}
    t = Table(name, keys, np.asarray(measured, float), np.asarray(model, float), "Hz", "frequency_Hz")
    extra = {"fit": {"aicc": aicc, "n_free": n_free},
             "noise": {"sigma": None if sigma is None else np.asarray(sigma, float).tolist(),
                       "source": "test"}}
    return FitResult("fit-ei", "span", [], dict(params or {}), {name: t}, success=success,
                     extra=extra)


# ------------------------------------------------------------------------------ p-values
@pytest.mark.parametrize("n,p,scale", [(5, 1, 1.0), (18, 1, 1.3), (18, 3, 0.7), (40, 2, 1.6)])
def test_chi_square_p_value_is_scipys(n, p, scale):
    rng = np.random.default_rng(n * 10 + p)
    sig = 0.01 + 0.02 * rng.random(n)
    model = 100 + rng.random(n)
    res = _result(model + scale * sig * rng.standard_normal(n), model, sigma=sig, n_free=p)
    noise = noise_model(res)
    assert noise["method"] == "uncertainty"
    c = consistency(res, noise)
    chi2 = float(np.sum((res.main_table.residual / sig) ** 2))
    assert c["chi2"] == pytest.approx(chi2, rel=1e-12)
    assert c["dof"] == n - p
    assert c["p_value"] == pytest.approx(stats.chi2.sf(chi2, n - p), rel=1e-9)
    assert c["consistent"] == (stats.chi2.sf(chi2, n - p) > ALPHA)


@pytest.mark.parametrize("chi2_target,consistent", [(31.0, True), (34.0, False), (35.0, False)])
def test_chi_square_of_18_points_one_parameter_uses_17_dof(chi2_target, consistent):
    """chi2 = 34 on 18 points and one parameter: p = chi2.sf(34, 17) = 0.008, not consistent at
    the 1 % level (with 18 dof it would be 0.013)."""
    z = np.ones(18)
    res = _result(100 + z * np.sqrt(chi2_target / 18) * 0.02, np.full(18, 100.0),
                  sigma=np.full(18, 0.02), n_free=1)
    c = consistency(res, noise_model(res))
    assert c["chi2"] == pytest.approx(chi2_target)
    assert c["consistent"] is consistent
    assert c["p_value"] == pytest.approx(stats.chi2.sf(chi2_target, 17), rel=1e-9)


def _replicate_table(rng, lack, noise):
    """(tension, mode) points measured by two sensors: pure error from their difference; the
    model misses each point by ``lack`` (a fixed pattern) on top."""
    F = np.repeat(F18, 2)
    M = np.repeat(M18, 2)
    sensor = np.tile(np.array(["a", "b"], dtype=object), 18)
    truth = string_f(F, M)
    miss = lack * np.cos(np.arange(18) * 1.7).repeat(2)
    measured = truth + miss + noise * rng.standard_normal(36)
    keys = {"tension_N": F, "mode": M, "sensor": sensor}
    return measured, truth, keys


@pytest.mark.parametrize("lack,p", [(0.0, 1), (0.05, 1), (0.2, 2)])
def test_lack_of_fit_F_p_value_is_scipys(lack, p):
    rng = np.random.default_rng(int(lack * 100) + p)
    measured, model, keys = _replicate_table(rng, lack, 0.05)
    res = _result(measured, model, keys=keys, n_free=p)
    noise = noise_model(res)
    assert noise["method"] == "replicates"
    # pure error: the scatter within each (tension, mode) pair, 1 dof per pair
    pairs = measured.reshape(18, 2)
    ss = float(np.sum((pairs - pairs.mean(axis=1, keepdims=True)) ** 2))
    assert noise["ss"] == pytest.approx(ss, rel=1e-12) and noise["dof"] == 18
    rss = float(np.sum((measured - model) ** 2))
    d1, d2 = (36 - p) - 18, 18
    F = ((rss - ss) / d1) / (ss / d2)
    c = consistency(res, noise)
    assert c["F"] == pytest.approx(F, rel=1e-12)
    assert c["dof"] == [d1, d2]
    assert c["p_value"] == pytest.approx(stats.f.sf(F, d1, d2), rel=1e-9)


def test_smooth_surrogate_noise_and_F_test_against_a_quadratic_fitted_here():
    """No uncertainty, no replicates, values written with many digits: the noise is the scatter
    of f^2 about a quadratic in tension per mode (residual of f^2 over 2 f), 3 parameters per
    mode; the model is F-tested against it."""
    F = np.repeat(np.linspace(150, 750, 8), 3)
    M = np.tile([1, 2, 3], 8)
    rng = np.random.default_rng(5)
    truth = string_f(F, M)
    measured = truth * (1 + 3e-4 * rng.standard_normal(F.size)) + 1e-7 * np.pi
    model = truth * (1 + 2e-3)
    res = _result(measured, model, keys={"tension_N": F, "mode": M}, n_free=1)
    noise = noise_model(res)
    assert noise["method"] == "smooth-surrogate"
    ss, dof = 0.0, 0
    for m in (1, 2, 3):
        sel = M == m
        x = F[sel]
        y2 = measured[sel] ** 2
        w = 1 / (2 * measured[sel])
        A = np.vander(x, 3) * w[:, None]
        coef = np.linalg.lstsq(A, y2 * w, rcond=None)[0]
        ss += float(np.sum((A @ coef - y2 * w) ** 2))
        dof += sel.sum() - 3
    assert noise["ss"] == pytest.approx(ss, rel=1e-6) and noise["dof"] == dof
    rss = float(np.sum((measured - model) ** 2))
    d1 = (F.size - 1) - dof
    Fst = ((rss - ss) / d1) / (ss / dof)
    c = consistency(res, noise)
    assert c["p_value"] == pytest.approx(stats.f.sf(Fst, d1, dof), rel=1e-6)
    assert c["consistent"] is False


# ------------------------------------------------------------------------------- patterns
def _orthogonal_noise(x, n_extra_cols, rng, norm):
    """A vector orthogonal to 1, x (and the extra columns) with the given norm."""
    A = np.column_stack([np.ones_like(x), x] + n_extra_cols)
    e = rng.standard_normal(x.size)
    e -= A @ np.linalg.lstsq(A, e, rcond=None)[0]
    return e * norm / np.linalg.norm(e)


@pytest.mark.parametrize("z", [2.5, 3.5])
def test_tension_trend_z_score_and_the_3_sigma_threshold(z):
    """Relative residual = b F + e with e orthogonal to [1, F, mode, mode^2]: the slope's
    standard error is s/sqrt(Sxx), s^2 = |e|^2/(n - 2), so b is set for the wanted z."""
    rng = np.random.default_rng(int(z * 10))
    x = F18.astype(float)
    m = M18.astype(float)
    e = _orthogonal_noise(x, [m, m**2], rng, 1e-3)
    s = np.linalg.norm(e) / np.sqrt(16)
    b = z * s / np.sqrt(np.sum((x - x.mean()) ** 2))
    rel = b * (x - x.mean()) + e
    measured = np.full(18, 100.0)
    res = _result(measured, measured * (1 - rel))
    st = residual_structure(res.main_table)
    tr = st["trends"]["relative_residual_vs_tension_N"]
    slope, cov = np.polyfit(x, res.main_table.residual / measured, 1, cov="unscaled")
    resid = res.main_table.residual / measured - np.polyval(slope, x)
    se = np.sqrt(cov[0, 0] * resid @ resid / 16)
    assert tr["slope"] == pytest.approx(slope[0], rel=1e-9)
    assert tr["std"] == pytest.approx(se, rel=1e-9)
    assert tr["significance_sigma"] == pytest.approx(z, rel=1e-6)
    found = {p["pattern"] for p in residual_patterns(res)}
    assert ("tension" in found) is (z > 3), found


@pytest.mark.parametrize("z", [2.5, 3.5])
def test_offset_z_score_is_the_mean_over_its_standard_error(z):
    """Mean relative residual mu + e, e of zero mean and no trend: z = |mu| / (s / sqrt(n))."""
    rng = np.random.default_rng(int(z * 100))
    x = F18.astype(float)
    m = M18.astype(float)
    e = _orthogonal_noise(x, [m, m**2], rng, 1e-3)
    s = np.std(e, ddof=1)
    mu = z * s / np.sqrt(18)
    measured = np.full(18, 100.0)
    res = _result(measured, measured * (1 - (mu + e)))
    pats = {p["pattern"]: p for p in residual_patterns(res)}
    assert ("offset" in pats) is (z > 3), pats
    if z > 3:
        assert pats["offset"]["significance_sigma"] == pytest.approx(z, rel=1e-9)
        assert pats["offset"]["value"] == pytest.approx(mu, rel=1e-9)
    assert set(pats) <= {"offset"}


# --------------------------------------------------------------------------------- AICc
def _aicc(rss, n, k):
    return n * np.log(rss / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1)


def test_lsq_aicc_formula_and_its_limit():
    assert lsq.aicc(-10.0, 20, 3) == pytest.approx(-10 + 6 + 24 / 16)
    assert lsq.aicc(5.0, 5, 4) == float("inf")        # n - k - 1 = 0: too few points
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 12)
    y = 2 + 3 * x + 0.1 * rng.standard_normal(12)
    r = lsq.fit(lambda p: p[0] + p[1] * x, [0.0, 0.0], y, names=["a", "b"])
    rss = float(np.sum((y - r.model) ** 2))
    assert r.aic() == pytest.approx(_aicc(rss, 12, 3), rel=1e-12)
    assert r.bic() == pytest.approx(12 * np.log(rss / 12) + 3 * np.log(12), rel=1e-12)


def _span_table(seed=0):
    f = np.sqrt(5 * 9.6e-3 / RHO * (np.pi * M18**2 / (2 * L**2)) ** 2 + F18 / RHO * (M18 / (2 * L)) ** 2)
    rng = np.random.default_rng(seed)
    sig = 2e-4 * f
    return FrequencyTable(F18, M18, f * (1 + 0.003 / M18) + sig * rng.standard_normal(18), None, sig)


@pytest.mark.parametrize("cand", candidates_for("span", ("hysteretic-damping",)) + [(None, None)],
                         ids=lambda c: str(c))
def test_fit_ei_aicc_of_every_span_candidate_from_rss_n_k(cand):
    """Every candidate type of the span diagnosis (and the baseline): AICc = n ln(RSS_w/n) + 2 k +
    2 k (k + 1)/(n - k - 1), k = free parameters + 1 (the variance), RSS_w the sum of squared
    residuals weighted by the stated uncertainties (the sum the fit minimises)."""
    eff = {} if cand[0] is None else {cand[0]: dict(cand[1])}
    r = fit_ei(_span_table(), "span", CFG, eff)
    t = r.main_table
    k = r.extra["fit"]["n_free"] + 1
    assert k == 1 + 1 + sum(1 for n in r.parameters if n != "EI" and r.parameters[n].std != 0)
    wr = t.residual / np.asarray(r.extra["noise"]["sigma"])
    assert r.extra["fit"]["aicc"] == pytest.approx(_aicc(float(wr @ wr), 18, k), rel=1e-10)


def test_fit_ei_string_baseline_without_parameters_has_the_one_variance_correction():
    """--model string, no effect: no free parameter, k = 1 (the variance): the AICc still carries
    2 k (k + 1)/(n - k - 1) = 4/16."""
    r = fit_ei(_span_table(), "string", CFG, {})
    t = r.main_table
    wr = t.residual / np.asarray(r.extra["noise"]["sigma"])
    assert r.extra["fit"]["aicc"] == pytest.approx(_aicc(float(wr @ wr), 18, 1), rel=1e-10)


@pytest.mark.parametrize("lengths,effects", [
    ((0.2, 0.3, 0.39), {}), ((0.2, 0.3, 0.39), {"clamp-compliance": {}}),
    (tuple(np.linspace(0.15, 0.5, 8)), {}), (tuple(np.linspace(0.15, 0.5, 8)), {"clamp-compliance": {}})])
def test_fit_longitudinal_aicc_from_both_groups_rss(lengths, effects):
    """-2 ln L = sum over the frequency and damping groups of n_g ln(RSS_g/n_g), k = parameters +
    2 variances; AICc when n - k - 1 > 0, else the uncorrected AIC (flagged)."""
    Ls = np.array(lengths)
    w, z = modal_of(EA_TRUE, CA_TRUE, MASS_KG, Ls + 0.004)
    rng = np.random.default_rng(len(Ls))
    specs = [SpecimenObs(f"L{x}", x, MASS_KG, wi * (1 + 1e-3 * rng.standard_normal()),
                         zi * (1 + 1e-2 * rng.standard_normal())) for x, wi, zi in zip(Ls, w, z)]
    r = fit_longitudinal(specs, RIBS, effects)
    n_par = 2 + len(effects)
    m2 = sum(len(t.measured) * np.log(float(t.residual @ t.residual) / len(t.measured))
             for t in r.tables.values())
    n, k = 2 * len(Ls), n_par + 2
    fit = r.extra["fit"]
    assert (fit["n"], fit["k"]) == (n, k)
    if n - k - 1 > 0:
        assert fit["criterion"] == "AICc"
        assert fit["aicc"] == pytest.approx(m2 + 2 * k + 2 * k * (k + 1) / (n - k - 1), rel=1e-10)
    else:
        assert fit["criterion"].startswith("AIC ")
        assert fit["aicc"] == pytest.approx(m2 + 2 * k, rel=1e-10)


def test_rank_effects_delta_aicc_is_the_difference_of_the_refits():
    tb = _span_table(3)
    base = fit_ei(tb, "span", CFG, {})
    got = {}

    def refit(e):
        r = fit_ei(tb, "span", CFG, e)
        got[tuple(sorted((k, tuple(sorted(v.items()))) for k, v in e.items()))] = r
        return r

    d = rank_effects(refit, base, {}, candidates_for("span", ("hysteretic-damping",)), 18)
    assert len(d["candidates"]) >= 5
    for row in d["candidates"]:
        if "error" in row:
            continue
        eff = {e: (row["fixed"] if len(row["effects"]) == 1 else row["fixed"][e]) for e in row["effects"]}
        r = got[tuple(sorted((k, tuple(sorted(v.items()))) for k, v in eff.items()))]
        assert row["delta_aicc"] == pytest.approx(r.extra["fit"]["aicc"] - base.extra["fit"]["aicc"],
                                                  rel=1e-12)
    keys = [r["delta_aicc"] for r in d["candidates"] if "error" not in r]
    assert keys == sorted(keys)


# ---------------------------------------------------------------------------- verdict rules
SIG18 = np.full(18, 0.02)
MEAS = string_f(F18, M18)


def _bad_baseline():
    """Residuals of 5 sigma at every point: far from the noise."""
    return _result(MEAS, MEAS - 5 * SIG18, sigma=SIG18, aicc=100.0, n_free=1)


def _cand(aicc, *, consistent=True, value=5.0, std=0.5, effect="tension-offset.dF_N"):
    r = MEAS - (0.9 if consistent else 3.0) * SIG18 * np.cos(np.arange(18))
    return _result(MEAS, r, sigma=SIG18, aicc=aicc, n_free=2,
                   params={effect: Parameter(effect, value, std, "N")})


def _verdict(cands, pairs=None):
    base = _bad_baseline()

    def refit(e):
        key = "+".join(sorted(e))
        return pairs[key] if "+" in key else cands[key]

    names = [(n, {}) for n in cands]
    return rank_effects(refit, base, {}, names, 18)


@pytest.mark.parametrize("d_aicc,verdict", [(CLEARLY_BETTER - 0.5, "missing-effect"),
                                            (CLEARLY_BETTER + 0.5, "unexplained")])
def test_clearly_better_threshold(d_aicc, verdict):
    d = _verdict({"tension-offset": _cand(100.0 + d_aicc)})
    assert d["verdict"] == verdict, d["summary"]


@pytest.mark.parametrize("std_over_value,verdict", [(0.5, "missing-effect"), (0.95, "missing-effect"),
                                                    (1.05, "unexplained"), (2.0, "unexplained")])
def test_a_candidate_must_be_determined(std_over_value, verdict):
    d = _verdict({"tension-offset": _cand(80.0, std=5.0 * std_over_value)})
    assert d["verdict"] == verdict, d["summary"]


@pytest.mark.parametrize("value,verdict", [(50.0, "missing-effect"), (150.0, "unexplained")])
def test_a_candidate_must_be_plausible(value, verdict):
    """tension-offset.dF_N plausible within +-100 N (docs/model.md §5)."""
    d = _verdict({"tension-offset": _cand(80.0, value=value, std=1.0)})
    assert d["verdict"] == verdict, d["summary"]


def test_a_consistent_candidate_that_is_clearly_better_explains_and_is_added():
    d = _verdict({"tension-offset": _cand(80.0), "end-restraint": _cand(
        90.0, consistent=False, effect="end-restraint.k_theta_Nm_per_rad")})
    assert d["verdict"] == "missing-effect" and d["best"] == "tension-offset"
    assert d["add"] == [{"effect": "tension-offset", "given": {},
                         "option": "--effect tension-offset"}]
    assert d["partial_improvements"] == ["end-restraint"]


@pytest.mark.parametrize("pair_gain,verdict", [(CLEARLY_BETTER + 2.0, "unexplained"),
                                               (CLEARLY_BETTER - 2.0, "missing-effect")])
def test_a_pair_must_be_clearly_better_than_its_better_member(pair_gain, verdict):
    """Two partial improvements (clearly better, not at the noise); their pair reaches the noise:
    it explains only if its AICc is below the better member's by more than 4."""
    cands = {"tension-offset": _cand(80.0, consistent=False),
             "end-restraint": _cand(85.0, consistent=False, effect="end-restraint.k_theta_Nm_per_rad")}
    pair = _cand(80.0 + pair_gain)
    pair.parameters["end-restraint.k_theta_Nm_per_rad"] = Parameter(
        "end-restraint.k_theta_Nm_per_rad", 5.0, 0.5, "N m/rad")
    d = _verdict(cands, {"end-restraint+tension-offset": pair})
    assert d["verdict"] == verdict, d["summary"]
    if verdict == "missing-effect":
        assert d["add"][0]["effect"] == "tension-offset"      # the better member first


def test_consistent_baseline_is_adequate_whatever_the_candidates():
    base = _result(MEAS, MEAS - 0.5 * SIG18, sigma=SIG18, aicc=0.0, n_free=1)
    d = rank_effects(lambda e: _cand(-20.0), base, {}, [("tension-offset", {})], 18)
    assert d["verdict"] == "adequate"


# -------------------------------------------------- false discoveries and power, simulated
def _diagnose_string(f_true, seed):
    rng = np.random.default_rng(seed)
    sig = 3e-4 * f_true
    tb = FrequencyTable(F18, M18, f_true + sig * rng.standard_normal(18), None, sig)
    b = fit_ei(tb, "string", CFG, {})
    return rank_effects(lambda e: fit_ei(tb, "string", CFG, e), b, {},
                        candidates_for("string", ("hysteretic-damping",)), 18)


def test_false_discovery_rate_on_pure_noise_matches_the_test_level():
    """String data + noise stated exactly, string model (no free parameter: chi2 on 18 dof):
    anything but 'adequate' is a false discovery, expected in ALPHA = 1 % of 150 data sets
    (1.5); 6 or more has probability 0.4 % (binomial)."""
    bad = sum(_diagnose_string(string_f(F18, M18), 150_000 + s)["verdict"] != "adequate"
              for s in range(150))
    assert stats.binom.sf(bad - 1, 150, ALPHA) > 1e-3, bad
    assert bad <= 5


def test_detection_power_at_a_stated_effect_size():
    """A hidden span-force offset dF with noncentrality lambda = sum((df/sigma)^2) = 40 against
    the string model: the baseline's chi-square test rejects with probability
    ncx2.sf(chi2.isf(0.01, 18), 18, 40) = 0.966 (scipy); measured over 100 data sets, 'missing
    effect' in at least that fraction minus 4 binomial sigmas, and tension-offset named in at
    least 85 % (bending stiffness is the other candidate that lifts the string's frequencies)."""
    dF = np.sqrt(40 / np.sum((1 / (2 * F18 * 3e-4)) ** 2))     # df/f = dF/(2F) to first order
    f = string_f(F18 + dF, M18)
    lam = float(np.sum(((f - string_f(F18, M18)) / (3e-4 * f)) ** 2))
    assert lam == pytest.approx(40, rel=0.01)
    power = stats.ncx2.sf(stats.chi2.isf(ALPHA, 18), 18, lam)
    v = [_diagnose_string(f, 160_000 + s) for s in range(100)]
    found = np.mean([d["verdict"] == "missing-effect" for d in v])
    named = np.mean([d["best"] == "tension-offset" and d["verdict"] == "missing-effect" for d in v])
    assert found >= power - 4 * np.sqrt(power * (1 - power) / 100), (found, power)
    assert named >= 0.85, named
