"""A diagnosis to trust on blind data (issue 21): global refits, honest success, every form of
every effect in pairs, ties said out loud with model-averaged parameters, and the measurement
that separates them.

The data come from the exact frequency equation of a pre-tensioned Euler-Bernoulli beam with end
springs and point masses (data/hidden-effect/make.py: closed-form segments, roots of the
determinant), which shares no code with beltid's FE span or its fits."""

import importlib.util

import numpy as np
import pytest

from beltid.identify import lsq
from beltid.identify.diagnose import candidates_for, rank_effects
from beltid.identify.span_ei import FrequencyPlanner, fit_ei
from beltid.io import FrequencyTable, load_config
from tests.conftest import DATA

CFG = load_config()
L, RHO, RIBS = 0.515, 0.096, 5
EI_RIB = 9.6e-3
TENSIONS = (198.0, 297.0, 396.0, 495.0, 594.0, 693.0)


def _make():
    spec = importlib.util.spec_from_file_location(
        "hidden_make", DATA.parent / "hidden-effect" / "make.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


MAKE = _make()


def exact_rows(tensions, modes, *, k=0.0, scale=1.0, dF=0.0, masses=(), EI=EI_RIB * RIBS):
    """(tension, mode, exact frequency) of the independent generator; span force scale F + dF."""
    rows = []
    for F in tensions:
        f = MAKE.frequencies(scale * F + dF, EI, RHO, L, k, masses, max(modes))
        rows += [(F, m, f[m - 1]) for m in modes]
    return np.array(rows)


def table(rows, sigma, seed):
    rng = np.random.default_rng(seed)
    f = rows[:, 2] + sigma * rng.standard_normal(len(rows))
    return FrequencyTable(rows[:, 0], rows[:, 1].astype(int), f, None, np.full(len(rows), sigma))


def diagnose(tb, base=None, model="span"):
    base = dict(base or {})
    b = fit_ei(tb, model, CFG, base)
    d = rank_effects(lambda e: fit_ei(tb, model, CFG, e), b, base,
                     candidates_for(model, ("hysteretic-damping",)), len(tb),
                     planner=FrequencyPlanner(tb, CFG, model) if model != "drive" else None)
    return d, b


def loop(tb, rounds=3, first=None):
    """The README's loop, followed literally: fit, diagnose, add what it says, refit. ``first``:
    the (diagnosis, baseline) of round 0 when the test has it already (the same deterministic
    computation)."""
    eff = {}
    for k in range(rounds + 1):
        d, b = first if k == 0 and first is not None else diagnose(tb, eff)
        if d["verdict"] != "missing-effect":
            return d, b, eff
        a = d["add"][0]
        eff = {**eff, a["effect"]: dict(a["given"])}
    return d, b, eff


def within(p, truth, k=3.0):
    return abs(p.value - truth) <= k * p.std


# ---- global refits ------------------------------------------------------------------------------

@pytest.mark.parametrize("mass, frac, seed", [(0.0076, 0.48, 1), (0.0162, 0.33, 2)])
def test_free_point_mass_position_is_found_anywhere_on_the_span(mass, frac, seed):
    """A light mass far from the span's ends (0.48 L, 0.33 L; the old local search found
    masses at <= 0.25 L only): the diagnosis names added-mass with its position free, and the
    refit with it is adequate, mass and position (or its mirror, which the span cannot tell
    apart) within 3 sigma of the truth."""
    x = frac * L
    tb = table(exact_rows(TENSIONS, (1, 2, 3, 4), masses=[(mass, x)]), 0.02, seed)
    d, b, eff = loop(tb)
    assert d["verdict"] == "adequate", d["summary"]
    assert eff == {"added-mass": {"position_m": "free"}}
    assert within(b.parameters["added-mass.mass_kg"], mass)
    pos = b.parameters["added-mass.position_m"]
    assert within(pos, x) or abs(L - pos.value - x) <= 3 * pos.std
    assert within(b.parameters["EI"], EI_RIB)
    assert b.extra["fit"]["search"]["mirror_symmetric"] is True


def test_mass_and_tension_offset_pair_takes_the_offset_form():
    """A 20.5 g mass at the excitation point and a +10.6 N tension offset (the old search paired
    the mass with the scale form only): the pair added-mass + tension-offset (dF) explains, the
    loop ends adequate with both values within 3 sigma; the three-parameter fit is a success at
    its optimum (chi^2 near its dof), not at chi^2 1437."""
    tb = table(exact_rows(TENSIONS, (1, 2, 3, 4), dF=10.6, masses=[(0.0205, 0.0258)]), 0.02, 3)
    d0, b0 = diagnose(tb)
    assert d0["verdict"] == "missing-effect" and set(d0["candidates"][0]["effects"]) == \
        {"added-mass", "tension-offset"}
    assert "tension-offset: dF_N" in d0["candidates"][0]["form"]
    assert d0["search"]["pairs"] >= 6          # every form of two different effects
    d, b, eff = loop(tb, first=(d0, b0))
    assert d["verdict"] == "adequate", d["summary"]
    assert within(b.parameters["tension-offset.dF_N"], 10.6)
    assert within(b.parameters["added-mass.mass_kg"], 0.0205)
    direct = fit_ei(tb, "span", CFG, {"added-mass": {}, "tension-offset": {}})
    assert direct.success and direct.extra["fit"]["chi2"] < 2 * direct.extra["fit"]["dof"]
    assert direct.extra["fit"]["stationarity_sigma"] <= lsq.STATIONARY_SIGMA


def test_end_restraint_and_tension_scale_pair():
    """End springs of 8 N m/rad with a tension scale of 0.97 (the old pairs tried the dF form
    with end-restraint only, which fell to k = 4e-5): the loop adds the scale and the end
    restraint and ends adequate, k_theta and the scale within 3 sigma."""
    tb = table(exact_rows(TENSIONS, (1, 2, 3, 4), k=8.0, scale=0.97), 0.03, 4)
    d0, b0 = diagnose(tb)
    best = d0["candidates"][0]
    assert set(best["effects"]) == {"end-restraint", "tension-offset"}
    assert "tension-offset: scale" in best["form"]
    d, b, eff = loop(tb, first=(d0, b0))
    assert d["verdict"] == "adequate", d["summary"]
    assert within(b.parameters["end-restraint.k_theta_Nm_per_rad"], 8.0)
    assert within(b.parameters["tension-offset.scale"], 0.97)
    assert within(b.parameters["EI"], EI_RIB)


def test_baseline_on_its_bound_is_named_and_refits_start_inside():
    """A 16 g mass at 0.33 L drives the baseline's EI to its bound 0: the diagnosis names it, and
    the refits still find the mass (their starts include EI at its configured value)."""
    tb = table(exact_rows(TENSIONS, (1, 2, 3, 4), masses=[(0.0162, 0.33 * L)]), 0.03, 2)
    d, b = diagnose(tb)
    assert b.parameters["EI"].value < 1e-9 and d["baseline"]["at_bound"] == ["EI"]
    assert "ended on a bound" in d["summary"]
    assert d["verdict"] == "missing-effect" and d["best"] == "added-mass"


# ---- ties ---------------------------------------------------------------------------------------

def test_weak_end_restraint_is_a_tie_said_out_loud_and_the_plan_resolves_it():
    """A weak end restraint (0.6 N m/rad): end-restraint and tension-offset (dF) both bring the
    residuals to the noise within the tie margin. The verdict says so, gives Akaike weights,
    model-averages EI with a std that covers both explanations, and plans the measurement that
    separates them; measured with the independent generator (all modes at the planned
    tension), the tie is resolved in favour of the truth."""
    truth_k = 0.6
    rows = exact_rows(TENSIONS, (1, 2, 3, 4), k=truth_k)
    tb = table(rows, 0.03, 7)
    d, _ = diagnose(tb)
    assert d["verdict"] == "missing-effect"
    assert set(d["ambiguous"]) == {"end-restraint", "tension-offset"}, d["summary"]
    assert "these data cannot tell" in d["summary"]
    tied = [c for c in d["candidates"] if "weight_among_tied" in c]
    assert len(tied) == 2 and abs(sum(c["weight_among_tied"] for c in tied) - 1) < 1e-12
    avg = d["model_average"]["parameters"]["EI"]
    eis = [c["all_parameters"]["EI"] for c in tied]
    # the unconditional std is at least the largest conditional one, and covers both values
    assert avg["std"] >= max(e["std"] for e in eis) * (1 - 1e-12)
    assert min(e["value"] for e in eis) <= avg["value"] <= max(e["value"] for e in eis)
    plan = d["next_measurement"]
    assert plan and plan["explanations"] == [c["effect"] for c in tied]
    top = plan["suggestions"][0]
    assert top["separation_sigma"] > 1 and top["text"].startswith("measure mode")
    # make the measurement: every mode at the planned tension, from the generator
    extra = exact_rows([top["tension_N"]], (1, 2, 3, 4), k=truth_k)
    both = np.vstack([rows, extra])
    tb2 = table(both, 0.03, 8)
    d2, _ = diagnose(tb2)
    assert d2["verdict"] == "missing-effect" and not d2["ambiguous"], d2["summary"]
    assert d2["best"] == "end-restraint"


def test_an_extension_the_data_do_not_rule_out_widens_the_error_bars():
    """A tension offset of -13.66 N with a weak end spring (0.3 N m/rad) that the data cannot
    detect: after adding tension-offset the model is adequate, and the diagnosis says that dF
    model-averaged over the candidates (the spring neither needed nor ruled out) has an error
    bar several times the offset fit's own -- which covers the truth where the conditional one
    (22 sigma off in the report of issue 21) does not."""
    tb = table(exact_rows(TENSIONS, (1, 2, 3, 4), k=0.3, dF=-13.66), 0.03, 5)
    d, b = diagnose(tb, {"tension-offset": {}})
    assert d["verdict"] == "adequate"
    own = b.parameters["tension-offset.dF_N"]
    avg = d["model_average"]["parameters"]["tension-offset.dF_N"]
    assert avg["std"] > 3 * own.std and "model-averaged" in d["summary"]
    assert abs(avg["value"] + 13.66) < 3 * avg["std"]


# ---- properties ---------------------------------------------------------------------------------

def test_nested_candidates_never_end_above_the_baseline():
    """Over random tables (random EI, noise, and a random hidden effect from the catalogue or
    outside it), every candidate refit -- single, pair or triple, each containing the baseline
    -- ends at or below the baseline's chi^2 (to round-off), and every successful refit is a
    stationary point."""
    rng = np.random.default_rng(2112)
    n_rows = 0
    for trial in range(6):
        EI = EI_RIB * RIBS * rng.uniform(0.5, 1.5)
        kind = trial % 3
        kw = ({"masses": [(rng.uniform(0.003, 0.03), rng.uniform(0.05, 0.95) * L)]}
              if kind == 0 else {"k": rng.uniform(0.3, 20)} if kind == 1
              else {"scale": rng.uniform(0.95, 1.05)})
        rows = exact_rows((198.0, 396.0, 594.0, 693.0), (1, 2, 3), EI=EI, **kw)
        tb = table(rows, rng.uniform(0.01, 0.05), trial)
        d, b = diagnose(tb)
        base = d["baseline"]["chi2"]
        for c in d["candidates"]:
            if "error" in c:
                continue
            n_rows += 1
            assert c["chi2"] <= base * (1 + 1e-9) + 1e-12, (trial, c["effect"], c["chi2"], base)
    assert n_rows >= 6 * 5


def test_success_only_at_a_stationary_point():
    """A least-squares fit that scipy stops by a loose step tolerance far from the optimum is
    not a success; the same fit with the default tolerances is, and every success sits within
    STATIONARY_SIGMA of its local optimum (checked with an independent Gauss-Newton step)."""
    t = np.linspace(0, 4, 60)
    rng = np.random.default_rng(3)
    truth = np.array([2.0, 1.3, 0.4, 3.0])

    def model(x):
        return x[0] * np.exp(-x[1] * t) + x[2] * np.sin(x[3] * t)

    y = model(truth) + 0.01 * rng.standard_normal(t.size)
    sig = np.full(t.size, 0.01)
    loose = lsq.fit(model, [1.0, 0.5, 1.0, 2.5], y, names=list("abcd"), sigma=sig,
                    tol={"xtol": 0.3, "ftol": 0.3, "gtol": 1e-15}, max_nfev=3)
    assert not loose.success and "gradient" in loose.message and loose.distance_sigma > 0.1
    good = lsq.fit(model, [1.0, 0.5, 1.0, 2.5], y, names=list("abcd"), sigma=sig)
    assert good.success and good.distance_sigma <= lsq.STATIONARY_SIGMA
    # independent check: a Gauss-Newton step from the reported optimum barely moves it
    h = 1e-6
    J = np.column_stack([(model(good.x + h * e) - model(good.x - h * e)) / (2 * h)
                         for e in np.eye(4)]) / sig[:, None]
    r = (y - model(good.x)) / sig
    step = np.linalg.lstsq(J, r, rcond=None)[0]
    assert np.all(np.abs(step) < 0.1 * good.std)
    assert np.all(np.abs(good.x - truth) < 4 * good.std)
