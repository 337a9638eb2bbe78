"""Damped receptance of the tensioned span (the FE span of :mod:`beltid.models.beam_fe`).

With the span's FE matrices (pinned ends, cubic Hermite elements), the receptance between a
force at x_f and the transverse displacement at x_s is, for e^{+i omega t},

    H(omega) = N(x_s)^T [K (1 + i eta) + i omega C - omega^2 M]^{-1} N(x_f)          (m/N)

    K = EI K_b + F K_g (+ end springs),   C = alpha M_belt + beta EI K_b,   M = M_belt + point masses

i.e. Rayleigh damping with beta on the bending stiffness K_M only (docs/model.md (7), §4.4: a
mode then gets xi = alpha/(2 omega) + beta omega_b^2/(2 omega)), alpha on the belt's own mass,
and an optional frequency-independent loss factor eta on the whole stiffness (hysteretic-damping).
Point masses (added-mass) add inertia, no damping. One eigen-solve per tension covers
every frequency line through the span's complex modes (:func:`complex_modes`).
"""

from __future__ import annotations

import numpy as np

from beltid.models.span import beam


def _shape_vector(b, x):
    """N(x) on the reduced (pinned) dofs of the assembled span ``b`` (any node spacing)."""
    return b.shape_rows(x)[0]


def _span(span_m, n_elements, masses, force_at_m, response_at_m, k_theta=0.0):
    """The FE span with a node at every point mass, the force point and every sensor
    (:func:`beltid.models.beam_fe.mesh_with_nodes_at`): a point load, a point mass or a point
    response inside an element puts the kink of the mode shapes where the cubic shape
    functions cannot follow it (measured: a 25 g mass at the excitation point between nodes left
    a misfit of 0.078 dB against 0.067 dB of noise over 3486 FRF lines)."""
    pts = [x for m, x in masses if m] + [force_at_m] + list(np.atleast_1d(response_at_m))
    return beam(span_m, n_elements, pts, bool(k_theta))


def span_receptance(frequency_Hz, *, tension_N, span_m, rho_kg_m, EI_Nm2, alpha_1_s, beta_s,
                    force_at_m, response_at_m, k_theta=0.0, masses=(), eta=0.0,
                    n_elements=24) -> np.ndarray:
    """Receptance (m/N) at ``frequency_Hz`` (n_f,) for responses at ``response_at_m`` (n_s,) and
    a unit force at ``force_at_m`` (positions in m from the left end): array (n_s, n_f), complex.

    Whole-belt EI (N m^2), tension F (N), rho (kg/m), alpha (1/s), beta (s), end springs k_theta
    (N m/rad), point masses [(m_kg, x_m)], loss factor eta (1).

    Computed from the complex modes of the state-space form (exact for every mode of the FE
    span, no truncation): with z = [x, s x], (s A + B) z = [f, 0], A = [[C, M], [M, 0]],
    B = [[K, 0], [0, -M]], the eigenpairs (lambda_r, psi_r = [phi_r, lambda_r phi_r]) normalised
    by a_r = psi_r^T A psi_r give H(omega) = sum_r phi_r(x_s) phi_r(x_f) / (a_r (i omega - lambda_r)).
    """
    b = _span(span_m, n_elements, masses, force_at_m, response_at_m, k_theta)
    K, C, M = span_matrices(tension_N=tension_N, span_m=span_m, rho_kg_m=rho_kg_m, EI_Nm2=EI_Nm2,
                            alpha_1_s=alpha_1_s, beta_s=beta_s, k_theta=k_theta, masses=masses,
                            eta=eta, n_elements=n_elements, beam_=b)
    lam, phi, a = complex_modes(K, C, M)
    nf = _shape_vector(b, force_at_m)
    Ns = np.stack([_shape_vector(b, x) for x in np.atleast_1d(response_at_m)])  # (n_s, ndof)
    part = (Ns @ phi) * (nf @ phi)[None, :] / a[None, :]                       # (n_s, n_modes)
    s = 2j * np.pi * np.asarray(frequency_Hz, dtype=float)
    return part @ (1.0 / (s[None, :] - lam[:, None]))


