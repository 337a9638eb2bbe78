"""The ``drive`` model for the fits: upper-span natural frequencies of the two-pulley ANCF belt
drive (MODEL.md §0, §4.2), pre-tensioned to the span force F, from the simulator
:mod:`beltid.ancf` (linearised modes about the static equilibrium, or the free response after a
transverse release of the upper span, ``method="time"``).

Runs at different tensions are independent: they go through the executor seam
(:mod:`beltid.executor`), in parallel with ``jobs > 1``. Results are cached per
(tension, EI, point masses), because least squares revisits points.
"""

from __future__ import annotations

import numpy as np

from beltid import units
from beltid.errors import InputError
from beltid.executor import Executor


def drive_options(cfg, elements=None) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` from a config (whole-belt SI)."""
    b, r, s = cfg["belt"], cfg["rig"], cfg["simulator"]
    n = int(elements if elements is not None else s["elements"])
    if n < 8:
        raise InputError(f"the drive needs at least 8 belt elements, got {n}", column="--elements")
    return dict(
        n_elements=n, graded=bool(s["graded"]),
        EA=units.to_whole_belt(float(b["EA_N_per_rib"]), b["ribs"]),
        cA=units.to_whole_belt(float(b["cA_Ns_per_rib"]), b["ribs"]),
        rho=float(b["mass_per_length_kg_m"]),
        pulley_radius=float(r["pulley_radius_m"]), center_distance=float(r["center_distance_m"]),
        mu=float(r["friction"]), friction=str(s["friction"]), pulleys=str(s["pulleys"]),
        pulley_inertia=float(s["pulley_inertia_kg_m2"]),
    )


def _solve_linear(task):
    """(F, EI, masses, n_modes, options, pairs) -> upper-span frequencies (Hz) by linearised modes.

    Module-level so that a process pool can pickle it."""
    from beltid.ancf import build_drive, upper_span_frequencies

    F, EI, masses, n, opts, pairs = task
    system = build_drive(F, EI=EI, point_masses=[(x, m) for m, x in masses], **opts)
    method = "dominant" if masses else pairs  # a point mass breaks the top/bottom symmetry
    return upper_span_frequencies(system, n, method=method)


class DriveFrequencySolver:
    """Callable (tension_N, mode, EI_Nm2 whole belt, masses [(kg, m)]) -> frequencies (Hz)."""

    def __init__(self, cfg, method="linear", elements=None, jobs=1):
        if method not in ("linear", "time"):
            raise InputError(f"unknown method '{method}' (linear | time)", column="--method")
        self.method = method
        self.options = drive_options(cfg, elements)
        self.pairs = str(cfg["simulator"].get("mode_pairs", "weighted"))
        self.executor = Executor(jobs, desc="drive model")
        self.cache: dict = {}
        self.n_solves = 0

    def frequencies(self, tensions, EI, masses=(), n_modes=3) -> dict:
        """{tension: array of the first n_modes upper-span frequencies (Hz)}."""
        masses = tuple((float(m), float(x)) for m, x in masses)
        todo = [F for F in dict.fromkeys(float(F) for F in tensions)
                if (F, float(EI), masses, n_modes) not in self.cache]
        if todo:
            solve = _solve_linear if self.method == "linear" else _solve_time
            tasks = [(F, float(EI), masses, n_modes, self.options, self.pairs) for F in todo]
            for F, f in zip(todo, self.executor.map(solve, tasks)):
                self.cache[(F, float(EI), masses, n_modes)] = np.asarray(f)
            self.n_solves += len(todo)
        return {float(F): self.cache[(float(F), float(EI), masses, n_modes)] for F in tensions}

    def __call__(self, tension_N, mode, EI, masses=()):
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        res = self.frequencies(np.unique(F), EI, masses, int(mode.max()))
        return np.array([res[float(Fk)][m - 1] for Fk, m in zip(F, mode)])

    def close(self):
        self.executor.close()


def _solve_time(task):
    """Upper-span frequencies (Hz) from the free response after a transverse release."""
    from beltid.models.simulate import free_response_frequencies  # noqa: F401  (see simulate)

    F, EI, masses, n, opts, pairs = task
    return free_response_frequencies(F, EI, masses, n, opts)
