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


def option_text(effects_given: dict) -> str:
    """The command-line options that enable ``effects_given`` ({effect: given values}) as the
    diagnosis tried them, to copy and paste: ``--effect NAME`` for an effect with its defaults,
    ``--set 'effects.NAME={key=value, ...}'`` (a TOML inline table; ``"free"`` quoted) where
    values are given."""
    out = []
    for name, given in effects_given.items():
        if not given:
            out.append(f"--effect {name}")
            continue
        items = ", ".join(f'{k}="{v}"' if isinstance(v, str) else f"{k}={float(v)!r}"
                          for k, v in given.items())
        out.append(f"--set 'effects.{name}={{{items}}}'")
    return " ".join(out)


def _form(names, res, baseline) -> str:
    """Which parameters a refit fitted, in words ("tension-offset: dF_N"; "added-mass: mass_kg,
    position_m"), so the forms of one effect read apart."""
    fitted = [k for k, p in res.parameters.items()
              if k not in baseline.parameters and p.std != 0.0 and "." in k]
    parts = []
    for n in names:
        own = [k.split(".", 1)[1] for k in fitted if k.startswith(n + ".")]
        parts.append(f"{n}: {', '.join(own)}" if own else n)
    return "; ".join(parts)


def _free_names(res) -> frozenset:
    return frozenset(k for k, p in res.parameters.items() if p.std != 0.0)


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
    if not res.success:
        note = f"the refit did not converge ({res.message}); " + note
    given_all = given if len(names) > 1 else {names[0]: given}
    return {"effect": "+".join(names), "effects": list(names), "fixed": given,
            "setting": option_text(given_all), "form": _form(names, res, baseline),
            "rms_residual": res.rms_residual, "rms_change": res.rms_residual - baseline.rms_residual,
            "chi2": float(res.extra.get("fit", {}).get("chi2", np.nan)),
            "aicc": _aicc(res), "delta_aicc": d, "success": bool(res.success),
            "parameters": {k: p.to_dict() for k, p in new.items()},
            "all_parameters": {k: p.to_dict() for k, p in res.parameters.items()},
            "free_parameters": sorted(_free_names(res)), "plausible": plausible,
            "consistent_with_noise": cons["consistent"], "p_value": cons["p_value"],
            "clearly_better": clearly, "explains": explains, "note": note}


def _needed(res, noise):
    """The largest chi^2 (weighted, or RSS for the F tests) at which ``res`` would still be
    consistent with ``noise`` (p = ALPHA), or None."""
    p = _n_free(res)
    if noise["method"] in ("uncertainty", "resolution"):
        n = sum(len(res.tables[k].residual) for k in noise["sigma"])
        return float(2.0 * special.gammainccinv(max(n - p, 1) / 2, ALPHA))
    return None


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


#: Explanations that each reach the noise are *tied* when their AICc differ by less than this:
#: the same margin by which a candidate must beat the baseline to count (Burnham & Anderson:
#: dAICc < 4, "considerably less support" only beyond).
TIE_AICC = -CLEARLY_BETTER
#: Most refits with three effects, tried when no single effect or pair reaches the noise.
MAX_TRIPLES = 12


def akaike_weights(aicc) -> np.ndarray:
    """w_i = exp(-D_i/2) / sum_j exp(-D_j/2), D_i = AICc_i - min AICc (Burnham & Anderson 2002,
    eq. 2.14); non-finite AICc get weight 0."""
    a = np.asarray(aicc, dtype=float)
    ok = np.isfinite(a)
    w = np.zeros_like(a)
    if ok.any():
        e = np.exp(-0.5 * (a[ok] - a[ok].min()))
        w[ok] = e / e.sum()
    return w


