"""Rig/belt configuration (``configs/*.toml``, docs/data.md 'Rig and belt description') and
specimen manifests. ``--set section.key=value`` overrides go through :func:`apply_overrides`."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

from beltid import units
from beltid.defaults import DEFAULT_CONFIG
from beltid.errors import InputError
from beltid.io.types import Specimen


class Config(dict):
    """A nested dict of config sections plus the TOML text it came from (kept for provenance)."""

    def __init__(self, data, text="", source="<defaults>"):
        super().__init__(data)
        self.text = text
        self.source = source

    def get_value(self, dotted: str):
        sec, _, key = dotted.partition(".")
        return self[sec][key]


def _merge(base: dict, extra: dict, source: str, prefix=""):
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict) and k != "effects":
            _merge(base[k], v, source, prefix + k + ".")
        else:
            base[k] = v


def load_config(path=None, overrides=()) -> Config:
    """Defaults, updated by the TOML file ``path`` (if any), then by ``overrides``.

    Unknown sections are an InputError naming the file; unknown keys within known sections are
    accepted only in ``[effects]`` (effect names are checked by the effect registry).
    """
    data = copy.deepcopy(DEFAULT_CONFIG)
    text, source = "", "<defaults>"
    if path is not None:
        from beltid.io.csvtable import read_bytes  # pandas: imported only to read a file

        raw, source = read_bytes(path)
        text = raw.decode("utf-8", errors="replace")
        try:
            user = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"is not valid TOML: {exc}", path=source) from exc
        for sec, val in user.items():
            if sec not in data:
                raise InputError(f"unknown section [{sec}] (known: {', '.join(data)})", path=source)
            if not isinstance(val, dict):
                raise InputError(f"'{sec}' must be a table", path=source)
            if sec not in ("effects",):
                for key in val:
                    if key not in data[sec]:
                        raise InputError(f"unknown key '{sec}.{key}' (known: "
                                         f"{', '.join(data[sec])})", path=source)
        _merge(data, user, source)
    cfg = Config(data, text, source)
    apply_overrides(cfg, overrides)
    return cfg


def parse_value(text: str):
    """A ``--set`` value as a TOML literal (number, bool, string, array, inline table).

    Raises ``ValueError`` (with TOML's reason) when ``text`` is not a TOML value; a bare word
    such as ``free`` is not one (:func:`apply_overrides` accepts it for string-valued keys)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(str(exc)) from None


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _want(old) -> str:
    """What a ``--set`` value must be, from the key's current value ``old``."""
    if isinstance(old, bool):
        return "true or false"
    if isinstance(old, int):
        return "a number (an integer)"
    if isinstance(old, float):
        return "a number"
    if isinstance(old, str):
        return "a string"
    if isinstance(old, dict):
        return "an inline table of numbers, e.g. {mid=0.2575}"
    return "a TOML value"


def _checked_value(item: str, sec: str, key: str, text: str, old):
    """The parsed value of one ``--set`` item, of the type its key takes (InputError otherwise).

    Types come from the key's current value: numbers, integers, true/false, strings (a bare word
    is taken as a string), tables of numbers (sensor positions). ``[effects]`` entries are inline
    tables of numbers or ``"free"``, ``{}`` for an effect with its default parameters (the effect
    registry checks the names of effects and parameters)."""
    opt = f"--set '{item}'"
    try:
        val = parse_value(text)
    except ValueError as exc:
        if isinstance(old, str) and text and all(c.isalnum() or c in "-_." for c in text):
            return text                     # a bare word for a string-valued key
        want = ("an inline table such as {dF_N=0.0} (or {} to fit every parameter)"
                if sec == "effects" else _want(old))
        raise InputError(f"{opt}: {sec}.{key} must be {want}; {text!r} is not a TOML value "
                         f"({exc})") from None
    if sec == "effects":
        if not isinstance(val, dict):
            raise InputError(f"{opt}: effects.{key} must be an inline table of parameter values, "
                             f"e.g. {{dF_N=0.0}} (or {{}} to fit every parameter), got {text!r}")
        for p, v in val.items():
            if not (_is_number(v) or v == "free"):
                raise InputError(f"{opt}: effects.{key}.{p} must be a finite number (held fixed) "
                                 f"or \"free\" (fitted), got {v!r}")
        return val
    if isinstance(old, bool):
        ok = isinstance(val, bool)
    elif isinstance(old, int):
        ok = isinstance(val, int) and not isinstance(val, bool)
    elif isinstance(old, float):
        ok = _is_number(val)
    elif isinstance(old, str):
        ok = isinstance(val, str)
    elif isinstance(old, dict):
        ok = isinstance(val, dict) and all(_is_number(v) for v in val.values())
    else:
        ok = True
    if not ok:
        raise InputError(f"{opt}: {sec}.{key} must be {_want(old)}, got {text!r}")
    return val


def apply_overrides(cfg: Config, overrides):
    """Apply ``section.key=value`` overrides in order; a bad or unknown name, a value that is not
    TOML or has the wrong type for its key is an InputError naming the option and the key."""
    for item in overrides:
        name, eq, value = item.partition("=")
        sec, dot, key = name.strip().partition(".")
        sec, key = sec.strip(), key.strip()
        if not eq or not dot or not key:
            raise InputError(f"--set '{item}': expected section.key=value "
                             "(e.g. belt.EI_Nm2_per_rib=5.2e-3)")
        if sec not in cfg:
            raise InputError(f"--set '{item}': unknown section '{sec}' (known: {', '.join(cfg)})")
        if sec != "effects" and key not in cfg[sec]:
            raise InputError(f"--set '{item}': unknown key '{key}' in [{sec}] (known: "
                             f"{', '.join(cfg[sec])})")
        cfg[sec][key] = _checked_value(item, sec, key, value.strip(), cfg[sec].get(key))
    if overrides:
        cfg.text += "\n# --set overrides\n" + "\n".join(f"# {o}" for o in overrides) + "\n"


# ---- typed accessors: the one place that reads and checks config values -------------------------

def number(cfg, dotted, *, positive=False, nonneg=False) -> float:
    """The config value ``section.key`` as a finite float (optionally > 0 or >= 0); a missing key
    or a value of the wrong type is an InputError naming the key."""
    sec, _, key = dotted.partition(".")
    try:
        v = cfg[sec][key]
    except KeyError:
        raise InputError(f"config key {dotted} is missing") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"config {dotted} must be a finite number, got {v!r}")
    if positive and not v > 0:
        raise InputError(f"config {dotted} must be positive, got {v!r}")
    if nonneg and not v >= 0:
        raise InputError(f"config {dotted} must be non-negative, got {v!r}")
    return float(v)


