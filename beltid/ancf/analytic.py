"""Closed-form references used to check the simulator (docs/model.md (10), (11)).

These are the formulas of the spec, in the simulator's units, so that tests and benchmarks compare
against one implementation. The fitting code of ``models/`` keeps its own copy of the physics it fits.
"""

from __future__ import annotations

import numpy as np


def pinned_span_frequencies(EI, rho, tension, span_length, modes=(1, 2, 3)):
    """Equation (11): pre-tensioned pinned-pinned beam, f_i in Hz."""
    i = np.asarray(modes, float)
    return np.sqrt(EI / rho * (np.pi * i**2 / (2 * span_length**2)) ** 2
                   + tension / rho * (i / (2 * span_length)) ** 2)


def stretch_from_tension(tension, EA):
    """Stretch lambda of a straight belt whose physical axial force EA (lambda^2 - 1)/2 * lambda
    equals ``tension`` (Green strain law of the ANCF element)."""
    lam = 1.0 + tension / EA
    for _ in range(30):
        g = 0.5 * EA * (lam**3 - lam) - tension
        lam -= g / (0.5 * EA * (3 * lam**2 - 1))
    return lam


def one_dof_from_EA(EA, cA, length, mass, rho=0.0):
    """Natural frequency (Hz) and damping ratio of the belt-weight 1-DOF model (10), with the belt's
    own mass taken into account by Rayleigh's quotient (m_eff = m + rho L / 3; rho = 0 gives (10))."""
    m_eff = mass + rho * length / 3.0
    k = EA / length
    c = cA / length
    omega = np.sqrt(k / m_eff)
    return omega / (2 * np.pi), c / (2 * np.sqrt(k * m_eff))
