"""Linear transverse finite-element model of a pre-tensioned Euler–Bernoulli span.

This is the ANCF span of docs/model.md §1 linearised about its straight, tensioned equilibrium: for a
straight reference the transverse motion decouples from the axial one and the ANCF tangent
stiffness reduces to EI * K_bending + F * K_geometric with the same cubic Hermite shape functions.
It is written out here (rather than building the nonlinear ANCF system and solving its statics)
because the span fits call it hundreds of times per fit, and because end springs and point masses
enter it exactly. Tests check it against equation (11) and against the ANCF span.

Boundary conditions: w = 0 at both ends (pins); the end rotations are free, or restrained by
rotational springs k_theta. A point mass m at x_p adds m N(x_p)^T N(x_p) to the mass matrix.
(Which effects supply the springs and masses is the effects' business: beltid/effects.)
"""

from __future__ import annotations

import numpy as np
from scipy import linalg


def _element_matrices(h):
    """Bending stiffness (per EI), geometric stiffness (per F) and consistent mass (per rho)
    of a cubic Hermite beam element of length h; dofs (w1, w1', w2, w2')."""
    Kb = np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                   [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]) / h**3
    Kg = np.array([[36, 3 * h, -36, 3 * h], [3 * h, 4 * h * h, -3 * h, -h * h],
                   [-36, -3 * h, 36, -3 * h], [3 * h, -h * h, -3 * h, 4 * h * h]]) / (30 * h)
    M = np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]) * h / 420
    return Kb, Kg, M


def hermite(xi, h):
    """Cubic Hermite shape functions (w1, w1', w2, w2') at xi in [0, 1] (docs/model.md (1))."""
    return np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                     3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)])


class SpanBeam:
    """Assembled matrices of a span of length L (m) with n equal elements (built once, reused
    for every tension and EI: K = EI Kb + F Kg + k_theta (end terms), M = rho M0 + point masses)."""

    def __init__(self, span_m: float, n_elements: int = 24):
        self.L = float(span_m)
        self.n = int(n_elements)
        h = self.L / self.n
        self.h = h
        Kb, Kg, M = _element_matrices(h)
        ndof = 2 * (self.n + 1)
        idx = (2 * np.arange(self.n))[:, None] + np.arange(4)[None, :]  # (n_el, 4)
        rows = np.repeat(idx, 4, axis=1).ravel()
        cols = np.tile(idx, (1, 4)).ravel()

        def assemble(ke):
            A = np.zeros((ndof, ndof))
            np.add.at(A, (rows, cols), np.tile(ke.ravel(), self.n))
            return A

        self.Kb, self.Kg, self.M0 = assemble(Kb), assemble(Kg), assemble(M)
        # pins: w = 0 at both ends -> drop dofs 0 and ndof-2; rotations (1, ndof-1) stay
        self.free = np.setdiff1d(np.arange(ndof), [0, ndof - 2])
        self.ndof = ndof

    def matrices(self, EI, F, rho, k_theta=0.0, masses=()):
        """Reduced (K, M) for whole-belt EI (N m^2), tension F (N), rho (kg/m), end springs
        k_theta (N m/rad) and point masses [(m_kg, x_m), ...]."""
        K = EI * self.Kb + F * self.Kg
        M = rho * self.M0
        if k_theta:
            K[1, 1] += k_theta
            K[-1, -1] += k_theta
        for m, x in masses:
            if m == 0:
                continue
            e = min(int(np.clip(x, 0, self.L) / self.h), self.n - 1)
            xi = (np.clip(x, 0, self.L) - e * self.h) / self.h
            N = hermite(xi, self.h)
            d = 2 * e + np.arange(4)
            M[np.ix_(d, d)] += m * np.outer(N, N)
        f = self.free
        return K[np.ix_(f, f)], M[np.ix_(f, f)]

    def frequencies(self, EI, F, rho, n_modes=3, k_theta=0.0, masses=()):
        """First n_modes natural frequencies in Hz (generalised symmetric eigenproblem)."""
        K, M = self.matrices(EI, F, rho, k_theta, masses)
        w2 = linalg.eigh(K, M, eigvals_only=True, subset_by_index=[0, n_modes - 1])
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
