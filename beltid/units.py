"""SI unit names and the per-rib convention, in one place (docs/data.md, 'Per-rib convention').

A poly-V belt with ``ribs`` ribs is described per rib for EA (N/rib), cA (N s/rib) and EI (N m^2/rib);
mass per length and tensions are whole-belt. Every conversion between the two goes through
:func:`to_whole_belt` / :func:`to_per_rib` so there is exactly one place that multiplies by ``ribs``.
"""

from __future__ import annotations

#: Parameters that are quoted per rib, with their per-rib and whole-belt unit strings.
PER_RIB_UNITS = {
    "EA": ("N/rib", "N"),
    "cA": ("N s/rib", "N s"),
    "EI": ("N m^2/rib", "N m^2"),
}

#: Units of parameters that are never per rib.
UNITS = {
    "alpha": "1/s",
    "beta": "s",
    "omega0": "rad/s",
    "frequency": "Hz",
    "damping_ratio": "1",
    "loss_factor": "1",
    "tension": "N",
    "length": "m",
    "mass": "kg",
    "mass_per_length": "kg/m",
    "added-mass.mass_kg": "kg",
    "added-mass.position_m": "m",
    "end-restraint.k_theta_Nm_per_rad": "N m/rad",
    "clamp-compliance.dL_m": "m",
    "tension-offset.dF_N": "N",
    "tension-offset.scale": "1",
    "hysteretic-damping.eta": "1",
}


def is_per_rib(name: str) -> bool:
    """True when parameter ``name`` is quoted per rib."""
    return name in PER_RIB_UNITS


def unit_of(name: str, per_rib: bool = True) -> str:
    """Unit string of parameter ``name`` (per rib where that applies and ``per_rib`` is true)."""
    if name in PER_RIB_UNITS:
        return PER_RIB_UNITS[name][0 if per_rib else 1]
    return UNITS.get(name, "")


def _check_ribs(ribs) -> int:
    if ribs is None or int(ribs) != ribs or ribs < 1:
        raise ValueError(f"ribs must be a positive integer, got {ribs!r}")
    return int(ribs)


def to_whole_belt(value, ribs):
    """Per-rib value (EA, cA or EI) -> whole-belt value: multiply by the number of ribs."""
    return value * _check_ribs(ribs)


def to_per_rib(value, ribs):
    """Whole-belt value (EA, cA or EI) -> per-rib value: divide by the number of ribs."""
    return value / _check_ribs(ribs)
