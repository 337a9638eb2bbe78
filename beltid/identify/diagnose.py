"""Model discrepancy: where a fit fails, whether that is more than noise, and which missing effect
explains it (docs/model.md §5).

:func:`residual_structure` summarises residuals per mode, per tension (per specimen, per sensor)
and their trends. :func:`rank_effects` refits with each candidate effect of the registry added
(and, when no single one suffices, with pairs of them) and gives one of three verdicts:

``adequate``
    the baseline's residuals are consistent with the measurement noise (test below, p > ALPHA).
``missing-effect``
    the baseline is not, and a candidate (or a pair) is clearly better (dAICc < CLEARLY_BETTER),
    with plausible, determined parameter values (inside the effect's plausible range,
    1-sigma < |value|), *and* brings the residuals to the noise (p > ALPHA).
``unexplained``
    the baseline misses the data and no candidate or pair reaches the noise. Candidates that are
    clearly better but leave residuals above the noise are listed as partial improvements, with
    the significant residual patterns that remain and the kinds of effect that make them.

The noise, in this order of preference (the object says which was used, ``noise.method``):

1. ``uncertainty``: the data's own 1-sigma per point (the ``uncertainty_Hz`` column of a
   frequencies table, the decay-fit uncertainties of belt-weight specimens): chi-square test,
   chi2 = sum (r/sigma)^2 against chi2(n - p).
2. ``replicates``: repeated points (same tension and mode, e.g. two sensors): the pooled scatter
   between them (pure error), and a lack-of-fit F test.
3. ``resolution``: a table written with few decimals (the published one: 0.1 Hz) is taken at its
   word: one unit of the last digit as 1-sigma, chi-square test.
4. ``smooth-surrogate``: per mode (and sensor) a quadratic in tension of f^2 (which contains
   equation (11) and follows every smooth effect), fitted to the measured values; its residual
   scatter estimates the noise, and the model is F-tested against it (lack of fit).
5. none of these: ``unknown``; then the verdict can never be ``adequate``.

ALPHA = 0.01 per test, so on pure-noise data a false discovery happens in about 1 % of data sets
(tests/identify/test_diagnose.py measures it over many seeds). The AICc (Gaussian errors of
unknown variance) ranks the candidates: an extra parameter must pay for itself.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy import special

from beltid.effects import EFFECTS, FREE
from beltid.effects.registry import PATTERNS
from beltid.errors import BeltidError, InputError

#: dAICc below which an effect is 'clearly better' than the baseline (Burnham & Anderson).
CLEARLY_BETTER = -4.0
#: Significance level of the noise-consistency test.
ALPHA = 0.01
#: A residual trend above this many sigma is a significant pattern.
PATTERN_SIGMA = 3.0

#: Kinds of effect, in or outside the catalogue, that make each residual pattern.
KINDS = {
    "offset": "a mass per length, span length or calibration factor different from the config; "
              "an added inertia; an end restraint",
    "tension": "a tension-dependent stiffness or length: a tension calibration error, compliant "
               "supports or pulleys, a tension-dependent belt stiffness",
    "mode": "a concentrated mass or inertia, a boundary condition that acts differently per mode",
    "mode_squared": "bending stiffness, shear or rotary inertia of the belt section",
    "length": "compliance or slip at the clamps, a length measured from the wrong point",
    "damping": "a damping law other than Rayleigh (frequency-independent loss, friction)",
}


def _slope(x, y):
    """Least-squares slope of y on x with its 1-sigma (None when undetermined)."""
    if len(x) < 3 or np.ptp(x) == 0:
        return None
    A = np.column_stack([x, np.ones_like(x)])
    coef, res, *_ = np.linalg.lstsq(A, y, rcond=None)
    dof = len(x) - 2
    s2 = float(np.sum((y - A @ coef) ** 2) / dof)
    cov = s2 * np.linalg.inv(A.T @ A)
    return {"slope": float(coef[0]), "std": float(np.sqrt(cov[0, 0]))}


def residual_structure(table) -> dict:
    """Mean and RMS residual (absolute and relative to the measured value) grouped by every key
    column of ``table``, and linear trends of the relative residual against numeric keys."""
    r = table.residual
    rel = r / np.where(table.measured != 0, table.measured, np.nan)
    out = {"by": {}, "trends": {}}
    for key, vals in table.keys.items():
        groups = {}
        for v in dict.fromkeys(vals.tolist()):
            sel = vals == v
            groups[str(v)] = {"n": int(sel.sum()), "mean": float(r[sel].mean()),
                              "rms": float(np.sqrt(np.mean(r[sel] ** 2))),
                              "mean_relative": float(np.nanmean(rel[sel]))}
        out["by"][key] = groups
        if np.issubdtype(np.asarray(vals).dtype, np.number) and len(groups) >= 3:
            s = _slope(np.asarray(vals, dtype=float), rel)
            if s is not None:
                out["trends"][f"relative_residual_vs_{key}"] = s
    out["notes"] = []
    if "mode" in table.keys:
        m2 = np.asarray(table.keys["mode"], dtype=float) ** 2
        if len(np.unique(m2)) >= 2 and len(m2) >= 3:
            s = _slope(m2, rel)
            if s is not None:
                out["trends"]["relative_residual_vs_mode_squared"] = s
    for name, s in out["trends"].items():
        s["significance_sigma"] = abs(s["slope"]) / s["std"] if s["std"] > 0 else float("inf")
        if s["significance_sigma"] > PATTERN_SIGMA:
            out["notes"].append(f"the {name.replace('_', ' ')} has a slope of {s['slope']:.3g} "
                                f"({s['significance_sigma']:.1f} sigma): a systematic model error")
    return out


# ---- the noise ---------------------------------------------------------------------------------

def _sigma_of(result):
    """{table name: 1-sigma array} from the fit's stated uncertainties, or None."""
    s = (result.extra.get("noise") or {}).get("sigma")
    if s is None:
        return None
    if isinstance(s, dict):
        return {k: np.asarray(v, dtype=float) for k, v in s.items()}
    return {next(iter(result.tables)): np.asarray(s, dtype=float)}


