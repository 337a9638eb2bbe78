"""``beltid simulate``: run one solution of a model built from a config (docs/model.md §3).

:func:`simulate` dispatches to :func:`~beltid.models.solutions.run_static`,
:func:`~beltid.models.solutions.run_modes`, :func:`~beltid.models.free.run_free` and
:func:`~beltid.models.solutions.run_frf`. The model is built by :mod:`beltid.models.build`, the
virtual experiments are in :mod:`beltid.models.virtual_rig`.
"""

from __future__ import annotations

from beltid.defaults import FRF_METHODS, INTEGRATORS, MODELS, SOLUTIONS
from beltid.errors import InputError
from beltid.io.config import material
from beltid.models.build import SimModel, build_model, default_force_point
from beltid.models.free import run_free
from beltid.models.solutions import run_frf, run_modes, run_static
from beltid.result import FitResult


def simulate(solution, cfg, model="drive", **options) -> FitResult:
    """Run ``solution`` (static, modes, free, frf) of ``model`` with ``options`` (see run_*)."""
    runners = {"static": run_static, "modes": run_modes, "free": run_free, "frf": run_frf}
    if solution not in runners:
        raise InputError(f"unknown solution {solution!r}; choose one of {', '.join(SOLUTIONS)}")
    return runners[solution](cfg, model, **options)


__all__ = ["MODELS", "SOLUTIONS", "INTEGRATORS", "FRF_METHODS", "SimModel", "build_model", "material",
           "default_force_point", "run_static", "run_modes", "run_free", "run_frf", "simulate"]
