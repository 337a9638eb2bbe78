"""The typed config: frozen objects ``Belt``, ``Rig``, ``Simulator`` (and the effects' tables)
whose fields declare their unit and valid range, validated in one place (:func:`parse`).

Every config value comes through here, whatever brought it: the built-in defaults
(:data:`beltid.defaults.DEFAULT_CONFIG`), a ``--config`` TOML file, ``--set section.key=value``
or an API argument. A value of the wrong type or outside its range is an
:class:`~beltid.errors.InputError` naming the key, its range and unit, and what gave the value
(the file, the ``--set`` item). docs/data.md's config-key table is tested against :data:`KEYS`
(tests/io/test_settings.py).

The ranges are those of a belt on a laboratory rig, wide enough for any belt the toolkit models
(poly-V, timing, flat) and narrow enough that no value makes a model meaningless: a 1e300 kg/m
belt or a negative bending stiffness is refused here, before any work, instead of failing
inside a solver. An effect's own parameters are checked against the effect registry's bounds by
:func:`beltid.effects.values.check_given` (the effects sit a layer above this one).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Mapping

from beltid import units
from beltid.errors import InputError


@dataclass(frozen=True)
class Key:
    """One config key: its kind (``number``, ``integer``, ``bool``, ``text``, ``choice``,
    ``positions``: a table sensor name = position in m), unit, and valid range
    ``lo``..``hi`` (open at a side when ``lo_open``/``hi_open``) or ``choices``."""

    kind: str
    unit: str
    meaning: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()

    def range_text(self) -> str:
        """The valid values as docs/data.md writes them: ``[0, 10]``, ``(0, 100]``, ``true or
        false``, ``"free" or "fixed"``, ``text``."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "text":
            return "any text"
        if self.kind == "choice":
            return " or ".join(f'"{c}"' for c in self.choices)
        lo = "(" if self.lo_open else "["
        hi = ")" if self.hi_open else "]"
        txt = f"{lo}{_g(self.lo)}, {_g(self.hi)}{hi}"
        if self.kind == "integer":
            return "integer in " + txt
        if self.kind == "positions":
            return "each in " + txt
        return txt

    def want(self) -> str:
        """What a value must be, in words (the start of an error message)."""
        return {"bool": "true or false", "text": "a string", "integer": "a number (an integer)",
                "number": "a number", "choice": "a string",
                "positions": "an inline table of numbers, e.g. {mid=0.2575}"}[self.kind]

    def type_ok(self, v) -> bool:
        if self.kind == "bool":
            return isinstance(v, bool)
        if self.kind in ("text", "choice"):
            return isinstance(v, str)
        if self.kind == "integer":
            return isinstance(v, int) and not isinstance(v, bool)
        if self.kind == "number":
            return _is_number(v)
        if self.kind == "positions":
            return isinstance(v, dict) and bool(v) and all(_is_number(x) for x in v.values())
        return False

    def in_range(self, v, hi=None) -> bool:
        hi = self.hi if hi is None else hi
        if self.kind == "choice":
            return v in self.choices
        if self.kind not in ("number", "integer"):
            return True
        ok_lo = v > self.lo if self.lo_open else v >= self.lo
        ok_hi = v < hi if self.hi_open else v <= hi
        return ok_lo and ok_hi


def _g(x) -> str:
    """A bound as docs/data.md writes it (1e9, not 1e+09; the span as its key)."""
    if x == SPAN:
        return "rig.center_distance_m"
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _key(kind, unit, meaning, lo=None, hi=None, *, lo_open=False, hi_open=False, choices=()):
    return field(metadata={"key": Key(kind, unit, meaning, lo, hi, lo_open, hi_open,
                                      tuple(choices))})


