"""The drive model's free-response (time) route for the fits (docs/model.md §4.2): upper-span
frequencies of the two-pulley drive from the virtual rig's pluck release, one integration per
tension through the executor seam. The linearised route is :mod:`beltid.models.drive`.
"""

from __future__ import annotations

import copy

import numpy as np

from beltid import units
from beltid.executor import Executor
from beltid.io.config import Config
from beltid.models.free import run_free


def free_response_frequencies(cfg, tension_N, EI_Nm2, masses=(), n_modes=3, t_end=0.3):
    """First ``n_modes`` upper-span frequencies (Hz) of the drive by the reference method of
    docs/model.md §4.2: displace the upper span, release, integrate (generalised-alpha), extract the
    frequencies of the free response at the span sensors. ``EI_Nm2`` whole belt; ``masses``
    [(kg, m from the left tangent point)]. Per mode the sensor with the smallest frequency
    uncertainty is taken; a mode no sensor shows is NaN (the fit then reports failure)."""
    c = Config(copy.deepcopy(dict(cfg)), getattr(cfg, "text", ""))
    c["belt"]["EI_Nm2_per_rib"] = units.to_per_rib(float(EI_Nm2), c["belt"]["ribs"])
    c["effects"] = {}   # the fit's effects arrive applied: span force and point masses
    r = run_free(c, "drive", tension_N=float(tension_N), n_modes=int(n_modes), t_end=float(t_end),
                 point_masses=tuple((float(m), float(x)) for m, x in masses))
    t = r.tables["frequencies"]
    u = np.asarray(r.extra["frequency_uncertainty_Hz"], dtype=float)
    out = np.full(int(n_modes), np.nan)
    for k in range(1, int(n_modes) + 1):
        sel = (t.keys["mode"] == k) & np.isfinite(t.measured) & np.isfinite(u)
        if sel.any():
            i = np.flatnonzero(sel)[np.argmin(u[sel])]
            out[k - 1] = t.measured[i]
    return out


def _free_task(task):
    cfg, F, EI, masses, n = task
    return free_response_frequencies(cfg, F, EI, masses, n)


class FreeResponseSolver:
    """Callable (tension_N, mode, EI_Nm2 whole belt, masses) -> frequencies (Hz) of the drive by
    the free-response route, one integration per tension through the executor seam (cached)."""

    def __init__(self, cfg, elements=None, jobs=1):
        self.cfg = Config(copy.deepcopy(dict(cfg)), getattr(cfg, "text", ""))
        if elements is not None:
            self.cfg["simulator"]["elements"] = int(elements)
        self.executor = Executor(jobs, desc="drive free response")
        self.cache = {}
        self.n_solves = 0

    def __call__(self, tension_N, mode, EI, masses=()):
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        n = int(mode.max())
        masses = tuple((float(m), float(x)) for m, x in masses)
        todo = [Fk for Fk in dict.fromkeys(F.tolist()) if (Fk, float(EI), masses, n) not in self.cache]
        if todo:
            res = self.executor.map(_free_task, [(self.cfg, Fk, float(EI), masses, n) for Fk in todo])
            for Fk, f in zip(todo, res):
                self.cache[(Fk, float(EI), masses, n)] = np.asarray(f)
            self.n_solves += len(todo)
        return np.array([self.cache[(Fk, float(EI), masses, n)][m - 1] for Fk, m in zip(F.tolist(), mode)])

    def close(self):
        self.executor.close()
