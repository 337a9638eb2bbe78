"""Rig/belt configuration (``configs/*.toml``, docs/data.md 'Rig and belt description') and
specimen manifests. ``--set section.key=value`` overrides go through :func:`apply_overrides`."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

from beltid.defaults import DEFAULT_CONFIG
from beltid.errors import InputError
from beltid.io.types import Specimen


class Config(dict):
    """A nested dict of config sections plus the TOML text it came from (kept for provenance).

    :attr:`settings` is the typed, validated view (:class:`beltid.io.settings.Settings`: frozen
    ``belt``, ``rig``, ``simulator`` objects whose fields declare unit and range); models take
    that. The mapping itself stays readable (and writable, e.g. a value taken from a result
    store) while fits that still read it are migrated; ``settings`` validates what it holds
    now. ``origins``: ``"section.key"`` -> what gave the value (a ``--set`` item, or
    (None, file)), named by the errors."""

    def __init__(self, data, text="", source="<defaults>", origins=None):
        super().__init__(data)
        self.text = text
        self.source = source
        self.origins = dict(origins or {})

    def get_value(self, dotted: str):
        sec, _, key = dotted.partition(".")
        return self[sec][key]

    @property
    def settings(self):
        """The validated typed config (InputError naming key, range and origin otherwise)."""
        from beltid.io.settings import parse

        return parse(self, self.origins)


def settings_of(cfg):
    """The typed :class:`~beltid.io.settings.Settings` of a :class:`Config`, a plain config
    mapping, or a Settings itself."""
    from beltid.io.settings import Settings, parse

    if isinstance(cfg, Settings):
        return cfg
    if isinstance(cfg, Config):
        return cfg.settings
    return parse(cfg)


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
        origins = {f"{sec}.{key}": (None, source) for sec, val in user.items() for key in val}
    else:
        origins = {}
    cfg = Config(data, text, source, origins)
    apply_overrides(cfg, overrides)
    cfg.settings        # validated once, here at the edge: exit 2 before any work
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


def _checked_value(item: str, sec: str, key: str, text: str):
    """The parsed value of one ``--set`` item, of the type its key takes (InputError otherwise;
    the range is checked with the whole config, :mod:`beltid.io.settings`).

    Types come from the key's declaration (:data:`beltid.io.settings.KEYS`): numbers,
    integers, true/false, strings (a bare word is taken as a string), tables of numbers (sensor
    positions). ``[effects]`` entries are inline tables of numbers or ``"free"``, ``{}`` for an
    effect with its default parameters (the effect registry checks the names of effects and
    parameters and their ranges)."""
    from beltid.io.settings import KEYS, bad_value

    opt = f"--set '{item}'"
    spec = KEYS.get(f"{sec}.{key}")
    try:
        val = parse_value(text)
    except ValueError as exc:
        if spec is not None and spec.kind in ("text", "choice") and text and all(
                c.isalnum() or c in "-_." for c in text):
            return text                     # a bare word for a string-valued key
        want = ("an inline table such as {dF_N=0.0} (or {} to fit every parameter)"
                if sec == "effects" else spec.want())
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
    if not spec.type_ok(val):
        raise bad_value(f"{sec}.{key}", val, spec, opt)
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
        cfg[sec][key] = _checked_value(item, sec, key, value.strip())
        cfg.origins[f"{sec}.{key}"] = f"--set '{item}'"
    if overrides:
        cfg.text += "\n# --set overrides\n" + "\n".join(f"# {o}" for o in overrides) + "\n"


# ---- accessors over the typed config (for code not yet migrated to ``cfg.settings``) ----------

def number(cfg, dotted, *, positive=False, nonneg=False) -> float:
    """The validated config value ``section.key`` (a float; its range is the key's declared one,
    :data:`beltid.io.settings.KEYS`, so ``positive``/``nonneg`` are kept for old callers only)."""
    sec, _, key = dotted.partition(".")
    return float(getattr(getattr(settings_of(cfg), sec), key))


def positions(cfg, dotted) -> dict:
    """The validated config table ``section.key`` of sensor name = position (m) as {name: float}."""
    sec, _, key = dotted.partition(".")
    return dict(getattr(getattr(settings_of(cfg), sec), key))


def material(cfg) -> dict:
    """Whole-belt SI material values of the config's ``[belt]`` section
    (:meth:`beltid.io.settings.Belt.whole_belt`): EA (N), cA (N s), EI (N m^2), rho (kg/m),
    alpha (1/s), beta (s)."""
    return settings_of(cfg).belt.whole_belt()


def drive_rig_options(cfg) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` for the rig and simulator settings
    (:meth:`beltid.io.settings.Settings.drive_options`)."""
    return settings_of(cfg).drive_options()


def flag(cfg, dotted) -> bool:
    """The validated config value ``section.key`` as a bool."""
    sec, _, key = dotted.partition(".")
    return bool(getattr(getattr(settings_of(cfg), sec), key))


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
