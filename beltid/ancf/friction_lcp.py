"""Coulomb sticking forces as a linear complementarity problem (docs/model.md section 2, reference friction).

Setting (one instant)
---------------------
Active contact points k = 1..n_c have normal force ``F_N[k] >= 0``, friction coefficient ``mu[k]``
and relative tangential velocity ``v_slip[k] = (G v)[k]``. The tangential forces ``F_T`` act on the
system as ``G^T F_T``, so the accelerations are ``a = a_free + M^-1 G^T F_T`` and the relative
tangential accelerations are ``gdd = G a + gdot_v`` (``gdot_v = dG/dt v``, zero by default, or fold
it into ``a_free``).

- Sliding points (``|v_slip| > v_tol``): ``F_T = -mu F_N sign(v_slip)`` (known).
- Sticking candidates (``|v_slip| <= v_tol``), set S: ``|F_T| <= mu F_N``; while ``|F_T| < mu F_N``
  the point sticks (``gdd = 0``); at ``F_T = +mu F_N`` it may start sliding backwards
  (``gdd <= 0``), at ``F_T = -mu F_N`` forwards (``gdd >= 0``).

LCP (Pfeiffer & Glocker, "Multibody Dynamics with Unilateral Contacts", 1996: split the tangential
acceleration into its positive and negative parts and use the friction reserves)::

    gdd = gdd+ - gdd-,          gdd+, gdd- >= 0
    lam+ = mu F_N + F_T >= 0,   lam- = mu F_N - F_T >= 0   (so lam- = 2 mu F_N - lam+)
    gdd+ * lam+ = 0   (forward sliding only at F_T = -mu F_N)
    gdd- * lam- = 0   (backward sliding only at F_T = +mu F_N)

With ``W = G_S M^-1 G_S^T`` and ``w = G_S a_free' + gdot_v_S`` (``a_free'`` includes the known
sliding forces), ``gdd = W F_T + w`` and the unknowns ``x = [lam+, gdd-]``, ``y = [gdd+, lam-]``
satisfy the standard LCP ``y = A x + b``::

    A = [[ W, I],      b = [ w - W mu F_N ]
         [-I, 0]]          [ 2 mu F_N     ]

``x^T A x = lam+^T W lam+ >= 0``: A is positive semi-definite (copositive-plus) and the LCP is
feasible (``lam+ = mu F_N``, large ``gdd-``), so Lemke's algorithm always ends with a solution.
When W is singular (redundant contacts) the forces are not unique; Lemke returns one of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from beltid.ancf.lcp import LCPResult, lemke
from beltid.errors import InputError
from beltid.threads import one_blas_thread

__all__ = ["stick_forces", "StickInfo"]


@dataclass
class StickInfo:
    """Details of one :func:`stick_forces` call (returned with ``full_output=True``).

    ``candidates``: indices of the sticking candidates; ``accel``: relative tangential accelerations
    ``gdd`` of all points with the returned forces; ``lcp``: the Lemke result (``None`` without
    candidates); ``W``: the Delassus matrix of the candidates.
    """

    candidates: np.ndarray
    accel: np.ndarray
    lcp: LCPResult | None
    W: np.ndarray | None


def _as_1d(name, value, n):
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float).ravel()
    if arr.shape != (n,):
        raise InputError(f"stick_forces: {name} must have {n} entries, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"stick_forces: {name} must be finite")
    return arr


def stick_forces(apply_Minv, G, a_free, normal_force, mu, v_slip, v_tol, *, gdot_v=None,
                 accel_tol=None, try_all_stick=True, full_output=False, **lemke_options):
    """Tangential contact forces with Coulomb sticking/sliding at one instant.

    Parameters
    ----------
    apply_Minv : callable
        ``apply_Minv(X)`` returns ``M^-1 X`` for an ``(n_dof, k)`` array ``X``.
    G : (n_c, n_dof) array or sparse matrix
        Tangential Jacobian: relative tangential velocities are ``G v``.
    a_free : (n_dof,) array
        Accelerations without any tangential contact force.
    normal_force : (n_c,) array
        ``F_N >= 0``.
    mu : float or (n_c,) array
        Friction coefficients.
    v_slip : (n_c,) array
        Relative tangential velocities.
    v_tol : float
        Points with ``|v_slip| <= v_tol`` are sticking candidates.
    gdot_v : (n_c,) array, optional
        Velocity-product term of the relative tangential acceleration (default zero).
    accel_tol : float, optional
        Threshold on ``|gdd|`` below which a candidate is reported as sticking (default
        ``1e-9 * (1 + max|G a_free|)``).
    try_all_stick : bool
        First try the solution in which every candidate sticks, ``W F = -w``; when it satisfies
        ``|F| < mu F_N`` it *is* the LCP solution (all ``gdd = 0``, every reserve positive) and
        Lemke is skipped -- the common case on a pulley wrap, O(n^3) instead of O(n) pivots of
        O(n^2) each. ``lcp`` in the info is then ``None``.
    full_output : bool
        Also return a :class:`StickInfo`.
    **lemke_options
        Passed to :func:`beltid.ancf.lcp.lemke`.

    Returns
    -------
    F_T : (n_c,) array
        Tangential forces of all points (sliding and sticking).
    sticking_mask : (n_c,) bool array
        True where the point sticks (zero relative tangential acceleration, ``|F_T| <= mu F_N``).
    info : StickInfo
        Only with ``full_output=True``.
    """
    with one_blas_thread():   # small dense algebra: see beltid.threads
        return _stick_forces(apply_Minv, G, a_free, normal_force, mu, v_slip, v_tol, gdot_v,
                             accel_tol, try_all_stick, full_output, lemke_options)


def _stick_forces(apply_Minv, G, a_free, normal_force, mu, v_slip, v_tol, gdot_v, accel_tol,
                  try_all_stick, full_output, lemke_options):
    if sp.issparse(G):
        G = G.tocsr()
    else:
        G = np.atleast_2d(np.asarray(G, dtype=float))
    n_c, n_dof = G.shape
    a_free = np.asarray(a_free, dtype=float).ravel()
    if a_free.shape != (n_dof,):
        raise InputError(f"stick_forces: a_free must have {n_dof} entries, got {a_free.shape}")
    F_N = _as_1d("normal_force", normal_force, n_c)
    if np.any(F_N < 0):
        raise InputError("stick_forces: normal_force must be >= 0")
    mu = _as_1d("mu", mu, n_c)
    if np.any(mu < 0):
        raise InputError("stick_forces: mu must be >= 0")
    v_slip = _as_1d("v_slip", v_slip, n_c)
    gdot_v = np.zeros(n_c) if gdot_v is None else _as_1d("gdot_v", gdot_v, n_c)
    if not (np.isfinite(v_tol) and v_tol >= 0):
        raise InputError("stick_forces: v_tol must be finite and >= 0")

    limit = mu * F_N
    sliding = np.abs(v_slip) > v_tol
    cand = np.flatnonzero(~sliding)
    F_T = np.where(sliding, -limit * np.sign(v_slip), 0.0)

    def gT(rows):
        Gr = G[rows]
        return (Gr.toarray() if sp.issparse(Gr) else np.asarray(Gr)).T  # (n_dof, len(rows))

    # accelerations with the known sliding forces
    a1 = a_free.copy()
    sl = np.flatnonzero(sliding & (F_T != 0.0))
    if sl.size:
        a1 = a1 + np.asarray(apply_Minv(gT(sl) @ F_T[sl][:, None])).ravel()

    Ga_free = G @ a_free
    if accel_tol is None:
        accel_tol = 1e-9 * (1.0 + np.abs(Ga_free).max(initial=0.0))

    res, W = None, None
    if cand.size:
        GsT = gT(cand)
        MinvGsT = np.asarray(apply_Minv(GsT)).reshape(n_dof, cand.size)
        W = GsT.T @ MinvGsT
        W = 0.5 * (W + W.T)  # symmetric in exact arithmetic
        w = (G @ a1)[cand] + gdot_v[cand]
        m = cand.size
        lim = limit[cand]
        F_c = None
        if try_all_stick:
            try:
                F_try = np.linalg.solve(W, -w)
            except np.linalg.LinAlgError:
                F_try = None
            if F_try is not None and np.all(np.isfinite(F_try)) and np.all(np.abs(F_try) < lim):
                F_c = F_try
        if F_c is None:
            A = np.block([[W, np.eye(m)], [-np.eye(m), np.zeros((m, m))]])
            b = np.concatenate([w - W @ lim, 2.0 * lim])
            res = lemke(A, b, **lemke_options)
            F_c = np.clip(res.x[:m] - lim, -lim, lim)
        F_T[cand] = F_c
        a1 = a1 + MinvGsT @ F_T[cand]

    accel = G @ a1 + gdot_v
    sticking = np.zeros(n_c, dtype=bool)
    sticking[cand] = np.abs(accel[cand]) <= accel_tol
    if full_output:
        return F_T, sticking, StickInfo(candidates=cand, accel=accel, lcp=res, W=W)
    return F_T, sticking
