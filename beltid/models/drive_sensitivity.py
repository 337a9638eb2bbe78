"""Parameter sensitivities of the drive's modes by eigenvalue derivatives (issue 12).

Frequencies (undamped modes, mass-normalised shapes phi_r, eigenvalues lambda_r = omega_r^2)::

    d lambda_r / dp = phi_r^T (dK/dp - lambda_r dM/dp) phi_r,      df_r = f_r d lambda_r / (2 lambda_r)

where dK/dp is the *total* derivative of the tangent stiffness at the equilibrium:

    dK/dp = dK/dp|_q + D_q K [dq/dp],       dq/dp from  K_s dq - f_L dL = df/dp|_q,  c^T dq = 0

* ``dK/dp|_q``, ``dM/dp|_q``, ``df/dp|_q``: the drive assembled again with p changed
  (:func:`beltid.ancf.drive.drive_variant`) and evaluated at the *same* coordinates q (central
  differences of assembled forces and tangents, no solve: smooth to round-off). For p = EI this is
  K_M/EI, plus the change of the lift-off mesh, which the drive moves with EI (measured at 96
  elements, 198 N: without it d ln f_2/d ln EI would be 22 % high, at 693 N 40 %: the mesh motion
  is a discretisation effect, but the fitted model is the moving-mesh one, so its derivative must
  include it).
* The statics: the equilibrium moves with p (static variant of the drive, tangent K_s), and the
  belt length L is adjusted so that the centre distance stays C (c^T q = C, c picks the slider;
  ``f_L`` = df/dL|_q). This is the largest term for EI (the bending transitions change shape):
  K_M/EI alone gives d ln f_2 / d ln EI = 0.0158 where the total is 0.0033 (96 elements, 198 N,
  EI = 0.01 N m^2); the belt-length term is ~6 % of it (beltid/ancf/NOTES.md).
* ``D_q K [dq]``: the directional derivative of the dynamic tangent along dq (central
  difference of assembled tangents, stick anchors moved with the equilibrium).

Upper-span orders (:func:`beltid.ancf.upper_span_frequencies`): f_k = sum_r W_rk f_r / sum_r W_rk
over the members of a top/bottom pair. Its derivative is differentiated as a whole::

    df_k = [sum_r W_rk df_r + sum_r dW_rk (f_r - f_k)] / sum_r W_rk

with dW the directional derivative of the weight rule along (dphi, dq): dphi_r by Nelson's method
(one linear solve per member). The dW term is ~1 % of d f_1 at 198 N with free pulleys (the
order-1 pair is split by 2 % there); for a nearly degenerate pair dW is large but f_r - f_k ~ 0.
``method="dominant"``: df_k of the dominant member.

Damping ratios of complex modes (:func:`damping_sensitivities`): for (lambda^2 M + lambda C + K) x
= 0 with left vector y, d lambda = -y^T (lambda^2 dM + lambda dC + dK) x / y^T (2 lambda M + C) x;
Rayleigh bending damping (docs/model.md (7)) has dC/d alpha = M_B, dC/d beta = K_M and no other
change (the statics and K, M do not depend on alpha, beta), so d xi/d alpha and d xi/d beta are
exact to round-off.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from beltid.errors import InputError

#: relative step of the central differences of assembled (not solved) tangents
REL_STEP = 1e-4
#: relative step of the central differences of assembled static forces (smooth to round-off;
#: the statics amplify their error ~400x through the centre-distance constraint, so no one-sided
#: differences: at 1e-6 they cost 7e-4 of d f_2/d EI)
STATIC_STEP = 1e-5
#: relative eigenvalue split below which two members of an order count as one degenerate pair
DEGENERATE = 1e-7


def _static_forces(system, q_full):
    from beltid.ancf.static import static_variant

    s = static_variant(system)
    return s.forces_full(q_full, np.zeros(system.n_full), 0.0)[s.free]


def _dynamic_tangent(system, q_full):
    """Dense K = -df/dq over the dynamic free DOFs at q_full, stick anchors put at q_full."""
    from beltid.ancf.system import triplets_to_csr

    system.set_stick_anchors(q_full)
    tK, _ = system.jacobian_triplets(q_full, np.zeros(system.n_full), 0.0, damping=False)
    return triplets_to_csr(tK, system.free_index, system.n_dof, dense=True)


def _statics_factor(system, ss, q0, L0, match):
    """The factorised statics operator of a solved drive: K_s (static tangent at the
    equilibrium), bordered with the belt-length column -f_L = -df/dL|_q and the centre-distance
    row c when the belt length is matched. The same for every parameter direction, so it is
    built once per solved system (cached in ``system.info``; 2 assemblies, 1 tangent and 1 LU,
    ~26 ms at 96 elements, which every direction repeated before)."""
    from beltid.ancf.drive import drive_variant

    key = ("statics_factor", float(L0), bool(match))
    cached = system.info.get("_sensitivity_cache")
    if cached is not None and cached[0] == key and np.array_equal(cached[1], q0):
        return cached[2]
    fs = ss.free
    Ks = ss.force_jacobians_full_base(q0[fs], q0, 0.0)
    if match:
        hL = STATIC_STEP * L0
        f_L = (_static_forces(drive_variant(system, belt_length=L0 + hL), q0)
               - _static_forces(drive_variant(system, belt_length=L0 - hL), q0)) / (2 * hL)
        p1, p2 = system.pulleys[0], system.pulleys[1]
        c = np.zeros(fs.size)
        ix = ss.free_index[p2.dofs[0]]
        if ix < 0:
            raise InputError("drive sensitivities with a matched centre distance need a free slider")
        c[ix] = 1.0
        if ss.free_index[p1.dofs[0]] >= 0:
            c[ss.free_index[p1.dofs[0]]] = -1.0
        A = sp.bmat([[Ks, sp.csr_matrix(-f_L[:, None])], [sp.csr_matrix(c[None, :]), None]], format="csc")
        lu = spla.splu(A)
    else:
        lu = spla.splu(Ks.tocsc())
    system.info["_sensitivity_cache"] = (key, np.array(q0, copy=True), lu)
    return lu


def parameter_derivatives(system, changes, step, K0=None):
    """Total derivatives (dq_full, dL, dK, dM) of the equilibrium and of the dynamic tangent and
    mass matrices of a solved drive along one parameter p: ``changes(d)`` gives the build
    parameters (:func:`beltid.ancf.drive.drive_variant`) at p + d. See the module docstring.

    Forces at fixed q by central differences (relative step ``STATIC_STEP``); the tangent along
    the *total* direction (p, L, q) + d (1, dL, dq) by one central difference of two assembled
    variants evaluated at q +- d dq (stick anchors moved with the equilibrium): 6 assemblies
    (cheap: no solve) and 3 tangents in all.
    ``K0``: the dynamic tangent at the equilibrium, if already assembled (unused; kept for the
    caller's convenience)."""
    from beltid.ancf.drive import drive_variant
    from beltid.ancf.static import static_variant

    state = system.info["static_state"]
    rec = system.info["assembly"]
    q0 = np.asarray(state.q_full, float)
    if getattr(changes, "inertial_only", False):
        # a parameter of the mass matrix alone (a point mass or its position without gravity):
        # no static force, so dq = dL = 0, and no force at all, so dK = 0; dM exact
        dM = changes.mass_derivative()
        return np.zeros(system.n_full), 0.0, np.zeros_like(dM), dM
    ss = static_variant(system)
    fs = ss.free
    d1 = step * (STATIC_STEP / REL_STEP)
    f_p = (_static_forces(drive_variant(system, **changes(d1)), q0)
           - _static_forces(drive_variant(system, **changes(-d1)), q0)) / (2 * d1)
    dL = 0.0
    L0 = rec["belt_length_m"]
    lu = _statics_factor(system, ss, q0, L0, rec["match"])
    if rec["match"]:
        sol = lu.solve(np.concatenate([f_p, [0.0]]))
        dq_s, dL = sol[:-1], float(sol[-1])
    else:
        dq_s = lu.solve(f_p)
    dq = np.zeros(system.n_full)
    dq[fs] = dq_s
    Kpm, Mpm = [], []
    for sgn in (1.0, -1.0):
        v = drive_variant(system, belt_length=L0 + sgn * step * dL, **changes(sgn * step))
        Kpm.append(_dynamic_tangent(v, q0 + sgn * step * dq))
        Mpm.append(v.mass_matrix().toarray())
    system.set_stick_anchors(q0)
    dK = (Kpm[0] - Kpm[1]) / (2 * step)
    dM = (Mpm[0] - Mpm[1]) / (2 * step)
    return dq, dL, 0.5 * (dK + dK.T), 0.5 * (dM + dM.T)


def eigenvalue_derivatives(M, shapes, eigenvalues, dK, dM):
    """d lambda_r = phi_r^T (dK - lambda_r dM) phi_r / phi_r^T M phi_r for each column of ``shapes``."""
    V = np.real(shapes)
    mm = np.einsum("ij,ij->j", V, M @ V)
    return (np.einsum("ij,ij->j", V, dK @ V) - eigenvalues * np.einsum("ij,ij->j", V, dM @ V)) / mm


def nelson_factor(K, M, phi, lam):
    """(LU, k) of Nelson's operator for the eigenpair (lam, phi) of the symmetric pencil (K, M)
    (sparse CSC matrices): K - lam M with row and column k -- the largest component of phi --
    replaced by the unit vector. The same for every parameter direction, so it is factorised
    once per mode (:func:`eigenvector_derivative`'s ``factor``). The row and column are cleared
    on the CSC arrays in place (sparse products D A D had cost 3 ms of the 4.6 ms)."""
    k = int(np.argmax(np.abs(phi)))
    A = sp.csc_matrix(K - lam * M)
    cols = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
    on_k = (A.indices == k) | (cols == k)
    A.data[on_k] = 0.0
    diag = on_k & (A.indices == cols)
    if diag.any():
        A.data[diag] = 1.0
    else:                                       # no stored (k, k) entry
        A = A + sp.csc_matrix(([1.0], ([k], [k])), shape=A.shape)
    return spla.splu(sp.csc_matrix(A)), k       # banded: sparse LU, ~1 ms at 96 elements


def eigenvector_derivative(K, M, phi, lam, dK, dM, dlam, factor=None):
    """Nelson's method: d phi of a mass-normalised (phi^T M phi = 1) eigenvector of the symmetric
    pencil (K, M), from (K - lam M) v = -(dK - lam dM - dlam M) phi with the largest component
    of v held at 0, then d phi = v + c phi, c = -phi^T M v - phi^T dM phi / 2. ``factor``: the
    :func:`nelson_factor` of (K, M, phi, lam), if already computed (else K, M sparse or dense)."""
    if factor is None:
        factor = nelson_factor(sp.csc_matrix(K), sp.csc_matrix(M), phi, lam)
    lu, k = factor
    rhs = -(dK @ phi - lam * (dM @ phi) - dlam * (M @ phi))
    rhs[k] = 0.0
    v = lu.solve(rhs)
    v[k] = 0.0
    c = -phi @ (M @ v) - 0.5 * phi @ (dM @ phi)
    return v + c * phi


def EI_changes(system):
    """(changes(d), step) of p = EI (N m^2, whole belt) for :func:`parameter_derivatives`: the
    lift-off mesh moves with EI as in :func:`beltid.ancf.build_drive` (unless held by mesh_EI)."""
    kw = system.info["assembly"]["kw"]
    EI = float(kw["EI"])
    if not EI > 0:
        raise InputError("EI sensitivities need EI > 0")
    moving = kw.get("liftoff_mesh", True) and kw.get("mesh_EI") is None

    def changes(d):
        out = {"EI": EI + d}
        if moving:
            out["mesh_EI"] = EI + d
        return out

    return changes, REL_STEP * EI


def _point_mass_dM(system, i, what):
    """Exact derivative (dense, free DOFs) of the mass matrix of a drive along the mass (kg,
    ``what="mass"``) or the position (m along the stretched upper span, ``"position"``) of its
    i-th point mass. The mass m sits at material coordinate X = x / lambda
    (:meth:`beltid.ancf.system.MechanicalSystem.add_span_point_masses`) and adds m S(X)^T S(X)
    to M (S the 2 x 8 shape-function matrix, docs/model.md (1)), so dM/dm = S^T S and
    dM/dx = m (S'^T S + S^T S') / lambda, S' = dS/dX (the cubic Hermite field is C^1, so S' is
    continuous across nodes). Replaces the central differences of two assembled variants (~9 ms
    per direction at 96 elements); agrees with them to their truncation error."""
    from beltid.ancf.element import S_matrix, shape_functions

    kw = system.info["assembly"]["kw"]
    x, m = [tuple(p) for p in kw["point_masses"]][i]
    lam = float(kw["lam"])
    j, xi = system.mesh.locate(x / lam)
    N, dN, _ = shape_functions(xi[0], system.elements.L[j[0]])
    S = S_matrix(N)
    if what == "mass":
        B = S.T @ S
    else:
        Sp = S_matrix(dN)
        B = m * (Sp.T @ S + S.T @ Sp) / lam
    fi = system.free_index[system.conn[j[0]]]
    keep = fi >= 0
    dM = np.zeros((system.n_dof, system.n_dof))
    np.add.at(dM, (fi[keep][:, None], fi[keep][None, :]), B[np.ix_(keep, keep)])
    return dM


def mass_changes(system, i):
    """(changes(d), step) of the mass (kg) of the i-th point mass of a drive."""
    pm = [tuple(p) for p in system.info["assembly"]["kw"]["point_masses"]]
    x, m = pm[i]

    def changes(d):
        out = list(pm)
        out[i] = (x, m + d)
        return {"point_masses": out}

    # without gravity a point mass enters the mass matrix only (parameter_derivatives skips
    # the statics and the tangents for it, and takes dM exact)
    changes.inertial_only = not system.info["assembly"]["kw"].get("gravity", False)
    changes.mass_derivative = lambda: _point_mass_dM(system, i, "mass")
    return changes, 1e-4 * max(m, 1e-3)


def position_changes(system, i):
    """(changes(d), step) of the position (m along the upper span) of the i-th point mass of a
    drive. Without gravity the statics do not depend on it (dq = 0); the mass matrix does."""
    pm = [tuple(p) for p in system.info["assembly"]["kw"]["point_masses"]]
    x, m = pm[i]

    def changes(d):
        out = list(pm)
        out[i] = (x + d, m)
        return {"point_masses": out}

    # without gravity a point mass enters the mass matrix only (parameter_derivatives skips
    # the statics and the tangents for it, and takes dM exact)
    changes.inertial_only = not system.info["assembly"]["kw"].get("gravity", False)
    changes.mass_derivative = lambda: _point_mass_dM(system, i, "position")
    return changes, 1e-5


def upper_span_sensitivity(system, n=3, *, method="weighted", n_search=40, changes=None,
                           step=None, full_output=False, tension=False, positions=False,
                           masses=None):
    """Upper-span frequencies f_k (Hz) of a solved drive and their total derivatives df_k/dp.

    ``changes(d)`` -> build-parameter dict of the variant at p + d, with ``step`` the difference
    step of p (default: p = EI in N m^2, whole belt, :func:`EI_changes`). Returns (f, df) (n,)
    each; with ``full_output`` also a dict with the modes, weights, dlambda, dq, dL; with
    ``tension`` the dict also holds ``df_dF`` (Hz/N), the derivative along the span force
    (:func:`beltid.ancf.drive.tension_changes`), and ``df_dm`` (Hz/kg, one array per point mass,
    :func:`mass_changes`), from the same modes; with ``positions`` also ``df_dx`` (Hz/m, one
    array per point mass, :func:`position_changes`). ``masses`` (default: as ``tension``)
    switches the d f/d m directions on their own; a direction not asked for is None."""
    from beltid.ancf.drive import tension_changes

    if changes is None:
        changes, step = EI_changes(system)
    masses = tension if masses is None else bool(masses)
    directions = [(changes, step)]
    n_masses = len(system.info["assembly"]["kw"]["point_masses"])
    groups = {}                       # name -> slice of the directions
    for name, on, make in (("df_dF", tension, lambda: [tension_changes(system)]),
                           ("df_dm", masses, lambda: [mass_changes(system, i) for i in range(n_masses)]),
                           ("df_dx", positions,
                            lambda: [position_changes(system, i) for i in range(n_masses)])):
        if on:
            d = make()
            groups[name] = slice(len(directions), len(directions) + len(d))
            directions += d
    res = _orders_sensitivity(system, n, method, n_search, directions)
    fk, dfk, info = res[0], res[1][0], res[2]
    for name in ("df_dF", "df_dm", "df_dx"):
        g = groups.get(name)
        info[name] = None if g is None else (res[1][g][0] if name == "df_dF" else res[1][g])
    if full_output or groups:
        return fk, dfk, info
    return fk, dfk


def _orders_sensitivity(system, n, method, n_search, directions):
    """(f_k, [df_k per direction], info of the first direction): see upper_span_sensitivity."""
    from beltid.ancf import linearise
    from beltid.threads import one_blas_thread
    from beltid.ancf.modes import modes, order_weights

    if method not in ("weighted", "dominant"):
        raise InputError(f"unknown method {method!r}; use 'weighted' or 'dominant'")
    lin = linearise(system)
    with one_blas_thread():
        m = modes(lin, min(n_search, lin.n_dof))
        V = np.real(m.shapes)
        lam = np.asarray(m.eigenvalues, float)
        W = order_weights(system, lin.q_full, V, m.shares, n)
        out, first = [], None
        factors = {}                  # Nelson's factorisations per mode, shared by the directions
        for changes, step in directions:
            r = _one_direction(system, lin, m, V, lam, W, n, method, changes, step, factors)
            out.append(r[1])
            first = r if first is None else first
        fk = first[0]
    return fk, out, first[2]


def _one_direction(system, lin, m, V, lam, W, n, method, changes, step, factors):
    """(f_k, df_k, info) of the upper-span orders along one parameter direction."""
    from beltid.ancf.modes import classify, order_weights

    dq, dL, dK, dM = parameter_derivatives(system, changes, step)
    dlam = eigenvalue_derivatives(lin.M, V, lam, dK, dM)
    f = m.frequency_Hz
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(lam > 0, f * dlam / (2 * lam), 0.0)
    members = np.flatnonzero(W.max(axis=1) > 0)
    if members.size == 0 or np.any(W.sum(axis=0) <= 0):
        raise InputError("no upper-span transverse mode of some order among the modes searched")
    fk = (W * f[:, None]).sum(axis=0) / W.sum(axis=0)
    # members degenerate to round-off (a top/bottom pair whose spans decouple, e.g. order 2):
    # their shapes are any mix of the pair, so each member gets the pair's mean derivative
    # (the invariant trace) and no weight change (f_r - f_k = 0 there)
    degenerate = np.zeros(lam.size, bool)
    for r in members:
        near = members[np.abs(lam[members] - lam[r]) <= DEGENERATE * lam[r]]
        if near.size > 1:
            degenerate[near] = True
            df[near] = df[near].mean()
    if method == "weighted":
        # weights' change: directional derivative of the weight rule along (dphi, dq)
        mm = np.einsum("ij,ij->j", V, lin.M @ V)
        dV = np.zeros_like(V)
        for r in members[~degenerate[members]]:
            s = 1.0 / np.sqrt(mm[r])
            if r not in factors:
                if "sparse" not in factors:
                    factors["sparse"] = (sp.csc_matrix(0.5 * (lin.K + lin.K.T)), sp.csc_matrix(lin.M))
                factors[r] = nelson_factor(*factors["sparse"], V[:, r] * s, lam[r])
            dV[:, r] = eigenvector_derivative(None, lin.M, V[:, r] * s, lam[r], dK, dM, dlam[r],
                                              factor=factors[r]) / s
        t = 1e-7 / max(1e-12, np.max(np.linalg.norm(dV[:, members], axis=0)
                                     / np.linalg.norm(V[:, members], axis=0)))
        Wpm = []
        for sgn in (1.0, -1.0):
            qs = lin.q_full + sgn * t * dq
            Vs = V + sgn * t * dV
            shares, _ = classify(system, qs, Vs)
            Wpm.append(order_weights(system, qs, Vs, shares, n))
        dW = (Wpm[0] - Wpm[1]) / (2 * t)
        dW[degenerate] = 0.0
        dfk = ((W * df[:, None]).sum(axis=0) + (dW * (f[:, None] - fk[None, :])).sum(axis=0)) \
            / W.sum(axis=0)
    else:
        j = np.argmax(W, axis=0)
        fk, dfk = f[j], df[j]
    return fk, dfk, {"modes": m, "weights": W, "dlambda": dlam, "df_modes": df, "dq": dq, "dL": dL}


# ---- damping ---------------------------------------------------------------------------------

def complex_eigenvalue_derivatives(M, C, K, lam, X, Y, dM=None, dC=None, dK=None):
    """d lambda of complex modes (lambda, right displacement shapes X (n, k), left shapes Y (n, k))
    of (lambda^2 M + lambda C + K) x = 0: -y^T (lambda^2 dM + lambda dC + dK) x / y^T (2 lambda M
    + C) x (missing matrices: no change). For symmetric M, C, K the left shapes are the right ones
    (``Y = X``)."""
    # sparse or dense matrices alike: only products with the shapes (no dense copies)
    num = np.zeros(lam.shape, complex)
    for coef, D in ((lam**2, dM), (lam, dC), (1.0, dK)):
        if D is not None:
            num += coef * np.einsum("ij,ij->j", Y, np.asarray(D @ X))
    den = (2 * lam * np.einsum("ij,ij->j", Y, np.asarray(M @ X))
           + np.einsum("ij,ij->j", Y, np.asarray(C @ X)))
    return -num / den


def damping_ratio_derivative(lam, dlam):
    """d xi for xi = -Re(lambda)/|lambda|: -(Re dlam |lam| - Re lam d|lam|)/|lam|^2, d|lam| =
    Re(conj(lam) dlam)/|lam|."""
    a = np.abs(lam)
    da = np.real(np.conj(lam) * dlam) / a
    return -(np.real(dlam) * a - np.real(lam) * da) / a**2


def damping_sensitivities(mats, alpha, beta, lam, X, eta=0.0, Y=None):
    """d xi/d alpha and d xi/d beta (and d f/d alpha, d f/d beta in Hz) of complex modes of a
    linearised model with Rayleigh bending damping, for fit-rayleigh.

    ``mats``: :class:`beltid.models.modal_damping.DampingMatrices` (M, K, M_B, K_M, C_0; the
    damping is C_0 + alpha M_B + beta K_M, the stiffness K (1 + i eta)); ``lam``, ``X``: the
    complex modes of that model (e.g. from ``complex_modes_near``/``complex_modes_dense``:
    eigenvalues (k,), displacement shapes (n_dof, k)); ``Y``: left shapes (default X: symmetric
    K, e.g. penalty-stick at rest). Returns a dict of arrays (k,): ``xi``, ``dxi_dalpha`` (s),
    ``dxi_dbeta`` (1/s), ``df_dalpha_Hz`` (Hz s), ``df_dbeta_Hz`` (Hz/s). Exact: K, M and the
    statics do not depend on alpha, beta."""
    lam = np.asarray(lam, complex)
    X = np.asarray(X, complex)
    Y = X if Y is None else np.asarray(Y, complex)
    C = mats.damping(alpha, beta)
    K = mats.stiffness(eta)
    M = mats.M
    out = {"xi": -lam.real / np.abs(lam)}
    for name, dC in (("alpha", mats.MB), ("beta", mats.KM)):
        dl = complex_eigenvalue_derivatives(M, C, K, lam, X, Y, dC=dC)
        out[f"dxi_d{name}"] = damping_ratio_derivative(lam, dl)
        out[f"df_d{name}_Hz"] = np.real(np.conj(lam) * dl) / np.abs(lam) / (2 * np.pi)
    return out


def order_damping_sensitivities(prep, alpha, beta, eta=0.0, n_orders=None):
    """Damping ratios of the upper-span orders of one prepared drive tension
    (:class:`beltid.models.drive_damping.PreparedDrive`) and their derivatives in alpha and beta,
    by the same member matching and weighting as :func:`beltid.models.drive_damping.order_damping`
    (the weights W come from the undamped modes, so they do not depend on alpha, beta and the
    weighted derivative is exact). Returns a dict of arrays (n_orders,): ``xi``, ``dxi_dalpha``
    (s), ``dxi_dbeta`` (1/s)."""
    from beltid.models.modal_damping import complex_modes_near, mac

    W = prep.weights
    n = W.shape[1] if n_orders is None else int(n_orders)
    out = {k: np.full(n, np.nan) for k in ("xi", "dxi_dalpha", "dxi_dbeta")}
    for k in range(n):
        members = np.flatnonzero(W[:, k] > 0)
        if members.size == 0:
            raise InputError(f"no upper-span transverse mode of order {k + 1} at "
                             f"{prep.tension_N:g} N")
        if prep.method != "weighted":      # the member of largest weight only
            members = members[[int(np.argmax(W[members, k]))]]
        w = W[members, k]
        hit = (prep.solved or {}).get((k, tuple(members.tolist())))
        if hit is not None and hit[:3] == (float(alpha), float(beta), float(eta)):
            lam, X = hit[3], hit[4]        # the roots order_damping found at this point
        else:
            sigma = float(np.mean(prep.frequency_Hz[members]))
            lam, X = complex_modes_near(prep.mats, alpha, beta, eta, sigma, members.size + 4)
            best = np.argmax(mac(prep.mats.M, prep.shapes[:, members], X), axis=1)
            lam, X = lam[best], X[:, best]
        sens = damping_sensitivities(prep.mats, alpha, beta, lam, X, eta)
        for key in out:
            out[key][k] = float(np.sum(w * sens[key]) / np.sum(w))
    return out


__all__ = ["EI_changes", "mass_changes", "position_changes", "parameter_derivatives", "eigenvalue_derivatives",
           "eigenvector_derivative", "upper_span_sensitivity", "complex_eigenvalue_derivatives",
           "damping_ratio_derivative", "damping_sensitivities", "order_damping_sensitivities",
           "REL_STEP"]
