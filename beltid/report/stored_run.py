"""A run of the HDF5 result store (as :func:`beltid.store.read_run` returns it) back as the
:class:`~beltid.result.FitResult` that was stored, and its renderings for ``beltid show``.

Parameters and residual tables are rebuilt from the stored datasets (``parameters/``,
``measured/``, ``model/``, ``residuals/``: the quantity column and the key order come from the
residual group's ``quantity``/``keys`` attributes, the table order from the run's ``tables``
attribute; stores written before those attributes existed fall back on the run's ``result_json``);
the per-group results and the command-specific fields come from ``result_json``, the JSON object
the command itself produced. So ``show --format json`` gives the command's own JSON (with the
run's provenance added), and ``show`` its own table.
"""

from __future__ import annotations

import numpy as np

from beltid.result import FitResult, Parameter, Table

#: Fields of the FitResult JSON that are rebuilt from the datasets (the rest: result_json).
_REBUILT = ("parameters", "rms_residual", "n_points", "residuals", "tables", "groups", "command",
            "model", "success", "message", "warnings", "run_id")


def _float(x) -> float:
    return float("nan") if x is None else float(x)


def _parameter(name: str, d: dict) -> Parameter:
    """A Parameter from its stored form (datasets: value + attrs; JSON: to_dict)."""
    per_rib = bool(d.get("per_rib", False))
    return Parameter(name, _float(d.get("value")), _float(d.get("std")), str(d.get("unit", "")),
                     per_rib, _float(d.get("whole_belt")) if per_rib else None,
                     _float(d.get("whole_belt_std")) if per_rib else None)


