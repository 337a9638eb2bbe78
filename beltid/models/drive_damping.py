"""Modal damping ratios of the ``drive`` model: the linearised two-pulley ANCF drive with Rayleigh
bending damping (docs/model.md (7), §3, §4.4), the damping counterpart of
:class:`beltid.models.drive.DriveFrequencySolver`.

Per tension the drive is built and brought to static equilibrium once (the statics do not depend
on alpha, beta or eta; without gravity not on the point masses either), linearised with alpha =
beta = 0, and kept as :class:`~beltid.models.modal_damping.DampingMatrices`: C_0 holds the
Kelvin-Voigt damping cA and the contact damping, M_B and K_M are the belt elements' mass and
bending matrices of equation (7). A damping evaluation then only solves the complex eigenproblem
of (M, C_0 + alpha M_B + beta K_M, K (1 + i eta)) for the modes wanted: Newton's method on the
quadratic eigenproblem from each undamped mode (sparse LU, 3-4 iterations), checked by the MAC
of the root's shape with its undamped mode; where that check fails, shift-invert Arnoldi on the
full sparse pencil about the mode and the match of largest MAC.

Which mode is "mode k": the frequency route's rule (:func:`beltid.ancf.upper_span_frequencies`)
on the undamped modes, i.e. the weights W_rk of the upper-span transverse modes of order k. Each
undamped member r is matched to the complex mode of largest mass-weighted MAC; the damping ratio
of order k is the W-weighted mean over the members (``simulator.mode_pairs = "weighted"``) or that
of the member of largest weight (``"dominant"``, always used with a point mass on the span, which
breaks the top/bottom symmetry), exactly as the frequencies are picked.

Tensions are prepared in parallel through the executor seam (``jobs``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


from beltid.errors import InputError
from beltid.executor import Executor
from beltid.models.drive import drive_options
from beltid.models.modal_damping import (DampingMatrices, TransducerEffects, complex_modes_near,
                                         complex_modes_newton, damping_ratio, mac)

#: Undamped modes searched for the upper-span orders (as the frequency route).
N_SEARCH = 40
#: A Newton root whose shape has a mass-weighted MAC below this with its undamped mode is
#: distrusted (it may have converged to the pair partner): shift-invert decides instead.
NEWTON_MAC = 0.8


@dataclass
class PreparedDrive:
    """One tension's linearised drive (picklable: no system object)."""

    tension_N: float
    mats: DampingMatrices
    frequency_Hz: np.ndarray       # undamped modes searched
    shapes: np.ndarray             # (n_dof, n_search) undamped shapes
    weights: np.ndarray            # (n_search, n_orders) W_rk
    method: str
    order_frequency_Hz: np.ndarray
    n_dof: int
    state: object = None
    warm: dict | None = None        # (order, members) -> last Newton roots and shapes (warm start)
    solved: dict | None = None      # (order, members) -> (alpha, beta, eta, roots, shapes) last solved


def linearised_undamped(F, EI, masses, opts, start):
    """The drive at span force F (N), EI (N m^2, whole belt) and point masses [(kg, m)] built
    without Rayleigh damping, solved (continuing from ``start``) and linearised: (system, its
    LinearModel, the :class:`DampingMatrices` that add any alpha, beta to it)."""
    import scipy.sparse as sp

    from beltid.ancf import build_drive, linearise

    system = build_drive(F, EI=EI, alpha=0.0, beta=0.0, point_masses=[(x, m) for m, x in masses],
                         initial_state=start, **opts)
    lin = linearise(system)
    nd = system.free.size
    MB = system._M_belt.to_csr(system.free_index, nd)
    KM = system._tKM.to_csr(system.free_index, nd)
    mats = DampingMatrices(sp.csr_matrix(lin.M), sp.csr_matrix(lin.K), MB, KM, sp.csr_matrix(lin.C))
    return system, lin, mats


def _prepare(task):
    """(F, EI, masses [(kg, m)], n_orders, options, pairs, start) -> PreparedDrive. Module-level so
    that a process pool can pickle it."""
    from beltid.ancf import upper_span_frequencies
    from beltid.models.drive import continuation_state

    F, EI, masses, n, opts, pairs, start = task
    system, lin, mats = linearised_undamped(F, EI, masses, opts, start)
    method = "dominant" if masses else pairs
    f, md, W = upper_span_frequencies(lin, n, method=method, n_search=N_SEARCH, full_output=True)
    return PreparedDrive(float(F), mats, np.asarray(md.frequency_Hz), np.real(md.shapes),
                         np.asarray(W), method, np.asarray(f), int(system.free.size),
                         continuation_state(system))


