"""The discovery (beltid/identify/discover.py) as text: verdict, the selected terms with value,
uncertainty, physical reading and stability, the exact refit, the steps and the runner-up
subsets. Used by ``beltid discover --format table`` and by the table output of ``fit-ei
--discover``."""

from __future__ import annotations

import math


def _g(x, d=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{d}g}" if isinstance(x, (int, float)) else str(x)


def discovery_table(d: dict) -> str:
    b = d.get("baseline", {})
    nz = b.get("noise", {})
    out = [f"discovery: {d.get('verdict')}", f"  {d.get('summary', '')}",
           f"  baseline: effects {', '.join(b.get('effects', [])) or '-'}, RMS "
           f"{_g(b.get('rms_residual'))} over {b.get('n_points')} points; noise "
           f"{nz.get('method')} ({nz.get('source')})"]
    sel = d.get("selected", [])
    if sel:
        out.append("selected terms (value ± 1 sigma after the exact refit):")
        rows = [["term", "parameter", "value", "std", "unit", "stability", "first order"]]
        for s in sel:
            rows.append([s["term"], s["parameter"], _g(s["value"]), _g(s["std"], 2), s["unit"],
                         f"{100 * s['stability']:.0f} %", _g(s["first_order_value"], 3)])
        widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
        for r in rows:
            out.append("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        for s in sel:
            out.append(f"  {s['term']}: {s['reading']}")
        rf = d.get("refit") or {}
        out.append(f"  exact refit: RMS {_g(rf.get('rms_residual'))}, dAICc "
                   f"{_g(rf.get('delta_aicc'), 3)} against the baseline, p(noise) "
                   f"{_g(rf.get('p_value'), 2)}")
        for p in rf.get("patterns", []):
            out.append(f"  remaining pattern: {p['what']} ({_g(p['significance_sigma'], 2)} sigma)")
    out.append("steps:")
    for st in d.get("steps", []):
        cands = ", ".join(f"{c['term']} {100 * c['explained']:.0f} %"
                          for c in st.get("best_candidates", []))
        out.append(f"  {st['step']}. {st.get('result')}" + (f": {st['term']}" if "term" in st else "")
                   + f" (share of the residual explained, threshold {100 * st['threshold']:.0f} %: "
                   + (cands or "none") + ")")
    ru = d.get("runners_up", [])
    if ru:
        out.append("best subsets at first order (dAICc against the baseline):")
        for r in ru:
            out.append(f"  {' + '.join(r['terms'])}: dAICc {_g(r['delta_aicc_first_order'], 3)}, "
                       f"RMS {_g(r['rms_first_order_Hz'])}")
    return "\n".join(out) + "\n"