def _scalar(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _table(name: str, run: dict, legacy: dict) -> Table:
    """One residual table from the stored columns: measured/<name>, model/<name>,
    residuals/<name> share the key columns; the quantity column holds measured, model and
    residual values respectively."""
    res = run["residuals"][name]
    meas, mod = run["measured"].get(name, {}), run["model"].get(name, {})
    cols = [c for c in res if not c.startswith("_")]
    quantity = res.get("_quantity") or ""
    keys = res.get("_keys")
    if not quantity or keys is None:        # a store from before the quantity/keys attributes
        rec = (legacy.get(name) or [{}])[0]
        keys = [k for k in rec if k not in ("measured", "model", "residual")]
        rest = [c for c in cols if c not in keys]
        quantity = rest[0] if len(rest) == 1 else (quantity or (rest[-1] if rest else ""))
    keys = [k for k in keys if k in res]
    key_cols = {}
    for k in keys:
        v = np.asarray(res[k])
        if v.dtype.kind in "OSU":
            v = np.asarray([_scalar(x) for x in v], dtype=object)
        key_cols[k] = v
    return Table(name, key_cols, np.asarray(meas[quantity], float), np.asarray(mod[quantity], float),
                 res.get("_unit", ""), quantity)


def result_from_run(run: dict) -> FitResult:
    """The :class:`FitResult` of a stored run (see the module docstring)."""
    a = run["attrs"]
    rj = a.get("result_json") or {}
    order = a.get("tables") or []
    names = [n for n in order if n in run["residuals"]] + \
        [n for n in run["residuals"] if n not in order]
    if not order and rj.get("tables"):   # legacy stores: the JSON's table order
        names = [n for n in rj["tables"] if n in run["residuals"]] + \
            [n for n in names if n not in rj["tables"]]
    legacy = {n: t.get("residuals") for n, t in (rj.get("tables") or {}).items()}
    if names and names[0] not in legacy:
        legacy[names[0]] = rj.get("residuals")
    tables = {n: _table(n, run, legacy) for n in names}
    params = {k: _parameter(k, d) for k, d in run["parameters"].items()}
    porder = list((rj.get("parameters") or {}).keys())
    params = {k: params[k] for k in porder if k in params} | \
        {k: v for k, v in params.items() if k not in porder}
    groups = []
    for g in rj.get("groups") or []:
        g = dict(g)
        g["parameters"] = {k: _parameter(k, p) if isinstance(p, dict) else p
                           for k, p in (g.get("parameters") or {}).items()}
        groups.append(g)
    model = rj.get("model") or {}
    r = FitResult(command=str(a.get("command", "")), model=str(a.get("model", "")),
                  effects=list(a.get("effects") or []), parameters=params, tables=tables,
                  groups=groups, success=bool(a.get("success", True)),
                  message=str(a.get("message", "")), warnings=list(a.get("warnings") or []),
                  extra={k: v for k, v in rj.items() if k not in _REBUILT},
                  input_files=list(a.get("input_files") or []),
                  config_text=str(a.get("config", "")), run_id=run["run_id"])
    if not r.effects and isinstance(model, dict):
        r.effects = list(model.get("effects") or [])
    return r


def provenance(run: dict) -> dict:
    """Where a run came from: argv, times, version, input files (with checksums), config text."""
    a = run["attrs"]
    return {"argv": list(a.get("argv") or []), "started_utc": a.get("started_utc"),
            "finished_utc": a.get("finished_utc"), "beltid_version": a.get("beltid_version"),
            "input_files": list(a.get("input_files") or []), "config": a.get("config", ""),
            "series": {k: sorted(v) for k, v in run.get("series", {}).items()}}


def show_json(run: dict) -> dict:
    """The command's JSON object of the stored run (parameters and residual rows rebuilt from the
    datasets) with ``run_id`` and ``provenance``."""
    d = result_from_run(run).to_dict()
    d["provenance"] = provenance(run)
    return d


def header_lines(run: dict) -> list[str]:
    a = run["attrs"]
    out = [f"run {run['run_id']}: {a.get('command')}  model {a.get('model')}  effects "
           f"{', '.join(a.get('effects') or []) or '-'}",
           f"  started {a.get('started_utc')}  finished {a.get('finished_utc')}  "
           f"beltid {a.get('beltid_version')}",
           f"  argv: {' '.join(a.get('argv') or [])}"]
    for f in a.get("input_files") or []:
        if isinstance(f, dict):
            sha = f.get("sha256")
            out.append(f"  input {f.get('path')}"
                       + (f"  sha256 {str(sha)[:16]}..." if sha else "")
                       + (f"  rows {f.get('rows')}" if f.get("rows") is not None else ""))
    return out


def show_table(run: dict) -> str:
    """Provenance lines, then the command's own summary table of the stored result (parameters,
    groups, residual tables: :func:`beltid.report.writers.to_table`), then the stored series."""
    from beltid.report.writers import to_table

    out = header_lines(run)
    text = to_table(result_from_run(run))
    series = run.get("series") or {}
    tail = ["series: " + ", ".join(series)] if series else []
    return "\n".join(out) + "\n" + text + ("\n".join(tail) + "\n" if tail else "")


__all__ = ["result_from_run", "show_json", "show_table", "provenance", "header_lines"]


def residual_points(a: dict, b: dict) -> dict:
    """The main residual tables of two stored runs at their common points (matched by the key
    columns), for ``beltid compare``: ``{"table", "quantity", "unit", "points": {<key columns>,
    "measured", "residual_a", "residual_b"}}``. The quantity column is the one the store records
    for the table (:func:`result_from_run`), not guessed from the column types."""
    from beltid.errors import InputError

    ca, cb = (str(r["attrs"].get("command", "")) for r in (a, b))
    if ca != cb:
        raise InputError(f"runs {a['run_id']} ({ca}) and {b['run_id']} ({cb}) are runs of "
                         "different commands, whose residuals are not at the same points; "
                         "compare two runs of one command (`beltid history` lists them)")
    ta, tb = result_from_run(a).main_table, result_from_run(b).main_table
    if ta is not None and tb is not None and ta.name == tb.name and list(ta.keys) != list(tb.keys):
        raise InputError(f"runs {a['run_id']} and {b['run_id']} have residual tables "
                         f"'{ta.name}' keyed by different columns ({', '.join(ta.keys)} against "
                         f"{', '.join(tb.keys)}): their points cannot be matched")
    if ta is None or tb is None or ta.name != tb.name:
        raise InputError(f"runs {a['run_id']} and {b['run_id']} have different residual tables "
                         f"('{getattr(ta, 'name', None)}', '{getattr(tb, 'name', None)}')")
    keys = list(ta.keys)

    def lab(t, i):
        return tuple(str(t.keys[k][i]) for k in keys)

    ib = {lab(tb, i): i for i in range(len(tb.measured))}
    rb = tb.residual
    common = [(i, ib[lab(ta, i)]) for i in range(len(ta.measured)) if lab(ta, i) in ib]
    out = {k: [_scalar(ta.keys[k][i]) for i, _ in common] for k in keys}
    out.update(measured=[float(ta.measured[i]) for i, _ in common],
               residual_a=[float(ta.residual[i]) for i, _ in common],
               residual_b=[float(rb[j]) for _, j in common])
    return {"table": ta.name, "quantity": ta.quantity, "unit": ta.unit, "points": out}


def _summary(run):
    a = run["attrs"]
    return {"run_id": run["run_id"], "command": a.get("command"), "model": a.get("model"),
            "effects": list(a.get("effects", [])),
            "rms_residual": float(a.get("rms_residual", np.nan)),
            "rms_unit": a.get("rms_unit", "")}


def comparison(a: dict, b: dict) -> dict:
    """What ``beltid compare`` shows of two stored runs: ``{"runs": [summary a, summary b],
    "parameters": {name: {"a", "b"}}, "table", "quantity", "unit", "points"}`` (the points of
    :func:`residual_points`)."""
    pts = residual_points(a, b)
    names = list(dict.fromkeys(list(a["parameters"]) + list(b["parameters"])))
    params = {n: {"a": a["parameters"].get(n), "b": b["parameters"].get(n)} for n in names}
    return {"runs": [_summary(a), _summary(b)], "parameters": params, **pts}
