"""``bending-stiffness`` (docs/model.md §5): EI itself (N m^2/rib) added to the pure-string model,
turning it into equation (11). Its JSON name is plain ``EI``, the model's own bending stiffness,
so it needs no hook: a span model uses ``EI`` whenever it is among the fit's values."""

from beltid.effects.registry import Effect, EffectParam

PARAM = "EI"


def starts(ctx):
    return {"EI": float(ctx["EI_per_rib"])} if ctx.get("EI_per_rib") else {}


EFFECT = Effect(
    "bending-stiffness", "EI itself, for a pure-string model",
    (EffectParam("EI", 1e-3, 0.0, 10.0, "N m^2/rib", (1e-5, 1.0), json_name="EI", scan="log"),),
    ("string",),
    "error growing with mode number squared", patterns=("mode_squared", "mode"), starts=starts)
