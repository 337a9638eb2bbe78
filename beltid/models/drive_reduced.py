"""A reduced model of the drive about one solved equilibrium per tension, for screening the
candidate effects of a diagnosis (docs/model.md §5, "Screening on the drive") at a cost of
microseconds per evaluation instead of ~0.15 s per exact drive solve.

Built once per tension at the baseline's optimum (EI_0, F_0, its point masses), from the
undamped modes Phi (n_b = 40 lowest, mass-normalised) of the exact drive and the total
derivatives of its tangent stiffness and mass matrix along EI and along the span force F
(:func:`beltid.models.drive_sensitivity.parameter_derivatives`: the equilibrium's change, the
lift-off mesh's motion and the centre-distance constraint included), projected on the basis and
kept within clusters of equal eigenvalues (first-order eigenvalue shifts; see
:func:`_clusters_only`)::

    K_r = Lambda + dEI [Phi^T dK/dEI Phi] + dF [Phi^T dK/dF Phi]
    M_r = I + dEI [Phi^T dM/dEI Phi] + dF [Phi^T dM/dF Phi] + sum_i m_i S_i^T S_i - (built masses)

with S_i = S(x_i) Phi the displacement of the belt point at x_i (m along the stretched upper
span) in each basis mode. The reduced pencil (K_r, M_r) is solved exactly (n_b x n_b), and its
modes are classified by the same rule as the drive's (:func:`beltid.ancf.modes.
weights_from_span_shapes`: the upper-span share c^T A_r c, the transverse displacement at 41
span points G c), so a point mass anywhere on the span splits, mixes and reorders the top/bottom
pairs as in the exact model. What it leaves out: the second-order change of the equilibrium in
EI and F (the frequencies are first order in EI and F; measured linear in EI to ~1e-4 of
f over EI x 0.5 ... x 2.5 at 96 elements), the modes' change of shape with EI and F, modes
above the basis (Rayleigh-Ritz: the reduced frequencies of a point mass lie slightly above the
exact ones), the point mass's weight (gravity: not reduced, see :func:`reducible`). Its error
is measured against exact solves (tests/identify/test_drive_screen.py; NOTES in
docs/model.md §5): the screening only decides which candidates get exact refits.

Workers build it (:func:`reduce_task`, the simulator's code); it travels as plain arrays
(:class:`ReducedTension`), and the fitting process evaluates it with numpy alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: modes in the reduction basis (the drive's own search for upper-span orders uses 40)
N_BASIS = 40
#: points of the position grid on which S(x) Phi is tabulated (linear interpolation between them:
#: 1 mm apart on the 0.515 m span, an error of ~4e-5 of S, ~2e-6 of a 3 % mass effect)
N_GRID = 513
#: basis modes kept beside the static corrections of the point masses (:func:`_ritz_basis`)
N_LOW = 16


class ReducedTension(NamedTuple):
    """The reduced drive at one tension (whole-belt SI; see the module docstring)."""

    F: float                     # N, the span force it was built at
    EI: float                    # N m^2 (whole belt), the EI it was built at
    masses: tuple                # ((kg, m), ...) of the built system
    lam: np.ndarray              # (n_b,) eigenvalues omega^2 (rad^2/s^2)
    dK: dict                     # {"EI": (n_b, n_b), "F": ...}: Phi^T dK/dp Phi within clusters
    dM: dict                     # the same of the mass matrix
    x: np.ndarray                # (N_GRID,) positions along the upper span (m)
    S: np.ndarray                # (N_GRID, 2, n_b) belt point displacement per basis mode
    SQ: np.ndarray               # (N_GRID, 2, n_b) the same of Q Phi (upper-span transverse part)
    A: np.ndarray                # (n_b, n_b) upper-span share form Phi^T Q M Phi (symmetric part)
    G: np.ndarray                # (41, n_b) transverse displacement at 41 span points


def reducible(options) -> bool:
    """Whether the reduction applies to a drive built with ``options``: without gravity (a point
    mass then enters the mass matrix alone)."""
    return not options.get("gravity", False)


def reduce_task(task):
    """(F, EI, masses, options, start) -> (ReducedTension, exact upper-span frequencies (Hz) at
    the point, for ``pairs`` as the fit's solver takes them). Module-level so that a process pool
    can pickle it; ``EI`` > 0 (whole belt, N m^2)."""
    from beltid.ancf import build_drive, linearise
    from beltid.ancf.drive import tension_changes
    from beltid.threads import one_blas_thread
    from beltid.ancf.modes import group_projectors, modes
    from beltid.models.drive import _predicted_start
    from beltid.models.drive_sensitivity import EI_changes, parameter_derivatives

    F, EI, masses, opts, start = task
    system = build_drive(F, EI=EI, point_masses=[(x, m) for m, x in masses],
                         initial_state=_predicted_start(start, EI), **opts)
    lin = linearise(system)
    with one_blas_thread():
        md = modes(lin, min(N_BASIS, lin.n_dof))
        V = np.real(md.shapes)
        V = V / np.sqrt(np.einsum("ij,ij->j", V, lin.M @ V))[None, :]
        lam = np.asarray(md.eigenvalues, float)
        dK, dM = {}, {}
        for name, (ch, step) in (("EI", EI_changes(system)), ("F", tension_changes(system))):
            _, _, K1, M1 = parameter_derivatives(system, ch, step)
            dK[name] = _clusters_only(V.T @ K1 @ V, lam)
            dM[name] = _clusters_only(V.T @ M1 @ V, lam)
    q = lin.q_full
    Phi = np.zeros((system.n_full, V.shape[1]))
    Phi[system.free] = V
    Q = group_projectors(system, q)["upper-span-transverse"]
    QPhi = Q @ Phi
    A = Phi.T @ (Q @ (system.M_full @ Phi))
    span = system.info["upper_span"]
    stretch = float(span["stretch"])
    x = np.linspace(0.0, float(span["length_m"]), N_GRID)
    P = system.points_operator(x / stretch)
    S = (P @ Phi).reshape(N_GRID, 2, -1)
    SQ = (P @ QPhi).reshape(N_GRID, 2, -1)
    X41 = np.linspace(span["X0"], span["X1"], 41)
    rp = system.slopes(q, X41)
    nrm = np.stack([-rp[:, 1], rp[:, 0]], 1) / np.linalg.norm(rp, axis=1)[:, None]
    P41 = (system.points_operator(X41) @ Phi).reshape(41, 2, -1)
    G = np.einsum("pk,pkm->pm", nrm, P41)
    return ReducedTension(float(F), float(EI), tuple((float(m), float(x_)) for m, x_ in masses),
                          lam, dK, dM, x, S, SQ, 0.5 * (A + A.T), G)


def _clusters_only(D, lam):
    """The projected derivative D (n_b, n_b) kept only within clusters of nearly equal
    eigenvalues (relative gap < CLUSTER_GAP; a degenerate top/bottom pair): first-order eigenvalue
    shifts, with degenerate perturbation theory inside a pair. The off-diagonal couplings to
    distant modes are dropped: with first-order matrices alone they add a spurious second-order
    shift (measured at 96 elements, 198 N, EI x 1.5: -0.18 % with them, the whole effect of EI being
    +0.7 %)."""
    D = 0.5 * (D + D.T)
    same = np.abs(lam[:, None] - lam[None, :]) <= CLUSTER_GAP * np.abs(lam)[:, None]
    return np.where(same, D, 0.0)


#: relative eigenvalue gap within which two basis modes count as one cluster (a pair)
CLUSTER_GAP = 1e-3


def _ritz_basis(lam, S, n_low):
    """Columns (n_b, n_low + rank S) spanning the n_low lowest basis modes and the static
    correction of the others to forces at the point masses, Lambda_t^-1 S_t^T (the residual
    flexibility: a point mass's inertia loads the modes above the kept ones quasi-statically),
    orthonormalised. Measured at 96 elements (3 g at 0.07 m, 2-20 g at 0.0258 m, 10 g at 0.2 m;
    198 and 693 N): the frequencies of 16 modes + corrections agree with the whole 40-mode basis
    to 2e-6 (8 modes: up to 3e-2)."""
    n_b = lam.size
    n_low = min(int(n_low), n_b)
    T = np.zeros((n_b, n_low + S.shape[0]))
    T[np.arange(n_low), np.arange(n_low)] = 1.0
    R = S.T / np.where(lam > 0, lam, np.inf)[:, None]
    R[:n_low] = 0.0
    T[:, n_low:] = R
    q, r = np.linalg.qr(T)
    keep = np.abs(np.diag(r)) > 1e-12 * np.abs(np.diag(r)).max()
    return q[:, keep]


class ReducedDrive:
    """The reduced drive at every tension of a table: :class:`ReducedTension` stacked, evaluated
    for all tensions at once (batched n_t x r x r eigenproblems: ~0.3 ms for six tensions where a
    loop over them took ~6 ms)."""

    def __init__(self, tensions: list, nominal=None, n_keep=None):
        if not tensions:
            raise ValueError("no reduced tensions")
        nominal = [t.F for t in tensions] if nominal is None else [float(v) for v in nominal]
        order = np.argsort(nominal, kind="stable")
        tensions = [tensions[i] for i in order]
        #: the table's tension each reduction belongs to (its F is the effective span force there)
        self.nominal = np.asarray(nominal, float)[order]
        self.parts = list(tensions)
        self.F = np.array([t.F for t in tensions])
        self.EI = np.array([t.EI for t in tensions])
        self.masses = tensions[0].masses
        st = lambda f: np.stack([f(t) for t in tensions])  # noqa: E731
        self.lam = st(lambda t: t.lam)
        self.dK = {k: st(lambda t: t.dK[k]) for k in ("EI", "F")}
        self.dM = {k: st(lambda t: t.dM[k]) for k in ("EI", "F")}
        self.x = tensions[0].x
        self.S = st(lambda t: t.S)
        self.SQ = st(lambda t: t.SQ)
        self.A = st(lambda t: t.A)
        self.G = st(lambda t: t.G)
        if n_keep is not None and n_keep < self.lam.shape[1]:
            k = int(n_keep)
            self.lam = self.lam[:, :k]
            self.dK = {n: v[:, :k, :k] for n, v in self.dK.items()}
            self.dM = {n: v[:, :k, :k] for n, v in self.dM.items()}
            self.S, self.SQ = self.S[..., :k], self.SQ[..., :k]
            self.A, self.G = self.A[:, :k, :k], self.G[..., :k]
        n_b = self.lam.shape[1]
        self.eye = np.broadcast_to(np.eye(n_b), (len(tensions), n_b, n_b))

    def _at(self, xq):
        """S(x) Phi and S(x) Q Phi (n_t, 2, n_b) at position x (m), linear between grid points."""
        xg = self.x
        t = float(np.clip(xq, xg[0], xg[-1]))
        j = int(min(np.searchsorted(xg, t, side="right") - 1, xg.size - 2))
        w = (t - xg[j]) / (xg[j + 1] - xg[j])
        return ((1 - w) * self.S[:, j] + w * self.S[:, j + 1],
                (1 - w) * self.SQ[:, j] + w * self.SQ[:, j + 1])

    def frequencies(self, EI, F, masses, n_modes, method, n_low=N_LOW):
        """(n_t, n_modes) upper-span frequencies (Hz) at EI (whole belt, N m^2), span forces F
        (n_t,) (N) and point masses ((kg, m), ...), picked by ``method`` (``weighted`` /
        ``dominant``) as :func:`beltid.ancf.upper_span_frequencies` picks them; NaN where the
        reduced pencil is not positive definite or an order has no member.

        With the built point masses (none added, moved or changed) the basis modes keep their
        shapes and only their eigenvalues move (within each cluster: a 2 x 2 or smaller
        pencil); with other masses the pencil is solved on the ``n_low`` lowest modes and the
        static corrections of the rest (:func:`_ritz_basis`)."""
        from beltid.ancf.modes import weights_from_span_shapes

        n_t, n_b = self.lam.shape
        dE = float(EI) - self.EI
        dF = np.asarray(F, float) - self.F
        K = (self.lam[:, :, None] * self.eye + dE[:, None, None] * self.dK["EI"]
             + dF[:, None, None] * self.dK["F"])
        M = self.eye + dE[:, None, None] * self.dM["EI"] + dF[:, None, None] * self.dM["F"]
        A, G = self.A, self.G
        changes = [(1.0, m, xq) for m, xq in masses if m != 0.0]
        built = [(m, xq) for m, xq in self.masses if m != 0.0]
        if sorted((m, xq) for _, m, xq in changes) == sorted(built):
            changes = []                     # the built masses, unchanged
        else:
            changes += [(-1.0, m, xq) for m, xq in built]
        if changes:
            l = min(int(n_low), n_b)
            Ss, SQs = zip(*(self._at(xq) for _, _, xq in changes))
            w = np.array([sign * m for sign, m, _ in changes])
            S = np.concatenate(Ss, axis=1)                        # (n_t, 2 n_c, n_b)
            SQ = np.concatenate(SQs, axis=1)
            wS = np.repeat(w, 2)[None, :, None] * S
            M = M + np.swapaxes(S, 1, 2) @ wS
            A = A + 0.5 * (np.swapaxes(SQ, 1, 2) @ wS + np.swapaxes(wS, 1, 2) @ SQ)
            if l < n_b:
                # T = [E_l, R]: the l lowest modes and R = Lambda_t^-1 S_t^T on the others
                R = np.swapaxes(S[:, :, l:], 1, 2) / self.lam[:, l:, None]   # (n_t, n_b - l, 2 n_c)
                Rt = np.swapaxes(R, 1, 2)

                def project(X):
                    top = np.concatenate([X[:, :l, :l], X[:, :l, l:] @ R], axis=2)
                    bot = np.concatenate([Rt @ X[:, l:, :l], Rt @ X[:, l:, l:] @ R], axis=2)
                    return np.concatenate([top, bot], axis=1)

                K, M, A = project(K), project(M), project(A)
                G = np.concatenate([G[:, :, :l], G[:, :, l:] @ R], axis=2)
        else:
            # K and M are block-diagonal over clusters: the l lowest modes alone are exact
            l = min(int(n_low), n_b)
            K, M, A, G = K[:, :l, :l], M[:, :l, :l], A[:, :l, :l], G[:, :, :l]
        try:
            L = np.linalg.cholesky(0.5 * (M + np.swapaxes(M, 1, 2)))
            Li = np.linalg.inv(L)
            Ks = Li @ (0.5 * (K + np.swapaxes(K, 1, 2))) @ np.swapaxes(Li, 1, 2)
            w2, Z = np.linalg.eigh(Ks)
        except np.linalg.LinAlgError:
            return np.full((n_t, n_modes), np.nan)
        C = np.swapaxes(Li, 1, 2) @ Z                                   # C^T M C = I
        f = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)                  # (n_t, r)
        s_up = np.einsum("tir,tij,tjr->tr", C, A, C)
        W = weights_from_span_shapes(G @ C, s_up, n_modes)              # (n_t, r, n_modes)
        has = (W > 0).any(axis=1)
        if method == "weighted":
            tot = W.sum(axis=1)
            out = np.einsum("trk,tr->tk", W, f) / np.where(tot > 0, tot, 1.0)
        else:
            out = np.take_along_axis(f, np.argmax(W, axis=1), axis=1)
        return np.where(has, out, np.nan)


class ReducedDriveSolver:
    """Callable (tension_N, mode, EI whole belt, masses [(kg, m)]) -> frequencies (Hz), as
    :class:`beltid.models.drive.DriveFrequencySolver`, from a :class:`ReducedDrive` built at the
    table's tensions. The points' effective span force (a tension offset) is the F of the call;
    their nominal tension picks the reduction (``for_points``: the table's tensions, one per point,
    for the calls that follow; else the nearest built tension). ``pairs``: the simulator's
    mode-pair rule without point masses (with them the dominant member, as the exact solver).
    Cheap (``cheap`` = True): least squares on it uses difference Jacobians and the multistart
    search of the span fits."""

    cheap = True
    #: least-squares tolerances on the reduced drive: a screening, polished by the exact refit
    TOL = {"xtol": 1e-6, "ftol": 1e-6, "gtol": 1e-8}

    def __init__(self, reduced: ReducedDrive, pairs: str):
        self.reduced = reduced
        self.pairs = pairs
        self.nominal = None
        #: Hz per point added to every result (None: none): DriveScreen's correction
        self.offset = None
        self.n_evaluations = 0

    def for_points(self, tension_N):
        self.nominal = np.asarray(tension_N, dtype=float)
        return self

    def __call__(self, tension_N, mode, EI, masses=()):
        rd = self.reduced
        Feff = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        nominal = (self.nominal if self.nominal is not None and self.nominal.shape == Feff.shape
                   else rd.nominal[np.argmin(np.abs(Feff[:, None] - rd.F[None, :]), axis=1)])
        idx = np.clip(np.searchsorted(rd.nominal, nominal), 0, rd.nominal.size - 1)
        ok = rd.nominal[idx] == nominal
        Ft = rd.F.copy()
        Ft[idx[ok]] = Feff[ok]                       # one effective force per tension
        ms = tuple((float(m), float(x)) for m, x in masses if float(m) != 0.0)
        method = "dominant" if ms else self.pairs
        n = int(mode.max()) if mode.size else 1
        self.n_evaluations += 1
        f = rd.frequencies(EI, Ft, ms, n, method)
        out = np.full(Feff.shape, np.nan)
        out[ok] = f[idx[ok], mode[ok] - 1]
        if self.offset is not None and np.shape(self.offset) == out.shape:
            out = out + self.offset      # a correction to the exact model at one point
        return out

    def close(self):
        pass


__all__ = ["ReducedTension", "ReducedDrive", "ReducedDriveSolver", "reduce_task", "reducible",
           "N_BASIS", "N_LOW"]
