"""Planar ANCF beam element (no shear): shape functions and element terms, docs/model.md equations (1)-(7).

Element ``j`` of reference length ``L_j`` has 8 absolute coordinates
``e = [x1, y1, x1', y1', x2, y2, x2', y2']``. Internally every element vector is viewed as four nodal
vectors ``E[j, a, k]`` (a = 0..3 for N1..N4, k = x/y), so that ``r(xi) = sum_a N_a(xi) E[a]`` and the
8 x 8 matrices ``S^T A S`` are ``A_ab * I2`` blocks. Flattening ``(a, k) -> 2 a + k`` gives the
ordering above.

Everything is vectorised over elements and Gauss points: arrays are shaped
``(n_elements, n_gauss, ...)`` and combined with ``einsum``; there is no Python loop over elements.

Quadrature (Gauss-Legendre on [0, 1]) is exact for each term's polynomial degree:

* mass (2): integrand degree 6 -> 4 points;
* bending (6): degree 2 -> 2 points (we use the 5-point rule everywhere for simplicity);
* axial force (4) and Kelvin-Voigt force (5): degree 8 -> 5 points (exact).
"""

from __future__ import annotations

import functools

import numpy as np

N_GAUSS = 5


def gauss_legendre_01(n: int = N_GAUSS):
    """Gauss-Legendre points and weights on [0, 1] (copies of a cached table: numpy computes
    them by an eigenvalue problem, ~0.5 ms, and a drive fit builds thousands of element sets)."""
    x, w = _gauss_legendre_01(int(n))
    return x.copy(), w.copy()


