"""Linearised frequency-response functions between belt material points.

``H(omega) = c^T (K (1 + i eta) - omega^2 M + i omega C)^-1 b`` with ``b`` the generalised force of a
unit force at the force point and ``c`` the response operator (both along the belt's local normal,
"transverse", at the linearisation point, or along a given direction).

``method="modal"`` (default) uses the complete complex-mode expansion of the state-space form: one
dense eigendecomposition ``A = V diag(lambda) V^-1`` and then, for all lines at once,
``z = V (i omega - lambda)^-1 V^-1 [0; M^-1 b]`` -- exact (all modes kept) and O(n) per line.
``method="direct"`` solves the complex dynamic-stiffness system line by line (batched), the check.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from ..errors import InputError
from .linearise import LinearModel, linearise
from .modes import _state_space_eig

QUANTITIES = {"receptance": 0, "mobility": 1, "accelerance": 2}


def point_vectors(lin: LinearModel, X, direction="transverse"):
    """Free-DOF vectors (n_points, n_dof): generalised force of a unit force / response operator at
    material points X along ``direction`` ("transverse" = belt normal at the linearisation point,
    "longitudinal" = belt tangent, or a 2-vector)."""
    s = lin.system
    X = np.atleast_1d(np.asarray(X, float))
    out = np.zeros((X.size, s.n_full))
    for k, x in enumerate(X):
        P = s.point_operator(x)                      # (2, n_full)
        if isinstance(direction, str):
            rp = s.slopes(lin.q_full, [x])[0]
            t = rp / np.linalg.norm(rp)
            if direction == "transverse":
                d = np.array([-t[1], t[0]])
            elif direction == "longitudinal":
                d = t
            else:
                raise InputError(f"unknown direction {direction!r}; use 'transverse', 'longitudinal' or a 2-vector")
        else:
            d = np.asarray(direction, float)
            d = d / np.linalg.norm(d)
        out[k] = P.T @ d
    return out[:, s.free]


def frf_vectors(lin: LinearModel, freqs_Hz, b, c, *, quantity="receptance", method="modal"):
    """H (n_freq, n_resp, n_force) for force vectors b (n_force, n_dof), response rows c (n_resp, n_dof)."""
    if quantity not in QUANTITIES:
        raise InputError(f"unknown FRF quantity {quantity!r}; choose one of {tuple(QUANTITIES)}")
    f = np.atleast_1d(np.asarray(freqs_Hz, float))
    if f.ndim != 1 or np.any(f < 0) or not np.all(np.isfinite(f)):
        raise InputError("FRF frequencies must be a 1-D array of finite non-negative values (Hz)")
    w = 2 * np.pi * f
    b = np.atleast_2d(b)
    c = np.atleast_2d(c)
    n = lin.n_dof
    with threadpool_limits(1):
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
        else:
            raise InputError(f"unknown FRF method {method!r}; choose 'modal' or 'direct'")
    p = QUANTITIES[quantity]
    if p:
        H = H * ((1j * w) ** p)[:, None, None]
    return H


def frf(obj, freqs_Hz, force_at, response_at, *, direction="transverse", quantity="receptance",
        method="modal", eta: float = 0.0, rayleigh: str = "bending"):
    """FRF (m/N for receptance) between a unit force at material coordinate ``force_at`` (m) and the
    displacement at material coordinate(s) ``response_at`` (m), both along ``direction``.

    ``obj``: a LinearModel or a system (linearised at its reference configuration with ``eta`` and
    ``rayleigh``). Returns shape (n_freq,) for a scalar ``response_at``, else (n_freq, n_resp).
    """
    lin = obj if isinstance(obj, LinearModel) else linearise(obj, eta=eta, rayleigh=rayleigh)
    b = point_vectors(lin, force_at, direction)[:1]
    c = point_vectors(lin, response_at, direction)
    H = frf_vectors(lin, freqs_Hz, b, c, quantity=quantity, method=method)[:, :, 0]
    return H[:, 0] if np.ndim(response_at) == 0 else H
