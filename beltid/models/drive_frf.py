"""Damped receptance of the two-pulley ANCF drive, linearised about its static equilibrium
(docs/model.md §1-§3, damping (7), §4.4): the drive counterpart of :mod:`beltid.models.span_frf`.

Per span force F and bending stiffness EI the drive is built and brought to static equilibrium
once, linearised with alpha = beta = 0 and kept as
:class:`~beltid.models.modal_damping.DampingMatrices` (M, K, C_0, M_B, K_M; C_0 = Kelvin-Voigt cA
and contact damping, M_B and K_M the belt elements' mass and bending matrices of (7)), together
with the generalised force b of a unit transverse force at the excitation point and the
response rows c_s of the transverse displacement at the sensors -- the same points, by the same
rule, as ``beltid simulate frf --model drive`` (:func:`beltid.models.solutions.run_frf`): the
force ``force_at_m`` from the left tangent point, each sensor ``L_up - p_s`` from it with p_s its
``rig.sensor_positions_m`` (from the right end) and L_up the drive's upper-span length, both along
the belt's normal at equilibrium. Then, for e^{+i omega t},

    H_s(omega) = c_s^T [K (1 + i eta) + i omega (C_0 + alpha M_B + beta K_M) - omega^2 M]^-1 b   (m/N)

alpha, beta and eta change only the damping and stiffness factors, so a new (alpha, beta, eta)
needs no new statics; a new EI (or a new tension or point mass) does.

From ``defaults.FRF_REDUCED_MIN_DOF`` degrees of freedom (the symmetric drive) H and its
derivatives come from the reduced sweep of :mod:`beltid.ancf.frf_reduced` with the force and the
sensors' rows as its forces, so that its basis holds both D^-1 b and the adjoints D^-1 c_s and
every bilinear form below is one of the small reduced matrices (error measured to 1e-8 of the
peak; at 96 elements 40 ms for 300 lines with derivatives where the expansion below takes 0.55 s,
and 3e-11 from direct solves where the expansion's round-off is 4e-6). Otherwise, or where the
sweep declines, H is evaluated as in :func:`beltid.ancf.frf_vectors` (``method="modal"``): one dense
eigendecomposition of the state-space matrix A = [[0, I], [-M^-1 K~, -M^-1 C]] = V diag(lambda)
V^-1 and, for all lines at once, D(s)^-1 = V_u diag(1/(s - lambda)) U with V_u the displacement
half of V and U = (V^-1)[:, n:] M^-1 (exact: every mode kept). Where K, C and M are symmetric (the
penalty-stick drive at rest) the left eigenvectors are the right ones and U = diag(1/a) V_u^T
with a_r = phi_r^T C phi_r + 2 lambda_r phi_r^T M phi_r (as :func:`beltid.models.span_frf.
complex_modes`), which saves the inverse of V. The exact derivatives follow from
dH/dtheta = -(c^T D^-1) (dD/dtheta) (D^-1 b): dD/dalpha = i omega M_B, dD/dbeta = i omega K_M,
dD/deta = i K. EI enters through the statics; its derivative is a forward difference of two
prepared drives (:class:`DriveFRFModel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from beltid.executor import Executor
from beltid.models.drive import drive_options
from beltid.models.modal_damping import DampingMatrices

#: Relative step of the forward difference d H/d EI (two static equilibria): large against the
#: static solve's round-off (relative ~1e-10), small against EI's curvature (error ~1e-4 relative).
EI_STEP = 1e-4


@dataclass
class PreparedDriveFRF:
    """One (tension, EI, point masses) linearised drive with its force and sensor vectors
    (picklable: no system object). ``EI_Nm2`` whole belt; ``b`` (n_dof,), ``c`` (n_s, n_dof) in
    the order of ``sensors`` (names)."""

    tension_N: float
    EI_Nm2: float
    mats: DampingMatrices
    b: np.ndarray
    c: np.ndarray
    sensors: tuple
    upper_span_m: float
    state: object = None
    build_s: float = 0.0


def drive_frf_options(cfg, elements=None) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` for the FRF model: those of
    :func:`beltid.models.drive.drive_options` and ``simulator.gravity`` (as ``beltid simulate``)."""
    from beltid.io.config import flag

    return {**drive_options(cfg, elements), "gravity": flag(cfg, "simulator.gravity")}