def span_matrices(*, tension_N, span_m, rho_kg_m, EI_Nm2, alpha_1_s, beta_s, k_theta=0.0,
                  masses=(), eta=0.0, n_elements=24, beam_=None):
    """(K (1 + i eta), C, M) of the damped FE span on its reduced (pinned) dofs (module
    docstring); ``beam_`` the assembled span to use (default: nodes at the point masses)."""
    b = (beam(span_m, n_elements, [x for m, x in masses if m], bool(k_theta)) if beam_ is None
         else beam_)
    K, Mb = b.matrices(EI_Nm2, tension_N, rho_kg_m, k_theta)
    M = b.matrices(EI_Nm2, tension_N, rho_kg_m, 0.0, masses)[1] if masses else Mb
    f = b.free
    C = alpha_1_s * Mb + beta_s * EI_Nm2 * b.Kb[np.ix_(f, f)]
    return (K * (1 + 1j * eta) if eta else K), C, M


def complex_modes(K, C, M):
    """Eigenvalues lambda_r (1/s), mode shapes phi_r (columns) and normalisers
    a_r = psi_r^T A psi_r = phi_r^T C phi_r + 2 lambda_r phi_r^T M phi_r of K + s C + s^2 M
    (state-space form of :func:`span_receptance`, solved as the standard eigenproblem of
    [[0, I], [-M^-1 K, -M^-1 C]], whose eigenvectors are [phi_r, lambda_r phi_r])."""
    n = len(M)
    MiK = np.linalg.solve(M, K)
    MiC = np.linalg.solve(M, C)
    S = np.block([[np.zeros((n, n)), np.eye(n)], [-MiK, -MiC]])
    lam, psi = np.linalg.eig(S)
    phi = psi[:n]
    a = (phi * (C @ phi)).sum(0) + 2 * lam * (phi * (M @ phi)).sum(0)
    return lam, phi, a


def span_receptance_derivatives(frequency_Hz, *, tension_N, span_m, rho_kg_m, EI_Nm2, alpha_1_s,
                                beta_s, force_at_m, response_at_m, k_theta=0.0, masses=(),
                                eta=0.0, n_elements=24):
    """The receptance of :func:`span_receptance` and its exact derivatives with respect to the
    whole-belt EI (N m^2), alpha (1/s) and beta (s): (H, {"EI": dH, "alpha": dH, "beta": dH}),
    each (n_s, n_f). From dH/dtheta = -N_s^T D^-1 (dD/dtheta) D^-1 N_f with D^-1 in complex
    modes, dD/dEI = K_b (1 + i eta) + s beta K_b, dD/dalpha = s M_belt, dD/dbeta = s EI K_b."""
    b = _span(span_m, n_elements, masses, force_at_m, response_at_m, k_theta)
    K, C, M = span_matrices(tension_N=tension_N, span_m=span_m, rho_kg_m=rho_kg_m, EI_Nm2=EI_Nm2,
                            alpha_1_s=alpha_1_s, beta_s=beta_s, k_theta=k_theta, masses=masses,
                            eta=eta, n_elements=n_elements, beam_=b)
    lam, phi, a = complex_modes(K, C, M)
    fr = b.free
    Kb = b.Kb[np.ix_(fr, fr)]
    Mb = rho_kg_m * b.M0[np.ix_(fr, fr)]
    gf = _shape_vector(b, force_at_m) @ phi                                           # (m,)
    gs = np.stack([_shape_vector(b, x) for x in np.atleast_1d(response_at_m)]) @ phi   # (n_s, m)
    s = 2j * np.pi * np.asarray(frequency_Hz, dtype=float)
    G = 1.0 / (a[None, :] * (s[:, None] - lam[None, :]))                              # (n_f, m)
    uf = G * gf[None, :]
    H = (gs[:, None, :] * uf[None, :, :]).sum(-1)                                     # (n_s, n_f)
    PK = phi.T @ Kb @ phi
    PM = phi.T @ Mb @ phi

    us = gs[:, None, :] * G[None, :, :]                                               # (n_s, n_f, m)

    def bilinear(P):  # (n_s, n_f): u_s(s)^T P u_f(s)
        return np.einsum("sfm,fm->sf", us, uf @ P.T)

    tK, tM = bilinear(PK), bilinear(PM)
    sv = s[None, :]
    d = {"EI": -((1 + 1j * eta) * tK + sv * beta_s * tK),
         "alpha": -(sv * tM),
         "beta": -(sv * EI_Nm2 * tK)}
    return H, d


__all__ = ["span_receptance", "span_receptance_derivatives", "span_matrices", "complex_modes"]
