"""Complex modes of a linearised model with Rayleigh bending damping (docs/model.md (7), §3, §4.4).

A linearised model is held as the matrices that do not depend on the damping parameters,

    M            mass (belt elements, point masses, rigid bodies)
    K            tangent stiffness (bending + tension + contact + springs)
    M_B, K_M     belt-element mass and bending stiffness: the two matrices of equation (7)
    C_0          every other damping (Kelvin-Voigt cA, contact damping)

so that for Rayleigh parameters alpha (1/s), beta (s) and a hysteretic loss factor eta the damped
model is (M, C_0 + alpha M_B + beta K_M, K (1 + i eta)), without rebuilding or re-linearising
anything. Point masses and rigid bodies are not Rayleigh-damped (docs/model.md §1).

Complex modes are the roots of the state-space pencil ``[[0, I], [-K, -C]] z = lambda [[I, 0],
[0, M]] z`` with Im(lambda) > 0; damping ratio -Re(lambda)/|lambda|, natural frequency
|lambda|/(2 pi). Small models: dense ``eig`` of the whole pencil. Large ones (the drive):
shift-invert Arnoldi (ARPACK) about i omega near the modes wanted, with one sparse LU of
(A - sigma B) each; the roots are exact eigenvalues of the full pencil (converged to ARPACK's
tolerance), not of a reduced model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from beltid.threads import one_blas_thread


@dataclass
class DampingMatrices:
    """The parameter-free matrices of a linearised model (module docstring); dense or sparse."""

    M: object
    K: object
    MB: object
    KM: object
    C0: object

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def damping(self, alpha, beta):
        return self.C0 + alpha * self.MB + beta * self.KM

    def stiffness(self, eta):
        return self.K * (1.0 + 1j * eta) if eta else self.K


def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


def complex_modes_dense(mats: DampingMatrices, alpha, beta, eta=0.0, n=None, shapes=True):
    """All (or the ``n`` lowest by |lambda|) complex modes: (lambda, displacement shapes (n_dof, k),
    None with ``shapes=False``)."""
    M = _dense(mats.M)
    K = _dense(mats.stiffness(eta))
    C = _dense(mats.damping(alpha, beta))
    nd = M.shape[0]
    with one_blas_thread():
        L = sla.cho_factor(M)
        MK = sla.cho_solve(L, K)
        MC = sla.cho_solve(L, C)
        A = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-MK, -MC]])
        if shapes:
            lam, Z = sla.eig(A, check_finite=False)
        else:
            lam, Z = sla.eigvals(A, check_finite=False), None
    keep = lam.imag > 1e-9 * np.abs(lam).max()
    lam = lam[keep]
    o = np.argsort(np.abs(lam))
    if n is not None:
        o = o[:n]
    return lam[o], (Z[:nd, keep][:, o] if shapes else None)


def undamped_modes(mats: DampingMatrices, n: int):
    """The ``n`` lowest undamped modes (circular frequencies, mass-normalised shapes (n_dof, n))."""
    M, K = _dense(mats.M), _dense(mats.K)
    with one_blas_thread():
        w2, V = sla.eigh(0.5 * (K + K.T), M, subset_by_index=[0, n - 1])
    return np.sqrt(np.maximum(w2, 0.0)), V


def complex_modes_newton(mats: DampingMatrices, alpha, beta, eta, omega, phi, *, tol=1e-13,
                         max_iter=30, return_mac=False, start=None):
    """Complex roots continuing the undamped modes (``omega`` (k,), mass-normalised ``phi``
    (n_dof, k)) by Newton's method on the quadratic eigenproblem Q(lambda) x = (lambda^2 M +
    lambda C + K (1 + i eta)) x = 0 (nonlinear inverse iteration, Ruhe 1973; where it does not
    converge, e.g. a heavily damped mode, the root of the dense pencil nearest in |lambda|):

        u = Q(lambda)^-1 Q'(lambda) x,   lambda <- lambda - (v^H x)/(v^H u),   x <- u/(v^H u)

    with v = M phi (so v^H x = 1), from the first-order estimate lambda_0 = i omega - omega
    (phi^T C phi/(2 omega) + eta/2). Converges quadratically to the exact root of the full
    problem (the same roots as the state-space pencil, to ``tol`` relative); for well-separated
    modes (the span) it cannot wander to a neighbour. Returns lambda (k,); with ``return_mac``
    (lambda with NaN where Newton failed, the MAC of each root's shape with its undamped mode)
    and no fallback; ``start`` = (lambda (k,), shapes (n_dof, k)) of a previous solution at
    nearby parameters to start from (warm start: 2 iterations instead of 3-4; then the shapes
    are returned too). Sparse matrices are solved by sparse LU."""
    sparse = sp.issparse(mats.M)
    if sparse:
        M, K = sp.csc_matrix(mats.M), sp.csc_matrix(mats.stiffness(eta))
        C = sp.csc_matrix(mats.damping(alpha, beta))

        def solve(A, b):
            return spla.splu(A.tocsc()).solve(b)
    else:
        M, K = _dense(mats.M), _dense(mats.stiffness(eta))
        C = _dense(mats.damping(alpha, beta))
        solve = np.linalg.solve
    out = np.empty(len(omega), dtype=complex)
    assurance = np.zeros(len(omega))
    shapes = np.empty((M.shape[0], len(omega)), dtype=complex)
    with one_blas_thread():
        for j, (w, p) in enumerate(zip(omega, phi.T)):
            p = p / np.sqrt(p @ (M @ p))
            v = M @ p
            if start is not None and np.isfinite(start[0][j]):
                lam, x = complex(start[0][j]), start[1][:, j] / (v @ start[1][:, j])
            else:
                zeta = float(p @ (C @ p)) / (2 * w)
                lam = complex(-w * (zeta + 0.5 * eta), w)
                x = p.astype(complex)
            d = np.inf
            for _ in range(max_iter):
                Q = lam * lam * M + lam * C + K
                u = solve(Q, (2 * lam * M + C) @ x)
                d = (v @ x) / (v @ u)
                lam = lam - d
                x = u / (v @ u)
                if abs(d) <= tol * abs(lam):
                    break
            Mx = M @ x
            assurance[j] = abs(p @ Mx) ** 2 / float(np.real(x.conj() @ Mx))
            if not (abs(d) <= 1e-9 * abs(lam) and lam.imag > 0):
                lam = np.nan      # heavily damped or close modes: the dense solution below
            out[j] = lam
            shapes[:, j] = x
    if return_mac:
        return (out, assurance, shapes) if start is not None else (out, assurance)
    if np.isnan(out).any():
        lam_all, _ = complex_modes_dense(mats, alpha, beta, eta, shapes=False)
        for j in np.flatnonzero(np.isnan(out)):
            out[j] = lam_all[np.argmin(np.abs(np.abs(lam_all) - omega[j]))]
    return out


def complex_modes_near(mats: DampingMatrices, alpha, beta, eta, sigma_Hz: float, nev: int):
    """The ``nev`` complex modes nearest to i 2 pi ``sigma_Hz`` (shift-invert Arnoldi on the full
    sparse pencil): (lambda, displacement shapes (n_dof, nev))."""
    M = sp.csr_matrix(mats.M)
    K = sp.csr_matrix(mats.stiffness(eta))
    C = sp.csr_matrix(mats.damping(alpha, beta))
    n = M.shape[0]
    I = sp.identity(n, format="csr")
    A = sp.bmat([[None, I], [-K, -C]], format="csc")
    B = sp.bmat([[I, None], [None, M]], format="csr")
    sigma = 2j * np.pi * float(sigma_Hz)
    lu = spla.splu((A - sigma * B).astype(complex).tocsc())
    op = spla.LinearOperator((2 * n, 2 * n), matvec=lambda x: lu.solve(B @ x), dtype=complex)
    nev = int(min(nev, 2 * n - 2))
    rng = np.random.default_rng(0)          # a fixed start vector: reproducible to round-off
    v0 = rng.standard_normal(2 * n) + 1j * rng.standard_normal(2 * n)
    with one_blas_thread():
        mu, Z = spla.eigs(op, k=nev, which="LM", v0=v0, tol=1e-13,
                          ncv=min(2 * n, max(2 * nev + 1, 20)))
    lam = sigma + 1.0 / mu
    keep = lam.imag > 0
    return lam[keep], Z[:n, keep]



class TransducerEffects:
    """Mixin of the damping models: the enabled effects of a values dict, applied through the
    effect interface (no effect is named here), with the rig's transducer ``self.transducer`` =
    (kg, m from the left end) attached unless an effect places the point masses itself."""

    transducer = (0.0, 0.0)

    def _effects(self, v):
        from beltid.effects import EffectSet

        return EffectSet.from_values(v, {"excitation_m": self.transducer[1],
                                         "transducer_mass_kg": self.transducer[0]})

    def _inputs(self, values, tension_N, mode):
        """(values dict, EffectSet, tensions F (N), modes, effective span forces) of a call, or
        None when the effects make a span force non-positive (the model is then undefined)."""
        v = dict(values)
        es = self._effects(v)
        F = np.asarray(tension_N, dtype=float)
        Feff = es.effective_tension(F)
        if np.any(Feff <= 0):
            return None
        return v, es, F, np.asarray(mode, dtype=int), Feff

    def masses(self, v, es=None):
        """((kg, m), ...) of the point masses for the values ``v``."""
        es = self._effects(v) if es is None else es
        if es.places_masses():
            return tuple((float(m), float(x)) for m, x in es.point_masses())
        m, x = self.transducer
        return ((m, x),) if m else ()


def damping_ratio(lam) -> np.ndarray:
    lam = np.asarray(lam)
    return -lam.real / np.abs(lam)


def mac(M, phi, X) -> np.ndarray:
    """Mass-weighted modal assurance of real shapes ``phi`` (n, a) against complex shapes
    ``X`` (n, b): |phi^T M x|^2 / ((phi^T M phi)(x^H M x)), shape (a, b)."""
    MX = M @ X
    num = np.abs(phi.T @ MX) ** 2
    d1 = np.einsum("ij,ij->j", phi, M @ phi)
    d2 = np.real(np.einsum("ij,ij->j", X.conj(), MX))
    return num / np.outer(d1, d2)


__all__ = ["DampingMatrices", "complex_modes_dense", "complex_modes_near", "complex_modes_newton",
           "undamped_modes", "damping_ratio", "mac"]
