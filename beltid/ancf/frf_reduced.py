"""Linearised FRFs of a large model by a multi-point rational Krylov (reduced-basis) sweep with a
measured error (docs/model.md §3, "FRF solvers").

``H(omega) = c^T Z(omega)^-1 b``, ``Z(omega) = K - omega^2 M + i omega C`` (K complex with a loss
factor), at n_f lines. The exact complex-mode expansion (:func:`beltid.ancf.frf.frf_vectors`,
``method="modal"``) costs one dense eigendecomposition of the 2n state matrix, O(25 (2n)^3): 19 ms at
n = 131 (32 belt elements), 0.5 s at n = 387 (96). Only the modes in and near the band matter, so
the response is sought in a small real basis V (n x m, m << n) instead:

1. *Interpolation points.* At a few lines omega_j one complex LU of Z(omega_j) gives the exact
   solutions x_0 = Z^-1 b and their first frequency moment x_1 = -Z^-1 Z'(omega_j) x_0
   (Z' = -2 omega M + i C); V is an orthonormal basis of their real and imaginary parts. Galerkin
   projection then reproduces the exact response at every point (and its slope), and converges
   fast between them (Hetmaniuk, Tezaur & Farhat 2012, IJNME 90: "multi-point Pade via Galerkin").
2. *Reduced model.* M_r = V^T M V, K_r, C_r (m x m): its complete complex-mode expansion, as the
   modal route, for all lines at once.
3. *Measured error.* For every line the residual ||Z V y - b|| / ||b|| is formed (O(n m) a line);
   at the lines of the largest residual peaks the exact response is solved (one LU each) and
   compared with the reduced one, relative to each response's peak |H| over the band. All below
   ``tol``: done, the largest of those measured errors reported. Otherwise those lines become new
   interpolation points (their LUs are not wasted) and the sweep repeats.

If the basis would grow beyond ``max_fraction`` n (a band that holds most modes: the exact route is
cheaper), or the rounds run out, :class:`ReducedBasisTooLarge` is raised and the caller uses the
exact expansion. Written here by hand: pyMOR and similar reduced-basis libraries target parametric
PDEs and bring their own discretisation stack; the method is the 100 lines below.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..defaults import FRF_REDUCED_TOL

#: Interpolation points of the first round (interior, evenly spread over the band): this many
#: plus one a mode in the band (a Sturm count).
START_POINTS = 4
SLOPE = 1.0
#: Check lines (largest residual peaks) solved exactly per round.
CHECKS_PER_ROUND = 2
#: Residual peaks beyond the checks taken as points (unchecked) while the error is > 1e3 tol.
EXTRA = 2
MAX_ROUNDS = 12
#: Lines the rounds look at (every k-th of more); the final model is evaluated at every line.
COARSE_LINES = 500
#: Frequency moments (derivatives) kept at each point besides the response itself.
MOMENTS = 1


class ReducedBasisTooLarge(RuntimeError):
    """The reduced basis would not be worth it (or did not converge): use the exact expansion."""


@dataclass(frozen=True)
class ReducedFRFInfo:
    """How a reduced sweep went: basis size ``n_basis`` of ``n_dof``, ``n_points`` interpolation
    points, ``n_checks`` lines solved exactly to measure the error, ``rounds``, and
    ``max_error`` the largest measured |H_exact - H_reduced| / max_band |H| at the check lines of
    the last round (each below ``tol``)."""

    n_dof: int
    n_basis: int
    n_points: int
    n_checks: int
    rounds: int
    max_error: float
    tol: float

    def to_dict(self) -> dict:
        return {"solver": "reduced", "n_dof": self.n_dof, "n_basis": self.n_basis,
                "n_points": self.n_points, "n_checks": self.n_checks, "rounds": self.rounds,
                "max_measured_error": self.max_error, "tol": self.tol}


def reduced_frf(K, M, C, b, c, w, *, tol=FRF_REDUCED_TOL, max_fraction=0.5, return_model=False):
    """Receptance H (n_f, n_resp, n_force) (m/N) of ``c^T (K - w^2 M + i w C)^-1 b`` at the angular
    frequencies ``w`` (rad/s, (n_f,)) for K (n, n; real or complex), M (symmetric positive
    definite), C, dense or sparse, force vectors ``b`` (n_force, n) and response rows ``c``
    (n_resp, n); and its :class:`ReducedFRFInfo` (and with ``return_model`` the reduced model,
    whose ``coordinates(w, k)`` give the response to force k as V y). Module docstring for the
    method; :class:`ReducedBasisTooLarge` when the exact expansion should be used instead."""
    n = M.shape[0]
    w = np.asarray(w, float)
    order = np.argsort(w, kind="stable")
    ws = w[order]
    # the rounds look at <= COARSE_LINES lines (residual peaks are as wide as the modes' half-power
    # bands, resolved at that spacing in the tested bands); the last model is evaluated at all lines
    wc = ws[np.unique(np.r_[np.arange(0, ws.size, -(-ws.size // COARSE_LINES)), ws.size - 1])]
    Z = _Pencil(K, M, C)
    B = np.asarray(b, float).T.astype(complex)                  # (n, n_force)
    Cr = np.asarray(c, float)
    m_max = int(max_fraction * n)
    lo, hi = float(ws[0]), float(ws[-1])
    basis = np.zeros((n, 0))
    n_modes = Z.modes_between(lo, hi)
    # about one point (4 vectors: x, dx/dw, real and imaginary) per mode in the band, fewer as
    # they crowd: measured on the drive and span bands of tests/ancf/test_frf_reduced.py
    n_start = int(np.clip(round(START_POINTS + SLOPE * n_modes), START_POINTS,
                          m_max // (2 * MOMENTS + 2) + 1))
    pending = [p for p in (_solve_at(Z, B, wj) for wj in lo + (hi - lo)
                           * (np.arange(n_start) + 0.5) / n_start) if p is not None]
    n_points = n_checks = 0
    sep = max(2, wc.size // (4 * CHECKS_PER_ROUND))
    for rounds in range(1, MAX_ROUNDS + 1):
        X = np.concatenate([_moments(Z, wj, lu, x0, MOMENTS) for wj, lu, x0 in pending], 1)
        basis = _extend(basis, np.concatenate([X.real, X.imag], 1))
        n_points += len(pending)
        if basis.shape[1] > m_max:
            raise ReducedBasisTooLarge(f"the reduced basis reached {basis.shape[1]} of {n} "
                                       "degrees of freedom")
        model = _ReducedModel(Z, B, Cr, basis)
        Hc, res = model.evaluate(wc, residual=True)
        peak = np.abs(Hc).max(0)                                 # (n_resp, n_force)
        peak[peak == 0] = 1.0
        # the residual's peaks: where the basis misses most of the response
        lines = _peaks(res, CHECKS_PER_ROUND + EXTRA, sep)
        checks = lines[:CHECKS_PER_ROUND]
        pending, errors = [], []
        for j in checks:
            solved = _solve_at(Z, B, wc[j])
            if solved is None:                                   # Z singular at this line
                continue
            n_checks += 1
            errors.append(float((np.abs(Cr @ solved[2] - Hc[j]) / peak).max()))
            pending.append(solved)
        if errors and max(errors) < tol:
            H = np.empty((w.size,) + Hc.shape[1:], complex)
            H[order] = Hc if wc.size == ws.size else model.evaluate(ws)
            info = ReducedFRFInfo(n, basis.shape[1], n_points, n_checks, rounds, max(errors),
                                  float(tol))
            return (H, info, model) if return_model else (H, info)
        if not pending:
            raise ReducedBasisTooLarge("no check line could be solved exactly")
        if max(errors) > 1e3 * tol:      # far off: take more residual peaks as points, unchecked
            pending += [p for p in (_solve_at(Z, B, wc[j]) for j in lines[len(checks):])
                        if p is not None]
    raise ReducedBasisTooLarge(f"the measured error stayed above {tol:g} after {MAX_ROUNDS} rounds")


class _Pencil:
    """K, M, C on one sparse (CSC) pattern, so that Z(omega) = K - omega^2 M + i omega C is formed
    as one array of values and factorised by SuperLU (0.2 ms at n = 131, 0.5 ms at 387, where a
    dense LU takes 0.4 and 5.6 ms)."""

    def __init__(self, K, M, C):
        import scipy.sparse as sp

        dense = [X.toarray() if sp.issparse(X) else np.asarray(X) for X in (K, M, C)]
        mask = (dense[0] != 0) | (dense[1] != 0) | (dense[2] != 0)
        cols, rows = np.nonzero(mask.T)                             # CSC order: by column, then row
        self.indices = rows.astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(mask.sum(0))]).astype(np.int32)
        self.shape = mask.shape
        self.data = [X[rows, cols] for X in dense]
        # products with the basis: dense BLAS beats a sparse product at these sizes
        self.K, self.M, self.C = dense
        self._Z = None

    def factor(self, w):
        """SuperLU factors of Z(w) (w in rad/s), or None where Z is exactly singular."""
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        dK, dM, dC = self.data
        if self._Z is None:
            self._Z = sp.csc_matrix((dK.astype(complex), self.indices, self.indptr), shape=self.shape)
        # one matrix object, new values each time (SuperLU copies them): the constructor's format
        # checks cost half as much as the factorisation at these sizes
        Z = self._Z
        Z.data = dK - (w * w) * dM + (1j * w) * dC
        try:
            return spla.splu(Z)
        except RuntimeError:                                       # exactly singular
            return None


    def modes_between(self, lo, hi) -> int:
        """Undamped natural frequencies (of K with M; K's real part) in [lo, hi] rad/s, by Sylvester's
        law of inertia: the negative pivots of the symmetric factorisation of K - sigma M count the
        eigenvalues below sigma (the Sturm check of FE eigensolvers)."""
        return max(0, self._below(hi * hi) - self._below(lo * lo))

    def _below(self, sigma) -> int:
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        if sigma <= 0:
            return 0
        dK, dM, _ = self.data
        A = sp.csc_matrix((dK.real - sigma * dM, self.indices, self.indptr), shape=self.shape)
        try:   # no pivoting off the diagonal: U's diagonal is D of A = L D L^T
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:
            return 0
        return int((lu.U.diagonal() < 0).sum())


def _solve_at(Z, B, wj):
    """(omega_j, LU of Z(omega_j), x_0 = Z^-1 B); None if Z is singular there."""
    lu = Z.factor(wj)
    if lu is None:
        return None
    x0 = lu.solve(B)
    return (wj, lu, x0) if np.isfinite(x0).all() else None


def _moments(Z, wj, lu, x0, k):
    """[x_0, ..., x_k] with x_j the Taylor coefficients of x(w) = Z(w)^-1 b at omega_j:
    Z x_j = -Z' x_{j-1} - Z''/2 x_{j-2} = (2 omega_j M - i C) x_{j-1} + M x_{j-2}."""
    xs = [x0]
    for j in range(1, k + 1):
        rhs = (2 * wj) * (Z.M @ xs[-1]) - 1j * (Z.C @ xs[-1])
        if j >= 2:
            rhs = rhs + Z.M @ xs[-2]
        xs.append(lu.solve(rhs))
    return np.concatenate(xs, 1)


def _extend(V, X, rtol=1e-10):
    """Orthonormal basis of span(V, X) (V orthonormal): X's columns orthogonalised twice against V
    (classical Gram-Schmidt, re-orthogonalised) after scaling each to unit length, then a pivoted
    QR that keeps the directions above ``rtol``: what is left of a column already in span(V) is
    rounding noise, and normalising it would break V's orthogonality."""
    norms = np.linalg.norm(X, axis=0)
    X = X[:, norms > 0] / norms[norms > 0]      # each column its own scale (x and dx/dw differ)
    for _ in range(2):
        X = X - V @ (V.T @ X)
    Q, R, _ = sla.qr(X, mode="economic", pivoting=True, check_finite=False)
    keep = np.abs(np.diag(R)) > rtol
    return np.concatenate([V, Q[:, keep]], 1)


class _ReducedModel:
    """The Galerkin model on basis V (n x m): M_r = V^T M V, K_r, C_r and the complete complex-mode
    expansion of its state matrix, lambda (2m,), displacement parts P (m, 2m) and modal forces U
    (2m, n_force), so that y(w) = P diag(1 / (i w - lambda)) U."""

    def __init__(self, Z, B, Cr, V):
        m = V.shape[1]
        self.V, self.B = V, B
        self.KV, self.MV, self.CV = Z.K @ V, Z.M @ V, Z.C @ V
        Kr, Mr, Crr = V.T @ self.KV, V.T @ self.MV, V.T @ self.CV
        L = sla.cho_factor(Mr, check_finite=False)
        A = np.block([[np.zeros((m, m)), np.eye(m)],
                      [-sla.cho_solve(L, Kr, check_finite=False),
                       -sla.cho_solve(L, Crr, check_finite=False)]])
        lam, W = sla.eig(A, check_finite=False, overwrite_a=True)
        P = W[:m]
        br = V.T @ B                                            # (m, n_force)
        # U = (W^-1)[:, m:] M_r^-1 br. Not the symmetric shortcut diag(1/a) P^T br of
        # beltid.models.span_frf.complex_modes: with the drive's near-double mode pairs its
        # normalisations a_r nearly vanish and it lost 1e-7 of the peak at their resonance
        Fs = np.zeros((2 * m, B.shape[1]), complex)
        Fs[m:] = sla.cho_solve(L, br, check_finite=False)
        U = np.linalg.solve(W, Fs)      # (scipy's solve: 5x the time at this size)
        self.lam, self.P, self.U = lam, P, U
        self.CP = (Cr @ V) @ P                                  # (n_resp, 2m)

    def coordinates(self, w, k=0):
        """Reduced coordinates y (n_f, m) of the response to force k at ``w`` (rad/s): x = V y."""
        G = 1.0 / (1j * np.asarray(w, float)[:, None] - self.lam[None, :])
        return (G * self.U[:, k]) @ self.P.T

    def evaluate(self, w, residual=False):
        """H (n_f, n_resp, n_force) at ``w`` (rad/s); with ``residual`` also the relative residual
        ||Z(w) V y(w) - b|| / ||b|| per line (largest over the forces), (n_f,)."""
        G = 1.0 / (1j * w[:, None] - self.lam[None, :])         # (n_f, 2m)
        nf = self.B.shape[1]
        H = np.stack([(G * self.U[:, k]) @ self.CP.T for k in range(nf)], 2)
        if not residual:
            return H
        m = self.V.shape[1]
        s = 1j * w[:, None]
        # Z V y - b = [y, s y, s^2 y, -1] [KV, CV, MV, b]^T: with the thin QR [KV, CV, MV, B] =
        # Q T its norm is that of [y, s y, s^2 y, -e_k] T^T, 3m + n_force numbers a line, not n
        Bm = self.B if np.iscomplexobj(self.KV) else self.B.real
        T = sla.qr(np.concatenate([self.KV, self.CV, self.MV, Bm], 1), mode="r",
                   check_finite=False)[0][:3 * m + nf].T
        res = np.zeros(w.size)
        for k in range(nf):                                     # forces: usually one
            Y = (G * self.U[:, k]) @ self.P.T                   # (n_f, m)
            Z3 = np.concatenate([Y, s * Y, (s * s) * Y], 1)     # (n_f, 3m)
            Tk, t_k = T[:3 * m], T[3 * m + k]
            if np.isrealobj(T):  # complex-by-real as one real product (numpy would promote T)
                R = np.concatenate([Z3.real, Z3.imag]) @ Tk
                R[:w.size] -= t_k
                r2 = (R * R).reshape(2, w.size, -1).sum((0, 2))
            else:
                R = Z3 @ Tk - t_k
                r2 = (R.real ** 2 + R.imag ** 2).sum(1)
            res = np.maximum(res, np.sqrt(r2) / np.linalg.norm(self.B[:, k]))
        return H, res


def _peaks(d, k, sep):
    """Indices of up to ``k`` largest local maxima of ``d`` at least ``sep`` apart (the largest
    first; the band's ends count as maxima when they beat their one neighbour)."""
    pad = np.r_[-np.inf, d, -np.inf]
    cand = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:]))
    out = []
    for j in cand[np.argsort(d[cand])[::-1]]:
        if all(abs(int(j) - i) > sep for i in out):
            out.append(int(j))
            if len(out) == k:
                break
    return out


__all__ = ["reduced_frf", "ReducedFRFInfo", "ReducedBasisTooLarge"]