@dataclass(frozen=True)
class Belt:
    """``[belt]``: per-rib EA, cA, EI (belt makers' convention, docs/data.md); mass per length
    whole-belt."""

    name: str = _key("text", "text", "label")
    ribs: int = _key("integer", "1", "number of ribs; the per-rib conversion", 1, 100)
    length_m: float = _key("number", "m", "closed-loop length (descriptive)", 0.01, 100.0)
    mass_per_length_kg_m: float = _key("number", "kg/m", "whole-belt mass per unit length rho",
                                       1e-4, 100.0)
    EA_N_per_rib: float = _key("number", "N/rib", "longitudinal stiffness", 1.0, 1e9)
    cA_Ns_per_rib: float = _key("number", "N s/rib", "Kelvin-Voigt damping", 0.0, 1e6)
    EI_Nm2_per_rib: float = _key("number", "N m^2/rib",
                                 "bending stiffness; start of EI fits (their bounds)", 0.0, 10.0)
    alpha_1_s: float = _key("number", "1/s", "Rayleigh alpha, docs/model.md (7)", 0.0, 1e4)
    beta_s: float = _key("number", "s", "Rayleigh beta, docs/model.md (7)", 0.0, 1.0)

    def whole_belt(self) -> dict:
        """Whole-belt SI material values (per rib -> whole belt by
        :func:`beltid.units.to_whole_belt`): EA (N), cA (N s), EI (N m^2), rho (kg/m), alpha
        (1/s), beta (s)."""
        r = self.ribs
        return {"EA": units.to_whole_belt(self.EA_N_per_rib, r),
                "cA": units.to_whole_belt(self.cA_Ns_per_rib, r),
                "EI": units.to_whole_belt(self.EI_Nm2_per_rib, r),
                "rho": self.mass_per_length_kg_m, "alpha": self.alpha_1_s, "beta": self.beta_s}


#: Positions on the span are checked against the span length (``rig.center_distance_m``).
SPAN = math.inf