def prepare_drive_frf(task) -> PreparedDriveFRF:
    """(F (N), EI (N m^2, whole belt), masses ((kg, m from the left tangent point), ...),
    force_at_m (m from the left tangent point), sensors ((name, m from the right end), ...),
    options, start) -> :class:`PreparedDriveFRF`. Module-level so that a process pool can pickle
    it; ``start``: a static state of the same tension to continue from (or None)."""
    import time

    from beltid.ancf import point_vectors, span_point
    from beltid.models.drive import continuation_state
    from beltid.models.drive_damping import linearised_undamped

    F, EI, masses, force_at_m, sensors, opts, start = task
    t0 = time.perf_counter()
    system, lin, mats = linearised_undamped(F, EI, masses, opts, start)
    L_up = float(system.info["upper_span"]["length_m"])
    X_f = span_point(system, min(float(force_at_m), L_up))
    X_s = [span_point(system, L_up - float(p)) for _, p in sensors]
    b = point_vectors(lin, [X_f], "transverse")[0]
    c = point_vectors(lin, X_s, "transverse")
    return PreparedDriveFRF(float(F), float(EI), mats, b, c, tuple(n for n, _ in sensors), L_up,
                            continuation_state(system), time.perf_counter() - t0)


def drive_receptance(prep: PreparedDriveFRF, frequency_Hz, *, alpha_1_s, beta_s, eta=0.0,
                     sensors=None, derivatives=False, EI_neighbour=None):
    """Receptance (m/N) of a prepared drive at ``frequency_Hz`` (n_f,) for the sensors named in
    ``sensors`` (default: all of ``prep``): array (n_s, n_f), complex (module docstring).
    With ``derivatives``: (H, {"alpha": dH (m/N per 1/s), "beta": dH (m/N per s), "eta": dH}),
    exact, each (n_s, n_f); with ``EI_neighbour`` (the same drive prepared at a nearby EI) also
    "EI" (m/N per N m^2): the product rule on H = c^T D^-1 b,

        dH/dEI = dc^T (D^-1 b) + (c^T D^-1) db - (c^T D^-1) dD (D^-1 b),

    with dc, db, dD the forward differences of the two drives' vectors and matrices (the same
    first-order difference as of H itself, without a second eigendecomposition)."""
    import scipy.linalg as sla

    from beltid.defaults import FRF_REDUCED_MIN_DOF
    from beltid.threads import one_blas_thread

    m = prep.mats
    M = m.M.toarray()
    K = m.stiffness(eta).toarray()
    C = m.damping(alpha_1_s, beta_s).toarray()
    rows = (np.arange(len(prep.sensors)) if sensors is None
            else np.array([prep.sensors.index(str(s)) for s in sensors], dtype=int))
    c = prep.c[rows]
    n = M.shape[0]
    s = 2j * np.pi * np.asarray(frequency_Hz, dtype=float)
    symmetric = _symmetric(m.M) and _symmetric(m.K) and _symmetric(m.damping(alpha_1_s, beta_s))
    if n >= FRF_REDUCED_MIN_DOF and symmetric:
        out = _reduced_receptance(prep, m, K, M, C, c, rows, s, alpha_1_s, beta_s, eta,
                                  derivatives, EI_neighbour)
        if out is not None:
            return out
    with one_blas_thread():
        L = sla.cho_factor(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-sla.cho_solve(L, K), -sla.cho_solve(L, C)]])
        lam, V = sla.eig(A, check_finite=False)
        if symmetric:
            P = V[:n]
            a = (P * (C @ P)).sum(0) + 2 * lam * (P * (M @ P)).sum(0)
            U = P.T / a[:, None]                                 # (2n, n) = diag(1/a) V_u^T
        else:
            Vi = sla.inv(V, check_finite=False)
            U = sla.cho_solve(L, Vi[:, n:].T).T                  # (2n, n) = V^-1[:, n:] M^-1
        G = 1.0 / (s[:, None] - lam[None, :])                    # (n_f, 2n)
        cs = c @ V[:n]                                           # (n_s, 2n)
        ub = U @ prep.b                                          # (2n,)
        H = (cs[:, None, :] * (G * ub[None, :])[None]).sum(-1)   # (n_s, n_f)
        if not derivatives:
            return H
        x = (G * ub[None, :]) @ V[:n].T                          # D^-1 b: (n_f, n)
        y = (cs[:, None, :] * G[None]) @ U                       # c^T D^-1: (n_s, n_f, n)

    def bilinear(P, factor):
        return -factor[None, :] * np.einsum("sfn,fn->sf", y, (P @ x.T).T)

    d = {"alpha": bilinear(m.MB, s), "beta": bilinear(m.KM, s),
         "eta": bilinear(m.K, np.full(len(s), 1j))}
    if EI_neighbour is not None:
        o = EI_neighbour
        h = o.EI_Nm2 - prep.EI_Nm2
        dK = (o.mats.stiffness(eta) - m.stiffness(eta)) / h
        dC = (o.mats.damping(alpha_1_s, beta_s) - m.damping(alpha_1_s, beta_s)) / h
        dM = (o.mats.M - m.M) / h
        xt = x.T                                                 # (n, n_f)
        dDx = dK @ xt + s[None, :] * (dC @ xt) + (s * s)[None, :] * (dM @ xt)
        db = (o.b - prep.b) / h
        dc = (o.c[rows] - c) / h
        d["EI"] = dc @ xt + y @ db - np.einsum("sfn,nf->sf", y, dDx)
    return H, d


