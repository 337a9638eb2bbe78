"""``tension-offset`` (docs/model.md §5): the span force differs from the measured one,
F_model = scale * F_measured + dF (N); one of dF and scale is fitted."""

import numpy as np

from beltid.effects.registry import Effect, EffectParam


def effective_tension(tension_N, p=0.0, scale=1.0):
    """scale F + dF (N). ``p`` the effect's values {"dF_N", "scale"}; the older call
    ``effective_tension(F, dF_N, scale)`` with numbers still works."""
    if isinstance(p, dict):
        dF, scale = p.get("dF_N", 0.0), p.get("scale", 1.0)
    else:
        dF = p
    return scale * np.asarray(tension_N, dtype=float) + dF


EFFECT = Effect(
    "tension-offset", "span force F -> F + dF (or s F)",
    (EffectParam("dF_N", 0.0, -1e4, 1e4, "N", (-100.0, 100.0), typical=10.0, scan="signed-log"),
     EffectParam("scale", 1.0, 0.1, 10.0, "1", (0.8, 1.2), neutral=1.0, scan="linear")),
    ("string", "span", "drive"),
    "error of mode 1 at all tensions, a trend with tension", exclusive=("dF_N", "scale"),
    patterns=("tension", "offset"), effective_tension=effective_tension)
