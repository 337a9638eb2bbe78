"""The library of ``beltid discover`` (docs/model.md §5, "Beyond the catalogue"): one-parameter,
physically named perturbations of the span models' own equations, each a small change of the
matrices K = EI K_b + F K_g (+ end springs), M = rho M_0 (+ point masses) of
:mod:`beltid.models.beam_fe` or of the values they are built from.

Every term has a *hook* written exactly as an effect's hook (beltid/effects/registry.py), so that
a discovered term is refitted through the same fit code as an installed effect, and so that
``beltid effects new`` can copy the hook's source into a plugin package unchanged. A term is
neutral at 0.

Each hook is self-contained (numpy only, the parameter named by its literal): its source is
copied verbatim into the generated effect package.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


# ---- the hooks (their source goes into generated plugins: keep them self-contained) -------------

def foundation_matrices(parts, p, ctx):
    """An elastic foundation of k_f N/m^2 under the span: K += k_f M_0, i.e.
    omega^2 = [EI (k pi/L)^4 + F (k pi/L)^2 + k_f]/rho on the pinned span."""
    return {"K": p["k_f_N_m2"] * parts["M0"]}


def ei_tension_matrices(parts, p, ctx):
    """A bending stiffness that grows with the span force, EI(F) = EI (1 + F/F0): K += (F/F0) EI K_b
    (``inv_F0_1_N`` = 1/F0 in 1/N)."""
    return {"K": p["inv_F0_1_N"] * parts["F"] * parts["EI"] * parts["Kb"]}


def ei_mode_matrices(parts, p, ctx):
    """A bending stiffness that depends on the wave number, EI_k = EI (1 + l2 (k pi/L)^2):
    K += l2 EI K3 (K3 = sym(K_g M_0^-1 K_b), modal value (k pi/L)^6); l2 > 0 stiffens the higher
    modes, l2 < 0 softens them as shear deformation and rotary inertia do."""
    return {"K": p["l2_m2"] * parts["EI"] * parts["K3"]}


def mass_matrices(parts, p, ctx):
    """A mass per length different from the config's: M += drho M_0 (kg/m)."""
    return {"M": p["drho_kg_m"] * parts["M0"]}


def bending_matrices(parts, p, ctx):
    """A bending stiffness of EI N m^2 (whole belt) added to the model's: K += EI K_b (what a
    string lacks; with EI fitted it adds nothing new)."""
    return {"K": p["EI_Nm2"] * parts["Kb"]}


def span_length(length_m, p, tension_N=None):
    """A span length different from the config's: L + dL (m)."""
    return np.asarray(length_m, dtype=float) + p["dL_m"]


def tension_scale(tension_N, p):
    """A span force proportional to the written one: F (1 + ds)."""
    return np.asarray(tension_N, dtype=float) * (1.0 + p["ds"])


def tension_shift(tension_N, p):
    """A span force offset from the written one: F + dF (N)."""
    return np.asarray(tension_N, dtype=float) + p["dF_N"]


def end_springs(p):
    """Rotational springs of k_theta N m/rad at both span ends."""
    return p["k_theta_Nm_per_rad"]


def point_mass(p, ctx):
    """A point mass of m kg at x m from the left end of the span."""
    return [(p["mass_kg"], p["position_m"])] if p["mass_kg"] else []


# ---- the library --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Term:
    """One library member: a one-parameter perturbation (neutral at 0)."""

    name: str            # library name, e.g. 'foundation'
    param: str           # the parameter's short name (also its name in a generated plugin)
    unit: str
    what: str            # physical reading, a noun phrase
    signature: str       # its residual signature in words
    hook: str            # the registry hook it acts through
    function: Callable   # that hook
    sign: int = 0        # +1: only positive values are physical; 0: either sign
    catalogue: str | None = None   # the catalogue effect it is a member of
    patterns: tuple = ()           # pattern keys (beltid.effects.registry.PATTERNS)
    typical: float = 1.0           # scale for the optimiser
    position_m: float | None = None  # point masses: the grid position
    extra_params: tuple = field(default=())   # (name, unit, lower, upper) fitted beside it

    @property
    def label(self) -> str:
        return self.name if self.position_m is None else f"{self.name}@{self.position_m:.4g}m"


