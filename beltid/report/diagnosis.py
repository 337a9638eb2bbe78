"""The diagnosis (beltid/identify/diagnose.py) as text: verdict, noise, the ranking as a table,
the remaining residual patterns. Used by ``beltid diagnose --format table`` and by the table
output of every fitting command run with ``--diagnose``."""

from __future__ import annotations

import math


def _g(x, d=4):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "-"
    return f"{x:.{d}g}" if isinstance(x, (int, float)) else str(x)


def _params(ps: dict) -> str:
    out = []
    for k, p in ps.items():
        v, s = p.get("value"), p.get("std")
        out.append(f"{k}={_g(v)}" + (f"±{_g(s, 2)}" if s else ""))
    return ", ".join(out)


def diagnosis_table(d: dict) -> str:
    b = d.get("baseline", {})
    nz = d.get("noise", {})
    test = b.get("test", {}) or {}
    out = [f"diagnosis: {d.get('verdict')}",
           f"  {d.get('summary', '')}",
           f"  noise: {nz.get('method')} ({nz.get('source')}), 1-sigma rms {_g(nz.get('sigma_rms'))}",
           f"  baseline: effects {', '.join(b.get('effects', [])) or '-'}, RMS "
           f"{_g(b.get('rms_residual'))} over {b.get('n_points')} points, "
           f"{test.get('test') or 'no test'} p = {_g(test.get('p_value'), 2)}"]
    if b.get("at_bound"):
        out.append(f"  baseline parameters on a bound: {', '.join(b['at_bound'])} (the refits "
                   "also started inside the bounds)")
    rows = [["rank", "candidate", "fits", "rms", "dAICc", "weight", "p(noise)", "plausible",
             "verdict", "parameters / to enable it"]]
    for k, c in enumerate(d.get("candidates", []), 1):
        word = ("explains" if c.get("explains") else "partial" if c.get("clearly_better")
                else "error" if "error" in c else "-")
        if c.get("effect") in (d.get("ambiguous") or []) and c.get("explains"):
            word = "tied"
        rows.append([str(k), c.get("effect", ""), c.get("form") or "-", _g(c.get("rms_residual")),
                     _g(c.get("delta_aicc"), 3), _g(c.get("akaike_weight"), 2),
                     _g(c.get("p_value"), 2), "yes" if c.get("plausible") else "no", word,
                     _params(c.get("parameters", {})) + "   " + (c.get("setting") or "")])
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]) - 1)]
    out.append("candidates (best first):")
    for r in rows:
        out.append("  " + "  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1])
    for p in d.get("patterns", []):
        out.append(f"  pattern: {p['what']} ({_g(p['significance_sigma'], 2)} sigma); made by "
                   + (", ".join(p["effects_in_catalogue"]) + "; " if p["effects_in_catalogue"] else "")
                   + p["kinds_of_effect"])
    for s in d.get("skipped", []):
        out.append(f"  skipped {s['effect']}: {s['reason']}")
    sr = d.get("search") or {}
    if sr:
        out.append(f"  searched: {sr.get('singles', 0)} single candidates, {sr.get('pairs', 0)} "
                   f"pairs, {sr.get('triples', 0)} triples (at most "
                   f"{(sr.get('budget') or {}).get('triples')} triples)")
    ma = d.get("model_average")
    if ma and ma.get("parameters"):
        out.append(f"model-averaged parameters (over {ma.get('over')}; Akaike weights; the std "
                   "includes the spread between the models):")
        for k, p in ma["parameters"].items():
            out.append(f"  {k} = {_g(p['value'], 6)} ± {_g(p['std'], 2)} {p.get('unit') or ''}"
                       + (f"   (in {', '.join(p['in'])})" if d.get("ambiguous") else ""))
    nm = d.get("next_measurement")
    if nm and nm.get("suggestions"):
        out.append(f"next measurement (separates {', '.join(nm['explanations'])}; searched "
                   f"{nm['grid']}):")
        for s in nm["suggestions"][:3]:
            out.append(f"  {s['text']}")
    return "\n".join(out) + "\n"