def _replicates(table):
    """Pure-error SS and dof from points with the same keys except 'sensor' (None if none)."""
    keys = [k for k in table.keys if k != "sensor"]
    if len(keys) == len(table.keys):
        return None
    labels = list(zip(*(table.keys[k].tolist() for k in keys)))
    groups = {}
    for i, lab in enumerate(labels):
        groups.setdefault(lab, []).append(i)
    ss, dof = 0.0, 0
    for idx in groups.values():
        if len(idx) > 1:
            y = table.measured[idx]
            ss += float(np.sum((y - y.mean()) ** 2))
            dof += len(idx) - 1
    return (ss, dof) if dof >= 3 else None


def _surrogate(table):
    """SS and dof of a quadratic in tension of f^2 per (mode, sensor) group, in units of f
    (residual of f^2 divided by 2 f); None when the table has no tension axis or too few points."""
    if "tension_N" not in table.keys:
        return None
    F = np.asarray(table.keys["tension_N"], dtype=float)
    y = table.measured
    gkeys = [k for k in table.keys if k != "tension_N"]
    labels = list(zip(*(table.keys[k].tolist() for k in gkeys))) if gkeys else [()] * len(F)
    groups = {}
    for i, lab in enumerate(labels):
        groups.setdefault(lab, []).append(i)
    ss, dof = 0.0, 0
    for idx in groups.values():
        idx = np.asarray(idx)
        if len(np.unique(F[idx])) < 4:
            continue
        x = (F[idx] - F[idx].mean()) / max(np.ptp(F[idx]), 1e-300)
        A = np.column_stack([np.ones_like(x), x, x * x])
        w = 1.0 / (2.0 * np.abs(y[idx]))
        coef = np.linalg.lstsq(A * w[:, None], y[idx] ** 2 * w, rcond=None)[0]
        r = (y[idx] ** 2 - A @ coef) * w
        ss += float(r @ r)
        dof += len(idx) - 3
    return (ss, dof) if dof >= 3 else None