def _reduced_receptance(prep, m, K, M, C, c, rows, s, alpha, beta, eta, derivatives, other):
    """:func:`drive_receptance` by the reduced sweep (:mod:`beltid.ancf.frf_reduced`), or None
    where it declines (then the complete expansion). The forces are b and the sensors' rows c_s
    (the drive is symmetric, so c_s^T D^-1 = (D^-1 c_s)^T): the basis holds both the response
    x = D^-1 b = V xi and the sensors' adjoints D^-1 c_s = V eta_s, checked to the sweep's
    tolerance, and every bilinear form of the derivatives is eta_s^T (V^T P V) xi."""
    from beltid.ancf.frf_reduced import ReducedBasisTooLarge, reduced_frf
    from beltid.defaults import FRF_REDUCED_TOL

    w = s.imag
    try:
        Hall, _, model = reduced_frf(K, M, C, np.vstack([prep.b, c]), c, w, tol=FRF_REDUCED_TOL,
                                     return_model=True)
    except ReducedBasisTooLarge:
        return None
    H = Hall[:, :, 0].T                                          # (n_s, n_f)
    if not derivatives:
        return H
    V = model.V
    xi = model.coordinates(w, 0)                                 # (n_f, mr)
    et = np.stack([model.coordinates(w, 1 + k) for k in range(c.shape[0])])   # (n_s, n_f, mr)

    def bilinear(P, factor):
        Pr = V.T @ (P @ V)
        return -factor[None, :] * np.einsum("sfm,fm->sf", et, xi @ Pr.T)

    d = {"alpha": bilinear(m.MB, s), "beta": bilinear(m.KM, s),
         "eta": bilinear(m.K, np.full(len(s), 1j))}
    if other is not None:
        h = other.EI_Nm2 - prep.EI_Nm2
        dK = V.T @ ((other.mats.stiffness(eta) - m.stiffness(eta)) @ V) / h
        dC = V.T @ ((other.mats.damping(alpha, beta) - m.damping(alpha, beta)) @ V) / h
        dM = V.T @ ((other.mats.M - m.M) @ V) / h
        dDx = (xi @ dK.T) + s[:, None] * (xi @ dC.T) + (s * s)[:, None] * (xi @ dM.T)   # (n_f, mr)
        db = V.T @ ((other.b - prep.b) / h)
        dc = ((other.c[rows] - c) / h) @ V                       # (n_s, mr)
        d["EI"] = dc @ xi.T + et @ db - np.einsum("sfm,fm->sf", et, dDx)
    return H, d


def _symmetric(A, rtol=1e-12) -> bool:
    """Whether the sparse matrix ``A`` is symmetric to ``rtol`` of its largest entry."""
    big = abs(A).max()
    return bool(big == 0 or abs(A - A.T).max() <= rtol * big)


