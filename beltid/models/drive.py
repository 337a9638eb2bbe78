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
absolute-coordinate statics). With the linearised method a fit of EI sees a C^1 interpolant between
exact solves on a 20 % lattice in EI (see :class:`DriveFrequencySolver`), so that its derivatives
are free of that round-off noise; a fit with further parameters solves every iterate exactly
(:meth:`DriveFrequencySolver.exact_solves`).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from beltid.errors import InputError
from beltid.executor import Executor
from beltid.io.config import settings_of


def drive_options(cfg, elements=None) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` from a config (whole-belt SI): the
    belt's EA, cA, rho (:func:`beltid.io.config.material`) and the rig/simulator settings
    (:func:`beltid.io.config.drive_rig_options`); EI is the fit's parameter."""
    from beltid.io.config import drive_rig_options, material

    n = int(elements if elements is not None else settings_of(cfg).simulator.elements)
    if n < 8:
        raise InputError(f"the drive needs at least 8 belt elements, got {n}", column="--elements")
    mat = material(cfg)
    return dict(n_elements=n, EA=mat["EA"], cA=mat["cA"], rho=mat["rho"], **drive_rig_options(cfg))


class ContinuationState(NamedTuple):
    """A solved drive's static state as plain data (the fields of
    :class:`beltid.ancf.static.StaticState`, which :func:`beltid.ancf.build_drive` accepts as
    ``initial_state``). Workers return it instead of a StaticState because unpickling that class
    imports the simulator (numba, ~0.5 s) into the fitting process, which never runs it: measured
    with ``--jobs 2``, the import held the parent's GIL and the pool's feeder thread idled both
    workers for 0.46 s."""

    q_full: np.ndarray
    q: np.ndarray
    residual_norm: float
    iterations: int
    info: dict


def continuation_state(system, **info) -> ContinuationState:
    """The static state of a drive solved by :func:`beltid.ancf.build_drive` as plain data: its
    coordinates, belt length and mesh (what a continuation needs), with ``info`` added."""
    st = system.info["static_state"]
    return ContinuationState(st.q_full, st.q, st.residual_norm, st.iterations,
                             {**{k: st.info[k] for k in ("belt_length_m", "mesh_X")}, **info})


def _solve_linear(task):
    """(F, EI, masses, n_modes, options, pairs, start[, derivative]) -> (upper-span frequencies
    (Hz) by linearised modes, their derivatives d f/d EI (Hz per N m^2, whole belt; None without
    ``derivative``), the static state to continue from; with ``derivative`` a dict of flags
    the state's ``info`` holds ``df_dF`` (Hz/N), ``df_dm`` (Hz/kg), ``df_dx`` (Hz/m) where asked,
    None where not).

    ``start``: a :class:`ContinuationState` of the same tension (continuation), optionally carrying a
    first-order predictor (``info["predictor"] = (EI, dq/dEI, dL/dEI)``, from a solve with the
    derivative): the start is then q + dq d and L + dL d with d = 2 sqrt(EI_0) (sqrt(EI) -
    sqrt(EI_0)) (first order in sqrt(EI), :func:`_predicted_start`), already on the new
    lift-off mesh (the derivative includes the mesh motion), so Newton only corrects a
    second-order error. Module-level so that a process pool can pickle it."""
    from beltid.ancf import build_drive, upper_span_frequencies

    F, EI, masses, n, opts, pairs, start = task[:7]
    # True (d f/d EI), or a dict of flags for more: {"tension": d f/d F, "masses": d f/d m,
    # "positions": d f/d x of the point masses}
    derivative = task[7] if len(task) > 7 else False
    start = _predicted_start(start, EI)
    # build_drive restarts cold itself if the continuation fails or ends implausibly
    system = build_drive(F, EI=EI, point_masses=[(x, m) for m, x in masses], initial_state=start,
                         **opts)
    method = "dominant" if masses else pairs  # a point mass breaks the top/bottom symmetry
    info = {}
    df = None
    if derivative and EI > 0:
        from beltid.models.drive_sensitivity import upper_span_sensitivity

        flags = derivative if isinstance(derivative, dict) else {}
        f, df, extra = upper_span_sensitivity(system, n, method=method, full_output=True,
                                              tension=bool(flags.get("tension")),
                                              masses=bool(flags.get("masses")) and bool(masses),
                                              positions=bool(flags.get("positions")) and bool(masses))
        info["predictor"] = (float(EI), extra["dq"], float(extra["dL"]))
        if flags:
            info["df_dF"] = None if extra["df_dF"] is None else np.asarray(extra["df_dF"])
            for key in ("df_dm", "df_dx"):
                info[key] = (None if extra[key] is None else [np.asarray(d) for d in extra[key]])
    else:
        f = upper_span_frequencies(system, n, method=method)
    return np.asarray(f), df, continuation_state(system, **info)


def warm_up_worker(options, pairs):
    """A worker's start-up before its first drive solve: imports the simulator and loads numba's
    cached kernels by solving the drive of ``options`` (:func:`drive_options`) cut to 16
    elements, one mode, with the EI derivative, so that every code path of :func:`_solve_linear`
    has run once. Measured in a fresh process: the first 96-element solve took 1.27 s against
    0.29 s for the next; after this warm-up (1.1 s) it takes 0.29 s. Run in each worker while the
    fitting process is still reading its input (:func:`start_pool`)."""
    _solve_linear((300.0, 0.01, (), 1, dict(options, n_elements=16), pairs, None, True))


def start_pool(cfg, jobs, elements=None, desc="drive model"):
    """An :class:`beltid.executor.Executor` of ``jobs`` processes for the drive solves of ``cfg``
    (``elements`` as in :func:`drive_options`), started now with :func:`warm_up_worker` (None
    for one job): the workers' ~1 s of start-up then overlaps the caller's imports and input
    reading. Pass it to the solvers' ``executor`` and close it when done."""
    if jobs is None or int(jobs) <= 1:
        return None
    from functools import partial

    # the fitting process imports scipy's sparse linear algebra too (scipy.optimize does): here,
    # before the fork, it is imported once for all three processes instead of once in each
    # (0.4 s of CPU each, on 2 cores shared by 3 processes: the workers were warm ~0.15 s later)
    import scipy.sparse.linalg  # noqa: F401

    warm = partial(warm_up_worker, drive_options(cfg, elements),
                   settings_of(cfg).simulator.mode_pairs)
    return Executor(jobs, desc=desc, warm_up=warm).start()


def _predicted_start(start, EI):
    """The continuation start at EI from a stored state (first-order predictor when it has one)."""
    if start is None or "predictor" not in start.info:
        return start
    EI0, dq, dL = start.info["predictor"]
    # first order in sqrt(EI), not in EI: the bending transitions and the lift-off mesh scale
    # with sqrt(EI/F), and so does most of the equilibrium's change. Measured at 96 elements,
    # 198 and 693 N, steps of a 20 % lattice node: the start is 4x closer (2.4e-4 m against
    # 9.0e-4 m from the exact equilibrium; EI^0.25 and ln EI are 2x worse than sqrt). Newton
    # still starts at ~1e3 N (the axial stiffness), so the gain is small: 111 tangents instead
    # of 118 for the fit of the published table.
    d = 2.0 * np.sqrt(EI0) * (np.sqrt(max(EI, 0.0)) - np.sqrt(EI0)) if EI0 > 0 else EI - EI0
    q = start.q_full + d * dq
    info = {"belt_length_m": start.info["belt_length_m"] + d * dL, "mesh_X": None}
    return ContinuationState(q, q, start.residual_norm, 0, info)


class DriveFrequencySolver:
    """Callable (tension_N, mode, EI_Nm2 whole belt, masses [(kg, m)]) -> frequencies (Hz), with
    analytic derivatives d f/d EI (:meth:`jacobian_EI`, :meth:`least_squares_jacobian`).

    ``lattice`` (default 0.2; 0 or None: off, every EI solved exactly): the drive is solved
    exactly at EI on the geometric lattice EI_k = 1e-3 (1 + lattice)^k N m^2, *with* the
    derivative of its frequencies by eigenvalue sensitivities
    (:mod:`beltid.models.drive_sensitivity`), and in between the frequencies are the cubic
    Hermite interpolant in ln EI of the two neighbouring nodes' values and slopes (C^1, exact at
    the nodes; error ~h^4: measured at 96 elements against exact solves at random EI in
    0.006-0.05 N m^2, 198 and 693 N: 5.0e-8 relative with the 20 % lattice, 3.9e-8 with 10 %,
    i.e. the round-off floor; slopes within 9e-4). Why an interpolant: the exact frequencies
    carry ~5e-9 relative round-off noise (absolute-coordinate statics, amplified at the contact
    edge); least squares would see it near the optimum. The interpolant is smooth, its
    derivative is the exact derivative of what the fit sees, and revisited intervals cost
    nothing. Why 20 %: a fit started at the span model's optimum (within ~15 % of the drive's on
    the published table) then needs the two nodes of one interval per tension, 12 solves (the
    10 % lattice needed three, 18; before the span start, from the config's EI, nine, 54). EI
    on the published table: 2.00731e-3 N m^2/rib (20 %) against 2.00737e-3 (10 %).

    Every tension keeps the equilibria it has solved; a new EI starts from the nearest one with
    the first-order predictor of its sensitivity (1-2 Newton corrections), a new tension from the
    nearest tension's equilibrium. Solves go through one executor (``jobs`` processes) with one
    progress bar for the whole fit (:mod:`beltid.executor`).
    """

    LATTICE_ORIGIN = 1e-3              # N m^2 (whole belt): EI of lattice node 0
    #: continuation only from a solved EI within this distance in ln EI (~3 lattice steps):
    #: from farther (the optimiser's first steps halve EI) the first-order start made Newton
    #: wander -- measured 9-12 s CPU for such a node against 0.3 s for a cold solve
    CONTINUATION_RANGE = 0.3
    #: tolerances of least squares on exact solves: their frequencies carry ~5e-9 relative
    #: round-off, ~1e-6 relative in EI and ~1e-5 relative in chi^2 (the residuals are ~5e-4 of
    #: the frequencies), so 1e-12 is never met and the optimiser wandered in the noise (21
    #: evaluations, 126 solves for an added-mass refit); steps of 1e-3 relative are far below
    #: every 1-sigma of such fits (EI to ~50-150 % with a nuisance parameter beside it), and a
    #: cost change of 1e-3 relative is ~0.03 in chi^2: the diagnosis' AICc differences moved by
    #: at most 0.07 against 1e-4 (its "clearly better" is -4), for 258 exact solves against 318
    EXACT_TOL = {"xtol": 1e-3, "ftol": 1e-3, "gtol": 1e-10}

    def __init__(self, cfg, elements=None, jobs=1, lattice=0.2, executor=None):
        if lattice is not None and not (lattice == 0 or 1e-4 <= lattice <= 0.5):
            raise InputError(f"drive lattice ratio must be 0 (off) or in [1e-4, 0.5], got {lattice!r}")
        self.options = drive_options(cfg, elements)
        self.pairs = settings_of(cfg).simulator.mode_pairs
        self.executor = executor if executor is not None else Executor(jobs, desc="drive model")
        self._own_executor = executor is None
        self.lattice = float(lattice) if lattice else 0.0
        self.cache: dict = {}            # (F, EI, masses, n_modes) -> (f, df/dEI)
        self.dfdF: dict = {}             # (F, masses, n_modes, EI solved) -> d f/d F or None
        self.nodes: dict = {}            # (F, masses, n_modes, k) -> (f, df/dk) at lattice node k
        self.states: dict = {}           # (tension, masses) -> [(EI, ContinuationState)]
        self.exact_cache: dict = {}      # (F, EI, masses, n_modes) -> (f, df/dEI), exact solves
        self.value_cache: dict = {}      # (F, EI, masses, n_modes) -> f, exact solves without df
        self.exact = False               # every EI solved exactly (see exact_solves)
        self.n_solves = 0
        self.last_call = None
        # which further derivatives the solves carry (set by least_squares_jacobian's probe,
        # or on the first Jacobian call that needs one): d f/d F, d f/d m, d f/d x
        self.want_tension = False
        self.want_masses = False
        self.want_positions = False
        self._probe = None
        self._tangent = None             # linear expansion answering the Jacobian's calls

    # ---- exact solves --------------------------------------------------------------------------
    def _solve(self, jobs, masses, n_modes):
        """Exact solves (with derivatives) of [(F, EI)], with continuation; returns [(f, df/dEI)]."""
        flags = {"tension": self.want_tension, "masses": self.want_masses,
                 "positions": self.want_positions}
        mode = flags if any(flags.values()) else True
        tasks = [(F, EI, masses, n_modes, self.options, self.pairs, self._start(F, EI, masses), mode)
                 for F, EI in jobs]
        out = []
        for (F, EI), (f, df, state) in zip(jobs, self.executor.map(_solve_linear, tasks)):
            self.states.setdefault((F, masses), []).append((EI, state))
            d = tuple(state.info.get(k) for k in ("df_dF", "df_dm", "df_dx"))
            self.dfdF[(F, masses, n_modes, float(EI))] = None if all(x is None for x in d) else d
            out.append((np.asarray(f), None if df is None else np.asarray(df)))
        self.n_solves += len(jobs)
        return out

    def _start(self, F, EI, masses):
        """The stored equilibrium to continue from (None: a cold start). At this tension and
        these point masses: the one nearest in ln EI, if within ``CONTINUATION_RANGE``. Else at
        this tension with other point masses, the same way: without gravity a point mass does not
        enter the statics at all (with it, barely), and every iterate of an added-mass refit has
        masses never solved before -- they had all started cold (measured: the diagnosis on the
        published table, 126 of its 234 solves). Else the nearest tension's state nearest in
        ln EI (these masses preferred), without its EI predictor."""
        done = self.states.get((F, masses))
        if done and EI > 0:
            dist = [abs(np.log(E / EI)) if E > 0 else np.inf for E, _ in done]
            k = int(np.argmin(dist))
            if dist[k] <= self.CONTINUATION_RANGE:
                return done[k][1]
            return None      # far from every solved EI: a cold start is cheaper (see below)
        if EI > 0:
            near = [(abs(np.log(E / EI)), st) for (Fo, _), lst in self.states.items() if Fo == F
                    for E, st in lst if E > 0]
            if near:
                d, st = min(near, key=lambda t: t[0])
                if d <= self.CONTINUATION_RANGE:
                    return st
        other = [(m != masses, abs(np.log(Fo / F)), Fo, m) for Fo, m in self.states]
        if not other:
            return None
        _, _, Fo, m = min(other, key=lambda t: t[:2])
        done = self.states[(Fo, m)]
        dist = [abs(np.log(E / EI)) if E > 0 and EI > 0 else np.inf for E, _ in done]
        st = done[int(np.argmin(dist))][1] if np.isfinite(min(dist)) else done[-1][1]
        return st._replace(info={k: v for k, v in st.info.items() if k != "predictor"})

    def _node_EI(self, k):
        return self.LATTICE_ORIGIN * np.exp(k * np.log1p(self.lattice))

    @contextmanager
    def exact_solves(self, on=True):
        """Within the block every call is solved exactly at its EI (no lattice), with the analytic
        derivatives of that solve. For fits with parameters besides EI (tension offsets, point
        masses): each of their iterates moves the effective tension or the masses, so the EI
        lattice would cost two nodes per tension per iterate where an exact solve costs one;
        least squares then stops at the solves' round-off (``EXACT_TOL``)."""
        was, self.exact = self.exact, bool(on)
        try:
            yield self
        finally:
            self.exact = was

    #: EI (N m^2, whole belt) of the lowest lattice node: below it the frequencies are
    #: interpolated between an exact solve at EI = 0 and that node (quadratic in sqrt(EI), C^1
    #: at the node: near 0 they grow as sqrt(EI), the bending transitions' length). Measured at
    #: 96 elements, 198 N: from EI = 0 to 1e-6 N m^2 the frequencies rise by 8e-5 relative.
    #: Why: a baseline pulled to EI = 0 (a point mass the model lacks) had walked the geometric
    #: lattice down to 1e-34 N m^2, two new nodes per step (150 solves for one fit)
    LATTICE_FLOOR = 1e-6

    def _floor_k(self):
        return int(np.ceil(np.log(self.LATTICE_FLOOR / self.LATTICE_ORIGIN) / np.log1p(self.lattice)))

    def snap(self, EI):
        """The lattice node nearest EI (N m^2, whole belt) in ln EI (at least the lowest node): a
        fit started there solves one node (with its derivative) for its first step instead of
        the two around EI. EI itself without a lattice."""
        if not self.lattice or not EI > 0:
            return float(EI)
        k = round(np.log(EI / self.LATTICE_ORIGIN) / np.log1p(self.lattice))
        return float(self._node_EI(max(k, self._floor_k())))

    # ---- public --------------------------------------------------------------------------------
    def _evaluate(self, tensions, EI, masses, n_modes):
        masses = tuple((float(m), float(x)) for m, x in masses)
        EI = float(EI)
        Fs = list(dict.fromkeys(float(F) for F in tensions))
        cache = self.exact_cache if self.exact else self.cache
        todo = [F for F in Fs if (F, EI, masses, n_modes) not in cache]
        if todo:
            if not EI > 0:
                # EI = 0 (the lower bound): no bending stiffness to differentiate; a forward
                # difference over 1e-4 of the lattice origin instead
                h = 1e-4 * self.LATTICE_ORIGIN
                res = self._solve([(F, E) for F in todo for E in (EI, h)], masses, n_modes)
                for i, F in enumerate(todo):
                    f0, f1 = res[2 * i][0], res[2 * i + 1][0]
                    cache[(F, EI, masses, n_modes)] = (f0, (f1 - f0) / h)
            elif not self.lattice or self.exact:
                for F, fd in zip(todo, self._solve([(F, EI) for F in todo], masses, n_modes)):
                    cache[(F, EI, masses, n_modes)] = fd
            else:
                self._interpolate(todo, EI, masses, n_modes)
        return {float(F): cache[(float(F), EI, masses, n_modes)] for F in tensions}

    def frequencies(self, tensions, EI, masses=(), n_modes=3) -> dict:
        """{tension: array of the first n_modes upper-span frequencies (Hz)}."""
        return {F: v[0] for F, v in self._evaluate(tensions, EI, masses, n_modes).items()}

    def derivatives(self, tensions, EI, masses=(), n_modes=3) -> dict:
        """{tension: d f/d EI (Hz per N m^2, whole belt) of the first n_modes frequencies}."""
        return {F: v[1] for F, v in self._evaluate(tensions, EI, masses, n_modes).items()}

    def _interpolate(self, todo, EI, masses, n_modes):
        du = np.log1p(self.lattice)
        x = np.log(EI / self.LATTICE_ORIGIN) / du
        k0 = self._floor_k()
        if x < k0 - 1e-12:
            return self._interpolate_floor(todo, EI, masses, n_modes, k0, du)
        k = int(np.floor(x))
        t = x - k
        if t < 1e-12 or t > 1 - 1e-12:            # on a node (to round-off)
            k, t = int(round(x)), 0.0
            ks = [k]
        else:
            ks = [k, k + 1]
        need = [(F, j) for F in todo for j in ks if (F, masses, n_modes, j) not in self.nodes]
        if need:
            for (F, j), (f, df) in zip(need, self._solve([(F, self._node_EI(j)) for F, j in need],
                                                         masses, n_modes)):
                self.nodes[(F, masses, n_modes, j)] = (f, df * self._node_EI(j) * du)  # df/dk
        for F in todo:
            p = [self.nodes[(F, masses, n_modes, j)] for j in ks]
            if t == 0.0:
                f, dfdx = p[0]
            else:
                (p0, m0), (p1, m1) = p
                t2, t3 = t * t, t * t * t
                f = ((2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0
                     + (-2 * t3 + 3 * t2) * p1 + (t3 - t2) * m1)
                dfdx = ((6 * t2 - 6 * t) * p0 + (3 * t2 - 4 * t + 1) * m0
                        + (-6 * t2 + 6 * t) * p1 + (3 * t2 - 2 * t) * m1)
            self.cache[(F, EI, masses, n_modes)] = (np.asarray(f), np.asarray(dfdx) / (EI * du))

    def _interpolate_floor(self, todo, EI, masses, n_modes, k0, du):
        """Below the lowest node E1: f(u) = f0 + c1 u + c2 u^2 in u = sqrt(EI/E1), through the
        exact solve at EI = 0 (f0) and node k0 (value and slope): C^1 there."""
        E1 = self._node_EI(k0)
        need = [(F, j) for F in todo for j in (k0,) if (F, masses, n_modes, j) not in self.nodes]
        if need:
            for (F, j), (f, df) in zip(need, self._solve([(F, E1) for F, _ in need], masses,
                                                         n_modes)):
                self.nodes[(F, masses, n_modes, j)] = (f, df * E1 * du)
        zero = [F for F in todo if (F, masses, n_modes, "zero") not in self.nodes]
        if zero:
            tasks = [(F, 0.0, masses, n_modes, self.options, self.pairs,
                      self._start(F, E1, masses), False) for F in zero]
            for F, (f, _, state) in zip(zero, self.executor.map(_solve_linear, tasks)):
                self.nodes[(F, masses, n_modes, "zero")] = (np.asarray(f), None)
            self.n_solves += len(zero)
        u = np.sqrt(max(EI, 0.0) / E1)
        for F in todo:
            f1, m1 = self.nodes[(F, masses, n_modes, k0)]
            f0 = self.nodes[(F, masses, n_modes, "zero")][0]
            s1 = 2.0 * m1 / du                   # df/du at u = 1 (m1 = df/dk, dk = 2 du_u / du)
            c2 = s1 - (f1 - f0)
            c1 = 2.0 * (f1 - f0) - s1
            f = f0 + c1 * u + c2 * u * u
            # d f/d EI = (c1 + 2 c2 u) / (2 u E1); at EI = 0 (the bound) that of u = 1e-6
            uu = max(u, 1e-6)
            self.cache[(F, EI, masses, n_modes)] = (np.asarray(f),
                                                    np.asarray((c1 + 2 * c2 * uu) / (2 * uu * E1)))

    @property
    def interpolation_nodes(self) -> int:
        return len(self.nodes)

    def __call__(self, tension_N, mode, EI, masses=()):
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        tg = self._tangent
        ms = tuple((float(m), float(x)) for m, x in masses)
        if self._probe is not None:               # least_squares_jacobian's probe: no solve
            self._probe.append((F.copy(), ms))
            return np.zeros(F.shape)
        if tg is not None and F.shape == tg["F"].shape and len(ms) == len(tg["masses"]):
            # inside the Jacobian: the first-order expansion about the base call (chain rule
            # through whatever maps the parameters to the effective tension and the masses),
            # in the directions whose derivatives the solves carry; a call moving another is
            # solved exactly, and the solves carry that derivative from then on
            need = {"dfdF": bool(np.any(F != tg["F"])),
                    "dfdm": any(m != m0 for (m, _), (m0, _) in zip(ms, tg["masses"])),
                    "dfdx": any(x != x0 for (_, x), (_, x0) in zip(ms, tg["masses"]))}
            lacking = [k for k, v in need.items() if v and tg.get(k) is None]
            for k in lacking:
                setattr(self, {"dfdF": "want_tension", "dfdm": "want_masses",
                               "dfdx": "want_positions"}[k], True)
            if not lacking:
                f = tg["f"] + tg["dfdEI"] * (float(EI) - tg["EI"])
                if need["dfdF"]:
                    f = f + tg["dfdF"] * (F - tg["F"])
                for key, i in (("dfdm", 0), ("dfdx", 1)):
                    if need[key]:
                        for new, old, d in zip(ms, tg["masses"], tg[key]):
                            f = f + d * (new[i] - old[i])
                return f
        self.last_call = (F.copy(), mode.copy(), float(EI), tuple(masses))
        res = self.frequencies(np.unique(F), EI, masses, int(mode.max()))
        return np.array([res[float(Fk)][m - 1] for Fk, m in zip(F, mode)])

    def jacobian_EI(self, tension_N, mode, EI, masses=()):
        """d f/d EI (Hz per N m^2, whole belt) at the points (tension_N, mode)."""
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        res = self.derivatives(np.unique(F), EI, masses, int(mode.max()))
        return np.array([res[float(Fk)][m - 1] for Fk, m in zip(F, mode)])

    def jacobian_F(self, tension_N, mode, EI, masses=(), with_masses=False, with_positions=False):
        """d f/d F (Hz/N) at the points (tension_N, mode): analytic at the exact solves (the
        lattice nodes), linear in ln EI between two nodes (used for the Jacobian only). With
        ``with_masses`` also d f/d m_i (Hz/kg) of each point mass, (n_masses, n_points); with
        ``with_positions`` (and ``with_masses``) also d f/d x_i (Hz/m) of their positions, or
        None where the solves did not compute them (``want_positions`` off)."""
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        n_modes = int(mode.max())
        masses = tuple((float(m), float(x)) for m, x in masses)
        self.frequencies(np.unique(F), EI, masses, n_modes)
        out = {}
        for Fk in np.unique(F):
            Fk = float(Fk)
            Es, w = self._support(float(EI))
            wanted = (self.want_tension, self.want_masses and bool(masses),
                      self.want_positions and bool(masses))
            if not any(wanted):
                wanted = (True, False, False)     # d f/d F asked for directly
            missing = [E for E in Es if self.dfdF.get((Fk, masses, n_modes, E)) is None
                       or any(w_ and self.dfdF[(Fk, masses, n_modes, E)][i] is None
                              for i, w_ in enumerate(wanted))]
            if missing:                   # solved before these derivatives were wanted
                keep = (self.want_tension, self.want_masses, self.want_positions)
                self.want_tension, self.want_masses, self.want_positions = (
                    keep[0] or wanted[0], keep[1] or wanted[1], keep[2] or wanted[2])
                try:
                    self._solve([(Fk, E) for E in missing], masses, n_modes)
                finally:
                    self.want_tension, self.want_masses, self.want_positions = keep
            parts = []
            for i in range(3):
                have = all(self.dfdF.get((Fk, masses, n_modes, E)) is not None
                           and self.dfdF[(Fk, masses, n_modes, E)][i] is not None for E in Es)
                if not have or (i > 0 and not masses):
                    parts.append(None)
                elif i == 0:
                    parts.append(sum(wi * self.dfdF[(Fk, masses, n_modes, E)][0]
                                     for E, wi in zip(Es, w)))
                else:
                    parts.append([sum(wi * self.dfdF[(Fk, masses, n_modes, E)][i][k]
                                      for E, wi in zip(Es, w)) for k in range(len(masses))])
            out[Fk] = parts
        pts = [(out[float(Fk)], m - 1) for Fk, m in zip(F, mode)]

        def gather(i):
            if any(d[i] is None for d, _ in pts):
                return None
            if i == 0:
                return np.array([d[0][j] for d, j in pts])
            return np.array([[d[i][k][j] for d, j in pts] for k in range(len(masses))])

        J_F, J_m, J_x = gather(0), gather(1), gather(2)
        if with_masses and with_positions:
            return J_F, J_m, J_x
        return (J_F, J_m) if with_masses else J_F

    def _support(self, EI):
        """The exact solves behind the value at EI and their linear weights in ln EI."""
        if not EI > 0:
            # EI = 0 (a bound, where dogbox lands): no sensitivities there (EI's relative step
            # is 0); those of the forward-difference point 1e-4 of the lattice origin, which
            # _evaluate solves with them (different by ~1e-7 N m^2 times d^2 f/dEI dp)
            return [1e-4 * self.LATTICE_ORIGIN], [1.0]
        if not self.lattice or self.exact:
            return [EI], [1.0]
        du = np.log1p(self.lattice)
        x = np.log(EI / self.LATTICE_ORIGIN) / du
        k = int(np.floor(x))
        t = x - k
        if t < 1e-12 or t > 1 - 1e-12:
            return [float(self._node_EI(int(round(x))))], [1.0]
        return [float(self._node_EI(k)), float(self._node_EI(k + 1))], [1.0 - t, t]

    def least_squares_jacobian(self, predict_x, names, ribs, scales=None, x0=None, lower=None,
                               upper=None):
        """A Jacobian function x -> d predict_x/dx (n_points, n_params) for least squares, where
        ``predict_x(x)`` calls this solver once (as ``span_ei`` does): the ``EI`` column (per rib)
        from the analytic derivative at the call ``predict_x`` made (chain rule: EI whole belt =
        ribs x EI per rib); any other column by central differences of ``predict_x`` with the
        step 1e-3 ``scales[j]`` (the parameter's typical size; default max(|x_j|, 1)), during
        which this solver answers with its first-order expansion in the effective tension and
        EI and the point masses (analytic d f/d F, d f/d m, d f/d x: tension_changes,
        mass_changes, position_changes): tension-offset and added-mass columns cost no solve.
        A call that adds a point mass is solved exactly. ``x0`` (the start): probed once,
        without solves, for which of d f/d F, d f/d m, d f/d x the columns need, so that the
        solves compute only those sensitivity directions (~0.1 s each per solve at 96 elements);
        a call that later moves another is solved exactly and switches that direction on.
        ``lower``/``upper``: the parameters' bounds, which the difference steps keep to."""
        names = list(names)

        def probe(x):
            """Which derivatives the non-EI columns need (d f/d F, d f/d m, d f/d x): the
            calls of their difference steps recorded, nothing solved."""
            calls = []
            self._probe = calls
            try:
                predict_x(x)
                for j, nm in enumerate(names):
                    if nm != "EI":
                        xp = np.array(x, float)
                        xp[j] += 1e-3 * (scales[j] if scales is not None else max(abs(x[j]), 1.0))
                        predict_x(xp)
            finally:
                self._probe = None
            if len(calls) != 1 + sum(nm != "EI" for nm in names):
                self.want_tension = self.want_masses = self.want_positions = True
                return
            F0, m0 = calls[0]
            for Fc, mc in calls[1:]:
                self.want_tension |= Fc.shape != F0.shape or bool(np.any(Fc != F0))
                if len(mc) != len(m0):
                    self.want_masses = self.want_positions = True
                    continue
                self.want_masses |= any(a[0] != b[0] for a, b in zip(mc, m0))
                self.want_positions |= any(a[1] != b[1] for a, b in zip(mc, m0))

        def jac(x):
            x = np.asarray(x, float)
            f0 = predict_x(x)
            J = np.empty((f0.size, x.size))
            base = self.last_call
            if base is not None:
                F, mode, EI, masses = base
                dEI = self.jacobian_EI(F, mode, EI, masses)
            for j, nm in enumerate(names):
                if nm == "EI" and base is not None:
                    J[:, j] = dEI * ribs
                    continue
                h = 1e-3 * (scales[j] if scales is not None else max(abs(x[j]), 1.0))
                xp, xm = x.copy(), x.copy()
                # one-sided next to a bound (``lower``/``upper``): a point mass of -1e-8 kg is
                # not a model
                lo = -np.inf if lower is None else lower[j]
                hi = np.inf if upper is None else upper[j]
                xp[j] = min(x[j] + h, hi)
                xm[j] = max(x[j] - h, lo)
                # tension parameters: differences of the first-order expansion (no solves);
                # a parameter that moves a point mass: differences of exact solves
                if base is not None:
                    J_F, J_m, J_x = self.jacobian_F(F, mode, EI, masses, with_masses=True,
                                                    with_positions=True)
                    self._tangent = {"F": F, "EI": EI, "f": f0, "dfdF": J_F, "dfdEI": dEI,
                                     "masses": tuple((float(m), float(x)) for m, x in masses),
                                     "dfdm": None if J_m is None else list(J_m),
                                     "dfdx": None if J_x is None else list(J_x)}
                try:
                    J[:, j] = (predict_x(xp) - predict_x(xm)) / (xp[j] - xm[j])
                finally:
                    self._tangent = None
            return J

        if x0 is not None and any(nm != "EI" for nm in names):
            probe(np.asarray(x0, float))
        elif any(nm != "EI" for nm in names):
            self.want_tension = self.want_masses = True
        return jac

    def exact_values(self, calls) -> list:
        """Exact frequencies (Hz, no derivatives) of several predictor calls at once, [(effective
        span force per point (N), mode per point, EI whole belt (N m^2), point masses ((kg, m),
        ...))] -> [array per call]: the distinct (tension, EI, masses) of all of them solved in
        one executor map (the diagnosis' screening checks every candidate's optimum this way),
        each continued from the nearest stored equilibrium."""
        keys, tasks = [], []
        todo = {}
        for Feff, mode, EI, masses in calls:
            n = int(np.max(mode))
            ms = tuple((float(m), float(x)) for m, x in masses)
            for F in np.unique(np.asarray(Feff, float)):
                key = (float(F), float(EI), ms, n)
                if key in self.value_cache or key in todo:
                    continue
                todo[key] = len(tasks)
                tasks.append((key[0], key[1], ms, n, self.options, self.pairs,
                              self._start(key[0], key[1], ms), False))
                keys.append(key)
        if tasks:
            for key, (f, _, state) in zip(keys, self.executor.map(_solve_linear, tasks)):
                self.states.setdefault((key[0], key[2]), []).append((key[1], state))
                self.value_cache[key] = np.asarray(f)
            self.n_solves += len(tasks)
        out = []
        for Feff, mode, EI, masses in calls:
            n = int(np.max(mode))
            ms = tuple((float(m), float(x)) for m, x in masses)
            out.append(np.array([self.value_cache[(float(F), float(EI), ms, n)][int(k) - 1]
                                 for F, k in zip(np.asarray(Feff, float), mode)]))
        return out

    def reductions(self, points) -> list:
        """Reduced drives (:class:`beltid.models.drive_reduced.ReducedTension`) at [(span force
        (N), EI whole belt (N m^2), point masses ((kg, m), ...))], built in one executor map, each
        from the nearest stored equilibrium."""
        from beltid.models.drive_reduced import reduce_task

        tasks = [(float(F), float(EI), tuple(ms), self.options, self._start(float(F), float(EI), tuple(ms)))
                 for F, EI, ms in points]
        out = self.executor.map(reduce_task, tasks)
        self.n_solves += len(tasks)
        return list(out)

    def close(self):
        if self._own_executor:
            self.executor.close()
