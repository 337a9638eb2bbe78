"""The planar ANCF belt simulator (docs/model.md §1-§3): pure numpy/scipy, no files, no printing.

Top-level API (whole-belt SI units: N, N s, N m^2, kg/m, m, kg, Hz)::

    build_span(tension, span_length, n_elements, ...)        -> MechanicalSystem   (pinned span)
    build_belt_weight(length, mass, n_elements, ...)         -> MechanicalSystem   (belt-weight specimen)
    build_drive(tension, n_elements, ...)                    -> MechanicalSystem   (two-pulley drive, in equilibrium)
    solve_static(system)                                     -> StaticState
    linearise(system, state=None, eta=0, rayleigh="bending") -> LinearModel (M, K, C)
    modes(system_or_linear, n, damped=False)                 -> Modes (frequency_Hz, damping_ratio, kind, ...)
    upper_span_frequencies(system_or_linear, n)              -> ndarray (Hz)
    frf(system_or_linear, freqs_Hz, force_at, response_at)   -> complex ndarray (m/N)
    span_point(system, distance)                             -> material coordinate (m) on the upper span

Time integration of the same systems: :mod:`beltid.ancf.integrate` (rk4, lsoda, generalized_alpha).
"""

from .analytic import one_dof_from_EA, pinned_span_frequencies, stretch_from_tension
from .builders import RIG, build_belt_weight, build_span, span_point
from .drive import build_drive
from .frf import frf, frf_vectors, point_vectors
from .linearise import LinearModel, linearise
from .modes import KINDS, Modes, modes, upper_span_frequencies
from .static import StaticState, solve_static
from .system import BeltProperties, MechanicalSystem

__all__ = [
    "RIG", "BeltProperties", "MechanicalSystem", "StaticState", "LinearModel", "Modes", "KINDS",
    "build_span", "build_belt_weight", "build_drive", "span_point", "solve_static", "linearise",
    "modes", "upper_span_frequencies", "frf", "frf_vectors", "point_vectors",
    "pinned_span_frequencies", "one_dof_from_EA", "stretch_from_tension",
]