def model_average(rows, weights) -> dict:
    """Model-averaged parameters over the explanations ``rows`` (their ``all_parameters``) with
    Akaike ``weights``: theta = sum w_i theta_i and the unconditional standard deviation
    sum w_i sqrt(var_i + (theta_i - theta)^2) (Burnham & Anderson 2002, eqs. 4.1, 4.9), which
    includes the spread between the explanations. A parameter that only some explanations have
    is averaged over those, weights renormalised (``in`` names them)."""
    names = list(dict.fromkeys(k for r in rows for k in r.get("all_parameters", {})))
    out = {}
    for k in names:
        have = [(r, w) for r, w in zip(rows, weights) if k in r.get("all_parameters", {})
                and r["all_parameters"][k].get("value") is not None]
        if not have:
            continue
        ws = np.array([w for _, w in have], dtype=float)
        if ws.sum() <= 0:
            ws = np.ones(len(have))
        ws = ws / ws.sum()
        v = np.array([r["all_parameters"][k]["value"] for r, _ in have], dtype=float)
        sd = np.array([r["all_parameters"][k].get("std") or 0.0 for r, _ in have], dtype=float)
        mean = float(ws @ v)
        std = float(ws @ np.sqrt(sd**2 + (v - mean) ** 2))
        if all((r["all_parameters"][k].get("std") or 0.0) == 0.0 for r, _ in have):
            continue              # held fixed in every explanation: nothing to average
        cond = float(np.max(sd)) if len(sd) else 0.0
        out[k] = {"value": mean, "std": std, "unit": have[0][0]["all_parameters"][k].get("unit"),
                  "largest_conditional_std": cond,
                  "in": [r["effect"] for r, _ in have]}
    return out


def _nested_in(a, b) -> bool:
    """Row ``a``'s fitted parameters are a subset of row ``b``'s (b contains a's model)."""
    fa, fb = set(a.get("free_parameters", [])), set(b.get("free_parameters", []))
    return bool(fa) and fa < fb


def _ties(explaining: list) -> list:
    """The explanations tied with the best (module docstring of the tie rule): within TIE_AICC
    of it, none containing a simpler tied explanation (a point mass with its position free
    beside the same mass at a given position is one explanation, not two)."""
    if not explaining:
        return []
    ranked = sorted(explaining, key=lambda r: r["aicc"])
    close = [r for r in ranked if r["aicc"] - ranked[0]["aicc"] < TIE_AICC]
    return [r for r in close if not any(_nested_in(o, r) for o in close if o is not r)]


def next_measurement(planner, explanations: list, results: dict, top: int = 5) -> dict | None:
    """Where the explanations ``explanations`` (rows; two or more) disagree most, in units of the
    expected measurement noise and their own prediction uncertainty:
    z = |a - b| / sqrt(sigma_new^2 + s_a^2 + s_b^2), the smallest over the pairs of explanations,
    at every point of ``planner``'s grid of measurements not in the data (higher modes, other
    tensions, other positions). Returns {"explanations", "grid", "suggestions": [{keys,
    "predictions": {effect: [value, std]}, "separation_sigma", "text"}], "best"} or None."""
    if planner is None or len(explanations) < 2:
        return None
    preds = []
    for r in explanations:
        res = results.get(id(r))
        if res is None:
            return None
        try:
            preds.append(planner.predict(res))
        except BeltidError:
            return None
    v = np.array([p[0] for p in preds])
    sd = np.array([p[1] for p in preds])
    noise = np.asarray(planner.noise, dtype=float)
    z = np.full(v.shape[1], np.inf)
    for i, j in combinations(range(len(explanations)), 2):
        zij = np.abs(v[i] - v[j]) / np.sqrt(noise**2 + sd[i] ** 2 + sd[j] ** 2)
        z = np.minimum(z, zij)
    z = np.where(np.isfinite(z), z, -np.inf)
    order = np.argsort(-z, kind="stable")[:top]
    names = [r["effect"] + (f" ({r.get('form')})" if [o["effect"] for o in explanations].count(
        r["effect"]) > 1 else "") for r in explanations]
    sugg = []
    for i in order:
        if not np.isfinite(z[i]):
            continue
        where = planner.describe(int(i))
        said = ", ".join(f"{n} predicts {v[k, i]:.{planner.digits}f} {planner.unit}"
                         for k, n in enumerate(names))
        sugg.append({**{k: _plain(a[i]) for k, a in planner.keys.items()},
                     "predictions": {n: [float(v[k, i]), float(sd[k, i])]
                                     for k, n in enumerate(names)},
                     "noise": float(noise[i]), "separation_sigma": float(z[i]),
                     "text": f"measure {where}: {said} ({z[i]:.1f} sigma apart)"})
    return {"explanations": names, "grid": planner.grid_text, "suggestions": sugg,
            "best": sugg[0]["text"] if sugg else None}


def _plain(x):
    return x.item() if isinstance(x, np.generic) else x


