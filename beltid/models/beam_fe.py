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
from scipy.linalg import lapack


def _element_matrices(h):
    """Bending stiffness (per EI), geometric stiffness (per F) and consistent mass (per rho)
    of cubic Hermite beam elements of lengths h (array (n,) -> arrays (n, 4, 4)); dofs
    (w1, w1', w2, w2')."""
    h = np.asarray(h, dtype=float)[:, None, None]
    o = np.ones_like(h)
    Kb = np.block([[12 * o, 6 * h, -12 * o, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                   [-12 * o, -6 * h, 12 * o, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]) / h**3
    Kg = np.block([[36 * o, 3 * h, -36 * o, 3 * h], [3 * h, 4 * h * h, -3 * h, -h * h],
                   [-36 * o, -3 * h, 36 * o, -3 * h], [3 * h, -h * h, -3 * h, 4 * h * h]]) / (30 * h)
    M = np.block([[156 * o, 22 * h, 54 * o, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                  [54 * o, 13 * h, 156 * o, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]) * h / 420
    return Kb, Kg, M


def hermite(xi, h):
    """Cubic Hermite shape functions (w1, w1', w2, w2') at xi in [0, 1] (docs/model.md (1))."""
    return np.array([1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3),
                     3 * xi**2 - 2 * xi**3, h * (xi**3 - xi**2)])


#: Nodes added on each side of a point mass, at these fractions of the element length: the mass
#: makes a kink of width sqrt(EI/F) in the mode shapes (8 mm at 693 N), which 24 equal elements
#: miss by 4e-4 in mode 3 with 20 g at 0.05 m; with these 4 nodes the error is 5e-5 (against the
#: exact frequency equation, tests/identify/test_diagnose.py).
MASS_REFINEMENT = (0.25, 0.6)


def mesh_with_nodes_at(span_m, n_elements, points=(), ends=False):
    """Node coordinates of n equal elements, with the nearest interior node moved onto each of
    ``points`` (m; point masses) and the mesh refined beside it (``MASS_REFINEMENT``). Points at
    the ends, or a second point for the same node, are left alone. ``ends``: refined the same
    way at both ends, where end springs put a boundary layer of width sqrt(EI/F) into the mode
    shapes (measured against the exact frequency equation, 24 elements, k = 20 N m/rad at 693 N:
    3.6e-4 relative error in modes 1-4 without, 1.0e-5 with)."""
    L, n = float(span_m), int(n_elements)
    h = L / n
    x = np.linspace(0.0, L, n + 1)
    taken, extra = set(), []
    if ends:
        extra += [d * h for d in MASS_REFINEMENT] + [L - d * h for d in MASS_REFINEMENT]
    for p in sorted(float(q) for q in points):
        if not (0.0 < p < L):
            continue
        k = int(np.clip(round(p / h), 1, n - 1))
        if k in taken or not (x[k - 1] < p < x[k + 1]):
            continue
        x[k] = p
        taken.add(k)
        extra += [p + s * d * h for d in MASS_REFINEMENT for s in (-1.0, 1.0)]
    pts = np.concatenate([x, [e for e in extra if 0.0 < e < L]])
    pts = np.unique(pts)
    # drop nodes closer than h/20 to another (two masses close together)
    keep = np.concatenate([[True], np.diff(pts) > 0.05 * h])
    keep[-1] = True
    return pts[keep]


def _lowest_eigenvalues(K, M, n):
    """The n lowest eigenvalues of K x = lambda M x (symmetric, M positive definite): LAPACK's
    dsygvx directly for real matrices -- scipy.linalg.eigh's checks and dispatch cost as much as
    the solve on these ~30-60 dof spans, called ~20 000 times by one diagnosis -- else eigh."""
    if K.dtype == np.float64 and M.dtype == np.float64:
        w, _, m, _, info = lapack.dsygvx(K, M, itype=1, jobz="N", range="I", il=1, iu=n)
        if info == 0 and m >= n:
            return w[:n]
    return linalg.eigh(K, M, eigvals_only=True, subset_by_index=[0, n - 1])


def _lowest_eigenpairs(K, M, n):
    """The n lowest eigenpairs (lambda, phi with phi^T M phi = 1) of K x = lambda M x: dsygvx
    directly as :func:`_lowest_eigenvalues` (the sensitivities of every diagnosis refit's
    Jacobian), else eigh."""
    if K.dtype == np.float64 and M.dtype == np.float64:
        w, z, m, _, info = lapack.dsygvx(K, M, itype=1, jobz="V", range="I", il=1, iu=n)
        if info == 0 and m >= n:
            return w[:n], z[:, :n]
    return linalg.eigh(K, M, subset_by_index=[0, n - 1])


class SpanBeam:
    """Assembled matrices of a span of length L (m) with n elements, equal unless ``nodes`` (the
    node coordinates, 0 ... L) are given (built once, reused for every tension and EI:
    K = EI Kb + F Kg + k_theta (end terms), M = rho M0 + point masses)."""

    def __init__(self, span_m: float, n_elements: int = 24, nodes=None):
        self.L = float(span_m)
        self.nodes = (np.linspace(0.0, self.L, int(n_elements) + 1) if nodes is None
                      else np.asarray(nodes, dtype=float))
        self.n = len(self.nodes) - 1
        hs = np.diff(self.nodes)
        self.h = float(self.L / self.n)
        Kb, Kg, M = _element_matrices(hs)
        ndof = 2 * (self.n + 1)
        idx = (2 * np.arange(self.n))[:, None] + np.arange(4)[None, :]  # (n_el, 4)
        rows = np.repeat(idx, 4, axis=1).ravel()
        cols = np.tile(idx, (1, 4)).ravel()

        def assemble(ke):
            A = np.zeros((ndof, ndof))
            np.add.at(A, (rows, cols), ke.reshape(self.n, 16).ravel())
            return A

        self.Kb, self.Kg, self.M0 = assemble(Kb), assemble(Kg), assemble(M)
        # pins: w = 0 at both ends -> drop dofs 0 and ndof-2; rotations (1, ndof-1) stay
        self.free = np.setdiff1d(np.arange(ndof), [0, ndof - 2])
        self.ndof = ndof
        f = self.free
        self._Kb, self._Kg, self._M0 = (A[np.ix_(f, f)].copy() for A in (self.Kb, self.Kg, self.M0))
        # a bending energy growing with the wave number squared, for the matrix hook
        # (beltid/effects/registry.py): sym(Kg M0^-1 Kb), whose modal value on the pinned span's
        # modes is (k pi/L)^6, to 3e-5 at mode 3 with 24 elements (the element integral of
        # (w''')^2, piecewise constant for cubics, converges as h^2 only: 8e-3)
        A = self._Kg @ np.linalg.solve(self._M0, self._Kb)
        self._K3 = 0.5 * (A + A.T)
        self._red = -np.ones(ndof, dtype=int)   # full dof -> reduced dof (-1: dropped)
        self._red[f] = np.arange(len(f))
        self._pm: dict = {}
        self._rows: dict = {}

    def shape(self, x):
        """The interpolation vector N(x) in the reduced dofs at x (m from the left end)."""
        xc = float(np.clip(x, 0, self.L))
        e = int(np.clip(np.searchsorted(self.nodes, xc, side="right") - 1, 0, self.n - 1))
        h = self.nodes[e + 1] - self.nodes[e]
        out = np.zeros(len(self.free))
        d = self._red[2 * e + np.arange(4)]
        ok = d >= 0
        out[d[ok]] = hermite((xc - self.nodes[e]) / h, h)[ok]
        return out

    def parts(self, EI, F, rho) -> dict:
        """The model's parts for the effects' matrix hook (beltid/effects/registry.py): reduced
        M0, Kb, Kg, K3, the values EI (N m^2), F (N), rho (kg/m), L (m), ``shape(x)`` and the end
        rotation indices ``ends``."""
        return {"model": "span-fe", "M0": self._M0, "Kb": self._Kb, "Kg": self._Kg,
                "K3": self._K3, "EI": float(EI), "F": float(F), "rho": float(rho), "L": self.L,
                "shape": self.shape, "ends": (0, len(self.free) - 1)}

    def matrices(self, EI, F, rho, k_theta=0.0, masses=(), extra=None):
        """Reduced (K, M) for whole-belt EI (N m^2), tension F (N), rho (kg/m), end springs
        k_theta (N m/rad) and point masses [(m_kg, x_m), ...]; ``extra(parts) -> {"K", "M"}``
        adds matrices (the effects' matrix hook, :meth:`parts`)."""
        K = EI * self._Kb + F * self._Kg
        M = rho * self._M0
        if extra is not None:
            add = extra(self.parts(EI, F, rho))
            if "K" in add:
                K = K + add["K"]
            if "M" in add:
                M = M + add["M"]
        if k_theta:
            K[0, 0] += k_theta      # rotation dofs of the two ends: first and last reduced dof
            K[-1, -1] += k_theta
        for m, x in masses:
            if m == 0:
                continue
            flat, NN = self._point_mass(x)
            M.flat[flat] += m * NN
        return K, M

    def _point_mass(self, x):
        """(flat indices into the reduced M, N N^T at them) of a unit point mass at x (m),
        remembered: a refit evaluates the same position at every tension (and the pattern was
        4/5 of the matrix build)."""
        key = float(x)
        got = self._pm.get(key)
        if got is None:
            xc = min(max(key, 0.0), self.L)
            e = int(np.clip(np.searchsorted(self.nodes, xc, side="right") - 1, 0, self.n - 1))
            h = self.nodes[e + 1] - self.nodes[e]
            N = hermite((xc - self.nodes[e]) / h, h)
            d = self._red[2 * e + np.arange(4)]
            ok = d >= 0
            d, N = d[ok], N[ok]
            nr = len(self.free)
            got = ((d[:, None] * nr + d[None, :]).ravel(), np.outer(N, N).ravel())
            if len(self._pm) >= 256:
                self._pm.pop(next(iter(self._pm)))
            self._pm[key] = got
        return got

    def frequencies(self, EI, F, rho, n_modes=3, k_theta=0.0, masses=(), extra=None):
        """First n_modes natural frequencies in Hz (generalised symmetric eigenproblem)."""
        K, M = self.matrices(EI, F, rho, k_theta, masses, extra)
        w2 = _lowest_eigenvalues(K, M, n_modes)
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)

    def shape_rows(self, x):
        """Rows (N(x), N'(x)) on the reduced dofs: the transverse displacement and slope at x (m)
        of a reduced dof vector, (2, n_reduced); remembered per x (the sensitivities ask for the
        same position at every tension). Read-only."""
        key = float(x)
        got = self._rows.get(key)
        if got is None:
            if len(self._rows) >= 256:
                self._rows.pop(next(iter(self._rows)))
            got = self._rows[key] = self._shape_rows(key)
            got.flags.writeable = False
        return got

    def _shape_rows(self, x):
        xc = min(max(x, 0.0), self.L)
        e = int(np.clip(np.searchsorted(self.nodes, xc, side="right") - 1, 0, self.n - 1))
        h = self.nodes[e + 1] - self.nodes[e]
        xi = (xc - self.nodes[e]) / h
        # d/dx of the Hermite functions (d/dxi divided by h)
        dN = np.array([6 * xi**2 - 6 * xi, h * (1 - 4 * xi + 3 * xi**2), 6 * xi - 6 * xi**2,
                       h * (3 * xi**2 - 2 * xi)]) / h
        rows = np.zeros((2, self.ndof))
        rows[0, 2 * e + np.arange(4)] = hermite(xi, h)
        rows[1, 2 * e + np.arange(4)] = dN
        return rows[:, self.free]

    def sensitivities(self, EI, F, rho, n_modes=3, k_theta=0.0, masses=()):
        """First n_modes frequencies f (Hz) and their exact first-order derivatives (first-order
        perturbation of the eigenproblem, d lambda = phi^T (dK - lambda dM) phi with
        phi^T M phi = 1, lambda = (2 pi f)^2, df = d lambda / (8 pi^2 f); docs/model.md §5):
        {"f", "EI" (per N m^2 whole belt), "F" (per N), "k_theta" (per N m/rad), "mass" (n_masses,
        n_modes: per kg), "position" (n_masses, n_modes: per m)}. ``masses`` may hold zero masses:
        their derivatives are those of a mass appearing there."""
        K, M = self.matrices(EI, F, rho, k_theta, masses)
        lam, phi = _lowest_eigenpairs(K, M, n_modes)
        lam = np.maximum(lam, 1e-300)
        f = np.sqrt(lam) / (2 * np.pi)
        to_f = 1.0 / (8 * np.pi**2 * f)
        out = {"f": f,
               "EI": np.einsum("im,ij,jm->m", phi, self._Kb, phi) * to_f,
               "F": np.einsum("im,ij,jm->m", phi, self._Kg, phi) * to_f,
               "k_theta": (phi[0] ** 2 + phi[-1] ** 2) * to_f}
        dm, dx = [], []
        for m, x in masses:
            w, slope = self.shape_rows(x) @ phi      # (n_modes,) each
            dm.append(-lam * w * w * to_f)
            dx.append(-lam * float(m) * 2 * w * slope * to_f)
        out["mass"] = np.array(dm).reshape(len(dm), n_modes)
        out["position"] = np.array(dx).reshape(len(dx), n_modes)
        return out
