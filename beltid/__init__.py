"""beltid: identification of flexible-belt material parameters with an ANCF belt-drive model inside.

The Python API (:mod:`beltid.api`): ``beltid.fit_longitudinal``, ``beltid.fit_ei``,
``beltid.fit_rayleigh``, ``beltid.fit_frf``, ``beltid.diagnose``, ``beltid.discover``,
``beltid.new_effect_package``, ``beltid.frequencies``,
``beltid.frf``, ``beltid.circle_fit``, ``beltid.simulate`` take paths, DataFrames or arrays and
return a :class:`beltid.result.FitResult` (``.to_frame()``, ``.to_dict()``);
``beltid.load_config`` the typed, validated config. Bad input raises
:class:`beltid.errors.InputError` (a ValueError) naming the parameter, a fit that does not
converge :class:`beltid.errors.ConvergenceError`.
"""

import sys as _sys

if _sys.argv and _sys.argv[0].replace("\\", "/").rsplit("/", 1)[-1] in ("beltid", "beltid.exe"):
    # the beltid program: from its first import on, Ctrl-C exits 130 without a traceback
    from beltid.cli.interrupts import install as _install_sigint

    _install_sigint()
    # and one BLAS thread for the whole process, set before numpy loads OpenBLAS (beltid.threads)
    from beltid.threads import single_threaded_process as _single

    _single()

from beltid._version import __version__  # noqa: E402
from beltid.api import (circle_fit, diagnose, discover, fit_ei, fit_frf,  # noqa: E402
                        fit_longitudinal, fit_rayleigh, frequencies, frf, load_config,
                        new_effect_package, simulate)
from beltid.errors import BeltidError, ConvergenceError, InputError  # noqa: E402

__all__ = ["__version__", "fit_longitudinal", "fit_ei", "fit_rayleigh", "fit_frf", "diagnose",
           "discover", "new_effect_package", "frequencies", "frf", "circle_fit", "simulate", "load_config", "InputError",
           "ConvergenceError", "BeltidError"]
