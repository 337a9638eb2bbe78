"""``end-restraint`` (docs/model.md §5): rotational springs k_theta (N m/rad, whole belt, both ends
equal) at the span ends, standing in for the belt's wrap on the pulleys in the span models (a
spring on each end rotation of the tensioned-beam FE)."""

from beltid.effects.registry import Effect, EffectParam


def end_springs(p):
    return p["k_theta_Nm_per_rad"]


EFFECT = Effect(
    "end-restraint", "rotational springs k_theta at both span ends (belt wrap)",
    (EffectParam("k_theta_Nm_per_rad", 1.0, 0.0, 1e5, "N m/rad", (0.0, 1e3), scan="log"),),
    ("span",),
    "all modes underpredicted by a similar fraction that falls with tension; EI biased high",
    patterns=("offset", "tension"), end_springs=end_springs)
