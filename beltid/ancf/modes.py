"""Undamped and complex (damped) modes of a linearised system, classified by kinetic-energy share.

Undamped: ``K phi = omega^2 M phi`` (dense ``scipy.linalg.eigh``; ``eig`` if K_t is not symmetric).
Damped: the state-space pencil ``[[0, I], [-K, -C]] z = lambda [[I, 0], [0, M]] z`` (dense ``eig``),
roots with Im(lambda) > 0 sorted by |lambda|; ``frequency_Hz = |lambda| / 2 pi`` (undamped natural
frequency of the mode), ``damped_frequency_Hz = Im(lambda) / 2 pi``, ``damping_ratio = -Re(lambda)/|lambda|``.

Classification (``kind``): the modal kinetic energy ``phi^H M phi`` (full coordinates) is split by
projectors onto groups of DOFs, share_g = Re(phi^H P_g M phi) / Re(phi^H M phi), which add up to 1.
Each belt node's position and slope pairs are resolved along the local belt direction
(from r' at the linearisation point: "longitudinal") and normal to it ("transverse"). Groups:
``upper-span-transverse`` / ``lower-span-transverse`` (transverse motion of nodes on the free upper /
lower span), ``longitudinal`` (longitudinal motion of every belt node), ``pulley`` (rigid DOFs: pulley
centres, angles, slider), ``other`` (the rest: radial motion on the pulley arcs, transverse motion of a
belt-weight specimen, ...). ``kind`` is the group with the largest share.

Dense LAPACK calls run with single-threaded BLAS (threadpoolctl): multithreaded BLAS was measured
100x slower on these small eigenproblems.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..errors import InputError
from ..threads import one_blas_thread
from .linearise import LinearModel, linearise

KINDS = ("upper-span-transverse", "lower-span-transverse", "longitudinal", "pulley", "other")


@dataclass
class Modes:
    frequency_Hz: np.ndarray
    damping_ratio: np.ndarray
    kind: list
    shares: np.ndarray               # (n_modes, 5) in the order of KINDS
    shapes: np.ndarray               # (n_dof, n_modes) free-DOF displacement shapes
    eigenvalues: np.ndarray          # omega^2 (undamped) or lambda (damped)
    damped_frequency_Hz: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def select(self, kind):
        i = [k for k, s in enumerate(self.kind) if s == kind]
        return i


def _lin(obj, **kw) -> LinearModel:
    return obj if isinstance(obj, LinearModel) else linearise(obj, **kw)


def group_projectors(system, q_full):
    """Sparse projectors P_g (n_full, n_full) for the groups of KINDS (see module docstring)."""
    n = system.n_full
    nn = system.mesh.n_nodes
    rp = q_full[: 4 * nn].reshape(nn, 4)[:, 2:4]
    t = rp / np.linalg.norm(rp, axis=1)[:, None]
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    region = np.asarray(system.node_region)

    def block(mask_nodes, vec):
        rows, cols, vals = [], [], []
        for off in (0, 2):           # position pair, slope pair
            base = 4 * np.nonzero(mask_nodes)[0] + off
            v = vec[mask_nodes]
            for a in range(2):
                for b in range(2):
                    rows.append(base + a)
                    cols.append(base + b)
                    vals.append(v[:, a] * v[:, b])
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    allnodes = np.ones(nn, bool)
    P = {
        "upper-span-transverse": block(region == "upper-span", nrm),
        "lower-span-transverse": block(region == "lower-span", nrm),
        "longitudinal": block(allnodes, t),
    }
    rig = np.arange(4 * nn, n)
    P["pulley"] = sp.csr_matrix((np.ones(rig.size), (rig, rig)), shape=(n, n))
    P["other"] = sp.identity(n, format="csr") - P["upper-span-transverse"] - P["lower-span-transverse"] \
        - P["longitudinal"] - P["pulley"]
    return P


def classify(system, q_full, shapes):
    """Kinetic-energy shares (n_modes, 5) and kinds of free-DOF mode shapes (n_dof, n_modes).

    The projections of :func:`group_projectors` applied node by node without building them:
    phi^H P_g M phi sums, over the nodes of the group, the products of the position and slope
    pairs of phi and of M phi resolved along the group's direction (2.5 ms -> 0.6 ms per call at
    96 elements; the sensitivities call it three times per solve)."""
    Phi = np.zeros((system.n_full, shapes.shape[1]), dtype=shapes.dtype)
    Phi[system.free] = shapes
    MPhi = system.M_full @ Phi
    tot = np.real(np.einsum("ij,ij->j", Phi.conj(), MPhi))
    nn = system.mesh.n_nodes
    rp = q_full[: 4 * nn].reshape(nn, 4)[:, 2:4]
    t = rp / np.linalg.norm(rp, axis=1)[:, None]
    nrm = np.stack([-t[:, 1], t[:, 0]], axis=1)
    region = np.asarray(system.node_region)
    pairs = Phi[: 4 * nn].reshape(nn, 2, 2, -1)        # node, (position, slope), (x, y), mode
    mpairs = MPhi[: 4 * nn].reshape(nn, 2, 2, -1)

    def share(vec, mask):
        a = np.einsum("nk,nokm->nom", vec[mask], pairs[mask])
        b = np.einsum("nk,nokm->nom", vec[mask], mpairs[mask])
        return np.real(np.einsum("nom,nom->m", a.conj(), b))

    up = share(nrm, region == "upper-span")
    lo = share(nrm, region == "lower-span")
    lon = share(t, np.ones(nn, bool))
    pul = np.real(np.einsum("ij,ij->j", Phi[4 * nn:].conj(), MPhi[4 * nn:]))
    shares = np.stack([up, lo, lon, pul, tot - up - lo - lon - pul], axis=1) / tot[:, None]
    kinds = [KINDS[i] for i in np.argmax(shares, axis=1)]
    return shares, kinds


def _classify_by_projectors(system, q_full, shapes):
    """The reference formulation of :func:`classify` (its test compares the two)."""
    Phi = np.zeros((system.n_full, shapes.shape[1]), dtype=shapes.dtype)
    Phi[system.free] = shapes
    MPhi = system.M_full @ Phi
    tot = np.real(np.einsum("ij,ij->j", Phi.conj(), MPhi))
    P = group_projectors(system, q_full)
    return np.stack([np.real(np.einsum("ij,ij->j", Phi.conj(), P[k] @ MPhi)) / tot for k in KINDS],
                    axis=1)


def modes(obj, n: int = 10, *, damped: bool = False, eta: float = 0.0, rayleigh: str = "bending") -> Modes:
    """The ``n`` lowest modes of a LinearModel (or of a system at its reference configuration).

    ``damped=False``: undamped modes (damping_ratio from the modal damping phi^T C phi / (2 omega),
    i.e. the proportional-damping estimate). ``damped=True``: complex modes of (M, C, K(1 + i eta)).
    """
    if int(n) != n or n < 1:
        raise InputError(f"number of modes must be a positive integer, got {n!r}")
    lin = _lin(obj, eta=eta, rayleigh=rayleigh)
    sysm = lin.system
    n = min(int(n), lin.n_dof)
    with one_blas_thread():
        if not damped:
            K = lin.K
            asym = np.abs(K - K.T).max() / max(np.abs(K).max(), 1e-300)
            if asym < 1e-9:
                Ks = 0.5 * (K + K.T)
                w2, V = sla.eigh(Ks, lin.M, subset_by_index=[0, n - 1])
                # Rayleigh-quotient refinement: eigh's eigenvalues carry an absolute error
                # ~eps ||K|| (stiff axial/contact terms: ~1e-9 relative on the span modes of the
                # drive), the Rayleigh quotient of its vectors only the square of their error, so
                # frequencies stay smooth in the parameters down to ~1e-12 (finite differences)
                w2 = np.einsum("ij,ij->j", V, Ks @ V) / np.einsum("ij,ij->j", V, lin.M @ V)
            else:
                w2, V = sla.eig(K, lin.M)
                o = np.argsort(w2.real)[:n]
                w2, V = w2[o].real, V[:, o].real
            omega = np.sqrt(np.maximum(w2, 0.0))
            # (one product then a column dot: the three-operand einsum ran unoptimised, ~25 ms)
            mC = np.einsum("ij,ij->j", V, lin.C @ V)
            mM = np.einsum("ij,ij->j", V, lin.M @ V)
            with np.errstate(divide="ignore", invalid="ignore"):
                zeta = np.where(omega > 0, mC / (2 * omega * mM), np.nan)
            shares, kinds = classify(sysm, lin.q_full, V)
            return Modes(omega / (2 * np.pi), zeta, kinds, shares, V, w2)
        lam, Z = _state_space_eig(lin)
        keep = lam.imag > 1e-9 * np.abs(lam).max()
        lam, Z = lam[keep], Z[:, keep]
        o = np.argsort(np.abs(lam))[:n]
        lam, Z = lam[o], Z[:, o]
    X = Z[: lin.n_dof]
    shares, kinds = classify(sysm, lin.q_full, X)
    w = np.abs(lam)
    return Modes(w / (2 * np.pi), -lam.real / w, kinds, shares, X, lam, lam.imag / (2 * np.pi))


def state_space(lin: LinearModel):
    """Pencil (A, B) of the first-order form B z' = A z + [0; f], z = [q; v]."""
    n = lin.n_dof
    I = np.eye(n)
    Z = np.zeros((n, n))
    A = np.block([[Z, I], [-lin.K_complex, -lin.C]])
    B = np.block([[I, Z], [Z, lin.M]])
    return A, B