@dataclass(frozen=True)
class Rig:
    """``[rig]``: the two-pulley rig. Positions along the span: the excitation from the left
    tangent point, the sensors from the right end (docs/data.md)."""

    pulley_radius_m: float = _key("number", "m", "radius R of both pulleys", 1e-3, 1.0)
    center_distance_m: float = _key("number", "m", "centre distance C = span length L_sp",
                                    0.01, 10.0)
    friction: float = _key("number", "1", "belt-pulley friction coefficient mu", 0.0, 10.0)
    transducer_mass_kg: float = _key("number", "kg", "mass at the excitation point", 0.0, 10.0)
    excitation_position_m: float = _key("number", "m", "shaker position from the left tangent "
                                        "point", 0.0, SPAN)
    sensor_positions_m: Mapping = _key("positions", "m", "FRF sensors from the right end",
                                       0.0, SPAN, lo_open=True, hi_open=True)
    span_sensor_positions_m: Mapping = _key("positions", "m", "free-response sensors from the "
                                            "right end", 0.0, SPAN, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class Simulator:
    """``[simulator]``: the ANCF models' numerical settings."""

    elements: int = _key("integer", "1", "belt elements of the ANCF models", 4, 2000)
    graded: bool = _key("bool", "bool", "graded drive mesh")
    pulleys: str = _key("choice", "text", "pulley joints", choices=("free", "fixed"))
    pulley_inertia_kg_m2: float = _key("number", "kg m^2", "pulley inertia when free", 1e-9, 100.0)
    friction: str = _key("choice", "text", "friction law",
                         choices=("penalty-stick", "regularised", "lcp", "none"))
    mode_pairs: str = _key("choice", "text", "frequency of a top/bottom mode pair",
                           choices=("weighted", "dominant"))
    slider_mass_kg: float = _key("number", "kg", "tensioner slider mass", 1e-3, 1e4)
    penetration_ratio: float = _key("number", "1", "penalty rule: penetration / pulley radius",
                                    1e-8, 0.1)
    gravity: bool = _key("bool", "bool", "gravity on belt and masses")
    rho_inf: float = _key("number", "1", "generalised-alpha spectral radius at infinity",
                          0.0, 1.0)


SECTIONS = {"belt": Belt, "rig": Rig, "simulator": Simulator}

#: Every config key outside ``[effects]``: ``"section.key"`` -> :class:`Key`.
KEYS = {f"{sec}.{f.name}": f.metadata["key"] for sec, cls in SECTIONS.items()
        for f in fields(cls)}


@dataclass(frozen=True)
class Settings:
    """A whole validated config. ``effects``: effect name -> {parameter: number (held fixed) or
    ``"free"``} (read-only mappings; the names and ranges are the effect registry's to check)."""

    belt: Belt
    rig: Rig
    simulator: Simulator
    effects: Mapping = field(default_factory=lambda: MappingProxyType({}))

    def effects_table(self) -> dict:
        """The effects as plain nested dicts {name: {parameter: value}} (a copy)."""
        return {name: dict(given) for name, given in self.effects.items()}

    def drive_options(self) -> dict:
        """Keyword arguments of :func:`beltid.ancf.build_drive` for the rig and simulator
        settings (lengths m, inertia kg m^2, slider mass kg)."""
        s, r = self.simulator, self.rig
        return dict(graded=s.graded, pulleys=s.pulleys, friction=s.friction,
                    pulley_inertia=s.pulley_inertia_kg_m2, slider_mass=s.slider_mass_kg,
                    penetration_ratio=s.penetration_ratio, pulley_radius=r.pulley_radius_m,
                    center_distance=r.center_distance_m, mu=r.friction)


def bad_value(dotted: str, value, key: Key, origin: str | None, path=None, hi=None,
              why: str = "") -> InputError:
    """The one error of a config value: origin (``--set '...'``, the file), key, value, range
    and unit."""
    unit = "" if key.unit in ("1", "text", "bool") else f" {key.unit}"
    if not key.type_ok(value):
        msg = f"{dotted} must be {key.want()}"
        if key.kind in ("number", "integer"):
            rng = Key(key.kind, key.unit, key.meaning, key.lo, key.hi if hi is None else hi,
                      key.lo_open, key.hi_open).range_text()
            msg += f" in {rng.removeprefix('integer in ')}{unit}"
        msg += f", got {value!r}"
    else:
        rng = Key(key.kind, key.unit, key.meaning, key.lo, key.hi if hi is None else hi,
                  key.lo_open, key.hi_open, key.choices).range_text()
        rng = rng.removeprefix("integer in ").removeprefix("each in ")
        if key.kind == "choice":
            msg = f"{dotted} = {value!r} is not one of {rng} ({key.meaning})"
        else:
            msg = (f"{dotted} = {value!r} is outside its range {rng}{unit} ({key.meaning})"
                   f"{why}")
    if origin:
        msg = f"{origin}: {msg}"
    return InputError(msg, path=path)


def _origin(origins, dotted):
    o = (origins or {}).get(dotted) or (origins or {}).get(dotted.split(".")[0] + "." +
                                                           dotted.split(".")[1])
    if o is None:
        return None, None
    return o if isinstance(o, tuple) else (o, None)


def parse(data: Mapping, origins: Mapping | None = None) -> Settings:
    """The validated :class:`Settings` of a config mapping ``{"belt": {...}, "rig": {...},
    "simulator": {...}, "effects": {...}}``. ``origins``: ``"section.key"`` -> what gave the
    value, as text (``"--set 'belt.ribs=0'"``) or (text, file path); named in the error.
    A missing key, a value of the wrong type or outside its range is an InputError."""
    built = {}
    span = None
    for sec, cls in SECTIONS.items():
        table = data.get(sec)
        if not isinstance(table, Mapping):
            raise InputError(f"config section [{sec}] must be a table, got {table!r}")
        vals = {}
        for f in fields(cls):
            dotted, key = f"{sec}.{f.name}", f.metadata["key"]
            if f.name not in table:
                raise InputError(f"config key {dotted} is missing")
            v = table[f.name]
            origin, path = _origin(origins, dotted)
            hi = span if key.hi == SPAN else None
            why = (f"; {_g(hi)} m is the span length rig.center_distance_m" if hi is not None
                   else "")
            if not key.type_ok(v):
                raise bad_value(dotted, v, key, origin, path, hi)
            if key.kind == "positions":
                sub = Key("number", key.unit, key.meaning, key.lo, key.hi, key.lo_open,
                          key.hi_open)
                for name, x in v.items():
                    if not sub.in_range(x, hi):
                        raise bad_value(f"{dotted}.{name}", x, sub, origin, path, hi, why)
                v = MappingProxyType({str(n): float(x) for n, x in v.items()})
            elif not key.in_range(v, hi):
                raise bad_value(dotted, v, key, origin, path, hi, why)
            elif key.kind == "number":
                v = float(v)
            vals[f.name] = v
            if dotted == "rig.center_distance_m":
                span = v        # the positions that follow are checked against the span
        built[sec] = cls(**vals)
    eff = data.get("effects") or {}
    if not isinstance(eff, Mapping):
        raise InputError(f"config section [effects] must be a table, got {eff!r}")
    effects = {}
    for name, given in eff.items():
        origin, path = _origin(origins, f"effects.{name}")
        pre = f"{origin}: " if origin else ""
        if not isinstance(given, Mapping):
            raise InputError(f"{pre}effects.{name} must be an inline table of parameter values, "
                             f"e.g. {{dF_N=0.0}} (or {{}} to fit every parameter), got {given!r}",
                             path=path)
        for p, v in given.items():
            if not (_is_number(v) or v == "free"):
                raise InputError(f"{pre}effects.{name}.{p} must be a finite number (held fixed) "
                                 f"or \"free\" (fitted), got {v!r}", path=path)
        effects[str(name)] = MappingProxyType(dict(given))
    return Settings(built["belt"], built["rig"], built["simulator"], MappingProxyType(effects))


# ---- arguments of the API functions and their command-line options --------------------------

def _arg(kind, unit, meaning, lo, hi, *, lo_open=False, hi_open=False):
    return Key(kind, unit, meaning, lo, hi, lo_open, hi_open)


#: Numeric arguments of the operations (API parameter = command-line option, e.g. ``tension_N``
#: = ``--tension-N``): unit and valid range, checked by :func:`check_arguments` before any work.
ARGUMENTS = {
    "tension_N": _arg("number", "N", "span force", 1e-3, 1e6),
    "fmin": _arg("number", "Hz", "lowest frequency", 0.0, 1e5),
    "fmax": _arg("number", "Hz", "highest frequency", 0.0, 1e5, lo_open=True),
    "f_max_Hz": _arg("number", "Hz", "highest frequency line kept", 0.0, 1e5, lo_open=True),
    "lines": _arg("integer", "1", "frequency lines", 2, 10_000_000),
    "n_modes": _arg("integer", "1", "number of modes", 1, 1000),
    "elements": _arg("integer", "1", "belt elements", 1, 2000),
    "jobs": _arg("integer", "1", "parallel processes", 1, 256),
    "averages": _arg("integer", "1", "Welch averages of the virtual shaker record", 1, 10_000),
    "segment_s": _arg("number", "s", "Welch segment length", 0.0, 1e5, lo_open=True),
    "overlap": _arg("number", "1", "Welch segment overlap", 0.0, 1.0, hi_open=True),
    "min_coherence": _arg("number", "1", "lowest coherence kept", 0.0, 1.0),
    "t_start": _arg("number", "s", "start of the analysed record", 0.0, 1e6),
    "p_false_alarm": _arg("number", "1", "false-alarm probability", 0.0, 0.5, lo_open=True),
    "length_m": _arg("number", "m", "specimen length", 0.0, 100.0, lo_open=True),
    "mass_kg": _arg("number", "kg", "specimen weight", 0.0, 1e5, lo_open=True),
    "ribs": _arg("integer", "1", "number of ribs", 1, 100),
    "dt": _arg("number", "s", "time step", 0.0, 1.0, lo_open=True),
    "t_end": _arg("number", "s", "simulated time", 0.0, 1e5, lo_open=True),
    "amplitude_m": _arg("number", "m", "pluck amplitude", 0.0, 1.0, lo_open=True),
    "force_rms_N": _arg("number", "N", "RMS of the random force", 0.0, 1e5, lo_open=True),
}


def check_arguments(**values):
    """InputError for the first of ``values`` (name -> value, or a list of values given once per
    file; None: not given) that is not a finite number of its declared kind within its range
    (:data:`ARGUMENTS`). The error names the parameter (the option, under the CLI)."""
    for name, v in values.items():
        key = ARGUMENTS[name]
        for x in (v if isinstance(v, (list, tuple)) else [v]):
            if x is None:
                continue
            unit = "" if key.unit == "1" else f" {key.unit}"
            rng = key.range_text().removeprefix("integer in ")
            ok = (isinstance(x, numbers.Integral) and not isinstance(x, bool)
                  if key.kind == "integer" else _is_number(x))
            if not ok:
                raise InputError(f"{x!r} is not {key.want()} ({key.meaning}, {rng}{unit})",
                                 param=name)
            if not key.in_range(x):
                raise InputError(f"{x!r} is outside its range {rng}{unit} ({key.meaning})",
                                 param=name)