FREQUENCY_TERMS = (
    Term("foundation", "k_f_N_m2", "N/m^2", "a distributed elastic support under the span",
         "every mode raised by the same omega^2 = k_f/rho: most at mode 1 and low tension",
         "matrices", foundation_matrices, sign=+1, patterns=("tension", "mode", "offset"),
         typical=1e3),
    Term("EI-tension", "inv_F0_1_N", "1/N",
         "a bending stiffness that grows with tension, EI(F) = EI0 (1 + F/F0)",
         "the bending share of the higher modes grows with tension",
         "matrices", ei_tension_matrices, patterns=("tension", "mode_squared"), typical=1e-3),
    Term("EI-mode", "l2_m2", "m^2",
         "a bending stiffness that depends on the mode number, EI_k = EI (1 + l2 (k pi/L)^2) "
         "(shear, rotary inertia or a layered section)",
         "the error grows faster than mode number squared", "matrices", ei_mode_matrices,
         patterns=("mode_squared", "mode"), typical=1e-4),
    Term("tension-scale", "ds", "1", "a span force proportional to the written one, F (1 + ds)",
         "mode 1 off at every tension by the same fraction", "effective_tension", tension_scale,
         catalogue="tension-offset", patterns=("tension", "offset"), typical=1e-2),
    Term("tension-shift", "dF_N", "N", "a span force offset from the written one, F + dF",
         "an error that falls with tension", "effective_tension", tension_shift,
         catalogue="tension-offset", patterns=("tension",), typical=10.0),
    Term("end-springs", "k_theta_Nm_per_rad", "N m/rad", "rotational springs at both span ends",
         "every mode too low by a similar fraction that falls with tension", "end_springs",
         end_springs, sign=+1, catalogue="end-restraint", patterns=("offset", "tension"),
         typical=1.0),
    Term("bending", "EI_Nm2", "N m^2", "a bending stiffness (whole belt) the model lacks",
         "the error grows with mode number squared", "matrices", bending_matrices, sign=+1,
         catalogue="bending-stiffness", patterns=("mode_squared", "mode"), typical=1e-2),
    Term("mass-per-length", "drho_kg_m", "kg/m", "a mass per length different from the config's",
         "every frequency off by about the same fraction", "matrices", mass_matrices,
         patterns=("offset",), typical=1e-3),
    Term("span-length", "dL_m", "m", "a vibrating span length different from the config's",
         "every frequency off by about the same fraction, the bending share twice as much",
         "effective_length", span_length, patterns=("offset",), typical=1e-3),
)

#: Positions of the point-mass grid, as fractions of the span: a symmetric span cannot tell x
#: from L - x, so the grid covers the left half.
MASS_GRID = tuple(np.round(np.arange(1, 11) / 20.0, 4))


def point_mass_terms(span_m: float) -> tuple:
    """The point mass of the library on its grid (one term per position, the mass the parameter;
    the exact refit frees the position too)."""
    return tuple(Term("point-mass", "mass_kg", "kg", "a point mass on the span",
                      "the modes shifted by amounts that depend on where the mass sits",
                      "point_masses", point_mass, sign=+1, catalogue="added-mass",
                      patterns=("mode", "offset"), typical=1e-2,
                      position_m=float(g * span_m),
                      extra_params=(("position_m", "m", 0.0, float(span_m)),))
                 for g in MASS_GRID)


def frequency_library(span_m: float) -> tuple:
    """Every frequency term, the point masses last. Where two terms move the frequencies the same
    way (a mass-per-length error, a span-length error and a tension scale do, once EI is fitted),
    discover keeps the first in this order and names the others as indistinguishable from it."""
    return FREQUENCY_TERMS + point_mass_terms(span_m)


__all__ = ["Term", "FREQUENCY_TERMS", "MASS_GRID", "frequency_library", "point_mass_terms"]