def _evaluate(task):
    """(prep, frequency_Hz, sensors, alpha, beta, eta, derivatives, EI neighbour or None) ->
    drive_receptance(...)."""
    prep, f, sensors, a, b, eta, der, other = task
    return drive_receptance(prep, f, alpha_1_s=a, beta_s=b, eta=eta, sensors=sensors,
                            derivatives=der, EI_neighbour=other)


class DriveFRFModel:
    """Receptances of the linearised drive over several tensions, with a cache of prepared
    drives keyed by (F, EI, masses) and the tensions prepared and evaluated in parallel through
    the executor seam (``jobs``).

    ``cfg``: the config (EA, cA, rho, rig and simulator settings); ``force_at_m``: excitation
    point (m from the left tangent point); ``sensors``: {name: m from the right end};
    ``elements``: belt elements (default ``simulator.elements``)."""

    def __init__(self, cfg, *, force_at_m, sensors, elements=None, jobs=1):
        self.options = drive_frf_options(cfg, elements)
        self.force_at_m = float(force_at_m)
        self.sensors = tuple((str(k), float(v)) for k, v in sensors.items())
        self.executor = Executor(jobs, desc="drive FRF")
        self.prepared: dict = {}
        self.states: dict = {}
        self.n_statics = 0
        self.statics_s = 0.0
        self.n_evaluations = 0

    @property
    def n_elements(self) -> int:
        return int(self.options["n_elements"])

    @staticmethod
    def _key(F, EI, masses):
        return (float(F), float(f"{float(EI):.12g}"), tuple(masses))

    def prepare(self, keys):
        """Statics of every (F, EI (whole belt, N m^2), masses) key not prepared yet, in parallel;
        each continues from the last static state of its tension."""
        todo = [k for k in dict.fromkeys(keys) if k not in self.prepared]
        if not todo:
            return
        tasks = [(F, EI, masses, self.force_at_m, self.sensors, self.options, self.states.get(F))
                 for F, EI, masses in todo]
        for k, prep in zip(todo, self.executor.map(prepare_drive_frf, tasks)):
            self.prepared[k] = prep
            self.states[k[0]] = prep.state
            self.n_statics += 1
            self.statics_s += prep.build_s

    def receptances(self, requests, *, EI_Nm2, alpha_1_s, beta_s, eta=0.0, masses=(),
                    derivatives=False):
        """For ``requests`` [(F (N), frequency_Hz (n_f,), sensor names)]: the list of H (n_s, n_f)
        (m/N) at whole-belt EI (N m^2), alpha (1/s), beta (s), loss factor eta and point masses
        ((kg, m), ...); with ``derivatives`` the list of (H, dH) with dH for alpha, beta, eta
        (exact) and "EI" (per N m^2 whole belt: product rule with the forward differences of the
        drive at EI and at (1 + ``EI_STEP``) EI, :func:`drive_receptance`)."""
        masses = tuple((float(mk), float(xk)) for mk, xk in masses)
        keys = [self._key(F, EI_Nm2, masses) for F, _, _ in requests]
        h = EI_STEP * EI_Nm2
        keys_h = [self._key(F, EI_Nm2 + h, masses) for F, _, _ in requests] if derivatives else []
        self.prepare(keys + keys_h)
        tasks = [(self.prepared[k], f, list(sn), alpha_1_s, beta_s, eta, derivatives,
                  self._neighbour(k, kh) if derivatives else None)
                 for k, kh, (_, f, sn) in zip(keys, keys_h or keys, requests)]
        out = self.executor.map(_evaluate, tasks)
        self.n_evaluations += 1
        return out

    def _neighbour(self, k, kh):
        """The drive at the EI step of ``k``: same degrees of freedom (else a ConvergenceError:
        the two equilibria are not neighbours)."""
        from beltid.errors import ConvergenceError

        a, b = self.prepared[k], self.prepared[kh]
        if a.mats.n_dof != b.mats.n_dof:
            raise ConvergenceError(f"the drive at {k[0]:g} N has {a.mats.n_dof} degrees of "
                                   f"freedom at EI = {k[1]:g} but {b.mats.n_dof} at {kh[1]:g} "
                                   "N m^2: no derivative in EI")
        return b

    def close(self):
        self.executor.close()


__all__ = ["DriveFRFModel", "PreparedDriveFRF", "prepare_drive_frf", "drive_receptance",
           "drive_frf_options", "EI_STEP"]
