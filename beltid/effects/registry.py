"""The one table of model effects (docs/model.md §5). Each effect names its parameters (JSON names
``<effect>.<parameter>``), their default start values and bounds, and the models it applies to.
The physics of an effect lives in its own module beside this one; this table only describes."""

from __future__ import annotations

from dataclasses import dataclass, field

from beltid.errors import InputError


@dataclass(frozen=True)
class EffectParam:
    name: str          # JSON name without the effect prefix, e.g. 'mass_kg'
    start: float       # start value of a fit
    lower: float
    upper: float
    unit: str
    plausible: tuple = (-float("inf"), float("inf"))  # physically plausible range


@dataclass(frozen=True)
class Effect:
    name: str
    what: str
    params: tuple
    models: tuple      # models the effect can be added to
    signature: str     # typical residual signature when the effect is missing
    exclusive: tuple = field(default=())  # parameter groups of which only one is fitted


EFFECTS = {e.name: e for e in (
    Effect("added-mass", "a point mass on the span (transducer base, mounting plate)",
           (EffectParam("mass_kg", 0.02, 0.0, 1.0, "kg", (0.0, 0.2)),
            EffectParam("position_m", 0.0, 0.0, 10.0, "m", (0.0, 10.0))),
           ("span", "drive"),
           "higher modes mispredicted, depending on where the mass sits; FRF peaks shifted"),
    Effect("end-restraint", "rotational springs k_theta at both span ends (belt wrap)",
           (EffectParam("k_theta_Nm_per_rad", 1.0, 0.0, 1e5, "N m/rad", (0.0, 1e3)),),
           ("span",),
           "all modes underpredicted by a similar fraction that falls with tension; EI biased high"),
    Effect("clamp-compliance", "extra effective length dL at the specimen clamps",
           (EffectParam("dL_m", 0.0, -0.1, 0.5, "m", (0.0, 0.1)),),
           ("belt-weight",),
           "identified EA drifts with specimen length"),
    Effect("tension-offset", "span force F -> F + dF (or s F)",
           (EffectParam("dF_N", 0.0, -1e4, 1e4, "N", (-100.0, 100.0)),
            EffectParam("scale", 1.0, 0.1, 10.0, "1", (0.8, 1.2))),
           ("string", "span", "drive"),
           "error of mode 1 at all tensions, a trend with tension", exclusive=("dF_N", "scale")),
    Effect("hysteretic-damping", "frequency-independent loss factor eta on the linearised stiffness",
           (EffectParam("eta", 0.0, 0.0, 0.5, "1", (0.0, 0.1)),),
           ("span", "drive"),
           "a damping residual pattern alpha/(2 omega) + beta omega/2 cannot follow"),
    Effect("bending-stiffness", "EI itself, for a pure-string model",
           (EffectParam("EI", 1e-3, 0.0, 10.0, "N m^2/rib", (1e-5, 1.0)),),
           ("string",),
           "error growing with mode number squared"),
)}


def get_effect(name: str) -> Effect:
    if name not in EFFECTS:
        raise InputError(f"unknown effect '{name}' (parameter --effect or [effects]); known effects: "
                         + ", ".join(EFFECTS))
    return EFFECTS[name]


def resolve_effects(model: str, cli_effects=(), config_effects=None) -> dict:
    """Effects enabled for ``model``: those of the config's ``[effects]`` table, then ``--effect``.

    Returns name -> dict of fixed parameter values from the config (empty dict: all fitted).
    Unknown names, or effects that do not apply to ``model``, are an InputError.
    """
    out = {}
    for name, val in (config_effects or {}).items():
        eff = get_effect(name)
        out[name] = dict(val) if isinstance(val, dict) else {}
        for k in out[name]:
            if k not in {p.name for p in eff.params}:
                raise InputError(f"[effects] {name}: unknown parameter '{k}' (known: "
                                 + ", ".join(p.name for p in eff.params) + ")")
    for name in cli_effects:
        get_effect(name)
        out.setdefault(name, {})
    for name in out:
        if model not in EFFECTS[name].models:
            raise InputError(f"effect '{name}' does not apply to model '{model}' (it applies to: "
                             + ", ".join(EFFECTS[name].models) + ")")
    return out