@functools.lru_cache(maxsize=8)
def _gauss_legendre_01(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def shape_functions(xi, L):
    """Hermite shape functions and their x-derivatives, equation (1), evaluated pointwise.

    ``xi`` (local coordinates) and ``L`` (element lengths) broadcast against each other to a shape
    ``P``. Returns ``N, dN, ddN`` each shaped ``P + (4,)``: values, d/dx and d^2/dx^2.
    """
    xi, L = np.broadcast_arrays(np.asarray(xi, dtype=float), np.asarray(L, dtype=float))
    x2, x3 = xi * xi, xi * xi * xi
    N = np.stack([1 - 3 * x2 + 2 * x3, L * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, L * (x3 - x2)], axis=-1)
    dN = np.stack([(-6 * xi + 6 * x2) / L, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / L, 3 * x2 - 2 * xi],
                  axis=-1)
    ddN = np.stack([(-6 + 12 * xi) / L**2, (-4 + 6 * xi) / L, (6 - 12 * xi) / L**2, (6 * xi - 2) / L],
                   axis=-1)
    return N, dN, ddN


def expand_blocks(A):
    """(..., 4, 4) scalar block matrix -> (..., 8, 8) matrix ``A kron I2`` in the (2a + k) ordering."""
    out = np.zeros(A.shape[:-2] + (4, 2, 4, 2))
    out[..., :, 0, :, 0] = A
    out[..., :, 1, :, 1] = A
    return out.reshape(A.shape[:-2] + (8, 8))


def S_matrix(Nvals):
    """(..., 4) shape-function values -> (..., 2, 8) matrix S = [N1 I2, N2 I2, N3 I2, N4 I2]."""
    S = np.zeros(Nvals.shape[:-1] + (2, 4, 2))
    S[..., 0, :, 0] = Nvals
    S[..., 1, :, 1] = Nvals
    return S.reshape(Nvals.shape[:-1] + (2, 8))


class ElementSet:
    """All belt elements at once: reference lengths, material data and quadrature tables.

    Parameters are whole-belt SI values, scalars or arrays (n_el,): ``EA`` (N), ``cA`` (N s),
    ``EI`` (N m^2), ``rho`` (kg/m, per reference length).
    """

    def __init__(self, lengths, EA, cA, EI, rho):
        self.L = np.asarray(lengths, dtype=float)
        if self.L.ndim != 1 or self.L.size == 0 or np.any(self.L <= 0):
            raise ValueError("element lengths must be a non-empty 1-D array of positive values")
        n = self.L.size
        self.EA = np.broadcast_to(np.asarray(EA, float), (n,)).copy()
        self.cA = np.broadcast_to(np.asarray(cA, float), (n,)).copy()
        self.EI = np.broadcast_to(np.asarray(EI, float), (n,)).copy()
        self.rho = np.broadcast_to(np.asarray(rho, float), (n,)).copy()
        self.xg, self.wg = gauss_legendre_01(N_GAUSS)
        self.N, self.dN, self.ddN = shape_functions(self.xg[None, :], self.L[:, None])  # (n_el, n_g, 4)
        self.wL = self.wg[None, :] * self.L[:, None]                      # dx weights (n_el, n_g)

    @property
    def n(self) -> int:
        return self.L.size

    # ---- constant matrices -------------------------------------------------------------------
    def mass_matrices(self):
        """Element mass matrices (2): (n_el, 8, 8)."""
        A = np.einsum("eg,ega,egb->eab", self.wL * self.rho[:, None], self.N, self.N)
        return expand_blocks(A)

    def bending_matrices(self):
        """Element bending stiffness matrices (6): (n_el, 8, 8)."""
        A = np.einsum("eg,ega,egb->eab", self.wL * self.EI[:, None], self.ddN, self.ddN)
        return expand_blocks(A)

    def load_vectors(self, g):
        """Consistent element load vectors of a distributed load ``rho * g`` (g: (2,) m/s^2): (n_el, 8)."""
        ints = np.einsum("eg,ega->ea", self.wL * self.rho[:, None], self.N)   # (n_el, 4)
        return (ints[:, :, None] * np.asarray(g, float)[None, None, :]).reshape(self.n, 8)

    # ---- nonlinear axial terms ---------------------------------------------------------------
    def slopes(self, E):
        """r'(x) at the Gauss points, (n_el, n_g, 2), from nodal vectors E (n_el, 4, 2)."""
        return np.einsum("ega,eak->egk", self.dN, E)

    def strain(self, E):
        """Green axial strain (3) at the Gauss points, (n_el, n_g)."""
        rp = self.slopes(E)
        return 0.5 * (np.einsum("egk,egk->eg", rp, rp) - 1.0)

    def axial_forces(self, E, Ed=None, *, with_tangent=True, damping=True):
        """Axial elastic (4) + Kelvin-Voigt (5) forces and their tangents.

        ``E``, ``Ed``: nodal vectors of positions and velocities (n_el, 4, 2).
        Returns ``f`` (n_el, 8) and, with ``with_tangent``, ``K = df/de`` and ``C = df/de'``
        (n_el, 8, 8; C None without ``damping``): the forces enter the equation of motion on
        the left-hand side.
        """
        rp = self.slopes(E)                                      # (e, g, 2)
        eps = 0.5 * (np.einsum("egk,egk->eg", rp, rp) - 1.0)
        EA = self.EA[:, None] * self.wL
        cA = self.cA[:, None] * self.wL
        if Ed is not None and np.any(self.cA != 0.0):
            rpd = self.slopes(Ed)
            epsd = np.einsum("egk,egk->eg", rp, rpd)
        else:
            rpd = None
            epsd = np.zeros_like(eps)
        s = EA * eps + cA * epsd                                 # axial "stress resultant" weight
        f = np.einsum("eg,ega,egk->eak", s, self.dN, rp).reshape(self.n, 8)
        if not with_tangent:
            return f
        # K_ak,bl = sum_g dN_a dN_b [ (EA r'_k r'_l + cA r'_k r'd_l + cA ...) ] ; see module docstring
        # d f / d e:  EA (r' r'^T + eps I) + cA (r' rd'^T + epsd I)   (blocks dN_a dN_b)
        rr = np.einsum("egk,egl->egkl", rp, rp)
        outer = EA[..., None, None] * rr
        if rpd is not None:
            outer = outer + cA[..., None, None] * np.einsum("egk,egl->egkl", rp, rpd)
        iso = s[..., None, None] * np.eye(2)
        K = self._gauss_blocks(outer + iso)
        # d f / d e':  cA r' r'^T
        C = self._gauss_blocks(cA[..., None, None] * rr) if damping else None
        return f, K, C

    def _gauss_blocks(self, A):
        """(n_el, 8, 8) element matrices sum_g dN_a dN_b A_kl at (2a + k, 2b + l) from the
        Gauss-point blocks A (n_el, n_g, 2, 2): one batched matmul over the Gauss points with the
        constant dN_a dN_b table (the three-operand einsum took 0.43 ms of a 1.25 ms
        axial_forces at 96 elements, this 0.03 ms)."""
        if getattr(self, "_dNdN", None) is None:
            self._dNdN = np.ascontiguousarray(
                np.einsum("ega,egb->eabg", self.dN, self.dN).reshape(self.n, 16, -1))
        Z = self._dNdN @ A.reshape(self.n, A.shape[1], 4)                 # (n_el, ab, kl)
        return Z.reshape(self.n, 4, 4, 2, 2).transpose(0, 1, 3, 2, 4).reshape(self.n, 8, 8)

    def axial_force_resultant(self, E, xi):
        """Physical axial force N = EA eps |r'| (the force transmitted along the deformed belt).

        ``xi``: local coordinates shaped (n_el, P) (or broadcastable to it). Returns (n_el, P).
        """
        xi = np.broadcast_to(np.asarray(xi, float), (self.n,) + np.shape(xi)[-1:])
        _, dN, _ = shape_functions(xi, self.L[:, None])
        rp = np.einsum("epa,eak->epk", dN, E)
        lam2 = np.einsum("epk,epk->ep", rp, rp)
        return self.EA[:, None] * 0.5 * (lam2 - 1.0) * np.sqrt(lam2)
