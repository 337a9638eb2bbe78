"""The ``belt-weight`` model as a 1-DOF spring–damper (docs/model.md equation (10)).

A specimen of free length L (m) carrying a weight m (kg) has stiffness k = EA/L and damping
c = cA/L (EA in N, cA in N s, whole belt), hence

    omega0 = sqrt(EA / (m L)),   delta = c / (2 sqrt(k m)) = cA / (2 sqrt(EA m L))         (10)

L is the vibrating length: the fit passes the effective length that its enabled effects make of
the free length (beltid/effects, hook ``effective_length``). The full ANCF version of this rig
(belt segment with the weight attached) lives in :mod:`beltid.ancf`.
"""

from __future__ import annotations

import numpy as np

from beltid.errors import InputError


def _length(length_m):
    L = np.asarray(length_m, dtype=float)
    return np.where(L > 0, L, np.nan)  # a non-positive length is unphysical


def natural_frequency(EA_N, mass_kg, length_m):
    """Undamped natural frequency omega0 in rad/s of equation (10), whole-belt EA in N."""
    return np.sqrt(EA_N / (mass_kg * _length(length_m)))


def damping_ratio(EA_N, cA_Ns, mass_kg, length_m):
    """Viscous damping ratio delta of equation (10), whole-belt EA (N) and cA (N s)."""
    return cA_Ns / (2.0 * np.sqrt(EA_N * mass_kg * _length(length_m)))


def ea_ca_from_modal(omega0, delta, mass_kg, length_m, omega0_std=0.0, delta_std=0.0, cov=0.0):
    """Equation (10) solved for the whole-belt EA (N) and cA (N s), with 1-sigma uncertainties
    propagated to first order from those of omega0 (rad/s) and delta (and their covariance).

    Returns (EA, EA_std, cA, cA_std). Uncertainties of m and L are not included. Inputs outside
    the range of a vibrating belt–weight specimen (omega0, m, L not finite and positive, delta not
    in (0, 1)) or results that overflow are an InputError naming the value, not an OverflowError.
    """
    check_modal_range(omega0, delta, mass_kg, length_m)
    omega0, delta = np.float64(omega0), np.float64(delta)
    mass_kg, length_m = np.float64(mass_kg), np.float64(length_m)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
        mL = mass_kg * length_m
        EA = omega0**2 * mL
        cA = 2.0 * delta * mL * omega0
        EA_std = 2.0 * omega0 * mL * omega0_std
        # d cA = 2 mL (delta d omega0 + omega0 d delta)
        g_w, g_d = 2.0 * mL * delta, 2.0 * mL * omega0
        cA_var = g_w**2 * omega0_std**2 + g_d**2 * delta_std**2 + 2 * g_w * g_d * cov
        out = (EA, EA_std, cA, np.sqrt(np.maximum(cA_var, 0.0)))
    if not (np.isfinite(out[0]) and np.isfinite(out[2]) and not np.any(np.isinf(out))):  # nan std: unknown
        raise InputError(f"EA/cA from omega0 = {float(omega0):g} rad/s, delta = {float(delta):g}, "
                         f"m = {float(mass_kg):g} kg, L = {float(length_m):g} m overflow: the values "
                         "are outside the physically meaningful range")
    return tuple(float(x) for x in out)


def check_modal_range(omega0, delta, mass_kg, length_m):
    """InputError naming the value unless omega0 (rad/s), m (kg) and L (m) are finite and
    positive and delta is in (0, 1): the range where equation (10) describes a vibrating
    specimen."""
    for name, v, unit in (("omega0", omega0, "rad/s"), ("mass_kg", mass_kg, "kg"),
                          ("length_m", length_m, "m")):
        v = float(v)
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{name} = {v:g} {unit} must be finite and positive")
    d = float(delta)
    if not (np.isfinite(d) and 0 < d < 1):
        raise InputError(f"damping ratio {d:g} is not that of a vibrating specimen (must be in "
                         "(0, 1))")
