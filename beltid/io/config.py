"""Rig/belt configuration (``configs/*.toml``, DATA.md 'Rig and belt description') and
specimen manifests. ``--set section.key=value`` overrides go through :func:`apply_overrides`."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

from beltid.defaults import DEFAULT_CONFIG
from beltid.errors import InputError
from beltid.io.csvtable import read_bytes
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
    """A ``--set`` value as a TOML literal (number, bool, string, inline table), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(cfg: Config, overrides):
    """Apply ``section.key=value`` overrides in order; a bad or unknown name is an InputError."""
    for item in overrides:
        name, eq, value = item.partition("=")
        sec, dot, key = name.strip().partition(".")
        if not eq or not dot or not key:
            raise InputError(f"--set '{item}': expected section.key=value "
                             "(e.g. belt.EI_Nm2_per_rib=5.2e-3)")
        if sec not in cfg:
            raise InputError(f"--set '{item}': unknown section '{sec}' (known: {', '.join(cfg)})")
        if sec != "effects" and key not in cfg[sec]:
            raise InputError(f"--set '{item}': unknown key '{key}' in [{sec}] (known: "
                             f"{', '.join(cfg[sec])})")
        val = parse_value(value.strip())
        old = cfg[sec].get(key)
        if isinstance(old, (int, float)) and not isinstance(old, bool):
            if not isinstance(val, (int, float)) or isinstance(val, bool):
                raise InputError(f"--set '{item}': {sec}.{key} must be a number, got '{value}'")
        cfg[sec][key] = val
    if overrides:
        cfg.text += "\n# --set overrides\n" + "\n".join(f"# {o}" for o in overrides) + "\n"


def read_manifest(path) -> tuple[dict, list[Specimen]]:
    """A specimen manifest (DATA.md §1): top-level keys (e.g. ``ribs``) and ``[[specimen]]`` entries.

    File paths are resolved relative to the manifest.
    """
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
