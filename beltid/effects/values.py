"""The values a config gives its effects (``[effects]``, ``--set 'effects.NAME={...}'``), checked
against the effect registry before any work: a known effect, known parameters, each number
within the parameter's bounds (``EffectParam.lower``..``upper``, those of a fit), and each point
mass it places on the span (the ``point_masses`` hook) inside the span [0, L_sp].

Called on every loaded config (:func:`beltid.api.load_config`), so that a negative mass or
spring stiffness is exit 2 naming the key and range, not a failed eigensolver or a fit that
silently starts from an unphysical value.
"""

from __future__ import annotations

import math
from typing import Mapping

from beltid.effects.registry import FREE, get_effect
from beltid.errors import InputError


def _where(origins, name):
    o = (origins or {}).get(f"effects.{name}")
    if o is None:
        return "", None
    text, path = o if isinstance(o, tuple) else (o, None)
    return (f"{text}: " if text else ""), path


def check_given(effects: Mapping, span_m: float | None = None, origins: Mapping | None = None):
    """Raise InputError for the first bad value of ``effects`` (name -> {parameter: number or
    ``"free"``}). ``span_m``: the span length (m) point masses must lie on; ``origins``:
    ``"effects.NAME"`` -> what gave the table (a ``--set`` item or (None, file))."""
    for name, given in (effects or {}).items():
        pre, path = _where(origins, name)
        try:
            eff = get_effect(name)
        except InputError as exc:
            raise InputError(f"{pre}{exc}", path=path) from None
        params = {p.name: p for p in eff.params}
        for k, v in dict(given or {}).items():
            p = params.get(k)
            if p is None:
                raise InputError(f"{pre}effects.{name}: unknown parameter '{k}' (known: "
                                 + ", ".join(params) + ")", path=path)
            if v == FREE:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{pre}effects.{name}.{k} = {v!r}: give a number (held fixed) or "
                                 f"\"{FREE}\" (fitted)", path=path)
            if not p.lower <= v <= p.upper:
                unit = "" if p.unit == "1" else f" {p.unit}"
                raise InputError(f"{pre}effects.{name}.{k} = {v:g}{unit} is outside its range "
                                 f"[{p.lower:g}, {p.upper:g}]{unit} ({eff.what})", path=path)
        if span_m and eff.point_masses is not None:
            vals = {p.name: (given.get(p.name) if isinstance(given.get(p.name), (int, float))
                             else p.start) for p in eff.params}
            placed = eff.point_masses(vals, {"span_m": span_m}) or []
            for _m, x in placed:
                if not 0.0 <= float(x) <= span_m:
                    raise InputError(
                        f"{pre}effects.{name}: a point mass at {float(x):g} m is outside the "
                        f"span [0, {span_m:g}] m (positions from the left tangent point; the "
                        "span length is rig.center_distance_m)", path=path)
