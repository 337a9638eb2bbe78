"""``clamp-compliance`` (docs/model.md §5): an effective extra length dL at the clamps of a belt–weight
specimen, so that k = EA/(L + dL) and c = cA/(L + dL)."""

import numpy as np


def effective_length(length_m, dL_m=0.0):
    """Effective specimen length L + dL in m; a non-positive result is unphysical (nan)."""
    Le = np.asarray(length_m, dtype=float) + dL_m
    return np.where(Le > 0, Le, np.nan)
