"""Model discrepancy: where a fit fails and which missing effect explains it (docs/model.md §5).

:func:`residual_structure` summarises residuals per mode, per tension (per specimen, per sensor)
and their trends. :func:`rank_effects` refits with each candidate effect added, one at a time,
and ranks the candidates by the change in the corrected Akaike criterion AICc (Gaussian errors of
unknown variance): an extra parameter must lower n ln(RSS/n) by more than its penalty, so noise
alone does not "discover" an effect. A candidate counts as clearly better when dAICc < -4
(Burnham & Anderson: 'considerably less support' for the other model) and its fitted values are
physically plausible and determined (std < |value|).
"""

from __future__ import annotations

import numpy as np

from beltid.effects import EFFECTS
from beltid.errors import BeltidError

#: dAICc below which an effect is 'clearly better' than the baseline.
CLEARLY_BETTER = -4.0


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
        if s["significance_sigma"] > 3:
            out["notes"].append(f"the {name.replace('_', ' ')} has a slope of {s['slope']:.3g} "
                                f"({s['significance_sigma']:.1f} sigma): a systematic model error")
    return out


def _plausible(effect_name, params) -> tuple[bool, str]:
    eff = EFFECTS[effect_name]
    notes = []
    ok = True
    for p in eff.params:
        full = "EI" if effect_name == "bending-stiffness" else f"{effect_name}.{p.name}"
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


def rank_effects(refit, baseline, base_effects: dict, candidates, n_points: int) -> dict:
    """Refit with each candidate effect added to ``base_effects`` and rank them.

    ``refit(effects) -> FitResult`` runs the same fit with another effect set; ``baseline`` is the
    FitResult of ``base_effects``. Returns {"baseline": {...}, "candidates": [...], "verdict": str}
    with candidates sorted by dAICc (best first).
    """
    def aicc(res):
        return float(res.extra.get("fit", {}).get("aicc", np.nan))

    base_aicc = aicc(baseline)
    rows = []
    for cand in candidates:
        name, given = cand if isinstance(cand, tuple) else (cand, {})
        if name in base_effects:
            continue
        try:
            res = refit({**base_effects, name: dict(given)})
        except BeltidError as exc:
            rows.append({"effect": name, "error": str(exc)})
            continue
        new = {k: p for k, p in res.parameters.items() if k not in baseline.parameters}
        plausible, note = _plausible(name, new)
        d = aicc(res) - base_aicc
        rows.append({
            "effect": name,
            "fixed": dict(given),
            "rms_residual": res.rms_residual,
            "rms_change": res.rms_residual - baseline.rms_residual,
            "delta_aicc": d,
            "success": res.success,
            "parameters": {k: p.to_dict() for k, p in new.items()},
            "plausible": plausible,
            "note": note or EFFECTS[name].signature,
            "clearly_better": bool(res.success and plausible and d < CLEARLY_BETTER),
        })
    rows.sort(key=lambda r: (r.get("delta_aicc", np.inf) if np.isfinite(r.get("delta_aicc", np.inf))
                             else np.inf))
    best = next((r for r in rows if r.get("clearly_better")), None)
    if best is None:
        verdict = ("no candidate effect is clearly better than the baseline (dAICc < "
                   f"{CLEARLY_BETTER:g} with plausible values): the model is adequate for these data")
    else:
        verdict = (f"'{best['effect']}' is clearly better (dAICc {best['delta_aicc']:.1f}, RMS "
                   f"{baseline.rms_residual:.4g} -> {best['rms_residual']:.4g}; enable it with "
                   f"--effect {best['effect']}"
                   + (f" (with [effects] {best['effect']} = {best['fixed']})" if best["fixed"] else "")
                   + ")")
    return {"baseline": {"effects": list(base_effects), "rms_residual": baseline.rms_residual,
                         "aicc": base_aicc, "n_points": n_points},
            "candidates": rows, "verdict": verdict}


def candidates_for(model: str, exclude=()) -> list:
    """Candidate (effect, fixed values) pairs of the registry that apply to ``model``; an effect
    with an exclusive parameter group is tried once per member (e.g. tension-offset as dF_N and,
    with dF_N = 0, as scale)."""
    out = []
    for n, e in EFFECTS.items():
        if model not in e.models or n in exclude:
            continue
        out.append((n, {}))
        for q in e.exclusive[1:]:
            out.append((n, {p: (0.0 if p.startswith("d") else 1.0) for p in e.exclusive if p != q}))
    return out
