"""Text renderings of a :class:`~beltid.result.FitResult`: a human table, the JSON object
and the parameter CSV of docs/data.md ('Results on standard output')."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from beltid.result import FitResult, Parameter, json_default


def fmt_number(x, digits=4) -> str:
    """A number for a human table: ``digits`` significant digits, '-' for None, 'nan'/'inf'."""
    if x is None:
        return "-"
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return "nan" if math.isnan(x) else str(x)
    return f"{x:.{digits}g}"


_fmt = fmt_number


def to_json(result: FitResult) -> str:
    return json.dumps(_strict(result.to_dict()), indent=2, default=json_default, allow_nan=False)


def _strict(o):
    """Replace non-finite floats anywhere in a JSON tree by None (strict JSON has no NaN)."""
    if isinstance(o, dict):
        return {k: _strict(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_strict(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return float(o) if np.isfinite(o) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def to_csv(result: FitResult) -> str:
    """One row per parameter: ``name,value,std,unit,per_rib`` (per-group parameters follow,
    named ``<group>/<name>``)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["name", "value", "std", "unit", "per_rib"])
    for name, p in result.parameters.items():
        w.writerow([name, repr(p.value), repr(p.std), p.unit, str(p.per_rib).lower()])
    for g in result.groups:
        label = group_label(g)
        for name, p in g.get("parameters", {}).items():
            if isinstance(p, Parameter):
                w.writerow([f"{label}/{name}", repr(p.value), repr(p.std), p.unit,
                            str(p.per_rib).lower()])
    return buf.getvalue()


def group_label(g: dict) -> str:
    return str(next((g[k] for k in ("name", "specimen", "label") if k in g), "group"))


def _param_lines(params: dict, indent="  ") -> list[str]:
    lines = []
    width = max((len(n) for n in params), default=4)
    for name, p in params.items():
        if not isinstance(p, Parameter):
            continue
        rel = abs(p.std / p.value) * 100 if p.value not in (0, 0.0) and np.isfinite(p.std) else float("nan")
        s = f"{indent}{name:<{width}}  {_fmt(p.value, 5):>11} ± {_fmt(p.std, 2):<9} {p.unit:<10}"
        s += f" ({_fmt(rel, 2)} %)" if np.isfinite(rel) else ""
        if p.per_rib:
            s += f"   whole belt {_fmt(p.whole_belt, 5)} ± {_fmt(p.whole_belt_std, 2)}"
        lines.append(s)
    return lines


def to_table(result: FitResult, max_rows: int = 40) -> str:
    """A readable summary: model, parameters with uncertainty, groups, residual table, warnings."""
    out = [f"{result.command}: model '{result.model}'"
           + (f" + effects {', '.join(result.effects)}" if result.effects else "")
           + ("" if result.success else "   ** NOT CONVERGED **")]
    if result.message:
        out.append(f"  {result.message}")
    if result.parameters:
        out.append("parameters (1-sigma):")
        out += _param_lines(result.parameters)
    for g in result.groups:
        out.append(f"group {group_label(g)}:")
        extra = {k: v for k, v in g.items() if k not in ("parameters", "name", "specimen", "label")}
        if extra:
            out.append("  " + ", ".join(f"{k}={_fmt(v) if not isinstance(v, str) else v}"
                                        for k, v in extra.items()))
        out += _param_lines(g.get("parameters", {}), "    ")
    for name, t in result.tables.items():
        out.append(f"residuals '{name}' (measured - model, {t.unit}): rms {_fmt(t.rms)} over "
                   f"{len(t.measured)} points")
        keys = list(t.keys)
        hdr = keys + ["measured", "model", "residual"]
        rows = []
        for i in range(min(len(t.measured), max_rows)):
            rows.append([str(t.keys[k][i]) if not isinstance(t.keys[k][i], (float, np.floating))
                         else _fmt(t.keys[k][i]) for k in keys]
                        + [_fmt(t.measured[i], 5), _fmt(t.model[i], 5), _fmt(t.residual[i], 3)])
        widths = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h)
                  for j, h in enumerate(hdr)]
        out.append("  " + "  ".join(h.rjust(w) for h, w in zip(hdr, widths)))
        for r in rows:
            out.append("  " + "  ".join(c.rjust(w) for c, w in zip(r, widths)))
        if len(t.measured) > max_rows:
            out.append(f"  ... {len(t.measured) - max_rows} more rows (use --format json)")
    if result.run_id:
        out.append(f"stored as run {result.run_id}")
    return "\n".join(out) + "\n"


def render(result: FitResult, fmt: str) -> str:
    if fmt == "json":
        return to_json(result) + "\n"
    if fmt == "csv":
        return to_csv(result)
    return to_table(result)
