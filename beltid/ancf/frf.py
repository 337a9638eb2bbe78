"""Linearised frequency-response functions between belt material points.

``H(omega) = c^T (K (1 + i eta) - omega^2 M + i omega C)^-1 b`` with ``b`` the generalised force of a
unit force at the force point and ``c`` the response operator (both along the belt's local normal,
"transverse", at the linearisation point, or along a given direction).

``method="modal"`` uses the complete complex-mode expansion of the state-space form: one
dense eigendecomposition ``A = V diag(lambda) V^-1`` and then, for all lines at once,
``z = V (i omega - lambda)^-1 V^-1 [0; M^-1 b]`` -- exact (all modes kept) and O(n) per line, but
the eigendecomposition is O(25 (2n)^3). ``method="reduced"`` (what ``"auto"``, the default, picks
for large models) solves the same problem in a small basis of exact responses at a few lines,
with its error measured against exact solves (:mod:`beltid.ancf.frf_reduced`).
``method="direct"`` solves the complex dynamic-stiffness system line by line (batched), the check.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..errors import InputError
from ..threads import one_blas_thread
from .element import shape_functions
from .frf_reduced import ReducedBasisTooLarge, reduced_frf
from .linearise import LinearModel, linearise
from .modes import _state_space_eig

QUANTITIES = {"receptance": 0, "mobility": 1, "accelerance": 2}
FRF_SOLVERS = ("auto", "reduced", "modal", "direct")


def point_vectors(lin: LinearModel, X, direction="transverse"):
    """Free-DOF vectors (n_points, n_dof): generalised force of a unit force / response operator at
    material points X along ``direction`` ("transverse" = belt normal at the linearisation point,
    "longitudinal" = belt tangent, or a 2-vector)."""
    return point_rows(lin.system, lin.q_full, X, direction)


def point_rows(s, q_full, X, direction="transverse"):
    """:func:`point_vectors` of system ``s`` with the directions taken in configuration
    ``q_full`` (full coordinates): rows (n_points, n_dof) over the free DOFs."""
    X = np.atleast_1d(np.asarray(X, float))
    if isinstance(direction, str):
        if direction not in ("transverse", "longitudinal"):
            raise InputError(f"unknown direction {direction!r}; use 'transverse', 'longitudinal' or a 2-vector")
        rp = s.slopes(q_full, X)                                     # (p, 2)
        t = rp / np.linalg.norm(rp, axis=1)[:, None]
        d = np.stack([-t[:, 1], t[:, 0]], 1) if direction == "transverse" else t
    else:
        d = np.asarray(direction, float)
        d = np.broadcast_to(d / np.linalg.norm(d), (X.size, 2))
    # row k = d_k^T S(X_k): r = sum_a N_a (x_a, y_a), so d_k weights the x and y entries of the
    # element's nodal coordinates (conn[:, 0::2] and conn[:, 1::2]) by N_a d_kx and N_a d_ky
    j, xi = s.mesh.locate(X)
    N = shape_functions(xi, s.elements.L[j])[0]                      # (p, 4)
    conn = s.conn[j]                                                 # (p, 8)
    out = np.zeros((X.size, s.n_full))
    rows = np.arange(X.size)[:, None]
    np.add.at(out, (rows, conn[:, 0::2]), N * d[:, :1])
    np.add.at(out, (rows, conn[:, 1::2]), N * d[:, 1:])
    return out[:, s.free]


def frf_vectors(lin: LinearModel, freqs_Hz, b, c, *, quantity="receptance", method="auto",
                full_output=False):
    """H (n_freq, n_resp, n_force) for force vectors b (n_force, n_dof), response rows c (n_resp, n_dof).

    ``method``: "modal" (complete complex-mode expansion, exact), "reduced" (rational Krylov sweep
    with a measured error, :mod:`beltid.ancf.frf_reduced`; the exact expansion where that would
    not pay), "direct" (dense solves line by line, the check) or "auto" (default: "reduced" from
    ``defaults.FRF_REDUCED_MIN_DOF`` degrees of freedom, else "modal"). With ``full_output`` also
    a dict saying which solver ran (and, reduced, its basis size and measured error)."""
    from ..defaults import FRF_REDUCED_MIN_DOF, FRF_REDUCED_TOL

    if quantity not in QUANTITIES:
        raise InputError(f"unknown FRF quantity {quantity!r}; choose one of {tuple(QUANTITIES)}")
    if method not in FRF_SOLVERS:
        raise InputError(f"unknown FRF method {method!r}; choose one of {', '.join(FRF_SOLVERS)}")
    f = np.atleast_1d(np.asarray(freqs_Hz, float))
    if f.ndim != 1 or np.any(f < 0) or not np.all(np.isfinite(f)):
        raise InputError("FRF frequencies must be a 1-D array of finite non-negative values (Hz)")
    w = 2 * np.pi * f
    b = np.atleast_2d(b)
    c = np.atleast_2d(c)
    n = lin.n_dof
    if method == "auto":
        method = "reduced" if n >= FRF_REDUCED_MIN_DOF else "modal"
    info = {"solver": method, "n_dof": n}
    with one_blas_thread():
        if method == "reduced":
            try:
                H, red = reduced_frf(lin.K_complex, lin.M, lin.C, b, c, w, tol=FRF_REDUCED_TOL)
                info = red.to_dict()
            except ReducedBasisTooLarge as e:
                method = "modal"
                info = {"solver": "modal", "n_dof": n, "reduced_declined": str(e)}
        if method == "modal":
            lam, V = _state_space_eig(lin)
            Fs = np.zeros((2 * n, b.shape[0]), complex)
            Fs[n:] = sla.solve(lin.M, b.T, assume_a="pos")
            W = sla.solve(V, Fs)                                       # (2n, n_force)
            CV = c @ V[:n]                                             # (n_resp, 2n)
            G = 1.0 / (1j * w[:, None] - lam[None, :])                 # (n_freq, 2n)
            H = np.einsum("rm,fm,mk->frk", CV, G, W)
        elif method == "direct":
            Kc = lin.K_complex
            H = np.empty((w.size, c.shape[0], b.shape[0]), complex)
            chunk = max(1, int(2e7 // (16 * n * n)))
            for s0 in range(0, w.size, chunk):
                ww = w[s0:s0 + chunk]
                D = Kc[None] - ww[:, None, None] ** 2 * lin.M[None] + 1j * ww[:, None, None] * lin.C[None]
                x = np.linalg.solve(D, np.broadcast_to(b.T.astype(complex), (ww.size,) + b.T.shape))
                H[s0:s0 + chunk] = np.einsum("rn,fnk->frk", c, x)
    p = QUANTITIES[quantity]
    if p:
        H = H * ((1j * w) ** p)[:, None, None]
    return (H, info) if full_output else H


def frf(obj, freqs_Hz, force_at, response_at, *, direction="transverse", quantity="receptance",
        method="auto", eta: float = 0.0, rayleigh: str = "bending", full_output=False):
    """FRF (m/N for receptance) between a unit force at material coordinate ``force_at`` (m) and the
    displacement at material coordinate(s) ``response_at`` (m), both along ``direction``.

    ``obj``: a LinearModel or a system (linearised at its reference configuration with ``eta`` and
    ``rayleigh``). Returns shape (n_freq,) for a scalar ``response_at``, else (n_freq, n_resp);
    ``method`` and ``full_output`` as :func:`frf_vectors`.
    """
    lin = obj if isinstance(obj, LinearModel) else linearise(obj, eta=eta, rayleigh=rayleigh)
    b = point_vectors(lin, force_at, direction)[:1]
    c = point_vectors(lin, response_at, direction)
    H, info = frf_vectors(lin, freqs_Hz, b, c, quantity=quantity, method=method, full_output=True)
    H = H[:, 0, 0] if np.ndim(response_at) == 0 else H[:, :, 0]
    return (H, info) if full_output else H