#: A screened candidate gets an exact refit when its exact chi^2 at the reduced optimum already
#: reaches the noise, or when the reduced fit's chi^2, lowered by SCREEN_SAFETY times the reduced
#: model's own error there (in sigmas), would (docs/model.md §5, "Screening on the drive").
SCREEN_SAFETY = 2.0


def _relaxed_consistency(res, noise, shrink) -> dict:
    """:func:`consistency` of ``res`` with every residual multiplied by ``shrink`` (<= 1)."""
    from copy import copy

    from beltid.result import Table

    scaled = copy(res)
    scaled.tables = {k: Table(t.name, t.keys, t.measured, t.measured - shrink * t.residual,
                              t.unit, t.quantity) for k, t in res.tables.items()}
    return consistency(scaled, noise)


def screening_verdict(reduced, at, noise) -> dict:
    """Whether a candidate screened on a reduced model (``reduced``: the fit there; ``at``: the
    exact model at its optimum, :func:`beltid.identify.span_ei.at_exact_model`) can reach the
    noise, so that it needs an exact refit: {"can_pass", "exact_chi2", "reduced_chi2",
    "reduced_model_error" (the norm of exact - reduced frequencies at that optimum, in the units
    of the noise test), "lowest_chi2" (the reduced chi^2 lowered by SCREEN_SAFETY times that
    error, in square-root terms: what an exact refit could at best reach), "p_value_at_lowest"}.
    """
    ta, tr = at.main_table, reduced.main_table
    sig = (noise.get("sigma") or {}).get(ta.name) if noise["method"] in ("uncertainty",
                                                                        "resolution") else None
    w = 1.0 / np.asarray(sig, float) if sig is not None else np.ones(len(ta.residual))
    # in the units of the noise test: chi^2 (weighted) for the chi-square tests, the RSS for the
    # lack-of-fit F tests
    chi2_at = float(np.sum((ta.residual * w) ** 2))
    chi2_red = float(np.sum((tr.residual * w) ** 2))
    err = float(np.sqrt(np.sum(((ta.model - tr.model) * w) ** 2)))
    out = {"exact_chi2": chi2_at, "reduced_chi2": chi2_red, "reduced_model_error": err,
           "units": "chi^2 in the noise's sigmas" if sig is not None else "RSS (Hz^2)"}
    cons_at = consistency(at, noise)
    if cons_at["consistent"] is None:
        return {**out, "can_pass": False, "lowest_chi2": None, "p_value_at_lowest": None,
                "why": "the noise is unknown: no candidate can be shown to reach it"}
    if cons_at["consistent"]:
        return {**out, "can_pass": True, "lowest_chi2": chi2_at,
                "p_value_at_lowest": cons_at["p_value"],
                "why": "the exact model at the reduced optimum already reaches the noise"}
    if (reduced.extra.get("screening_trust") or {}).get("at_edge"):
        return {**out, "can_pass": True, "undecided": True, "lowest_chi2": None,
                "p_value_at_lowest": None,
                "why": "EI ended on the edge of the range the reduced drive is trusted in"}
    if not (np.isfinite(chi2_red) and np.isfinite(err) and chi2_at > 0):
        return {**out, "can_pass": True, "lowest_chi2": None, "p_value_at_lowest": None,
                "why": "the reduced fit gave no usable chi^2"}
    low = max(np.sqrt(min(chi2_red, chi2_at)) - SCREEN_SAFETY * err, 0.0) ** 2
    cons = _relaxed_consistency(at, noise, np.sqrt(low / chi2_at))
    ok = bool(cons["consistent"])
    return {**out, "can_pass": ok, "lowest_chi2": float(low), "p_value_at_lowest": cons["p_value"],
            "why": ("within reach of the noise allowing for the reduced model's error" if ok else
                    "misses the noise even allowing for twice the reduced model's error")}


