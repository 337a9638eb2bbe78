"""beltid: identification of flexible-belt material parameters with an ANCF belt-drive model inside.

The Python API (:mod:`beltid.api`): ``beltid.fit_longitudinal``, ``beltid.fit_ei``,
``beltid.frequencies``, ``beltid.frf``, ``beltid.circle_fit``, ``beltid.simulate`` (and
``beltid.fit_rayleigh`` where present) take paths, DataFrames or arrays and return a
:class:`beltid.result.FitResult`; bad input raises :class:`beltid.errors.InputError`.
"""

from beltid._version import __version__
from beltid.api import circle_fit, fit_ei, fit_longitudinal, frequencies, frf, load_config, simulate
from beltid.errors import BeltidError, ConvergenceError, InputError

__all__ = ["__version__", "fit_longitudinal", "fit_ei", "frequencies", "frf", "circle_fit",
           "simulate", "load_config", "InputError", "ConvergenceError", "BeltidError"]
