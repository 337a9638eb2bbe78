"""Closed-form references used to check the simulator (docs/model.md (10), (11)).

These are the formulas of the spec, in the simulator's units, so that tests and benchmarks compare
against one implementation. The fitting code of ``models/`` keeps its own copy of the physics it fits.
"""

from __future__ import annotations

import numpy as np

from beltid.errors import InputError

#: Largest span force, as a multiple of EA, the elastic (Green strain) belt model is used for:
#: 0.5 EA is a 50 % strain, far beyond any belt; beyond it a force is an input error.
MAX_TENSION_PER_EA = 0.5


def pinned_span_frequencies(EI, rho, tension, span_length, modes=(1, 2, 3)):
    """Equation (11): pre-tensioned pinned-pinned beam, f_i in Hz."""
    i = np.asarray(modes, float)
    return np.sqrt(EI / rho * (np.pi * i**2 / (2 * span_length**2)) ** 2
                   + tension / rho * (i / (2 * span_length)) ** 2)


def stretch_from_tension(tension, EA):
    """Stretch lambda of a straight belt whose physical axial force EA (lambda^2 - 1)/2 * lambda
    equals ``tension`` (Green strain law of the ANCF element).

    The elastic belt model is meaningful for strains well below one: a force beyond
    ``MAX_TENSION_PER_EA`` EA (or one that is not finite and non-negative) is an InputError naming
    it, not an overflow of the Newton iteration.
    """
    t, ea = float(tension), float(EA)
    if not (np.isfinite(ea) and ea > 0):
        raise InputError(f"axial stiffness EA = {ea:g} N must be finite and positive")
    if not (np.isfinite(t) and 0 <= t <= MAX_TENSION_PER_EA * ea):
        raise InputError(f"span force {t:g} N is outside the physically meaningful range of the "
                         f"belt model (0 ... {MAX_TENSION_PER_EA:g} EA = {MAX_TENSION_PER_EA * ea:g} N "
                         "for this belt's EA)")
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