def _state_space_eig(lin, left=False):
    A, B = state_space(lin)
    # B is block-diagonal and positive definite: solve M^-1 blocks explicitly for a standard problem
    n = lin.n_dof
    Minv_K = sla.solve(lin.M, lin.K_complex, assume_a="pos")
    Minv_C = sla.solve(lin.M, lin.C, assume_a="pos")
    Astd = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv_K, -Minv_C]])
    if left:
        lam, VL, VR = sla.eig(Astd, left=True, right=True)
        return lam, VL, VR, Astd
    lam, VR = sla.eig(Astd)
    return lam, VR


def _ramp(x, lo, hi):
    return np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def upper_span_frequencies(obj, n: int = 3, *, method: str = "weighted", n_search: int = 40,
                           min_weight: float = 0.05, full_output: bool = False, **kw):
    """Frequencies (Hz) of the first ``n`` transverse modes of the upper span.

    Each undamped mode r has the fractions a_rk of its upper-span transverse displacement (sampled at
    41 points between the tangent points) carried by the sines sin(k pi x / L), and the share
    ``s_r``, its upper-span transverse kinetic-energy share (modes with ``s_r < min_weight`` are
    ignored). Its weight for order k is ``W_rk = s_r ramp(a_rk; 0.35, 0.45) ramp(E_rk/max_r E_rk;
    0.4, 0.5)`` with the order-k energy ``E_rk = s_r a_rk``: the modes in which order k leads and
    which carry at least half the largest order-k energy count with their share (the pair members),
    mixed and minor modes drop out. The ramps keep W continuous in the parameters (the former
    argmax-order rule with hard thresholds let a pulley-coupled mode with 46 % order 3 and 45 %
    order 5 jump in and out of order 3: f_3 148.0 -> 162.7 Hz between EI = 0.095 and 0.1 N m^2).

    ``method="weighted"`` (default): f_k = sum_r W_rk f_r / sum_r W_rk.
    In the symmetric drive every span mode comes as a pair of nearly equal
    frequencies in which the upper and lower spans move together (50/50 shares, arbitrarily mixed
    when the pair is degenerate); the weighted mean is the pair's centre, invariant to that mixing and
    continuous in the parameters (good for fitting). With the symmetry broken (a transducer mass on
    the upper span) it tends to the upper span's own mode.
    ``method="dominant"``: the single mode of order k with the largest ``W_rk``.
    ``full_output``: also return the Modes and the weights (n_search, n).
    """
    if method not in ("weighted", "dominant"):
        raise InputError(f"unknown method {method!r}; use 'weighted' or 'dominant'")
    lin = _lin(obj, **kw)
    sysm = lin.system
    m = modes(lin, min(n_search, lin.n_dof))
    W = order_weights(sysm, lin.q_full, np.real(m.shapes), m.shares, n, min_weight)
    f = np.full(n, np.nan)
    for k in range(n):
        sel = W[:, k] > 0
        if not sel.any():
            raise InputError(f"no upper-span transverse mode of order {k + 1} among the {m.frequency_Hz.size} lowest")
        if method == "weighted":
            f[k] = np.sum(W[sel, k] * m.frequency_Hz[sel]) / np.sum(W[sel, k])
        else:
            f[k] = m.frequency_Hz[np.argmax(W[:, k])]
    return (f, m, W) if full_output else f


