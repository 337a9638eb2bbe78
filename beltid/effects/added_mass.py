"""``added-mass`` (docs/model.md §5): a point mass m_p (kg) on the span at x_p (m from the left
pulley's tangent point), e.g. the shaker's mounting plate and force-transducer base. The span
models add m_p N(x_p)^T N(x_p) to their mass matrix, the ANCF drive a point mass.

Where it sits: unless given, x_p is held at the rig's excitation point ``ctx["excitation_m"]``,
which the fit takes from the same rule as ``beltid simulate`` (``rig.excitation_position_m``; see
:func:`beltid.models.build.default_force_point`); the diagnosis also tries it with x_p free
(``position_m = "free"``), where the data determine it. The start mass is
``rig.transducer_mass_kg``. A mass at a support (a pin of the span) does not move and changes
nothing: :func:`check` warns about it.
"""

from beltid.defaults import END_ZONE_FRACTION
from beltid.effects.registry import FREE, Effect, EffectParam


def point_masses(p, ctx):
    """[(mass_kg, position_m)] of the effect's values ``p`` (a zero mass too: the models drop it,
    the sensitivities of a mass about to appear use it)."""
    return [(p["mass_kg"], p["position_m"])]


def defaults(ctx):
    x = ctx.get("excitation_m")
    return {} if x is None else {"position_m": float(x)}


def starts(ctx):
    out = {}
    if ctx.get("transducer_mass_kg"):
        out["mass_kg"] = float(ctx["transducer_mass_kg"])
    if ctx.get("excitation_m") is not None:
        out["position_m"] = float(ctx["excitation_m"])
    elif ctx.get("span_m"):
        out["position_m"] = 0.25 * float(ctx["span_m"])
    return out


def check(p, ctx):
    L = ctx.get("span_m")
    x = p["position_m"]
    if not L or not p["mass_kg"]:
        return []
    if x < END_ZONE_FRACTION * L or x > (1 - END_ZONE_FRACTION) * L:
        return [f"added-mass at position_m = {x:g} m sits at a support of the {L:g} m span, where "
                "it barely moves and hardly changes the frequencies; give its position "
                "(effects.added-mass={position_m=...}) or fit it (position_m=\"free\")"]
    return []


EFFECT = Effect(
    "added-mass", "a point mass on the span (transducer base, mounting plate)",
    (EffectParam("mass_kg", 0.02, 0.0, 1.0, "kg", (0.0, 0.2), typical=0.01, scan="log"),
     EffectParam("position_m", 0.0, 0.0, 10.0, "m", (0.0, 10.0), typical=0.05,
                 scan="position")),
    ("span", "drive"),
    "higher modes mispredicted, depending on where the mass sits; FRF peaks shifted",
    patterns=("mode", "offset"),
    point_masses=point_masses, defaults=defaults, starts=starts, check=check,
    variants=({"position_m": FREE},))
