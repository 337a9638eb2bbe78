"""The ``drive`` model for the fits: upper-span natural frequencies of the two-pulley ANCF belt
drive (docs/model.md §0, §4.2), pre-tensioned to the span force F, from the simulator
:mod:`beltid.ancf` (linearised modes about the static equilibrium). The free-response (time) route is
:class:`beltid.models.drive_time.FreeResponseSolver`.

Runs at different tensions are independent: they go through the executor seam
(:mod:`beltid.executor`), in parallel with ``jobs > 1``. Results are cached per
(tension, EI, point masses), because least squares revisits points, and each tension keeps the
static equilibria it has solved: a new EI starts from the one at the nearest EI (continuation,
``build_drive(initial_state=...)``: 1-3 Newton iterations per static solve instead of 8-15).
The frequencies do not depend on the start beyond ~1e-8 relative (the round-off floor of the
absolute-coordinate statics). With the linearised method the fit sees a C^1 interpolant between
exact solves on a 2 % lattice in EI (see :class:`DriveFrequencySolver`), so that its
finite-difference derivatives are free of that round-off noise.
"""

from __future__ import annotations

import numpy as np

from beltid.errors import InputError
from beltid.executor import Executor


def drive_options(cfg, elements=None) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` from a config (whole-belt SI): the
    belt's EA, cA, rho (:func:`beltid.io.config.material`) and the rig/simulator settings
    (:func:`beltid.io.config.drive_rig_options`); EI is the fit's parameter."""
    from beltid.io.config import drive_rig_options, material

    n = int(elements if elements is not None else cfg["simulator"]["elements"])
    if n < 8:
        raise InputError(f"the drive needs at least 8 belt elements, got {n}", column="--elements")
    mat = material(cfg)
    return dict(n_elements=n, EA=mat["EA"], cA=mat["cA"], rho=mat["rho"], **drive_rig_options(cfg))


def _solve_linear(task):
    """(F, EI, masses, n_modes, options, pairs, start) -> (upper-span frequencies (Hz) by
    linearised modes, the static state to continue from).

    Module-level so that a process pool can pickle it."""
    from beltid.ancf import StaticState, build_drive, upper_span_frequencies

    F, EI, masses, n, opts, pairs, start = task
    # build_drive restarts cold itself if the continuation fails or ends implausibly
    system = build_drive(F, EI=EI, point_masses=[(x, m) for m, x in masses], initial_state=start,
                         **opts)
    method = "dominant" if masses else pairs  # a point mass breaks the top/bottom symmetry
    f = upper_span_frequencies(system, n, method=method)
    st = system.info["static_state"]
    light = StaticState(st.q_full, st.q, st.residual_norm, st.iterations,
                        {k: st.info[k] for k in ("belt_length_m", "mesh_X")})
    return f, light


class DriveFrequencySolver:
    """Callable (tension_N, mode, EI_Nm2 whole belt, masses [(kg, m)]) -> frequencies (Hz).

    ``lattice`` (default 0.02; 0 or None: off, every EI solved exactly): with the linearised
    method the drive is solved exactly at EI on the geometric lattice EI_k = 1e-3 (1 + lattice)^k
    N m^2, and in between the frequencies are the cubic Hermite interpolant in ln EI with
    central-difference slopes (Catmull-Rom; C^1, exact at the nodes). Why: the exact
    frequencies are smooth in EI but carry ~5e-9 relative round-off noise (the absolute-coordinate
    statics settle only to ~1e-12 m in their soft directions, and the contact edge amplifies
    that), while least squares differentiates them with steps of ~1.5e-8 N m^2/rib (~1e-7
    relative change of f): near the optimum the finite-difference gradient was noise and fits
    stopped anywhere within ~0.3 sigma. The interpolant's derivative is noise-free; its error
    vs the exact model is < 1e-7 relative (measured, NOTES.md), far below the discretisation
    error. ``interpolation_nodes`` counts the exact lattice solves.
    """

    LATTICE_ORIGIN = 1e-3              # N m^2 (whole belt): EI of lattice node 0

    def __init__(self, cfg, elements=None, jobs=1, lattice=0.02):
        if lattice is not None and not (lattice == 0 or 1e-4 <= lattice <= 0.5):
            raise InputError(f"drive lattice ratio must be 0 (off) or in [1e-4, 0.5], got {lattice!r}")
        self.options = drive_options(cfg, elements)
        self.pairs = str(cfg["simulator"].get("mode_pairs", "weighted"))
        self.executor = Executor(jobs, desc="drive model")
        self.lattice = float(lattice) if lattice else 0.0
        self.cache: dict = {}
        self.nodes: dict = {}            # (tension, masses, n_modes, k) -> frequencies at lattice node k
        self.states: dict = {}           # (tension, masses) -> [(EI, StaticState)] for continuation
        self.n_solves = 0

    # ---- exact solves --------------------------------------------------------------------------
    def _solve(self, jobs, masses, n_modes):
        """Exact solves of [(F, EI)] (linear method), with continuation; returns their frequencies."""
        tasks = [(F, EI, masses, n_modes, self.options, self.pairs, self._start(F, EI, masses))
                 for F, EI in jobs]
        out = []
        for (F, EI), (f, state) in zip(jobs, self.executor.map(_solve_linear, tasks)):
            self.states.setdefault((F, masses), []).append((EI, state))
            out.append(np.asarray(f))
        self.n_solves += len(jobs)
        return out

    def _start(self, F, EI, masses):
        """The stored equilibrium at this tension nearest in log EI (None before the first)."""
        done = self.states.get((F, masses))
        if not done or not EI > 0:
            return None
        k = int(np.argmin([abs(np.log(E / EI)) if E > 0 else np.inf for E, _ in done]))
        return done[k][1]

    def _node_EI(self, k):
        return self.LATTICE_ORIGIN * np.exp(k * np.log1p(self.lattice))

    # ---- public --------------------------------------------------------------------------------
    def frequencies(self, tensions, EI, masses=(), n_modes=3) -> dict:
        """{tension: array of the first n_modes upper-span frequencies (Hz)}."""
        masses = tuple((float(m), float(x)) for m, x in masses)
        EI = float(EI)
        Fs = list(dict.fromkeys(float(F) for F in tensions))
        todo = [F for F in Fs if (F, EI, masses, n_modes) not in self.cache]
        if todo:
            if not self.lattice or not EI > 0:
                for F, f in zip(todo, self._solve([(F, EI) for F in todo], masses, n_modes)):
                    self.cache[(F, EI, masses, n_modes)] = f
            else:
                self._interpolate(todo, EI, masses, n_modes)
        return {float(F): self.cache[(float(F), EI, masses, n_modes)] for F in tensions}

    def _interpolate(self, todo, EI, masses, n_modes):
        du = np.log1p(self.lattice)
        x = np.log(EI / self.LATTICE_ORIGIN) / du
        k = int(np.floor(x))
        t = x - k
        if t < 1e-12 or t > 1 - 1e-12:            # on a node (to round-off)
            k, t = int(round(x)), 0.0
            ks = [k]
        else:
            ks = [k - 1, k, k + 1, k + 2]
        need = [(F, j) for F in todo for j in ks if (F, masses, n_modes, j) not in self.nodes]
        if need:
            for (F, j), f in zip(need, self._solve([(F, self._node_EI(j)) for F, j in need],
                                                   masses, n_modes)):
                self.nodes[(F, masses, n_modes, j)] = f
        for F in todo:
            p = [self.nodes[(F, masses, n_modes, j)] for j in ks]
            if t == 0.0:
                f = p[0]
            else:
                m1, m2 = 0.5 * (p[2] - p[0]), 0.5 * (p[3] - p[1])
                t2, t3 = t * t, t * t * t
                f = ((2 * t3 - 3 * t2 + 1) * p[1] + (t3 - 2 * t2 + t) * m1
                     + (-2 * t3 + 3 * t2) * p[2] + (t3 - t2) * m2)
            self.cache[(F, EI, masses, n_modes)] = np.asarray(f)

    @property
    def interpolation_nodes(self) -> int:
        return len(self.nodes)

    def __call__(self, tension_N, mode, EI, masses=()):
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        res = self.frequencies(np.unique(F), EI, masses, int(mode.max()))
        return np.array([res[float(Fk)][m - 1] for Fk, m in zip(F, mode)])

    def close(self):
        self.executor.close()