def rank_effects(refit, baseline, base_effects: dict, candidates, n_points: int, *,
                 pairs: bool = True, triples: bool = True, planner=None, screen=None) -> dict:
    """Refit with each candidate effect added to ``base_effects``, rank them and give a verdict.

    ``refit(effects) -> FitResult`` runs the same fit with another effect set; ``baseline`` is the
    FitResult of ``base_effects``; ``candidates`` (name, given values) pairs, e.g. from
    :func:`candidates_for` (every form of every effect). When the baseline misses the noise and
    no single candidate reaches it, every pair of forms of two different effects is tried, and
    when no pair does either, triples (at most MAX_TRIPLES, the most promising first).
    Explanations that each reach the noise within TIE_AICC of the best are *tied*: reported
    together (``ambiguous``), with Akaike weights and model-averaged parameters, and
    ``planner`` (optional: the fit's grid of measurements not in the data, see
    :func:`next_measurement`) says which new measurement separates them best.
    ``screen`` (optional; the drive, :class:`beltid.identify.span_ei.DriveScreen`): every
    candidate is first fitted on a reduced model (``screen.fit(effects)``), the exact model is
    evaluated at all those optima in one batch (``screen.check``), and only the candidates that
    can reach the noise (:func:`screening_verdict`) are refitted exactly (``screen.refit``,
    started at the reduced optimum); the others keep the exact model's residuals at the reduced
    optimum and say so (``screened`` in their row).
    Returns the diagnosis object (docs/model.md §5):
    {"verdict", "summary", "noise", "baseline", "candidates", "patterns", "partial_improvements",
    "best", "add" (the effect to add next, with its given values: one at a time), "ambiguous",
    "model_average", "next_measurement", "search", "skipped"}.
    """
    noise = noise_model(baseline)
    base_cons = consistency(baseline, noise)
    rows, skipped, results = [], [], {}

    def run(names, given_by_name, error=None):
        eff = {**base_effects, **{n: dict(given_by_name[n]) for n in names}}
        try:
            if error is not None:
                raise error
            res = refit(eff)
        except InputError as exc:     # does not apply to this fit's quantity
            if len(names) == 1:
                skipped.append({"effect": names[0], "fixed": dict(given_by_name[names[0]]),
                                "reason": str(exc)})
            return None
        except BeltidError as exc:
            g = given_by_name[names[0]] if len(names) == 1 else given_by_name
            row = {"effect": "+".join(names), "effects": list(names), "fixed": g,
                   "setting": option_text({n: given_by_name[n] for n in names}),
                   "error": str(exc), "clearly_better": False, "explains": False,
                   "plausible": False, "success": False, "note": f"refit failed: {exc}"}
            return row
        g = given_by_name[names[0]] if len(names) == 1 else {n: given_by_name[n] for n in names}
        row = _row(list(names), g, res, baseline, noise)
        results[id(row)] = res
        return row

    screening = {"reduced_fits": 0, "exact_checks": 0, "exact_refits": 0,
                 "rule": (f"each candidate fitted on the reduced drive; the exact model at that "
                          f"optimum; an exact refit only where the noise is within reach "
                          f"(allowing {SCREEN_SAFETY:g} x the reduced model's error there)")}

    def run_screened(batch):
        """Rows of [(names, given_by_name)] by the screen (see the docstring)."""
        out = [None] * len(batch)
        effs = [{**base_effects, **{n: dict(g[n]) for n in names}} for names, g in batch]
        def undecided(red, at):
            # a correction only where the screening cannot yet speak: EI on the edge of the
            # reduced drive's trusted range, and the baseline not already at the noise
            return (base_cons["consistent"] is False
                    and screening_verdict(red, at, noise).get("undecided", False))

        got = screen.screen(effs, undecided)
        todo = []
        for i, ((names, given_by_name), eff, r) in enumerate(zip(batch, effs, got)):
            if isinstance(r, InputError):
                if len(names) == 1:
                    skipped.append({"effect": names[0], "fixed": dict(given_by_name[names[0]]),
                                    "reason": str(r)})
                continue
            if isinstance(r, BaseException):
                out[i] = run(names, given_by_name, error=r)
                continue
            screening["reduced_fits"] += 1
            todo.append((i, eff, r[0], r[1]))
        screening["exact_checks"] += len(todo)
        for i, eff, red, at in todo:
            names, given_by_name = batch[i]
            verdict = (screening_verdict(red, at, noise) if base_cons["consistent"] is False
                       else {"can_pass": False, "why": "the baseline reaches the noise"})
            res = at
            if verdict["can_pass"]:
                try:
                    res = screen.refit(eff, red)
                    screening["exact_refits"] += 1
                except BeltidError as exc:
                    out[i] = run(names, given_by_name, error=exc)
                    continue
            g = (given_by_name[names[0]] if len(names) == 1
                 else {n: given_by_name[n] for n in names})
            row = _row(list(names), g, res, baseline, noise)
            sc = {k: v for k, v in verdict.items()}
            sc["exact_refit"] = res is not at
            sc["corrections"] = len((at.extra.get("screening") or {}).get("corrections") or [])
            row["screening"] = sc
            if res is at:
                need = _needed(at, noise)
                row["screened"] = True
                row["note"] = ("screened out (fitted on the reduced drive; residuals of the exact "
                               f"model at that optimum): chi^2 {verdict.get('exact_chi2', np.nan):.4g}"
                               + (f", at best ~{verdict['lowest_chi2']:.4g} allowing for the reduced "
                                  f"model's error ({verdict['reduced_model_error']:.2g})"
                                  if verdict.get("lowest_chi2") is not None else "")
                               + (f", where the noise needs <= {need:.4g}" if need else "")
                               + "; no exact refit; " + row["note"])
            results[id(row)] = res
            out[i] = row
        return [r for r in out if r is not None]

    def run_all(batch):
        if screen is None:
            return [r for r in (run(n, g) for n, g in batch) if r is not None]
        return run_screened(batch)

    singles = []
    for cand in candidates:
        name, given = cand if isinstance(cand, tuple) else (cand, {})
        if name in base_effects:
            continue
        singles.append(([name], {name: given}))
    rows += run_all(singles)
    rows.sort(key=_key)
    singles_explain = [r for r in rows if r.get("explains")]
    ok_singles = [r for r in rows if "error" not in r and r.get("success")]
    pair_rows, triple_rows = [], []
    search = {"singles": len(rows), "pairs": 0, "triples": 0,
              "budget": {"triples": MAX_TRIPLES},
              "rule": "pairs of every form of two different effects when no single effect "
                      "reaches the noise; triples when no pair does"}

    def better_than_members(row, members):
        best_member = min(_key(m) for m in members)
        if row["explains"] and not (row["delta_aicc"] - best_member < CLEARLY_BETTER):
            row["explains"] = False
            row["note"] = "no clear gain over its better member alone; " + row["note"]

    if pairs and base_cons["consistent"] is not True and not singles_explain:
        combos = [(a, b) for a, b in combinations(ok_singles, 2)
                  if a["effects"][0] != b["effects"][0]]
        got = run_all([([a["effects"][0], b["effects"][0]],
                        {a["effects"][0]: a["fixed"], b["effects"][0]: b["fixed"]})
                       for a, b in combos])
        by_key = {(tuple(r["effects"]), repr(r["fixed"])): r for r in got}
        for a, b in combos:
            pr = by_key.get(((a["effects"][0], b["effects"][0]),
                             repr({a["effects"][0]: a["fixed"], b["effects"][0]: b["fixed"]})))
            if pr is None:
                continue
            better_than_members(pr, [a, b])
            pr["members"] = [a["setting"], b["setting"]]
            pair_rows.append(pr)
        pair_rows.sort(key=_key)
        search["pairs"] = len(pair_rows)
        if triples and not any(r["explains"] for r in pair_rows):
            trip = [(a, b, c) for a, b, c in combinations(ok_singles, 3)
                    if len({a["effects"][0], b["effects"][0], c["effects"][0]}) == 3]
            trip.sort(key=lambda t: sum(_key(m) for m in t))
            search["budget"]["triples_possible"] = len(trip)
            pair_of = {frozenset(p["members"]): p for p in pair_rows if "members" in p}
            got = run_all([([m["effects"][0] for m in t], {m["effects"][0]: m["fixed"] for m in t})
                           for t in trip[:MAX_TRIPLES]])
            by_key = {(tuple(r["effects"]), repr(r["fixed"])): r for r in got}
            for a, b, c in trip[:MAX_TRIPLES]:
                members = [a, b, c]
                tr = by_key.get((tuple(m["effects"][0] for m in members),
                                 repr({m["effects"][0]: m["fixed"] for m in members})))
                if tr is None:
                    continue
                inner = [pair_of[k] for k in (frozenset([x["setting"], y["setting"]])
                                              for x, y in combinations(members, 2)) if k in pair_of]
                better_than_members(tr, members + inner)
                tr["members"] = [m["setting"] for m in members]
                triple_rows.append(tr)
            triple_rows.sort(key=_key)
            search["triples"] = len(triple_rows)
    if screen is not None:
        search["screening"] = screening
    all_rows = sorted(rows + pair_rows + triple_rows, key=_key)
    explaining = (singles_explain or [r for r in pair_rows if r["explains"]]
                  or [r for r in triple_rows if r["explains"]])
    partial = [r for r in all_rows if r.get("clearly_better") and not r.get("explains")]
    tied = _ties(explaining)
    best = tied[0] if tied else None
    model = baseline.model

    # Akaike weights over the baseline and every refit that converged
    fitted = [r for r in all_rows if r.get("success") and np.isfinite(r.get("aicc", np.nan))]
    w_all = akaike_weights([_aicc(baseline)] + [r["aicc"] for r in fitted])
    for r, w in zip(fitted, w_all[1:]):
        r["akaike_weight"] = float(w)
    ambiguous = [r["effect"] for r in tied] if len(tied) > 1 else []
    base_row = {"effect": "baseline", "effects": [], "aicc": _aicc(baseline),
                "all_parameters": {k: p.to_dict() for k, p in baseline.parameters.items()},
                "free_parameters": sorted(_free_names(baseline))}
    if len(tied) > 1:
        over, how = tied, "the tied explanations"
    else:
        # Burnham & Anderson's unconditional uncertainty over the whole candidate set: an
        # extension the data neither need nor rule out (a weak end spring beside a tension
        # offset) widens the error bars of the parameters it shares
        over, how = [base_row] + fitted, "the baseline and every converged candidate"
    wt = akaike_weights([r["aicc"] for r in over])
    if len(tied) > 1:
        for r, w in zip(tied, wt):
            r["weight_among_tied"] = float(w)
    averaged = None
    if np.sum(wt > 0.01) >= 2:
        averaged = {"over": how, "weights": {r.get("setting") or r["effect"]: float(w)
                                             for r, w in zip(over, wt) if w > 1e-4},
                    "parameters": model_average(over, wt)}
    # the explanations a new measurement should separate: the tied ones, else the best and the
    # best-ranked other that neither contains it nor is contained in it
    pool = explaining[:1] or [r for r in all_rows if r.get("success")][:1]
    if len(tied) > 1:
        contenders = tied
    elif pool:
        other = next((r for r in all_rows if r.get("success") and r is not pool[0]
                      and not _nested_in(r, pool[0]) and not _nested_in(pool[0], r)), None)
        contenders = pool + ([other] if other is not None else [])
    else:
        contenders = []
    plan = (next_measurement(planner, contenders, results)
            if base_cons["consistent"] is not True else None)

    add = []
    if base_cons["consistent"] is True:
        verdict = "adequate"
        patterns = []
        summary = (f"the residuals are consistent with the noise ({noise['method']}: "
                   f"{noise['source']}; p = {base_cons['p_value']:.2g}): the model is adequate "
                   "for these data")
        wide = _widened(averaged, baseline)
        if wide:
            summary += ("; but candidates the data do not rule out change some values: "
                        + "; ".join(wide) + " (model-averaged over the candidates, Akaike "
                        "weights; the std includes the spread between them)")
    elif best is not None:
        verdict = "missing-effect"
        patterns = residual_patterns(results[id(best)], model)
        given_all = best["fixed"] if len(best["effects"]) > 1 else {best["effects"][0]: best["fixed"]}
        if ambiguous:
            labels = [r["effect"] + (f" ({r['form']})" if [o["effect"] for o in tied].count(
                r["effect"]) > 1 else "") for r in tied]
            told = (f"{labels[0]} from {labels[1]}" if len(labels) == 2
                    else _join(labels) + " apart")
            summary = (f"missing effect, ambiguous: these data cannot tell {told} "
                       f"-- each brings the residuals to the noise (RMS "
                       f"{baseline.rms_residual:.4g} -> "
                       + ", ".join(f"{r['rms_residual']:.4g}" for r in tied)
                       + "), their AICc within "
                       f"{max(r['aicc'] for r in tied) - min(r['aicc'] for r in tied):.1f} "
                       f"(tie: < {TIE_AICC:g}); Akaike weights "
                       + ", ".join(f"{r['weight_among_tied']:.2f}" for r in tied)
                       + "; shared parameters are model-averaged with the spread between the "
                         "explanations in their std")
            if plan and plan.get("best"):
                summary += f"; to separate them, {plan['best']}"
            summary += f"; the most likely: {option_text(given_all)}"
        else:
            summary = (f"missing effect: '{best['effect']}' brings the residuals to the noise (RMS "
                       f"{baseline.rms_residual:.4g} -> {best['rms_residual']:.4g}, dAICc "
                       f"{best['delta_aicc']:.1f}, p = {best['p_value']:.2g}); enable it with "
                       f"{option_text(given_all)}")
        add = [{"effect": best["effects"][0], "given": dict(best["fixed"]),
                "option": option_text(given_all)}]
        if len(best["effects"]) > 1:
            first = next((r for r in rows if r["effects"][0] in best["effects"]
                          and r.get("success")), None)
            fe = first["effects"][0] if first else best["effects"][0]
            add = [{"effect": fe, "given": dict(best["fixed"][fe]),
                    "option": option_text({fe: best["fixed"][fe]})}]
            summary += (f"; no single effect suffices: add '{fe}' first "
                        f"({add[0]['option']}) and diagnose again")
    else:
        verdict = "unexplained"
        ref = results.get(id(partial[0])) if partial else baseline
        patterns = residual_patterns(ref if ref is not None else baseline, model)
        if base_cons["consistent"] is None:
            why = ("the noise is unknown (no uncertainty column, no repeated points, no tension "
                   "axis), so no model can be shown to reach it")
        else:
            why = (f"the residuals exceed the noise ({noise['method']}; p = "
                   f"{base_cons['p_value']:.2g}) and no candidate, pair or triple of the "
                   "catalogue brings them to it")
        summary = "unexplained: " + why
        if partial:
            summary += ("; partial improvements: " + ", ".join(
                f"{r['effect']} (RMS {r['rms_residual']:.4g})" for r in partial[:3]))
        if patterns:
            summary += "; remaining patterns: " + "; ".join(
                f"{p['what']} ({p['significance_sigma']:.1f} sigma) - made by "
                + (", ".join(p["effects_in_catalogue"]) + " or " if p["effects_in_catalogue"] else "")
                + p["kinds_of_effect"] for p in patterns)
    if screen is not None and screening["exact_checks"]:
        n_out = sum(1 for r in all_rows if r.get("screened"))
        summary += (f"; screening: {screening['exact_checks']} candidate(s) fitted on the reduced "
                    f"drive, {screening['exact_refits']} refitted exactly, {n_out} screened out "
                    "(their rows: the exact model at the reduced optimum, and by how much they "
                    "miss the noise)")
    at_bound = list(baseline.extra.get("fit", {}).get("at_bound") or [])
    if at_bound:
        summary += ("; the baseline's " + ", ".join(at_bound) + " ended on a bound (the refits "
                    "also started inside the bounds)")
    noise_out = {k: v for k, v in noise.items() if k != "sigma"}
    return {
        "verdict": verdict, "summary": summary,
        "noise": {**noise_out, "alpha": ALPHA},
        "baseline": {"effects": list(base_effects), "rms_residual": baseline.rms_residual,
                     "chi2": float(baseline.extra.get("fit", {}).get("chi2", np.nan)),
                     "aicc": _aicc(baseline), "n_points": n_points, "test": base_cons,
                     "at_bound": at_bound, "akaike_weight": float(w_all[0])},
        "candidates": all_rows, "best": best["effect"] if best else None, "add": add,
        "ambiguous": ambiguous, "model_average": averaged, "tie_aicc": TIE_AICC,
        "next_measurement": plan,
        "partial_improvements": [r["effect"] for r in partial],
        "patterns": patterns, "skipped": skipped, "search": search,
    }


#: A model-averaged std this many times the baseline's own is worth saying in an adequate verdict.
WIDENED = 1.5


def _widened(averaged, baseline) -> list:
    """'name = value ± std unit (alone: value ± std)' for the baseline's fitted parameters whose
    model-averaged std exceeds WIDENED times their own."""
    out = []
    if not averaged:
        return out
    for k, a in averaged["parameters"].items():
        p = baseline.parameters.get(k)
        if p is None or not (p.std > 0) or not np.isfinite(p.std):
            continue
        if a["std"] > WIDENED * p.std:
            out.append(f"{k} = {a['value']:.5g} ± {a['std']:.2g} {a['unit']} "
                       f"(the baseline alone: {p.value:.5g} ± {p.std:.2g})")
    return out


def _join(items) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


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


__all__ = ["ALPHA", "CLEARLY_BETTER", "FREE", "TIE_AICC", "akaike_weights", "candidates_for",
           "consistency", "model_average", "next_measurement", "noise_model", "option_text",
           "rank_effects", "residual_patterns", "residual_structure"]
