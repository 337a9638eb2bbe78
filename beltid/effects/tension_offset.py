"""``tension-offset`` (docs/model.md §5): the span force differs from the measured one,
F_model = scale * F_measured + dF (N)."""

import numpy as np


def effective_tension(tension_N, dF_N=0.0, scale=1.0):
    return scale * np.asarray(tension_N, dtype=float) + dF_N
