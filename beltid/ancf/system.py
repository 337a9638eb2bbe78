"""The mechanical system: belt + rigid DOFs + point masses + loads + contact, reduced to free DOFs.

Protocol used by the time integrators (integrate.py) and by static/linearise/modes/frf::

    n_dof: int                                      free DOFs
    mass_matrix() -> csr_matrix (n_dof, n_dof)      constant
    forces(q, v, t) -> ndarray                      f with M a = f: Q_ext + Q_contact - elastic - damping
    force_jacobians(q, v, t) -> (K, C)              K = -df/dq, C = -df/dv, csr

``q``, ``v`` are free-DOF vectors; :meth:`expand` / :meth:`reduce` convert to and from the full
coordinates (belt nodal coordinates first, ``4 * n_nodes`` of them, then the rigid DOFs in the order
they were added). Fixed DOFs keep their reference value (and zero velocity).

Damping of the belt follows docs/model.md (5), (7): Kelvin-Voigt axial damping ``cA`` and Rayleigh
damping ``alpha M^j + beta K_M^j`` of the *belt elements* (point masses and rigid bodies are not
Rayleigh-damped).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from . import kernels
from .assembly import Triplets, assemble_vector
from .contact import Contact, ContactParameters, Pulley
from .element import ElementSet, S_matrix, shape_functions
from .mesh import BeltMesh


def triplets_to_csr(tri: Triplets, free_index: np.ndarray, n_free: int, dense: bool = False):
    """Sum the triplets ``tri`` (full numbering) into an (n_free, n_free) matrix over the free DOFs:
    CSR (:meth:`Triplets.to_csr`), or with ``dense`` a dense array summed by one ``np.bincount``
    on the linear index (no CSR detour for the dense eigenproblems)."""
    if not dense:
        return tri.to_csr(free_index, n_free)
    r, c, v = tri.arrays()
    fr, fc = free_index[r], free_index[c]
    keep = (fr >= 0) & (fc >= 0)
    lin = fr[keep] * n_free + fc[keep]
    A = np.bincount(lin, weights=v[keep], minlength=n_free * n_free).reshape(n_free, n_free)
    return A


@dataclass
class BeltProperties:
    """Whole-belt SI parameters: EA (N), cA (N s), EI (N m^2), rho (kg/m of reference length),
    Rayleigh alpha (1/s) and beta (s)."""

    EA: float
    cA: float
    EI: float
    rho: float
    alpha: float = 0.0
    beta: float = 0.0

    def __post_init__(self):
        for name in ("EA", "rho"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise InputError(f"belt parameter {name} must be positive, got {getattr(self, name)!r}")
        for name in ("cA", "EI", "alpha", "beta"):
            if not np.all(np.asarray(getattr(self, name)) >= 0):
                raise InputError(f"belt parameter {name} must be non-negative, got {getattr(self, name)!r}")


class MechanicalSystem:
    """Planar ANCF belt with optional rigid DOFs, point masses, point loads and pulley contact.

    Build it with the ``add_*`` methods, then call :meth:`finalize` (builders.py does all that).
    ``q_belt``: initial belt coordinates (4 * n_nodes,), the reference values of fixed belt DOFs.
    """

    def __init__(self, mesh: BeltMesh, props: BeltProperties, q_belt):
        self.mesh = mesh
        self.props = props
        self.elements = ElementSet(mesh.lengths, props.EA, props.cA, props.EI, props.rho)
        self.conn = mesh.connectivity()
        self.n_belt = mesh.n_dof
        q_belt = np.asarray(q_belt, dtype=float)
        if q_belt.shape != (self.n_belt,):
            raise InputError(f"initial belt coordinates must have {self.n_belt} entries")
        self._q_ref = list(q_belt)
        self._rigid_mass = []
        self.rigid_labels = []
        self.point_masses = []           # (X, mass)
        self._point_loads = []           # (X, direction(2,), amplitude, time_function)
        self._dof_loads = []             # (full index, amplitude, time_function)
        self._springs = []               # (X, direction(2,), stiffness, target, static_only)
        self.static_springs_active = False
        self.gravity = None
        self.pulleys = []
        self._contact_params = None
        self.contact = None
        self._fixed = set()
        self.node_region = np.array(["belt"] * mesh.n_nodes, dtype=object)
        self.info = {}                   # builder metadata (span geometry, target tension, ...)
        self._final = False

    # ---- building -------------------------------------------------------------------------------
    def add_rigid_dof(self, label: str, mass: float, value: float = 0.0, fixed: bool = False) -> int:
        """Add a rigid DOF (pulley centre coordinate, pulley angle, slider ...) with diagonal mass
        (kg, or kg m^2 for an angle). Returns its full index."""
        self._require_open()
        if not mass >= 0:
            raise InputError(f"mass of rigid DOF {label!r} must be non-negative")
        i = len(self._q_ref)
        self._q_ref.append(float(value))
        self._rigid_mass.append(float(mass))
        self.rigid_labels.append(label)
        if fixed:
            self._fixed.add(i)
        return i

    def add_pulley(self, center, radius, *, mass=0.1, inertia=1e-4, fix_x=True, fix_y=True,
                   fix_theta=True, name=None) -> Pulley:
        """Rigid pulley: centre (m), radius (m), mass (kg) on the centre DOFs, inertia (kg m^2)."""
        if not radius > 0:
            raise InputError(f"pulley radius must be positive, got {radius!r}")
        name = name or f"pulley{len(self.pulleys) + 1}"
        ix = self.add_rigid_dof(f"{name}.x", mass, center[0], fix_x)
        iy = self.add_rigid_dof(f"{name}.y", mass, center[1], fix_y)
        it = self.add_rigid_dof(f"{name}.theta", inertia, 0.0, fix_theta)
        p = Pulley(float(radius), (ix, iy, it))
        self.pulleys.append(p)
        return p

    def add_span_point_masses(self, point_masses, span_length: float, stretch: float):
        """Point masses given as (distance along the stretched span from its left end (m), kg):
        checked against the span length and placed at material coordinate distance/stretch."""
        for d, m in point_masses:
            if not 0 <= d <= span_length:
                raise InputError(f"point mass position {d!r} m is outside the span "
                                 f"[0, {span_length:.4f}] m")
            self.add_point_mass(d / stretch, m)

    def add_point_mass(self, X: float, mass: float):
        """A point mass (kg) attached at belt material coordinate X (m)."""
        self._require_open()
        if not mass >= 0:
            raise InputError(f"point mass must be non-negative, got {mass!r}")
        self.point_masses.append((float(X), float(mass)))

    def add_point_force(self, X: float, direction, amplitude: float, time_function=None):
        """A force amplitude * time_function(t) (N) along the fixed unit ``direction`` at material
        point X (m). time_function=None means constant."""
        self._require_open()
        d = np.asarray(direction, float)
        self._point_loads.append((float(X), d / np.linalg.norm(d), float(amplitude), time_function))

    def add_dof_force(self, index: int, amplitude: float, time_function=None):
        """A generalised force on full DOF ``index`` (N, or N m for an angle)."""
        self._require_open()
        self._dof_loads.append((int(index), float(amplitude), time_function))

    def add_point_spring(self, X: float, direction, stiffness: float, target: float = 0.0,
                         static_only: bool = True):
        """A grounded linear spring (N/m) on the displacement of material point X along the fixed unit
        ``direction``: force -k (d . r(X) - target). ``static_only`` springs act only in the static
        variant (static regularisation, see static.py)."""
        self._require_open()
        d = np.asarray(direction, float)
        self._springs.append((float(X), d / np.linalg.norm(d), float(stiffness), float(target), bool(static_only)))

    def set_gravity(self, g=(0.0, -9.81)):
        self._require_open()
        self.gravity = None if g is None else np.asarray(g, float)

    def set_contact(self, params: ContactParameters):
        self._require_open()
        self._contact_params = params

    def fix(self, indices):
        self._require_open()
        self._fixed.update(int(i) for i in np.atleast_1d(indices))

    def _require_open(self):
        if self._final:
            raise RuntimeError("system is finalised")

    def finalize(self) -> "MechanicalSystem":
        self.n_full = len(self._q_ref)
        self.q_ref = np.asarray(self._q_ref, float)
        n = self.n_full
        el = self.elements
        # constant matrices (full numbering)
        Me = el.mass_matrices()
        KMe = el.bending_matrices()
        tM = Triplets().add_elements(self.conn, Me)
        self._M_belt = Triplets().add_elements(self.conn, Me)
        for X, m in self.point_masses:
            conn, S = self._point_S(X)
            tM.add_elements(conn[None], (m * S.T @ S)[None])
        rig = np.arange(self.n_belt, n)
        tM.add(rig, rig, np.asarray(self._rigid_mass, float))
        self._tM = tM
        self._tKM = Triplets().add_elements(self.conn, KMe)
        self._tCR = Triplets().add_elements(self.conn, self.props.alpha * Me + self.props.beta * KMe)
        self._full_mats = {}             # M_full, KM_full, CR_full: built on first use
        # element arrays of the compiled residual (kernels.belt_forces)
        self._k_conn = np.ascontiguousarray(self.conn, dtype=np.int64)
        self._k_KMe = np.ascontiguousarray(KMe, dtype=float)
        self._k_CRe = np.ascontiguousarray(self.props.alpha * Me + self.props.beta * KMe, dtype=float)
        self._k_rayleigh = bool(self.props.alpha != 0.0 or self.props.beta != 0.0)
        self._k_cd = bool(np.any(el.cA != 0.0))
        # loads
        Q0 = np.zeros(n)
        self._timed = []
        if self.gravity is not None:
            Q0 += assemble_vector(self.conn, el.load_vectors(self.gravity), n)
            for X, m in self.point_masses:
                conn, S = self._point_S(X)
                Q0[conn] += m * S.T @ self.gravity
        for X, d, a, fn in self._point_loads:
            conn, S = self._point_S(X)
            vec = np.zeros(n)
            vec[conn] += a * S.T @ d
            if fn is None:
                Q0 += vec
            else:
                self._timed.append((vec, fn))
        for i, a, fn in self._dof_loads:
            if fn is None:
                Q0[i] += a
            else:
                vec = np.zeros(n)
                vec[i] = a
                self._timed.append((vec, fn))
        self.Q0 = Q0
        # grounded springs: K_s = sum k a a^T with a = S^T d (full numbering)
        self._spring_ops = []
        for X, d, k, target, static_only in self._springs:
            conn, S = self._point_S(X)
            self._spring_ops.append((conn, S.T @ d, k, target, static_only))
        if self._contact_params is not None and self.pulleys:
            self.contact = Contact(el, self.conn, self.pulleys, self._contact_params, n)
        self.fixed_mask = np.zeros(n, bool)
        self.fixed_mask[list(self._fixed)] = True
        self._final = True
        self._set_free()
        return self

    def _set_free(self):
        self.free = np.nonzero(~self.fixed_mask)[0]
        self.free_index = -np.ones(self.n_full, dtype=np.int64)
        self.free_index[self.free] = np.arange(self.free.size)
        self._M = None                   # free-DOF mass matrix, built on first use (mass_matrix)

    # ---- variants ---------------------------------------------------------------------------------
    def with_fixed(self, extra=(), *, release=(), friction=None, static_springs=False) -> "MechanicalSystem":
        """A variant sharing everything but the fixed-DOF set (``extra`` fixed, ``release`` freed),
        optionally the friction law (e.g. ``"none"`` for statics) and whether the static-only springs
        act. Stick anchors are shared."""
        s = copy.copy(self)
        s.static_springs_active = static_springs
        s.fixed_mask = self.fixed_mask.copy()
        s.fixed_mask[list(extra)] = True
        s.fixed_mask[list(release)] = False
        if friction is not None and self.contact is not None:
            c = copy.copy(self.contact)
            c.params = copy.copy(self.contact.params)
            c.params.friction = friction
            s.contact = c
        s._set_free()
        return s

    # ---- coordinates ------------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return int(self.free.size)

    def expand(self, q, base=None):
        """Free-DOF vector -> full coordinates (fixed DOFs from ``base``, default the reference)."""
        full = (self.q_ref if base is None else base).copy()
        full[self.free] = q
        return full

    def expand_v(self, v):
        full = np.zeros(self.n_full, dtype=np.result_type(v, float))
        full[self.free] = v
        return full

    def reduce(self, full):
        return np.asarray(full)[..., self.free]

    @property
    def q0(self):
        """Initial (reference) configuration as a free-DOF vector."""
        return self.q_ref[self.free].copy()

    def _point_S(self, X):
        j, xi = self.mesh.locate(X)
        N, _, _ = shape_functions(xi[0], self.elements.L[j[0]])
        return self.conn[j[0]], S_matrix(N)

    def points_operator(self, X) -> sp.csr_matrix:
        """(2 len(X), n_full) matrix: rows 2k, 2k + 1 give the position (x, y) of material point X[k]
        from full coordinates (all points at once; :meth:`point_operator` for one)."""
        X = np.atleast_1d(np.asarray(X, float))
        j, xi = self.mesh.locate(X)
        N, _, _ = shape_functions(xi, self.elements.L[j])           # (p, 4)
        conn = self.conn[j]                                          # (p, 8): node dofs x,y,x',y' x2
        # S = [N1 I, N2 I, N3 I, N4 I]: row x uses conn[:, 0::2], row y conn[:, 1::2]
        p = X.size
        rows = np.concatenate([np.repeat(2 * np.arange(p), 4), np.repeat(2 * np.arange(p) + 1, 4)])
        cols = np.concatenate([conn[:, 0::2].ravel(), conn[:, 1::2].ravel()])
        vals = np.concatenate([N.ravel(), N.ravel()])
        return sp.csr_matrix((vals, (rows, cols)), shape=(2 * p, self.n_full))

    def point_operator(self, X) -> sp.csr_matrix:
        """(2, n_full) matrix giving the position (x, y) of material point X from full coordinates."""
        conn, S = self._point_S(X)
        rows = np.repeat([0, 1], 8)
        cols = np.tile(conn, 2)
        return sp.csr_matrix((S.ravel(), (rows, cols)), shape=(2, self.n_full))

    def _interpolate(self, q_full, X, derivative):
        """r (derivative 0) or r' (derivative 1) at material points X, shaped (len(X), 2)."""
        X = np.atleast_1d(X)
        j, xi = self.mesh.locate(X)
        shapes = shape_functions(xi, self.elements.L[j])[derivative]
        E = q_full[self.conn[j]].reshape(-1, 4, 2)
        return np.einsum("pa,pak->pk", shapes, E)

    def positions(self, q_full, X):
        """Positions (len(X), 2) of material points X in configuration q_full."""
        return self._interpolate(q_full, X, 0)

    def slopes(self, q_full, X):
        """Slopes r' (len(X), 2) at material points X in configuration q_full."""
        return self._interpolate(q_full, X, 1)

    def axial_force(self, q_full, X):
        """Physical axial force EA eps |r'| (N) at material points X."""
        rp = self.slopes(q_full, X)
        lam2 = np.einsum("pk,pk->p", rp, rp)
        j, _ = self.mesh.locate(X)
        return self.elements.EA[j] * 0.5 * (lam2 - 1.0) * np.sqrt(lam2)

    def _E(self, full):
        return full[self.conn].reshape(-1, 4, 2)

    # ---- protocol -----------------------------------------------------------------------------
    def mass_matrix(self) -> sp.csr_matrix:
        if self._M is None:
            self._M = self._tM.to_csr(self.free_index, self.free.size)
        return self._M

    def _full_matrix(self, name, tri):
        m = self._full_mats.get(name)
        if m is None:
            m = self._full_mats[name] = tri.to_csr(np.arange(self.n_full), self.n_full)
        return m

    @property
    def M_full(self) -> sp.csr_matrix:
        """Mass matrix over all coordinates (full numbering)."""
        return self._full_matrix("M", self._tM)

    @property
    def KM_full(self) -> sp.csr_matrix:
        """Bending stiffness matrix of the belt elements (full numbering)."""
        return self._full_matrix("KM", self._tKM)

    @property
    def CR_full(self) -> sp.csr_matrix:
        """Rayleigh damping matrix of the belt elements (full numbering)."""
        return self._full_matrix("CR", self._tCR)

    def external_forces_full(self, t):
        Q = self.Q0.copy()
        for vec, fn in self._timed:
            Q += vec * fn(t)
        return Q

    def forces_full(self, q_full, v_full, t, *, contact=True, compiled=None):
        """f (full coordinates) of M a = f. ``compiled``: use the compiled kernels (kernels.py;
        default: when available) or the numpy reference (False); the same numbers to round-off."""
        if kernels.AVAILABLE if compiled is None else compiled:
            f = self.external_forces_full(t)
            el = self.elements
            qc = np.ascontiguousarray(q_full, dtype=float)
            vc = np.ascontiguousarray(v_full, dtype=float)
            kernels.belt_forces(f, qc, vc, self._k_conn,
                                el.dN, el.wL, el.EA, el.cA, self._k_KMe, self._k_CRe, self._k_cd,
                                self._k_rayleigh)
            if contact and self.contact is not None:
                self.contact.add_forces(f, q_full, v_full)
        else:
            fax = self.elements.axial_forces(self._E(q_full), self._E(v_full), with_tangent=False)
            f = self.external_forces_full(t) - assemble_vector(self.conn, fax, self.n_full)
            f -= self.KM_full @ q_full
            f -= self.CR_full @ v_full
            if contact and self.contact is not None:
                f += self.contact.evaluate(q_full, v_full).Q
        for conn, a, k, target, static_only in self._spring_ops:
            if static_only and not self.static_springs_active:
                continue
            f[conn] -= k * (a @ q_full[conn] - target) * a
        return f

    def kernel_args(self, t, extra_force=None):
        """Arguments (after ``out, q, v``) of the compiled :func:`kernels.free_forces` that give
        :meth:`forces` at time ``t`` (plus ``extra_force``, a full-coordinate force vector, N), or
        None where only the numpy path applies (numba missing or ``BELTID_KERNELS=numpy``, LCP
        friction, active grounded springs)."""
        c = self.contact
        if not kernels.AVAILABLE or (c is not None and c.params.friction == "lcp") or any(
                self.static_springs_active or not so for *_, so in self._spring_ops):
            return None
        el = self.elements
        Q = self.external_forces_full(t) if self._timed else self.Q0
        if extra_force is not None:
            Q = Q + extra_force
        head = (self.q_ref, self.free, Q, self._k_conn, el.dN, el.wL, el.EA, el.cA, self._k_KMe,
                self._k_CRe, self._k_cd, self._k_rayleigh)
        if c is None:
            return head + (False,) + kernels.NO_CONTACT
        p = c.params
        return head + (True, c._k_Nc, c._k_L, c._k_wpts, c._k_pdofs, c._k_R, c.anchor, float(p.k_P),
                       float(p.c_P), float(p.mu), kernels.LAW_CODES[p.friction], float(p.v_reg),
                       float(p.k_T), float(p.c_T), kernels.SCHEME_CODES[p.scheme])

    def forces(self, q, v, t) -> np.ndarray:
        args = self.kernel_args(t)
        if args is None:
            if self.contact is not None and self.contact.params.friction == "lcp":
                return self._forces_lcp(self.expand(q), self.expand_v(v), t)
            return self.forces_full(self.expand(q), self.expand_v(v), t)[self.free]
        out = np.empty(self.free.size)
        kernels.free_forces(out, np.ascontiguousarray(q, dtype=float),
                            np.ascontiguousarray(v, dtype=float), *args)
        return out

    def _forces_lcp(self, qf, vf, t):
        """Reference Coulomb friction (friction="lcp"): the normal contact forces as usual, then the
        tangential forces of the active contact points from the LCP of friction_lcp.stick_forces
        (sticking points: zero relative tangential acceleration; sliding: -mu F_N sign(v_rel), with
        |v_rel| <= v_reg counted as sticking). The velocity-product term dG/dt v is neglected."""
        from .friction_lcp import stick_forces   # written against the same protocol, optional

        c = self.contact
        f_full = self.external_forces_full(t) - assemble_vector(
            self.conn, self.elements.axial_forces(self._E(qf), self._E(vf), with_tangent=False), self.n_full)
        f_full -= self.KM_full @ qf + self.CR_full @ vf
        res = c.evaluate(qf, vf)
        f_full += res.Q
        for conn, a, k, target, static_only in self._spring_ops:
            if not static_only or self.static_springs_active:
                f_full[conn] -= k * (a @ qf[conn] - target) * a
        f = f_full[self.free]
        if res.info.get("n_active", 0) == 0:
            return f
        on = res.info["normal_force"] > 0
        pairs, FN = res.info["pairs"][on], res.info["normal_force"][on]
        a, idx = c.tangential_jacobian(qf, pairs)
        fi = self.free_index[idx]
        keep = fi >= 0
        rows = np.broadcast_to(np.arange(pairs.size)[:, None], idx.shape)
        G = sp.csr_matrix((a[keep], (rows[keep], fi[keep])), shape=(pairs.size, self.n_dof))
        if getattr(self, "_M_lu_for", None) is not self.mass_matrix():
            from scipy.sparse.linalg import splu
            self._M_lu = splu(self._M.tocsc())
            self._M_lu_for = self._M
        lu = self._M_lu
        FT, _ = stick_forces(lambda X: lu.solve(np.asarray(X, float)), G, lu.solve(f), FN,
                             c.params.mu, G @ self.reduce(vf), c.params.v_reg)
        return f + G.T @ FT

    def jacobian_triplets(self, q_full, v_full, t, damping=True):
        """Triplets (full numbering) of K = -df/dq and C = -df/dv (C None without ``damping``:
        the static and modal tangents need K only)."""
        _, Ke, Ce = self.elements.axial_forces(self._E(q_full), self._E(v_full), damping=damping)
        tK = Triplets().add_elements(self.conn, Ke).extend(self._tKM)
        tC = Triplets().add_elements(self.conn, Ce).extend(self._tCR) if damping else None
        if self.contact is not None and not damping and kernels.AVAILABLE and not np.any(v_full):
            r, c, v = self.contact.stiffness_triplets(q_full)      # compiled (at rest: K only)
            tK.add(r, c, -v)
        elif self.contact is not None:
            res = self.contact.evaluate(q_full, v_full, jacobians=True, velocity=damping)
            r, c, v = res.dQdq
            tK.add(r, c, -v)
            if damping:
                r, c, v = res.dQdv
                tC.add(r, c, -v)
        for conn, a, k, target, static_only in self._spring_ops:
            if static_only and not self.static_springs_active:
                continue
            tK.add_elements(conn[None], (k * np.outer(a, a))[None])
        return tK, tC

    def force_jacobians(self, q, v, t):
        """(K, C) = (-df/dq, -df/dv). With friction="lcp" the LCP tangential forces are left out of the
        tangent (frictionless-contact Jacobian): implicit integrators then iterate with an
        approximate matrix."""
        tK, tC = self.jacobian_triplets(self.expand(q), self.expand_v(v), t)
        n = self.n_dof
        return tK.to_csr(self.free_index, n), tC.to_csr(self.free_index, n)

    def force_jacobians_full_base(self, q, base, t):
        """K = -df/dq at free DOFs q with fixed DOFs taken from ``base`` (rates zero)."""
        tK, _ = self.jacobian_triplets(self.expand(q, base), np.zeros(self.n_full), t, damping=False)
        if self.n_dof <= 200:
            # small systems: a dense sum and one CSC conversion is ~2x faster than COO -> CSR
            # (sorting ~25k duplicates) and the CSR -> CSC the LU wants (measured, 32 elements)
            return sp.csc_matrix(triplets_to_csr(tK, self.free_index, self.n_dof, dense=True))
        return tK.to_csr(self.free_index, self.n_dof)

    def adopt_equilibrium(self, q_full):
        """Make ``q_full`` the reference configuration (values of fixed DOFs, initial state ``q0``)
        and put every stick anchor there."""
        self.q_ref = np.ascontiguousarray(q_full, dtype=float).copy()
        self.set_stick_anchors(self.q_ref)

    def update_state(self, q, v, t):
        """Commit history variables (penalty-stick anchors) after an accepted time step."""
        if self.contact is not None:
            self.contact.update_state(self.expand(q), self.expand_v(v))

    def set_stick_anchors(self, q_full):
        if self.contact is not None:
            self.contact.set_anchors(q_full)
