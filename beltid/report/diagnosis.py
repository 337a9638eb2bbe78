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
    rows = [["rank", "candidate", "setting", "rms", "dAICc", "p(noise)", "plausible", "verdict",
             "parameters"]]
    for k, c in enumerate(d.get("candidates", []), 1):
        fixed = c.get("fixed") or {}
        setting = ("; ".join(f"{e}:{v}" for e, v in fixed.items() if v) if len(c.get("effects", [])) > 1
                   else ", ".join(f"{q}={v}" for q, v in fixed.items()))
        word = ("explains" if c.get("explains") else "partial" if c.get("clearly_better")
                else "error" if "error" in c else "-")
        rows.append([str(k), c.get("effect", ""), setting or "-", _g(c.get("rms_residual")),
                     _g(c.get("delta_aicc"), 3), _g(c.get("p_value"), 2),
                     "yes" if c.get("plausible") else "no", word, _params(c.get("parameters", {}))])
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
    return "\n".join(out) + "\n"