def _resolution(values):
    """One unit of the last decimal the values are written with (0.1 for 45.3, 69, 82.1), if they
    are written with at most MAX_DECIMALS decimals and that unit is at least
    MIN_RELATIVE_RESOLUTION of the median value; else None."""
    v = np.asarray(values, dtype=float)
    if v.size == 0 or not np.all(np.isfinite(v)):
        return None
    for d in range(MAX_DECIMALS + 1):
        x = v * 10.0 ** d
        if np.all(np.abs(x - np.round(x)) < 1e-6 * np.maximum(1.0, np.abs(x)) ):
            step = 10.0 ** -d
            return step if step >= MIN_RELATIVE_RESOLUTION * np.median(np.abs(v)) else None
    return None


#: Most decimals a table may be written with for its resolution to count as its precision, and
#: the smallest resolution relative to the values: a table written with more digits than that
#: (a program's output) says nothing about its precision by its digits.
MAX_DECIMALS = 6
MIN_RELATIVE_RESOLUTION = 1e-4


def noise_model(result) -> dict:
    """How the measurement noise of ``result``'s data is known (see the module docstring)."""
    sig = _sigma_of(result)
    if sig is not None:
        rms = float(np.sqrt(np.mean(np.concatenate([v ** 2 for v in sig.values()]))))
        src = (result.extra.get("noise") or {}).get("source") or "stated uncertainties"
        return {"method": "uncertainty", "source": src, "sigma": sig, "sigma_rms": rms}
    t = result.main_table
    got = _replicates(t) if t is not None else None
    if got is not None and got[0] > 0:
        ss, dof = got
        return {"method": "replicates", "source": "scatter between repeated points (same keys "
                "but the sensor)", "ss": ss, "dof": dof, "sigma_rms": float(np.sqrt(ss / dof))}
    step = _resolution(t.measured) if t is not None else None
    if step is not None:
        return {"method": "resolution", "source": f"the values are written to {step:g} "
                f"{t.unit}: one unit of the last digit taken as 1-sigma (no uncertainty column)",
                "sigma": {t.name: np.full(len(t.measured), step)}, "sigma_rms": step}
    got = _surrogate(t) if t is not None else None
    if got is not None and got[0] > 0:
        ss, dof = got
        return {"method": "smooth-surrogate", "source": "scatter about a quadratic in tension "
                "of f^2 per mode", "ss": ss, "dof": dof, "sigma_rms": float(np.sqrt(ss / dof))}
    return {"method": "unknown", "source": "no uncertainty column, no repeated points, no "
                                            "tension axis to estimate the noise from",
            "sigma_rms": None}


def _n_free(result) -> int:
    fit = result.extra.get("fit", {})
    if "n_free" in fit:
        return int(fit["n_free"])
    return sum(1 for p in result.parameters.values() if not (p.std == 0.0))


