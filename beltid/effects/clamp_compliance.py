"""``clamp-compliance`` (docs/model.md §5): an effective extra length dL at the clamps of a
belt–weight specimen, so that k = EA/(L + dL) and c = cA/(L + dL)."""

import numpy as np

from beltid.effects.registry import Effect, EffectParam


def effective_length(length_m, p=0.0, tension_N=None):
    """Effective specimen length L + dL in m; a non-positive result is unphysical (nan). ``p``
    the effect's values {"dL_m"} (or, as before, dL_m itself)."""
    dL = p["dL_m"] if isinstance(p, dict) else p
    Le = np.asarray(length_m, dtype=float) + dL
    return np.where(Le > 0, Le, np.nan)


EFFECT = Effect(
    "clamp-compliance", "extra effective length dL at the specimen clamps",
    (EffectParam("dL_m", 0.0, -0.1, 0.5, "m", (0.0, 0.1), typical=0.01),),
    ("belt-weight",),
    "identified EA drifts with specimen length",
    quantities=("longitudinal",), patterns=("length",), effective_length=effective_length)
