"""The ``string`` model: a tensioned string of span L_sp (docs/model.md §0),

    f_i = i / (2 L_sp) * sqrt(F / rho)        (F in N, rho in kg/m whole belt, f in Hz)

the simplest span baseline. With a bending stiffness EI it becomes equation (11) (span.py)."""

import numpy as np


def frequencies(tension_N, mode, span_m, rho_kg_m):
    """Natural frequencies in Hz of a string, broadcast over tension_N and mode."""
    return np.asarray(mode) / (2.0 * span_m) * np.sqrt(np.asarray(tension_N, dtype=float) / rho_kg_m)