def consistency(result, noise: dict) -> dict:
    """Are ``result``'s residuals consistent with ``noise``? {statistic, dof, p_value, consistent}."""
    p = _n_free(result)
    if noise["method"] in ("uncertainty", "resolution"):
        chi2, n = 0.0, 0
        for name, sig in noise["sigma"].items():
            r = result.tables[name].residual
            chi2 += float(np.sum((r / sig) ** 2))
            n += len(r)
        dof = max(n - p, 1)
        # chi2.sf(x; k) = Q(k/2, x/2), the regularised upper incomplete gamma function: scipy.stats
        # costs ~1 s of import on every fit, scipy.special nothing
        pv = float(special.gammaincc(dof / 2, chi2 / 2))
        return {"test": "chi-square", "chi2": chi2, "dof": dof, "reduced_chi2": chi2 / dof,
                "p_value": pv, "consistent": bool(pv > ALPHA)}
    if noise["method"] in ("replicates", "smooth-surrogate"):
        t = result.main_table
        rss = float(t.residual @ t.residual)
        dof_m = max(len(t.residual) - p, 1)
        ss, dof_s = noise["ss"], noise["dof"]
        if dof_m > dof_s:
            d1 = dof_m - dof_s
            Fst = max(rss - ss, 0.0) / d1 / (ss / dof_s)
        else:
            d1 = dof_m
            Fst = rss / dof_m / (ss / dof_s)
        # F.sf(x; d1, d2) = I_{d2/(d2 + d1 x)}(d2/2, d1/2), the regularised incomplete beta function
        pv = float(special.betainc(dof_s / 2, d1 / 2, dof_s / (dof_s + d1 * Fst)))
        return {"test": "lack-of-fit F", "F": float(Fst), "dof": [int(d1), int(dof_s)],
                "p_value": pv, "consistent": bool(pv > ALPHA)}
    return {"test": None, "p_value": None, "consistent": None}


# ---- candidates --------------------------------------------------------------------------------

def _plausible(effect_names, params) -> tuple[bool, str]:
    notes, ok = [], True
    for en in effect_names:
        eff = EFFECTS[en]
        for p in eff.params:
            full = eff.json_name(p.name)
            if full not in params:
                continue
            par = params[full]
            lo, hi = p.plausible
            if not (lo <= par.value <= hi):
                ok = False
                notes.append(f"{full} = {par.value:.4g} {par.unit} is outside the plausible range "
                             f"[{lo:g}, {hi:g}]")
            if not np.isfinite(par.std) or (par.std >= abs(par.value) and par.std > 0):
                ok = False
                notes.append(f"{full} is not determined by the data (std {par.std:.3g} >= |value|)")
    return ok, "; ".join(notes)


def _aicc(res):
    return float(res.extra.get("fit", {}).get("aicc", np.nan))


def _row(names, given, res, baseline, noise):
    new = {k: p for k, p in res.parameters.items() if k not in baseline.parameters}
    plausible, note = _plausible(names, new)
    d = _aicc(res) - _aicc(baseline)
    cons = consistency(res, noise)
    clearly = bool(res.success and plausible and d < CLEARLY_BETTER)
    explains = bool(clearly and cons["consistent"])
    if not note:
        note = "; ".join(EFFECTS[n].signature for n in names)
    if clearly and cons["consistent"] is False:
        note = ("lowers the AICc but leaves residuals above the noise (p = "
                f"{cons['p_value']:.2g}): a partial improvement; " + note)
    return {"effect": "+".join(names), "effects": list(names), "fixed": given,
            "rms_residual": res.rms_residual, "rms_change": res.rms_residual - baseline.rms_residual,
            "delta_aicc": d, "success": bool(res.success),
            "parameters": {k: p.to_dict() for k, p in new.items()}, "plausible": plausible,
            "consistent_with_noise": cons["consistent"], "p_value": cons["p_value"],
            "clearly_better": clearly, "explains": explains, "note": note}


def _key(r):
    d = r.get("delta_aicc", np.inf)
    return d if np.isfinite(d) else np.inf


def residual_patterns(result, model=None) -> list:
    """The significant residual patterns of ``result``'s main table, each with the catalogue's
    effects that make it (for ``model``) and the kinds of effect, in or outside the catalogue."""
    t = result.main_table
    if t is None or len(t.residual) < 3:
        return []
    st = residual_structure(t)
    found = []
    names = {"tension_N": "tension", "mode": "mode", "mode_squared": "mode_squared",
             "length_m": "length"}
    for trend, s in st["trends"].items():
        key = names.get(trend.replace("relative_residual_vs_", ""))
        if key and s["significance_sigma"] > PATTERN_SIGMA:
            found.append((key, trend.replace("_", " "), s["slope"], s["significance_sigma"]))
    rel = t.residual / np.where(t.measured != 0, t.measured, np.nan)
    if len(rel) >= 3 and np.nanstd(rel, ddof=1) > 0:
        z = abs(np.nanmean(rel)) / (np.nanstd(rel, ddof=1) / np.sqrt(len(rel)))
        if z > PATTERN_SIGMA:
            found.append(("offset", "mean relative residual", float(np.nanmean(rel)), float(z)))
    out = []
    for key, what, slope, sig in found:
        effs = [n for n, e in EFFECTS.items() if key in e.patterns
                and (model is None or model in e.models)]
        out.append({"pattern": key, "what": f"{what}: {PATTERNS.get(key, '')}",
                    "value": slope, "significance_sigma": sig,
                    "effects_in_catalogue": effs, "kinds_of_effect": KINDS.get(key, "")})
    return out


