"""The HDF5 result store (docs/data.md 'HDF5 result store').

Crash safety by copy-on-write: under an exclusive file lock (``<store>.lock``, filelock) the store
is copied to a temporary file beside it, the new run is written into the copy, the copy is flushed
and fsync'ed, and ``os.replace`` swaps it in atomically. A writer killed at any moment leaves either
the old file or the new one, never a half-written store; a reader never sees a partial run. The
cost is one copy of the store per run, which is small for the campaign-sized stores this is for.
HDF5's own single-writer-multiple-reader mode does not protect against a killed writer, hence this.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np
from filelock import FileLock, Timeout

from beltid import __version__
from beltid.errors import StoreError
from beltid.result import FitResult, json_default

SCHEMA = "beltid-store"
SCHEMA_VERSION = 1
LOCK_TIMEOUT_S = 120.0


def utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _lock(path: Path) -> FileLock:
    return FileLock(str(path) + ".lock", timeout=LOCK_TIMEOUT_S)


def _check_schema(f: h5py.File, path):
    if f.attrs.get("schema") != SCHEMA:
        raise StoreError(f"'{path}' is not a beltid result store (no schema='{SCHEMA}' attribute)")
    v = int(f.attrs.get("schema_version", 0))
    if v > SCHEMA_VERSION:
        raise StoreError(f"'{path}' has schema_version {v}, newer than this beltid "
                         f"({SCHEMA_VERSION}); upgrade beltid")


def _new_run_id(existing) -> str:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return f"{stamp}-{len(existing) + 1:04d}"


def _write_columns(group: h5py.Group, columns: dict, units: dict | None = None):
    for name, values in columns.items():
        arr = np.asarray(values)
        if arr.dtype.kind in "OUS":
            arr = np.asarray([str(x) for x in arr], dtype=h5py.string_dtype())
        ds = group.create_dataset(name, data=arr)
        u = (units or {}).get(name) or _unit_from_name(name)
        if u:
            ds.attrs["unit"] = u


def _unit_from_name(name: str) -> str:
    suffixes = {"_Hz": "Hz", "_N": "N", "_m": "m", "_s": "s", "_kg": "kg", "_m_s": "m/s",
                "_m_s2": "m/s^2"}
    for suf in sorted(suffixes, key=len, reverse=True):
        if name.endswith(suf):
            return suffixes[suf]
    if name in ("mode", "damping_ratio", "loss_factor", "coherence"):
        return "1"
    return ""


def write_run(path, result: FitResult, *, argv=(), started_utc=None, config_text="",
              input_files=(), measured_extra=None) -> str:
    """Append ``result`` as a new run to the store at ``path`` (created if absent); return run_id.

    Atomic and locked (see module docstring). ``measured_extra`` maps table name -> columns of
    input data to keep under ``measured/`` besides the result's own tables.
    """
    path = Path(path)
    if path.exists() and path.is_dir():
        raise StoreError(f"store '{path}' is a directory")
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with _lock(path):
            # temporary copies left by a writer that was killed: garbage, never a store
            for stale in path.parent.glob(f".{path.name}.*.tmp"):
                stale.unlink(missing_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            try:
                if path.exists():
                    shutil.copyfile(path, tmp)
                    mode = "r+"
                else:
                    mode = "w"
                try:
                    f = h5py.File(tmp, mode)
                except OSError as exc:
                    raise StoreError(f"'{path}' is not a readable HDF5 file: {exc}") from exc
                with f:
                    if mode == "w":
                        f.attrs["schema"] = SCHEMA
                        f.attrs["schema_version"] = SCHEMA_VERSION
                        f.attrs["created_utc"] = utc_now()
                    else:
                        _check_schema(f, path)
                    runs = f.require_group("runs")
                    run_id = _new_run_id(list(runs.keys()))
                    _fill_run(runs.create_group(run_id), result, argv, started_utc, config_text,
                              input_files, measured_extra or {})
                    f.flush()
                with open(tmp, "rb+") as fh:
                    os.fsync(fh.fileno())
                os.replace(tmp, path)
                tmp = None
            finally:
                if tmp is not None and os.path.exists(tmp):
                    os.unlink(tmp)
    except Timeout as exc:
        raise StoreError(f"store '{path}' is locked by another process for more than "
                         f"{LOCK_TIMEOUT_S:g} s ({path}.lock)") from exc
    return run_id


def _fill_run(g: h5py.Group, r: FitResult, argv, started, config_text, input_files, extra):
    g.attrs["command"] = r.command
    g.attrs["argv"] = json.dumps(list(argv))
    g.attrs["beltid_version"] = __version__
    g.attrs["started_utc"] = started or utc_now()
    g.attrs["finished_utc"] = utc_now()
    g.attrs["model"] = r.model
    g.attrs["effects"] = json.dumps(list(r.effects))
    g.attrs["config"] = config_text or r.config_text or ""
    g.attrs["input_files"] = json.dumps(list(input_files or r.input_files))
    g.attrs["success"] = bool(r.success)
    g.attrs["message"] = r.message or ""
    g.attrs["warnings"] = json.dumps(list(r.warnings))
    g.attrs["rms_residual"] = r.rms_residual
    main = r.main_table
    g.attrs["rms_unit"] = main.unit if main is not None else ""
    g.attrs["result_json"] = json.dumps(r.to_dict(), default=json_default)
    g.attrs["tables"] = json.dumps(list(r.tables))      # table order (the first is the main one)
    pg = g.create_group("parameters")
    for name, p in r.parameters.items():
        ds = pg.create_dataset(name, data=float(p.value))
        ds.attrs["unit"] = p.unit
        ds.attrs["std"] = float(p.std)
        ds.attrs["per_rib"] = bool(p.per_rib)
        if p.per_rib:
            ds.attrs["whole_belt"] = float(p.whole_belt)
            ds.attrs["whole_belt_std"] = float(p.whole_belt_std)
    mg, modg, rg = g.create_group("measured"), g.create_group("model"), g.create_group("residuals")
    for name, t in r.tables.items():
        unit_map = {t.quantity: t.unit}
        _write_columns(mg.create_group(name), {**t.keys, t.quantity: t.measured}, unit_map)
        _write_columns(modg.create_group(name), {**t.keys, t.quantity: t.model}, unit_map)
        rt = rg.create_group(name)
        _write_columns(rt, {**t.keys, t.quantity: t.residual}, unit_map)
        rt.attrs["rms"] = t.rms
        rt.attrs["unit"] = t.unit
        # HDF5 lists datasets alphabetically: keep which column is the quantity and the key order
        rt.attrs["quantity"] = t.quantity
        rt.attrs["keys"] = json.dumps(list(t.keys))
    for name, cols in extra.items():
        if name not in mg:
            _write_columns(mg.create_group(name), cols)
    sg = g.create_group("series")
    for name, cols in r.series.items():
        units = cols.get("_units", {})
        sub = sg.create_group(name)
        for k, v in cols.items():
            if k.startswith("_"):
                continue
            arr = np.asarray(v)
            if np.iscomplexobj(arr):
                _write_columns(sub, {k + "_re": arr.real, k + "_im": arr.imag},
                               {k + "_re": units.get(k, ""), k + "_im": units.get(k, "")})
            else:
                _write_columns(sub, {k: arr}, units)


def _open_read(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise StoreError(f"store '{path}' does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise StoreError(f"'{path}' is not a readable HDF5 file: {exc}") from exc
    _check_schema(f, path)
    return f


def list_runs(path) -> list[dict]:
    """Summaries of every run, oldest first: run_id, command, model, effects, rms, parameters."""
    with _open_read(path) as f:
        runs = f.get("runs")
        if runs is None:
            return []
        out = []
        for rid in sorted(runs.keys()):
            g = runs[rid]
            params = {k: {"value": float(ds[()]), "std": float(ds.attrs.get("std", np.nan)),
                          "unit": str(ds.attrs.get("unit", ""))}
                      for k, ds in g["parameters"].items()}
            out.append({
                "run_id": rid,
                "command": str(g.attrs.get("command", "")),
                "model": str(g.attrs.get("model", "")),
                "effects": json.loads(g.attrs.get("effects", "[]")),
                "rms_residual": float(g.attrs.get("rms_residual", np.nan)),
                "rms_unit": str(g.attrs.get("rms_unit", "")),
                "success": bool(g.attrs.get("success", True)),
                "started_utc": str(g.attrs.get("started_utc", "")),
                "parameters": params,
            })
        return out


def read_run(path, run_id: str) -> dict:
    """Everything stored for one run: attrs, parameters, tables (measured/model/residuals), series.

    ``run_id`` may be a full id, a unique prefix, or ``-1``/``last`` for the latest run.
    """
    with _open_read(path) as f:
        runs = f.get("runs")
        ids = sorted(runs.keys()) if runs is not None else []
        if not ids:
            raise StoreError(f"store '{path}' holds no runs")
        if run_id in ("last", "-1"):
            rid = ids[-1]
        else:
            matches = [r for r in ids if r == run_id] or [r for r in ids if r.startswith(run_id)]
            if len(matches) != 1:
                raise StoreError(f"run '{run_id}' {'is ambiguous' if matches else 'not found'} "
                                 f"in '{path}' (runs: {', '.join(ids[-5:])}{' ...' if len(ids) > 5 else ''})")
            rid = matches[0]
        g = runs[rid]
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
        for k in ("argv", "effects", "input_files", "warnings", "result_json", "tables"):
            if k in attrs:
                attrs[k] = json.loads(attrs[k])

        def cols(grp):
            return {k: (ds.asstr()[()] if ds.dtype.kind == "O" else ds[()]) for k, ds in grp.items()
                    if isinstance(ds, h5py.Dataset)}

        return {
            "run_id": rid,
            "attrs": attrs,
            "parameters": {k: {"value": float(ds[()]), **{a: (v.item() if isinstance(v, np.generic) else v)
                                                        for a, v in ds.attrs.items()}}
                           for k, ds in g["parameters"].items()},
            "measured": {k: cols(v) for k, v in g["measured"].items()},
            "model": {k: cols(v) for k, v in g["model"].items()},
            "residuals": {k: {**cols(v), "_rms": float(v.attrs.get("rms", np.nan)),
                              "_unit": str(v.attrs.get("unit", "")),
                              "_quantity": str(v.attrs.get("quantity", "")),
                              "_keys": json.loads(v.attrs.get("keys", "null"))}
                          for k, v in g["residuals"].items()},
            "series": {k: cols(v) for k, v in g["series"].items()},
        }
