"""beltid: identification of flexible-belt material parameters with an ANCF belt-drive model inside.

The Python API (:mod:`beltid.api`): ``beltid.fit_longitudinal``, ``beltid.fit_ei``,
``beltid.frequencies``, ``beltid.frf``, ``beltid.circle_fit``, ``beltid.simulate`` (and
``beltid.fit_rayleigh`` where present) take paths, DataFrames or arrays and return a
:class:`beltid.result.FitResult`; bad input raises :class:`beltid.errors.InputError`.
"""

import sys as _sys

if _sys.argv and _sys.argv[0].replace("\\", "/").rsplit("/", 1)[-1] in ("beltid", "beltid.exe"):
    # the beltid program: from its first import on, Ctrl-C exits 130 without a traceback
    from beltid.cli.interrupts import install as _install_sigint

    _install_sigint()

from beltid._version import __version__  # noqa: E402
from beltid.api import circle_fit, fit_ei, fit_longitudinal, frequencies, frf, load_config, simulate
from beltid.errors import BeltidError, ConvergenceError, InputError

__all__ = ["__version__", "fit_longitudinal", "fit_ei", "frequencies", "frf", "circle_fit",
           "simulate", "load_config", "InputError", "ConvergenceError", "BeltidError"]
