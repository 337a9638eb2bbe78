"""One result type for every fit (scipy.optimize.OptimizeResult in spirit).

A :class:`FitResult` is what every ``identify`` function returns and what the table/JSON/CSV writers
(:mod:`beltid.report`) and the HDF5 store (:mod:`beltid.store`) take. It holds parameters with 1-sigma
uncertainties and units, the residual tables (measured, model, residual at the same points), optional
per-group results, arrays worth plotting again, and success/message like an ``OptimizeResult``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from beltid import units


@dataclass
class Parameter:
    """A fitted value with its 1-sigma standard uncertainty.

    ``value``/``std`` are in ``unit``; per-rib parameters (EA, cA, EI) also carry their whole-belt
    value, converted by :mod:`beltid.units` (the one place that knows the number of ribs).
    """

    name: str
    value: float
    std: float
    unit: str
    per_rib: bool = False
    whole_belt: float | None = None
    whole_belt_std: float | None = None

    @classmethod
    def make(cls, name, value, std, ribs=None, whole_belt=False, unit=None):
        """Build a parameter; for EA/cA/EI pass ``ribs`` and whether ``value`` is whole-belt.

        The stored ``value``/``std`` of a per-rib parameter are always per rib.
        """
        value, std = float(value), float(std)
        if units.is_per_rib(name):
            if ribs is None:
                raise ValueError(f"parameter {name} is per rib: give the number of ribs")
            if whole_belt:
                wb, wbs = value, std
                value, std = units.to_per_rib(value, ribs), units.to_per_rib(std, ribs)
            else:
                wb, wbs = units.to_whole_belt(value, ribs), units.to_whole_belt(std, ribs)
            return cls(name, value, std, units.unit_of(name), True, float(wb), float(wbs))
        return cls(name, value, std, unit if unit is not None else units.unit_of(name))

    def to_dict(self) -> dict:
        """JSON form; an undetermined uncertainty (nan) becomes null."""
        d = {"value": _num(self.value), "std": _num(self.std), "unit": self.unit}
        if self.per_rib:
            d["per_rib"] = True
            d["whole_belt"] = _num(self.whole_belt)
            d["whole_belt_std"] = _num(self.whole_belt_std)
        return d


@dataclass
class Table:
    """Measured and model values at the same points, keyed by columns such as tension_N and mode.

    ``keys`` maps key-column name -> array; ``measured`` and ``model`` are arrays of the same length
    in ``unit``. The residual is measured minus model.
    """

    name: str
    keys: dict
    measured: np.ndarray
    model: np.ndarray
    unit: str
    quantity: str = "value"

    def __post_init__(self):
        self.measured = np.asarray(self.measured, dtype=float)
        self.model = np.asarray(self.model, dtype=float)
        self.keys = {k: np.asarray(v) for k, v in self.keys.items()}
        n = len(self.measured)
        if len(self.model) != n or any(len(v) != n for v in self.keys.values()):
            raise ValueError(f"table {self.name}: keys, measured and model must have the same length")

    @property
    def residual(self) -> np.ndarray:
        return self.measured - self.model

    @property
    def rms(self) -> float:
        r = self.residual
        return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")

    def records(self) -> list[dict]:
        out = []
        for i in range(len(self.measured)):
            rec = {k: _py(v[i]) for k, v in self.keys.items()}
            rec.update(measured=_num(self.measured[i]), model=_num(self.model[i]),
                       residual=_num(self.residual[i]))
            out.append(rec)
        return out


def _num(x):
    """float, or None where not finite (strict JSON has no NaN)."""
    return float(x) if x is not None and np.isfinite(x) else None


#: Units a column name ends in (docs/data.md, 'General rules').
_SUFFIX_UNITS = ("Hz", "N", "m", "s", "kg")


def _py(x):
    """numpy scalar -> plain Python scalar (for JSON)."""
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


@dataclass
class FitResult:
    """The outcome of one identification (see module docstring).

    ``parameters`` name -> :class:`Parameter` (docs/data.md names: EA, cA, EI, alpha, beta,
    ``<effect>.<parameter>``); ``tables`` name -> :class:`Table`; ``groups`` a list of
    ``{"name"/"specimen"/...: ..., "parameters": {name: Parameter}}``; ``series`` name -> dict of
    arrays (with optional ``"_units"`` dict); ``extra`` command-specific JSON fields.
    """

    command: str
    model: str
    effects: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)
    groups: list = field(default_factory=list)
    series: dict = field(default_factory=dict)
    success: bool = True
    message: str = ""
    warnings: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    input_files: list = field(default_factory=list)
    config_text: str = ""
    run_id: str | None = None
    #: in-memory objects for plots and callers (e.g. spectra); never serialised or stored
    artifacts: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def main_table(self) -> Table | None:
        return next(iter(self.tables.values()), None)

    @property
    def rms_residual(self) -> float:
        t = self.main_table
        return t.rms if t is not None else float("nan")

    @property
    def n_points(self) -> int:
        t = self.main_table
        return len(t.measured) if t is not None else 0

    def to_frame(self, what: str | None = None):
        """A :class:`pandas.DataFrame` of one part of the result. ``what``:

        - ``"parameters"``: name, value, std, unit, per_rib, whole_belt, whole_belt_std;
        - ``"residuals"``: the main table's keys, measured, model, residual; or a table's name;
        - ``"modes"`` (``simulate("modes")``): index, frequency_Hz, damping_ratio, kind;
        - ``"frf"`` (``frf``, ``simulate("frf")``): the FRF table of docs/data.md §3,
          frequency_Hz, re, im (m/N), tension_N, sensor[, coherence];
        - ``"frequencies"`` (``frequencies``): one row per (tension, sensor, mode);
        - ``"groups"`` (per specimen, tension, mode: ``circle_fit``): the group's keys and each
          parameter's value, ``<name>_std`` (and ``<name>_unit``);
        - ``"static"`` (``simulate("static")``): quantity, value.

        Default (None): the parameters of a fit, else the data product of the command
        (frequencies, modes, FRF, circle-fit groups, static quantities), else the residuals."""
        import pandas as pd

        frames = self._frames()
        if what is None:
            what = "parameters" if self.parameters else next(
                (w for w in ("frequencies", "modes", "frf", "groups", "static") if w in frames),
                "residuals")
        if what == "parameters":
            rows = [{"name": k, **p.to_dict()} for k, p in self.parameters.items()]
            return pd.DataFrame(rows, columns=None if rows else ["name", "value", "std", "unit"])
        if what in frames and what not in self.tables:
            return pd.DataFrame(frames[what]())
        t = self.main_table if what == "residuals" else self.tables.get(what)
        if t is None:
            known = ["parameters", *(["residuals"] if self.tables else []), *self.tables, *frames]
            raise KeyError(f"no table {what!r}; this result has: {', '.join(known)}")
        return pd.DataFrame(t.records())

    def _frames(self) -> dict:
        """name -> a function giving the rows of each data product this result holds."""
        out = {}
        ex = self.extra if isinstance(self.extra, dict) else {}
        if isinstance(ex.get("frequencies"), list):
            out["frequencies"] = lambda: [dict(r) for r in ex["frequencies"]]
        if isinstance(ex.get("modes"), list):
            out["modes"] = lambda: [{k: m.get(k) for k in ("index", "frequency_Hz",
                                                          "damping_ratio", "kind")}
                                    for m in ex["modes"]]
        if any(k.startswith("frf_") for k in self.series):
            out["frf"] = self._frf_rows
        if self.groups:
            out["groups"] = self._group_rows
        if isinstance(ex.get("static"), dict):
            out["static"] = lambda: [{"quantity": k, "value": v} for k, v in ex["static"].items()]
        return out

    def _frf_rows(self) -> list:
        tension = {}
        for fr in (self.extra.get("frfs", []) if isinstance(self.extra, dict) else []):
            if isinstance(fr, dict):
                tension[str(fr.get("sensor"))] = fr.get("tension_N")
        for fr in self.artifacts.get("frfs", []) or []:
            tension.setdefault(str(getattr(fr, "sensor", None) or "response"),
                               getattr(fr, "tension_N", None))
        rows = []
        for key, ser in self.series.items():
            if not key.startswith("frf_"):
                continue
            sensor = key[len("frf_"):]
            f = np.asarray(ser["frequency_Hz"], float)
            H = np.asarray(ser["H"], complex)
            coh = ser.get("coherence")
            for i in range(len(f)):
                row = {"frequency_Hz": float(f[i]), "re": float(H[i].real),
                       "im": float(H[i].imag), "tension_N": tension.get(sensor), "sensor": sensor}
                if coh is not None:
                    row["coherence"] = float(np.asarray(coh)[i])
                rows.append(row)
        return rows

    def _group_rows(self) -> list:
        rows = []
        for g in self.groups:
            row = {k: _py(v) for k, v in g.items() if k != "parameters"}
            for n, p in (g.get("parameters") or {}).items():
                if isinstance(p, Parameter):
                    # a column name carries its unit (docs/data.md): frequency -> frequency_Hz
                    col = f"{n}_{p.unit}" if p.unit in _SUFFIX_UNITS and not n.endswith(
                        "_" + p.unit) else n
                    row[col], row[f"{col}_std"] = p.value, p.std
                    if p.unit and p.unit != "1" and col == n:
                        row[f"{n}_unit"] = p.unit
                else:
                    row[n] = p
            rows.append(row)
        return rows

    def to_dict(self) -> dict:
        """The JSON object of docs/data.md ('Results on standard output')."""
        t = self.main_table
        d = {
            "command": self.command,
            "model": {"name": self.model, "effects": list(self.effects)},
            "parameters": {k: p.to_dict() for k, p in self.parameters.items()},
            "rms_residual": {"value": _num(self.rms_residual), "unit": t.unit if t else ""},
            "n_points": self.n_points,
            "residuals": t.records() if t is not None else [],
            "groups": [_group_dict(g) for g in self.groups],
            "success": self.success,
            "message": self.message,
        }
        if len(self.tables) > 1:
            d["tables"] = {name: {"unit": tb.unit, "rms": tb.rms, "residuals": tb.records()}
                           for name, tb in self.tables.items()}
        if self.warnings:
            d["warnings"] = list(self.warnings)
        d.update(self.extra)
        if self.run_id is not None:
            d["run_id"] = self.run_id
        return d


def _group_dict(g: dict) -> dict:
    out = {}
    for k, v in g.items():
        if k == "parameters":
            out[k] = {n: (p.to_dict() if isinstance(p, Parameter) else p) for n, p in v.items()}
        else:
            out[k] = _py(v)
    return out


def json_default(o):
    """``default=`` hook of json.dumps for numpy values, arrays and :class:`Parameter`."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Parameter):
        return o.to_dict()
    if isinstance(o, bytes):
        return o.decode()
    return str(o)