def rank_effects(refit, baseline, base_effects: dict, candidates, n_points: int, *,
                 pairs: bool = True) -> dict:
    """Refit with each candidate effect added to ``base_effects``, rank them and give a verdict.

    ``refit(effects) -> FitResult`` runs the same fit with another effect set; ``baseline`` is the
    FitResult of ``base_effects``; ``candidates`` (name, given values) pairs, e.g. from
    :func:`candidates_for`. Pairs of candidates (each effect in the setting that did best alone)
    are tried when the baseline misses the noise and no single candidate reaches it. Returns the diagnosis object (docs/model.md §5):
    {"verdict", "summary", "noise", "baseline", "candidates", "patterns", "partial_improvements",
    "best", "add" (the effect to add next, with its given values: one at a time), "skipped"}.
    """
    noise = noise_model(baseline)
    base_cons = consistency(baseline, noise)
    rows, skipped, results = [], [], {}
    for cand in candidates:
        name, given = cand if isinstance(cand, tuple) else (cand, {})
        if name in base_effects:
            continue
        try:
            res = refit({**base_effects, name: dict(given)})
        except InputError as exc:     # does not apply to this fit's quantity
            skipped.append({"effect": name, "fixed": dict(given), "reason": str(exc)})
            continue
        except BeltidError as exc:
            rows.append({"effect": name, "effects": [name], "fixed": dict(given), "error": str(exc),
                         "clearly_better": False, "explains": False, "plausible": False,
                         "note": f"refit failed: {exc}"})
            continue
        row = _row([name], dict(given), res, baseline, noise)
        rows.append(row)
        results[id(row)] = res
    rows.sort(key=_key)
    singles_explain = [r for r in rows if r.get("explains")]
    pair_rows = []
    if pairs and base_cons["consistent"] is not True and not singles_explain:
        # one setting per effect in the pairs: its best variant alone (by AICc)
        ok_rows, seen = [], set()
        for r in rows:
            if "error" not in r and r.get("success") and r["effects"][0] not in seen:
                ok_rows.append(r)
                seen.add(r["effects"][0])
        for a, b in combinations(ok_rows, 2):
            if a["effects"][0] == b["effects"][0]:
                continue
            eff = {**base_effects, a["effects"][0]: dict(a["fixed"]), b["effects"][0]: dict(b["fixed"])}
            try:
                res = refit(eff)
            except BeltidError:
                continue
            pr = _row([a["effects"][0], b["effects"][0]],
                      {a["effects"][0]: a["fixed"], b["effects"][0]: b["fixed"]}, res, baseline, noise)
            # a pair must also be clearly better than each of its members alone
            best_member = min(_key(a), _key(b))
            if pr["explains"] and not (pr["delta_aicc"] - best_member < CLEARLY_BETTER):
                pr["explains"] = False
                pr["note"] = "no clear gain over its better member alone; " + pr["note"]
            pair_rows.append(pr)
            results[id(pr)] = res
        pair_rows.sort(key=_key)
    all_rows = sorted(rows + pair_rows, key=_key)
    explaining = singles_explain or [r for r in pair_rows if r["explains"]]
    partial = [r for r in all_rows if r.get("clearly_better") and not r.get("explains")]
    best = explaining[0] if explaining else None
    model = baseline.model

    add = []
    if base_cons["consistent"] is True:
        verdict = "adequate"
        patterns = []
        summary = (f"the residuals are consistent with the noise ({noise['method']}: "
                   f"{noise['source']}; p = {base_cons['p_value']:.2g}): the model is adequate "
                   "for these data")
    elif best is not None:
        verdict = "missing-effect"
        patterns = residual_patterns(results[id(best)], model)
        how = " ".join(f"--effect {e}" for e in best["effects"])
        fixed = {e: g for e, g in (best["fixed"].items() if len(best["effects"]) > 1
                                   else [(best["effects"][0], best["fixed"])]) if g}
        summary = (f"missing effect: '{best['effect']}' brings the residuals to the noise (RMS "
                   f"{baseline.rms_residual:.4g} -> {best['rms_residual']:.4g}, dAICc "
                   f"{best['delta_aicc']:.1f}, p = {best['p_value']:.2g}); enable it with {how}"
                   + (f" (with [effects] {fixed})" if fixed else ""))
        add = [{"effect": best["effects"][0], "given": dict(best["fixed"])}]
        if len(best["effects"]) > 1:
            first = next((r["effects"][0] for r in rows if r["effects"][0] in best["effects"]),
                         best["effects"][0])
            add = [{"effect": first, "given": dict(best["fixed"][first])}]
            summary += (f"; no single effect suffices: add '{first}' first and diagnose again")
    else:
        verdict = "unexplained"
        ref = results.get(id(partial[0])) if partial else baseline
        patterns = residual_patterns(ref if ref is not None else baseline, model)
        if base_cons["consistent"] is None:
            why = ("the noise is unknown (no uncertainty column, no repeated points, no tension "
                   "axis), so no model can be shown to reach it")
        else:
            why = (f"the residuals exceed the noise ({noise['method']}; p = "
                   f"{base_cons['p_value']:.2g}) and no candidate or pair of the catalogue "
                   "brings them to it")
        summary = "unexplained: " + why
        if partial:
            summary += ("; partial improvements: " + ", ".join(
                f"{r['effect']} (RMS {r['rms_residual']:.4g})" for r in partial[:3]))
        if patterns:
            summary += "; remaining patterns: " + "; ".join(
                f"{p['what']} ({p['significance_sigma']:.1f} sigma) - made by "
                + (", ".join(p["effects_in_catalogue"]) + " or " if p["effects_in_catalogue"] else "")
                + p["kinds_of_effect"] for p in patterns)
    noise_out = {k: v for k, v in noise.items() if k != "sigma"}
    return {
        "verdict": verdict, "summary": summary,
        "noise": {**noise_out, "alpha": ALPHA},
        "baseline": {"effects": list(base_effects), "rms_residual": baseline.rms_residual,
                     "aicc": _aicc(baseline), "n_points": n_points, "test": base_cons},
        "candidates": all_rows, "best": best["effect"] if best else None, "add": add,
        "partial_improvements": [r["effect"] for r in partial],
        "patterns": patterns, "skipped": skipped,
    }


def candidates_for(model: str, exclude=()) -> list:
    """Candidate (effect, given values) pairs of the registry that apply to ``model``: each effect
    once as it is, once per further member of an exclusive parameter group (e.g. a tension
    offset fitted as dF_N and, with dF_N = 0, as a scale), and once per declared variant (e.g. a
    point mass with a free position)."""
    out = []
    for n, e in EFFECTS.items():
        if model not in e.models or n in exclude:
            continue
        out.append((n, {}))
        for q in e.exclusive[1:]:
            out.append((n, {p: e.param(p).neutral for p in e.exclusive if p != q}))
        for v in e.variants:
            out.append((n, dict(v)))
    return out


__all__ = ["ALPHA", "CLEARLY_BETTER", "FREE", "candidates_for", "consistency", "noise_model",
           "rank_effects", "residual_patterns", "residual_structure"]