def order_damping(prep: PreparedDrive, alpha, beta, eta=0.0, n_orders=None):
    """Damping ratios (and natural frequencies, Hz) of the upper-span modes of orders 1..n of one
    prepared tension (module docstring). Also returns the smallest MAC of a match."""
    W = prep.weights
    n = W.shape[1] if n_orders is None else int(n_orders)
    xi = np.full(n, np.nan)
    fr = np.full(n, np.nan)
    worst = 1.0
    for k in range(n):
        members = np.flatnonzero(W[:, k] > 0)
        if members.size == 0:
            raise InputError(f"no upper-span transverse mode of order {k + 1} at "
                             f"{prep.tension_N:g} N")
        if prep.method != "weighted":      # only the member of largest weight is used
            members = members[[int(np.argmax(W[members, k]))]]
        omega = 2 * np.pi * prep.frequency_Hz[members]
        key = (k, tuple(members.tolist()))
        start = prep.warm.get(key) if prep.warm is not None else None
        if start is None:
            start = (np.full(members.size, np.nan), np.zeros((prep.n_dof, members.size), complex))
        lam, A1, X1 = complex_modes_newton(prep.mats, alpha, beta, eta, omega,
                                           prep.shapes[:, members], return_mac=True, start=start)
        if prep.warm is not None and np.all(np.isfinite(lam)):
            prep.warm[key] = (lam, X1)
        if np.all(np.isfinite(lam)) and np.all(A1 > NEWTON_MAC):
            worst = min(worst, float(np.min(A1)))
        else:   # Newton wandered or failed: shift-invert about the members, match by MAC
            sigma = float(np.mean(prep.frequency_Hz[members]))
            lam_all, X = complex_modes_near(prep.mats, alpha, beta, eta, sigma, members.size + 4)
            A = mac(prep.mats.M, prep.shapes[:, members], X)          # (members, found)
            best = np.argmax(A, axis=1)
            worst = min(worst, float(np.min(A[np.arange(members.size), best])))
            lam, X1 = lam_all[best], X[:, best]
        if prep.solved is not None:     # the Jacobian at this point reuses the roots
            prep.solved[key] = (float(alpha), float(beta), float(eta), lam, X1)
        z = damping_ratio(lam)
        f = np.abs(lam) / (2 * np.pi)
        w = W[members, k]
        if prep.method == "weighted":
            xi[k] = float(np.sum(w * z) / np.sum(w))
            fr[k] = float(np.sum(w * f) / np.sum(w))
        else:
            j = int(np.argmax(w))
            xi[k], fr[k] = float(z[j]), float(f[j])
    return xi, fr, worst


class DriveDampingModel(TransducerEffects):
    """Callable ``(values, tension_N, mode) -> damping ratios`` of the drive (module docstring).

    ``values`` as for :class:`beltid.models.span_damping.SpanDampingModel`; ``EI`` is whole-belt
    (N m^2) and fixed, EA and cA come from ``cfg`` (``--set``/the store may change them before).
    ``transducer`` (kg, m from the left tangent point) is attached unless ``added-mass`` values
    override it. ``tension-offset`` and a changed mass rebuild the tension (cached).
    """

    def __init__(self, cfg, *, EI, transducer=(0.0, 0.0), elements=None, jobs=1):
        self.options = drive_options(cfg, elements)
        from beltid.io.config import settings_of

        self.pairs = settings_of(cfg).simulator.mode_pairs
        self.EI = float(EI)
        self.transducer = (float(transducer[0]), float(transducer[1]))
        self.executor = Executor(jobs, desc="drive damping")
        self.prepared: dict = {}
        self.states: dict = {}
        self.n_orders = 3
        self.n_solves = 0
        self.worst_mac = 1.0


    def prepare(self, tensions, masses, n_orders):
        """Build and linearise the drive at every tension not prepared yet (in parallel)."""
        todo = [float(F) for F in dict.fromkeys(np.asarray(tensions, float).tolist())
                if (float(F), masses, n_orders) not in self.prepared]
        if not todo:
            return
        tasks = [(F, self.EI, masses, n_orders, self.options, self.pairs, self.states.get(F))
                 for F in todo]
        for F, prep in zip(todo, self.executor.map(_prepare, tasks)):
            prep.warm, prep.solved = {}, {}
            self.prepared[(F, masses, n_orders)] = prep
            self.states.setdefault(F, prep.state)

    def _call(self, values, tension_N, mode):
        """(F, mode, effective F, masses, n_orders, alpha, beta, eta) of a call with its tensions
        prepared, or None when the effects make the model undefined."""
        inputs = self._inputs(values, tension_N, mode)
        if inputs is None:
            return None
        v, es, F, mode, Feff = inputs
        masses = self.masses(v, es)
        n = max(self.n_orders, int(mode.max()))
        self.prepare(np.unique(Feff), masses, n)
        return F, mode, Feff, masses, n, float(v["alpha"]), float(v["beta"]), es.extra_damping()

    def __call__(self, values, tension_N, mode):
        call = self._call(values, tension_N, mode)
        if call is None:
            return np.full(np.shape(tension_N), np.nan)
        F, mode, Feff, masses, n, a, b, eta = call
        out = np.empty(F.shape)
        for Fk in np.unique(Feff):
            xi, _, worst = order_damping(self.prepared[(float(Fk), masses, n)], a, b, eta, n)
            self.worst_mac = min(self.worst_mac, worst)
            self.n_solves += 1
            sel = Feff == Fk
            out[sel] = xi[mode[sel] - 1]
        return out

    def jacobian(self, values, tension_N, mode) -> dict:
        """{"alpha": d xi/d alpha (s), "beta": d xi/d beta (1/s)} at the points (tension_N, mode)
        by complex-eigenvalue sensitivities (:func:`beltid.models.drive_sensitivity.
        order_damping_sensitivities`: exact, the statics and K, M do not depend on alpha, beta);
        the fit differences any other parameter. {} where the effects make the model undefined."""
        from beltid.models.drive_sensitivity import order_damping_sensitivities

        call = self._call(values, tension_N, mode)
        if call is None:
            return {}
        F, mode, Feff, masses, n, a, b, eta = call
        out = {"alpha": np.empty(F.shape), "beta": np.empty(F.shape)}
        for Fk in np.unique(Feff):
            d = order_damping_sensitivities(self.prepared[(float(Fk), masses, n)], a, b, eta, n)
            sel = Feff == Fk
            out["alpha"][sel] = d["dxi_dalpha"][mode[sel] - 1]
            out["beta"][sel] = d["dxi_dbeta"][mode[sel] - 1]
        return out

    def close(self):
        self.executor.close()


__all__ = ["DriveDampingModel", "PreparedDrive", "order_damping", "N_SEARCH"]
