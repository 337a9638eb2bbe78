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


#: Shown in place of the uncertainty of a parameter that was held fixed, not fitted.
FIXED = "fixed"
#: Shown in place of an uncertainty that the data do not determine (e.g. a per-specimen value
#: solved exactly from a modal table row, which carries no uncertainty).
UNDETERMINED = "—"


def _is_fixed(name, p: Parameter, fixed_names) -> bool:
    """Held fixed: named in the result's ``extra['fixed']``, or a zero uncertainty (what the fits
    give a value they did not fit)."""
    return name in fixed_names or (p.std == 0.0 and np.isfinite(p.value))


def _std_text(std, fixed: bool) -> str:
    if fixed:
        return FIXED
    if std is None or not np.isfinite(std):
        return UNDETERMINED
    return _fmt(std, 2)


def _param_lines(params: dict, indent="  ", fixed_names=()) -> list[str]:
    """One line per parameter: value ± std unit (relative %) [whole belt]; a fixed parameter says
    ``fixed`` and an undetermined uncertainty ``—`` instead of ``± 0`` / ``± nan``."""
    lines = []
    width = max((len(n) for n in params), default=4)
    for name, p in params.items():
        if not isinstance(p, Parameter):
            continue
        fixed = _is_fixed(name, p, fixed_names)
        known = not fixed and p.std is not None and np.isfinite(p.std)
        rel = abs(p.std / p.value) * 100 if known and p.value not in (0, 0.0) else float("nan")
        std = _std_text(p.std, fixed)
        pm = "±" if known else " "
        s = f"{indent}{name:<{width}}  {_fmt(p.value, 5):>11} {pm} {std:<9} {p.unit:<10}"
        s += f" ({_fmt(rel, 2)} %)" if np.isfinite(rel) else ""
        if p.per_rib:
            s += f"   whole belt {_fmt(p.whole_belt, 5)}"
            s += (f" ± {_fmt(p.whole_belt_std, 2)}" if known else f"   {std}")
        lines.append(s.rstrip())
    return lines


def to_table(result: FitResult, max_rows: int = 40) -> str:
    """A readable summary: model, parameters with uncertainty, groups, residual table, warnings."""
    out = [f"{result.command}: model '{result.model}'"
           + (f" + effects {', '.join(result.effects)}" if result.effects else "")
           + ("" if result.success else "   ** NOT CONVERGED **")]
    if result.message:
        out.append(f"  {result.message}")
    fixed_names = set((result.extra or {}).get("fixed", {}) or {})
    undetermined = False
    if result.parameters:
        out.append("parameters (1-sigma):")
        out += _param_lines(result.parameters, fixed_names=fixed_names)
    for g in result.groups:
        out.append(f"group {group_label(g)}:")
        extra = {k: v for k, v in g.items() if k not in ("parameters", "name", "specimen", "label")}
        if extra:
            out.append("  " + ", ".join(f"{k}={_fmt(v) if not isinstance(v, str) else v}"
                                        for k, v in extra.items()))
        out += _param_lines(g.get("parameters", {}), "    ")
    for params in [result.parameters] + [g.get("parameters", {}) for g in result.groups]:
        undetermined |= any(isinstance(p, Parameter) and not _is_fixed(n, p, fixed_names)
                            and (p.std is None or not np.isfinite(p.std))
                            for n, p in params.items())
    if undetermined:
        out.append(f"  ({UNDETERMINED}: uncertainty not determined by the data, e.g. a value "
                   "solved exactly from one row without uncertainty)")
    for name, t in result.tables.items():
        out.append(f"residuals '{name}' (measured - model, {t.unit}): rms {_fmt(t.rms)} over "
                   f"{len(t.measured)} points")
        keys = list(t.keys)
        hdr = keys + ["measured", "model", "residual"]
        rows = []
        for i in range(min(len(t.measured), max_rows)):
            rows.append([(str(t.keys[k][i]) or "-")   # an empty key (no sensor name) prints '-'
                         if not isinstance(t.keys[k][i], (float, np.floating))
                         else _fmt(t.keys[k][i]) for k in keys]
                        + [_fmt(t.measured[i], 5), _fmt(t.model[i], 5), _fmt(t.residual[i], 3)])
        widths = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h)
                  for j, h in enumerate(hdr)]
        out.append("  " + "  ".join(h.rjust(w) for h, w in zip(hdr, widths)))
        for r in rows:
            out.append("  " + "  ".join(c.rjust(w) for c, w in zip(r, widths)))
        if len(t.measured) > max_rows:
            out.append(f"  ... {len(t.measured) - max_rows} more rows (use --format json)")
    if (result.extra or {}).get("diagnosis"):
        from beltid.report.diagnosis import diagnosis_table

        out.append(diagnosis_table(result.extra["diagnosis"]).rstrip("\n"))
    if (result.extra or {}).get("discovery"):
        from beltid.report.discovery import discovery_table

        out.append(discovery_table(result.extra["discovery"]).rstrip("\n"))
    if result.run_id:
        out.append(f"stored as run {result.run_id}")
    return "\n".join(out) + "\n"


def render(result: FitResult, fmt: str) -> str:
    if fmt == "json":
        return to_json(result) + "\n"
    if fmt == "csv":
        return to_csv(result)
    return to_table(result)
