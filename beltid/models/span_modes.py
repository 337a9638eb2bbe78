"""The span model's natural frequencies f_1, f_2, ... at a tension, for numbering the peaks of
records by the mode they are (:mod:`beltid.signal.mode_numbers`) and for checking the ``mode``
column of a table against the model (``fit-ei``, ``fit-rayleigh``).

From the config: span length ``rig.center_distance_m``, whole-belt rho and EI (``[belt]``).
A free response (pluck, ``beltid frequencies``) is the bare span: equation (11). A shaker test
(``beltid circle-fit``, ``fit-rayleigh``) carries the transducer ``rig.transducer_mass_kg`` at
the excitation point (the rule of ``beltid simulate`` and of the Rayleigh fit,
:func:`beltid.models.build.default_force_point`): the FE span with that point mass
(:func:`beltid.models.span.frequencies_fe`), which lowers the modes with a large amplitude
there (20 g at L_sp/20 on the 5PK1200: mode 3 from 190.8 to 163 Hz at 396 N).
"""

from __future__ import annotations

import numpy as np

from beltid.io.config import material, number
from beltid.models.span import frequencies_eq11, frequencies_fe

#: Modes predicted: up to this factor above the highest frequency asked about (at least 3).
OVERSHOOT = 1.3
MAX_MODES = 60


class SpanModes:
    """``modes(tension_N, f_max_Hz)`` -> the model's natural frequencies f_1 < f_2 < ... (Hz),
    enough of them to pass ``OVERSHOOT`` x ``f_max_Hz``. ``shaker``: with the transducer mass
    (module docstring); ``transducer_kg``: override of ``rig.transducer_mass_kg``."""

    def __init__(self, cfg, *, shaker: bool, transducer_kg: float | None = None):
        mat = material(cfg)
        self.rho, self.EI = mat["rho"], mat["EI"]
        self.span_m = number(cfg, "rig.center_distance_m", positive=True)
        self.masses = ()
        if shaker:
            from beltid.models.build import default_force_point

            m = (number(cfg, "rig.transducer_mass_kg", nonneg=True) if transducer_kg is None
                 else float(transducer_kg))
            if m > 0:
                x = default_force_point(cfg, self.span_m, [], None, "span")
                self.masses = ((m, float(x)),)
        self.shaker = bool(shaker)

    @property
    def description(self) -> str:
        what = (f"FE span with the {1e3 * self.masses[0][0]:g} g transducer at "
                f"{self.masses[0][1]:g} m" if self.masses else "equation (11)")
        return f"config span model ({what})"

    def __call__(self, tension_N: float, f_max_Hz: float) -> np.ndarray:
        F = float(tension_N)
        f1 = float(frequencies_eq11(F, 1, self.span_m, self.rho, self.EI))
        n = int(np.clip(np.ceil(OVERSHOOT * float(f_max_Hz) / f1) + 1, 3, MAX_MODES))
        k = np.arange(1, n + 1)
        if not self.masses:
            return frequencies_eq11(np.full(n, F), k, self.span_m, self.rho, self.EI)
        return frequencies_fe(np.full(n, F), k, self.span_m, self.rho, self.EI,
                              masses=self.masses)


__all__ = ["SpanModes"]