def positions(cfg, dotted) -> dict:
    """The config table ``section.key`` of sensor name = position (m) as {name: float}."""
    sec, _, key = dotted.partition(".")
    val = cfg[sec].get(key)
    if not isinstance(val, dict) or not val:
        raise InputError(f"config {dotted} must be a table of sensor name = position in m, got {val!r}")
    out = {}
    for name, pos in val.items():
        if isinstance(pos, bool) or not isinstance(pos, (int, float)) or not math.isfinite(pos):
            raise InputError(f"config {dotted}.{name} must be a number (m), got {pos!r}")
        out[str(name)] = float(pos)
    return out


def material(cfg) -> dict:
    """Whole-belt SI material values of the config's ``[belt]`` section (per rib -> whole belt by
    :func:`beltid.units.to_whole_belt`): EA (N), cA (N s), EI (N m^2), rho (kg/m), alpha (1/s),
    beta (s)."""
    ribs = cfg["belt"].get("ribs")
    if isinstance(ribs, bool) or not isinstance(ribs, int) or ribs < 1:
        raise InputError(f"config belt.ribs must be a positive integer, got {ribs!r}")
    return {
        "EA": units.to_whole_belt(number(cfg, "belt.EA_N_per_rib", positive=True), ribs),
        "cA": units.to_whole_belt(number(cfg, "belt.cA_Ns_per_rib", nonneg=True), ribs),
        "EI": units.to_whole_belt(number(cfg, "belt.EI_Nm2_per_rib", nonneg=True), ribs),
        "rho": number(cfg, "belt.mass_per_length_kg_m", positive=True),
        "alpha": number(cfg, "belt.alpha_1_s", nonneg=True),
        "beta": number(cfg, "belt.beta_s", nonneg=True),
    }


def drive_rig_options(cfg) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` for the rig and simulator settings of a
    config (validated; lengths m, inertia kg m^2, slider mass kg): the one place that maps the
    config's ``[rig]``/``[simulator]`` keys onto the drive builder."""
    sim = cfg["simulator"]
    return dict(graded=flag(cfg, "simulator.graded"),
                pulleys=str(sim.get("pulleys")), friction=str(sim.get("friction")),
                pulley_inertia=number(cfg, "simulator.pulley_inertia_kg_m2", positive=True),
                slider_mass=number(cfg, "simulator.slider_mass_kg", positive=True),
                penetration_ratio=number(cfg, "simulator.penetration_ratio", positive=True),
                pulley_radius=number(cfg, "rig.pulley_radius_m", positive=True),
                center_distance=number(cfg, "rig.center_distance_m", positive=True),
                mu=number(cfg, "rig.friction", nonneg=True))


def flag(cfg, dotted) -> bool:
    """The config value ``section.key`` as a bool (TOML true/false only)."""
    sec, _, key = dotted.partition(".")
    v = cfg[sec].get(key)
    if not isinstance(v, bool):
        raise InputError(f"config {dotted} must be true or false, got {v!r}")
    return v


def read_manifest(path) -> tuple[dict, list[Specimen]]:
    """A specimen manifest (docs/data.md §1): top-level keys (e.g. ``ribs``) and ``[[specimen]]`` entries.

    File paths are resolved relative to the manifest.
    """
    from beltid.io.csvtable import read_bytes

    raw, source = read_bytes(path)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"is not a valid TOML manifest: {exc}", path=source) from exc
    entries = data.pop("specimen", None)
    if not entries or not isinstance(entries, list):
        raise InputError("has no [[specimen]] entries", path=source)
    base = Path(source).parent if source != "-" else Path(".")
    out = []
    for i, e in enumerate(entries, start=1):
        if "file" not in e:
            raise InputError(f"specimen {i} has no 'file'", path=source)
        extra = {k: v for k, v in e.items() if k not in ("file", "length_m", "mass_kg", "tension_N")}
        for k in ("length_m", "mass_kg", "tension_N"):
            if k in e and (not isinstance(e[k], (int, float)) or isinstance(e[k], bool) or e[k] <= 0):
                raise InputError(f"specimen {i}: {k} must be a positive number, got {e[k]!r}",
                                 path=source)
        out.append(Specimen(str(base / e["file"]), e.get("length_m"), e.get("mass_kg"),
                            e.get("tension_N"), extra))
    return data, out
