"""Linear complementarity problems by Lemke's complementary pivoting (docs/model.md section 2).

Problem (LCP(A, b))::

    y = A x + b,   y >= 0,   x >= 0,   y^T x = 0

Method
------
Lemke's algorithm with an artificial variable ``z0`` and a covering vector ``d > 0`` (default all
ones) solves the augmented system ``y = A x + b + d z0``. Start: ``x = 0``, ``z0 = max_i(-b_i/d_i)``
(nothing to do when ``b >= 0``); then pivot complementarily -- the variable entering the basis is
always the complement of the one that just left -- until ``z0`` leaves (a solution) or the entering
column has no positive entry (*secondary ray*: for copositive-plus ``A``, e.g. positive
semi-definite, that proves the LCP infeasible).

Anti-cycling: the ratio test is lexicographic on the rows of ``[B^-1 b, B^-1]`` divided by the
pivot column, which is the same as solving the problem for ``b + (eps, eps^2, ..., eps^n)`` with
``eps -> 0``. Every basis is then nondegenerate in the perturbed problem, no basis repeats, and the
method terminates also for degenerate ``b`` (zeros, ties). Whenever ``z0`` is among the tied rows
of the ratio test it leaves at once (standard rule; it ends the run with a solution).

Numerics: the full tableau ``B^-1 [I, -A, -d | b]`` is updated by one rank-one Gauss--Jordan pivot per
step (O(n^2) per pivot: BLAS ``dger`` in place on a Fortran-ordered tableau). BLAS runs
single-threaded inside :func:`lemke` (threadpoolctl): on these small dense problems a
multithreaded BLAS was measured 20-200x slower when the machine is busy (a 224-unknown friction
LCP: 280 ms multithreaded, ~10 ms single-threaded). At the end the solution is *polished*: with the final
complementary basis fixed, ``A_JJ x_J = -b_J`` is solved directly (J = indices with ``x_j`` basic),
which removes the round-off accumulated over the pivots; the polished point is kept only if it
is feasible to the tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg.blas import dger

from beltid.errors import ConvergenceError, InputError
from beltid.threads import one_blas_thread

__all__ = ["LCPResult", "lemke", "lcp_violation"]

@dataclass
class LCPResult:
    """Outcome of :func:`lemke` (in the spirit of ``scipy.optimize.OptimizeResult``).

    ``x``, ``y``: the solution (``y = A x + b``); on failure the last basic point of the augmented
    problem (not a solution). ``iterations``: pivots done (the pivot bringing ``z0`` in counts).
    ``basis``: final basic variables (0..n-1: y_i, n..2n-1: x_i, 2n: z0). ``z0``: the final value of
    the artificial variable (0 on success). ``violation``: :func:`lcp_violation` of ``x, y``.
    """

    x: np.ndarray
    y: np.ndarray
    iterations: int
    success: bool
    message: str
    basis: np.ndarray | None = None
    z0: float = 0.0
    violation: float = 0.0

    def __repr__(self):  # compact: x, y and the basis can be long
        return (f"LCPResult(n={self.x.size}, success={self.success}, iterations={self.iterations}, "
                f"violation={self.violation:.2e}, message={self.message!r})")


def lcp_violation(A, b, x, y=None) -> float:
    """Largest violation of the LCP conditions by ``x`` (and ``y``; recomputed if ``None``).

    ``max( max(-x), max(-y), max|x*y|, max|y - A x - b| )``, each term clipped at 0; absolute, in
    the units of ``y`` (and ``x``).
    """
    A = A.toarray() if sp.issparse(A) else np.asarray(A, dtype=float)
    x = np.asarray(x, dtype=float)
    b = np.asarray(b, dtype=float)
    r = A @ x + b
    if y is None:
        y = r
    y = np.asarray(y, dtype=float)
    if x.size == 0:
        return 0.0
    return float(max(0.0, -x.min(), -y.min(), np.abs(x * y).max(), np.abs(y - r).max()))


def _lexmin_row(T, rows, p, rhs_col, binv_cols, tie_rtol):
    """Row of ``rows`` minimising ``[T[i, rhs_col], T[i, binv_cols]] / p_i`` lexicographically.

    ``p`` holds the positive divisors for ``rows``. Ties in a column are values within
    ``tie_rtol * max|values|`` (+ a tiny absolute floor) of the minimum.
    """
    cand = np.asarray(rows)
    pc = np.asarray(p, dtype=float)
    for col in [rhs_col, *binv_cols]:
        vals = T[cand, col] / pc
        vmin = vals.min()
        tol = tie_rtol * max(np.abs(vals).max(), 0.0) + 1e-300
        keep = vals <= vmin + tol
        cand, pc = cand[keep], pc[keep]
        if cand.size == 1:
            break
    return int(cand[0])


def lemke(
    A,
    b,
    *,
    d=None,
    max_pivots: int | None = None,
    pivot_tol: float = 1e-12,
    tie_rtol: float = 1e-10,
    feas_tol: float | None = None,
    raise_on_failure: bool = True,
    polish: bool = True,
) -> LCPResult:
    """Solve ``y = A x + b, y >= 0, x >= 0, y^T x = 0`` by Lemke's algorithm.

    Parameters
    ----------
    A : (n, n) array or sparse matrix
    b : (n,) array
    d : (n,) array, optional
        Covering vector, all entries > 0 (default: ones).
    max_pivots : int, optional
        Pivot limit (default ``1000 + 50 n``); reaching it is a failure.
    pivot_tol : float
        A pivot-column entry counts as positive when it exceeds ``pivot_tol`` times the largest
        magnitude of that variable's original column (relative, so the test is scale-free).
    tie_rtol : float
        Relative tolerance under which two ratios are a tie in the lexicographic ratio test.
    feas_tol : float, optional
        Tolerance for accepting the polished solution (default ``1e-9 * (1 + max|b|)``).
    raise_on_failure : bool
        ``True`` (default): ray termination or the pivot limit raise
        :class:`~beltid.errors.ConvergenceError` (with the :class:`LCPResult` as ``.result``).
        ``False``: return the result with ``success=False`` and the reason in ``message``.
    polish : bool
        Re-solve the final complementary basis directly (see the module docstring).

    Returns
    -------
    LCPResult
    """
    with one_blas_thread():
        return _lemke(A, b, d, max_pivots, pivot_tol, tie_rtol, feas_tol, raise_on_failure, polish)


def _lemke(A, b, d, max_pivots, pivot_tol, tie_rtol, feas_tol, raise_on_failure, polish):
    A = A.toarray() if sp.issparse(A) else np.array(A, dtype=float)
    b = np.array(b, dtype=float).ravel()
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise InputError(f"lemke: A must be a square matrix, got shape {A.shape}")
    n = A.shape[0]
    if b.shape != (n,):
        raise InputError(f"lemke: b must have shape ({n},), got {b.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        raise InputError("lemke: A and b must be finite (found NaN or inf)")
    if d is None:
        d = np.ones(n)
    else:
        d = np.array(d, dtype=float).ravel()
        if d.shape != (n,) or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise InputError("lemke: covering vector d must have n finite entries > 0")
    if max_pivots is None:
        max_pivots = 1000 + 50 * n
    if feas_tol is None:
        feas_tol = 1e-9 * (1.0 + (np.abs(b).max() if n else 0.0))

    if n == 0 or np.all(b >= 0):
        x = np.zeros(n)
        return LCPResult(x=x, y=b.copy(), iterations=0, success=True,
                         message="b >= 0: trivial solution x = 0",
                         basis=np.arange(n), violation=lcp_violation(A, b, x, b))

    # tableau columns: 0..n-1 -> y (w), n..2n-1 -> x (z), 2n -> z0, 2n+1 -> rhs
    iz0, irhs = 2 * n, 2 * n + 1
    T = np.empty((n, 2 * n + 2), order="F")
    T[:, :n] = np.eye(n)
    T[:, n:2 * n] = -A
    T[:, iz0] = -d
    T[:, irhs] = b
    colscale = np.abs(T[:, :irhs]).max(axis=0)
    colscale[colscale == 0.0] = 1.0
    basis = np.arange(n)  # y basic
    binv_cols = list(range(n))  # B^-1 lives in the y columns of the tableau

    def pivot(r, c):
        nonlocal T
        T[r] /= T[r, c]
        col = T[:, c].copy()
        col[r] = 0.0
        T = dger(-1.0, col, T[r].copy(), a=T, overwrite_a=True)   # T -= col (x) row, in place
        T[:, c] = 0.0
        T[r, c] = 1.0
        leaving = basis[r]
        basis[r] = c
        return leaving

    # initial pivot: z0 enters at the row of lexicographically smallest [b_i, e_i] / d_i
    rows = np.arange(n)
    r = _lexmin_row(T, rows, d, irhs, binv_cols, tie_rtol)
    leaving = pivot(r, iz0)
    iterations = 1
    success, message = False, ""
    while True:
        if leaving == iz0:
            success, message = True, f"solution found after {iterations} pivots"
            break
        if iterations >= max_pivots:
            message = f"pivot limit reached ({max_pivots} pivots) without a solution"
            break
        enter = leaving + n if leaving < n else leaving - n  # complement of the leaving variable
        colv = T[:, enter]
        pos = np.flatnonzero(colv > pivot_tol * colscale[enter])
        if pos.size == 0:
            message = (f"ray termination after {iterations} pivots (entering "
                       f"{'x' if enter >= n else 'y'}[{enter % n}]): no solution found; for "
                       "copositive-plus A (e.g. positive semi-definite) the LCP is infeasible")
            break
        # z0 priority: if z0's row ties for the minimum ratio, let z0 leave
        ratios = T[pos, irhs] / colv[pos]
        rmin = ratios.min()
        tied = pos[ratios <= rmin + tie_rtol * np.abs(ratios).max() + 1e-300]
        z0rows = tied[basis[tied] == iz0]
        if z0rows.size:
            r = int(z0rows[0])
        else:
            r = _lexmin_row(T, tied, colv[tied], irhs, binv_cols, tie_rtol)
        leaving = pivot(r, enter)
        iterations += 1

    vals = np.zeros(2 * n + 1)
    vals[basis] = T[:, irhs]
    x, y, z0 = vals[n:2 * n].copy(), vals[:n].copy(), float(vals[iz0])
    if success:
        x = np.maximum(x, 0.0)
        y = np.maximum(y, 0.0)
        if polish:
            J = basis[(basis >= n) & (basis < 2 * n)] - n
            if J.size:
                try:
                    xJ = np.linalg.solve(A[np.ix_(J, J)], -b[J])
                except np.linalg.LinAlgError:
                    xJ = None
                if xJ is not None and np.all(np.isfinite(xJ)):
                    xp = np.zeros(n)
                    xp[J] = xJ
                    yp = A @ xp + b
                    yp[J] = 0.0
                    if xp.min() >= -feas_tol and yp.min() >= -feas_tol:
                        x, y = np.maximum(xp, 0.0), np.maximum(yp, 0.0)
            else:
                y = b.copy()  # x = 0 is the solution: y = b exactly
    res = LCPResult(x=x, y=y, iterations=iterations, success=success, message=message,
                    basis=basis.copy(), z0=0.0 if success else z0,
                    violation=lcp_violation(A, b, x, y) if success else float("nan"))
    if not success and raise_on_failure:
        raise ConvergenceError("lemke: " + message, result=res)
    return res