def order_weights(sysm, q_full, shapes, shares, n, min_weight=0.05):
    """Weights W (n_modes, n) of the undamped modes (real free-DOF ``shapes`` (n_dof, n_modes),
    kinetic-energy ``shares`` (n_modes, 5)) for the upper-span orders 1..n: the soft membership
    rule of :func:`upper_span_frequencies`. A smooth function of the shapes and of the
    linearisation point ``q_full`` (its directional derivative gives the weights' change in the
    sensitivities, :mod:`beltid.models.drive_sensitivity`)."""
    span = sysm.info.get("upper_span")
    if span is None:
        raise InputError("the system has no upper span (builder metadata 'upper_span')")
    X = np.linspace(span["X0"], span["X1"], 41)
    rp = sysm.slopes(q_full, X)
    nrm = np.stack([-rp[:, 1], rp[:, 0]], 1) / np.linalg.norm(rp, axis=1)[:, None]
    Phi = np.zeros((sysm.n_full, shapes.shape[1]))
    Phi[sysm.free] = shapes
    P = (sysm.points_operator(X) @ Phi).reshape(X.size, 2, -1)
    U = np.einsum("pk,pkm->pm", nrm, P)                                            # (41, n_modes)
    # sine coefficients by the discrete orthogonality of sin(k pi i/40) on the 41 points; a_rk is the
    # fraction of the span displacement's squared norm carried by order k (k = 1..20)
    return weights_from_span_shapes(U, shares[:, 0], n, min_weight)


