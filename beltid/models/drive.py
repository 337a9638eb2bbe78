"""The ``drive`` model for the fits: upper-span natural frequencies of the two-pulley ANCF belt
drive (MODEL.md §0, §4.2), pre-tensioned to the span force F, from the simulator
:mod:`beltid.ancf` (linearised modes about the static equilibrium, or the free response after a
transverse release of the upper span, ``method="time"``).

Runs at different tensions are independent: they go through the executor seam
(:mod:`beltid.executor`), in parallel with ``jobs > 1``. Results are cached per
(tension, EI, point masses), because least squares revisits points, and each tension keeps the
static equilibria it has solved: a new EI starts from the one at the nearest EI (continuation,
``build_drive(initial_state=...)``: 1-3 Newton iterations per static solve instead of 8-15).
The frequencies do not depend on the start beyond ~1e-9 relative (the round-off floor of the
absolute-coordinate statics).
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
    """(F, EI, masses, n_modes, options, pairs, start) -> (upper-span frequencies (Hz) by
    linearised modes, the static state to continue from).

    Module-level so that a process pool can pickle it."""
    from beltid.ancf import StaticState, build_drive, upper_span_frequencies
    from beltid.errors import ConvergenceError

    F, EI, masses, n, opts, pairs, start = task
    pm = [(x, m) for m, x in masses]
    try:
        system = build_drive(F, EI=EI, point_masses=pm, initial_state=start, **opts)
    except ConvergenceError:
        if start is None:
            raise
        system = build_drive(F, EI=EI, point_masses=pm, **opts)     # cold start
    method = "dominant" if masses else pairs  # a point mass breaks the top/bottom symmetry
    f = upper_span_frequencies(system, n, method=method)
    st = system.info["static_state"]
    light = StaticState(st.q_full, st.q, st.residual_norm, st.iterations,
                        {"belt_length_m": st.info["belt_length_m"]})
    return f, light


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
        self.states: dict = {}           # (tension, masses) -> [(EI, StaticState)] for continuation
        self.n_solves = 0

    def frequencies(self, tensions, EI, masses=(), n_modes=3) -> dict:
        """{tension: array of the first n_modes upper-span frequencies (Hz)}."""
        masses = tuple((float(m), float(x)) for m, x in masses)
        todo = [F for F in dict.fromkeys(float(F) for F in tensions)
                if (F, float(EI), masses, n_modes) not in self.cache]
        if todo:
            if self.method == "linear":
                tasks = [(F, float(EI), masses, n_modes, self.options, self.pairs,
                          self._start(F, float(EI), masses)) for F in todo]
                for F, (f, state) in zip(todo, self.executor.map(_solve_linear, tasks)):
                    self.cache[(F, float(EI), masses, n_modes)] = np.asarray(f)
                    self.states.setdefault((F, masses), []).append((float(EI), state))
            else:
                tasks = [(F, float(EI), masses, n_modes, self.options, self.pairs) for F in todo]
                for F, f in zip(todo, self.executor.map(_solve_time, tasks)):
                    self.cache[(F, float(EI), masses, n_modes)] = np.asarray(f)
            self.n_solves += len(todo)
        return {float(F): self.cache[(float(F), float(EI), masses, n_modes)] for F in tensions}

    def _start(self, F, EI, masses):
        """The stored equilibrium at this tension nearest in log EI (None before the first)."""
        done = self.states.get((F, masses))
        if not done or not EI > 0:
            return None
        k = int(np.argmin([abs(np.log(E / EI)) if E > 0 else np.inf for E, _ in done]))
        return done[k][1]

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