def weights_from_span_shapes(U, s_up, n, min_weight=0.05):
    """The soft membership rule of :func:`order_weights` from its two inputs: ``U`` (..., 41,
    n_modes), the modes' transverse displacements at 41 equally spaced points of the upper span
    (ends included), and ``s_up`` (..., n_modes), their upper-span transverse kinetic-energy
    shares; leading axes are a batch (the reduced drive of :mod:`beltid.models.drive_reduced`
    classifies the modes of every tension at once). Returns W (..., n_modes, n)."""
    U = np.asarray(U, float)
    npts = U.shape[-2]
    xi = np.linspace(0.0, 1.0, npts)
    B = np.sin(np.pi * np.outer(xi, np.arange(1, 21)))
    coef = np.einsum("pk,...pm->...km", B, U) / (0.5 * (npts - 1))               # (..., 20, n_modes)
    frac = 0.5 * (npts - 1) * coef**2 / np.maximum((U**2).sum(axis=-2), 1e-300)[..., None, :]
    s_up = np.clip(s_up, 0, None)
    # soft membership (continuous in the mode shapes, hence in the parameters): mode r counts for
    # order k with its share s_r if its order-k fraction a_rk is a leading one (ramp 0.35 -> 0.45)
    # and its order-k energy E_rk = s_r a_rk is at least half the largest of that order (ramp
    # 0.4 -> 0.5). The old rule (argmax order, hard share threshold) let a pulley-coupled mode with
    # 46 % order 3 and 45 % order 5 switch in and out of order 3 (+10 % jump in f_3).
    frac_k = np.swapaxes(frac[..., :n, :], -1, -2)                                 # (..., n_modes, n)
    E = np.where(s_up[..., :, None] >= min_weight, s_up[..., :, None] * frac_k, 0.0)
    top = E.max(axis=-2, keepdims=True)
    W = s_up[..., :, None] * _ramp(frac_k, 0.35, 0.45) * _ramp(E / np.where(top > 0, top, 1.0),
                                                                0.4, 0.5)
    return W
