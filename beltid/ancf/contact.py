"""Belt-pulley contact: penalty normal contact (9) and tangential friction, with analytic tangents.

Contact points
--------------
Every element carries 5 contact points at xi = 0, 1/4, 1/2, 3/4, 1. Each point stands for a
tributary length ``w = L_el * (1/8, 1/4, 1/4, 1/4, 1/8)`` (trapezoidal rule), so a node shared by two
elements stands for L/4 like the interior points, the contact load is uniform along the belt and
the penalty parameters are *per unit length* and independent of the mesh:

    F_N = w * max(0, k_P g_N + c_P dg_N/dt)   if g_N = R - |r - c| > 0,   n = (r - c)/|r - c|

All (point, pulley) pairs are evaluated at once; no Python loop over points.

Penalty-value rule
------------------
``k_P`` (N/m^2, force per unit belt length per metre of penetration) is chosen from a target
penetration ``g* = penetration_ratio * R`` (default 1e-4 R) at the wrap pressure ``p = F/R`` of a
belt of tension F on a pulley of radius R:  ``k_P = F / (penetration_ratio R^2)``
(:func:`penalty_from_tension`). On the rig (F = 198 N, R = 27 mm) that is 2.7e9 N/m^2, i.e. a
penetration of 2.7 um, while the pulley contact springs stay far stiffer than the span: the span
frequencies change by < 1e-4 relative when k_P is varied by a factor 10 either way
(tests/ancf/test_drive.py::test_span_frequencies_insensitive_to_penalty).

Friction laws (``friction=``)
-----------------------------
``"none"``       frictionless (used for statics, see static.py).
``"regularised"`` ``F_T = -mu F_N tanh(v_rel / v_reg)``: smooth, no state; linearised at rest it is a
                 tangential damper ``mu F_N / v_reg`` and gives no tangential stiffness.
``"lcp"``        reference Coulomb friction for time integration: the system adds the tangential forces of
                 the active points from an LCP (friction_lcp.stick_forces, Lemke); ``v_reg`` is then the
                 sticking velocity tolerance. Linearised like ``"none"`` (use penalty-stick for modes).
``"penalty-stick"`` a tangential spring ``F_T = -w (k_T s + c_T ds/dt)`` to a stick anchor on the
                 pulley surface, capped at ``mu F_N`` (then sliding, ``F_T = -mu F_N sign``). The
                 anchor is state: :meth:`Contact.update_state` moves it after an accepted time step
                 (sliding drags it, lift-off resets it); :meth:`Contact.set_anchors` puts every anchor
                 at the current position (zero tangential force), which is how the static
                 equilibrium becomes the sticking reference of the linearised model. The spring uses
                 the slip ``s = R (phi(r - c) - theta - phi_anchor)`` and the generalised force
                 ``F_T ds/dq``, so the sticking tangent is symmetric (conservative).

Relative tangential velocity ``v_rel = (dr/dt - dc/dt) . t - R dtheta/dt`` with ``t = (-n_y, n_x)``.
The force on the belt point is ``F_N n + F_T t``; the pulley centre gets the opposite force and the
torque ``-R F_T`` (power balance: the friction dissipates ``F_T v_rel <= 0``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .element import S_matrix, shape_functions

CONTACT_XI = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
CONTACT_W = np.array([0.125, 0.25, 0.25, 0.25, 0.125])
FRICTION_LAWS = ("none", "regularised", "penalty-stick", "lcp")


def penalty_from_tension(tension: float, radius: float, penetration_ratio: float = 1e-4) -> float:
    """Penalty stiffness per unit length k_P (N/m^2) giving a penetration of ``penetration_ratio * R``
    under the wrap pressure F/R."""
    if not (tension > 0 and radius > 0 and penetration_ratio > 0):
        raise InputError("penalty rule needs positive tension, radius and penetration ratio")
    return float(tension) / (penetration_ratio * radius**2)


@dataclass
class Pulley:
    """A rigid disc: radius (m) and the full-coordinate indices of its centre x, y and angle."""

    radius: float
    dofs: tuple  # (i_cx, i_cy, i_theta)


@dataclass
class ContactParameters:
    k_P: float                       # N/m^2 normal penalty per unit length
    c_P: float = 0.0                 # N s/m^2 normal damping per unit length
    mu: float = 0.0
    friction: str = "none"
    v_reg: float = 1e-3              # m/s, regularised law
    k_T: float | None = None         # N/m^2 tangential stick stiffness per unit length (default k_P)
    c_T: float = 0.0                 # N s/m^2 tangential damping of the stick spring

    def __post_init__(self):
        if self.friction not in FRICTION_LAWS:
            raise InputError(f"unknown friction law {self.friction!r}; choose one of {FRICTION_LAWS}")
        if not self.k_P > 0:
            raise InputError(f"contact penalty k_P must be positive, got {self.k_P!r}")
        if self.k_T is None:
            self.k_T = self.k_P


@dataclass
class ContactResult:
    """Contact contributions in full coordinates: force ``Q`` (n_full,) and, when asked, the
    triplets of ``dQ/dq`` and ``dQ/dv`` (note the sign: these are derivatives of the *applied*
    force)."""

    Q: np.ndarray
    dQdq: tuple | None = None
    dQdv: tuple | None = None
    info: dict = field(default_factory=dict)


def _J(x):
    """Rotate 2-vectors by +90 degrees: (x, y) -> (-y, x)."""
    return np.stack([-x[..., 1], x[..., 0]], axis=-1)


class Contact:
    """All contact pairs (belt contact point x pulley) of a belt, evaluated at once."""

    def __init__(self, elements, conn, pulleys, params: ContactParameters, n_full: int):
        self.params = params
        self.pulleys = list(pulleys)
        self.n_full = n_full
        n_el = conn.shape[0]
        n_pt = CONTACT_XI.size
        n_pul = len(self.pulleys)
        xi = np.broadcast_to(CONTACT_XI, (n_el, n_pt))
        N, _, _ = shape_functions(xi, elements.L[:, None])
        S = S_matrix(N)                                                   # (n_el, 5, 2, 8)
        w = elements.L[:, None] * CONTACT_W[None, :]                      # (n_el, 5)
        # pairs ordered (pulley, element, point)
        self.n_pairs = n_pul * n_el * n_pt
        self.elem = np.tile(np.repeat(np.arange(n_el), n_pt), n_pul)
        self.xi = np.tile(np.tile(CONTACT_XI, n_el), n_pul)
        self.w = np.tile(w.ravel(), n_pul)
        self.R = np.repeat([p.radius for p in self.pulleys], n_el * n_pt).astype(float)
        pdofs = np.array([p.dofs for p in self.pulleys], dtype=np.int64).reshape(n_pul, 3)
        belt_idx = np.tile(np.repeat(conn, n_pt, axis=0), (n_pul, 1))     # (n_pairs, 8)
        self.idx = np.concatenate([belt_idx, np.repeat(pdofs, n_el * n_pt, axis=0)], axis=1)  # (np, 11)
        B = np.zeros((self.n_pairs, 2, 11))
        B[:, :, :8] = np.tile(S.reshape(-1, 2, 8), (n_pul, 1, 1))
        B[:, 0, 8] = -1.0
        B[:, 1, 9] = -1.0
        self.B = B
        self.anchor = np.zeros(self.n_pairs)     # stick anchor angle on the pulley (body frame)

    # ------------------------------------------------------------------------------------------
    def _kinematics(self, q_full, v_full):
        ql = q_full[self.idx]
        vl = v_full[self.idx]
        d = np.einsum("pij,pj->pi", self.B, ql)
        dd = np.einsum("pij,pj->pi", self.B, vl)
        rho = np.sqrt(np.einsum("pi,pi->p", d, d))
        return ql, vl, d, dd, rho

    def gaps(self, q_full):
        """Penetration g_N = R - |r - c| of every pair (positive = in contact)."""
        _, _, _, _, rho = self._kinematics(q_full, np.zeros_like(q_full))
        return self.R - rho

    def set_anchors(self, q_full):
        """Put every stick anchor at the current position (zero tangential spring force)."""
        _, _, d, _, _ = self._kinematics(q_full, np.zeros_like(q_full))
        theta = q_full[self.idx[:, 10]]
        self.anchor = np.arctan2(d[:, 1], d[:, 0]) - theta

    def _slip(self, d, theta, sel):
        phi = np.arctan2(d[:, 1], d[:, 0]) - theta - self.anchor[sel]
        phi = (phi + np.pi) % (2 * np.pi) - np.pi
        return self.R[sel] * phi

    def update_state(self, q_full, v_full):
        """Commit the penalty-stick anchors after an accepted time step (sliding drags the anchor to
        the friction cone, lift-off resets it). No-op for the other laws."""
        p = self.params
        if p.friction != "penalty-stick":
            return
        _, vl, d, dd, rho = self._kinematics(q_full, v_full)
        theta = q_full[self.idx[:, 10]]
        g = self.R - rho
        n = d / rho[:, None]
        gd = -np.einsum("pi,pi->p", n, dd)
        FN = self.w * np.maximum(0.0, p.k_P * g + p.c_P * gd) * (g > 0)
        phi_now = np.arctan2(d[:, 1], d[:, 0]) - theta
        sel = np.arange(self.n_pairs)
        s = self._slip(d, theta, sel)
        FT = -self.w * p.k_T * s
        cap = p.mu * FN
        slide = np.abs(FT) > cap
        s_new = np.where(slide, np.sign(s) * cap / (self.w * p.k_T), s)
        new_anchor = phi_now - s_new / self.R
        self.anchor = np.where(FN > 0, new_anchor, phi_now)

    # ------------------------------------------------------------------------------------------
    def evaluate(self, q_full, v_full, *, jacobians=False, friction=None) -> ContactResult:
        p = self.params
        law = p.friction if friction is None else friction
        ql, vl, d, dd, rho = self._kinematics(q_full, v_full)
        g = self.R - rho
        cand = np.nonzero(g > 0)[0]
        Q = np.zeros(self.n_full)
        res = ContactResult(Q)
        if cand.size == 0:
            if jacobians:
                e = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
                res.dQdq, res.dQdv = e, e
            res.info = {"n_active": 0, "max_penetration": float(max(g.max(initial=-np.inf), 0.0))}
            return res
        d, dd, rho, g = d[cand], dd[cand], rho[cand], g[cand]
        B = self.B[cand]
        idx = self.idx[cand]
        w, R = self.w[cand], self.R[cand]
        n = d / rho[:, None]
        t = _J(n)
        gd = -np.einsum("pi,pi->p", n, dd)
        pen = p.k_P * g + p.c_P * gd
        act = pen > 0
        FN = np.where(act, w * pen, 0.0)
        # generalised directions
        Bn = np.einsum("pij,pi->pj", B, n)            # B^T n   (n_c, 11)
        Bt = np.einsum("pij,pi->pj", B, t)            # B^T t
        e_th = np.zeros_like(Bt)
        e_th[:, 10] = 1.0
        Qloc = FN[:, None] * Bn
        # friction
        FT = np.zeros_like(FN)
        if law == "regularised":
            a = Bt - R[:, None] * e_th
            vrel = np.einsum("pj,pj->p", a, vl[cand])
            h = np.tanh(vrel / p.v_reg)
            FT = -p.mu * FN * h
            Qloc += FT[:, None] * a
        elif law == "penalty-stick":
            theta = ql[cand, 10]
            s = self._slip(d, theta, cand)
            b = (R / rho)[:, None] * Bt - R[:, None] * e_th          # ds/dq_loc
            sd = np.einsum("pj,pj->p", b, vl[cand])
            trial = -w * (p.k_T * s + p.c_T * sd)
            cap = p.mu * FN
            stick = np.abs(trial) <= cap
            FT = np.where(stick, trial, np.sign(trial) * cap)
            FT = np.where(act, FT, 0.0)
            Qloc += FT[:, None] * b
        elif law == "lcp":
            pass  # tangential forces are added by the time integrator through friction_lcp
        np.add.at(Q, idx, Qloc)
        res.info = {"n_active": int(act.sum()), "max_penetration": float(g.max()),
                    "normal_force": FN, "tangential_force": FT, "pairs": cand}
        if not jacobians:
            return res

        # ---- analytic derivatives (w.r.t. the pair's local coordinates) ----------------------
        inv_rho = 1.0 / rho
        ddt = np.einsum("pi,pi->p", dd, t)
        ddn = np.einsum("pi,pi->p", dd, n)
        # dF_N/dd, dF_N/d(dd)   (zero where inactive)
        dFN_dd = np.where(act[:, None], w[:, None] * (-p.k_P * n - p.c_P * (ddt * inv_rho)[:, None] * t), 0.0)
        dFN_ddd = np.where(act[:, None], -w[:, None] * p.c_P * n, 0.0)
        dFN_dq = np.einsum("pi,pij->pj", dFN_dd, B)
        dFN_dv = np.einsum("pi,pij->pj", dFN_ddd, B)
        # normal part: B^T [ n dFN/dd + FN t t^T / rho ] B
        Kq = np.einsum("pi,pj->pij", Bn, dFN_dq) + (FN * inv_rho)[:, None, None] * np.einsum("pi,pj->pij", Bt, Bt)
        Kv = np.einsum("pi,pj->pij", Bn, dFN_dv)
        if law == "regularised":
            sech2 = 1.0 - h * h
            dh = sech2 / p.v_reg
            dvrel_dq = -(ddn * inv_rho)[:, None] * Bt          # (dd . dt/dd) B
            dvrel_dv = a
            dFT_dq = -p.mu * (h[:, None] * dFN_dq + (FN * dh)[:, None] * dvrel_dq)
            dFT_dv = -p.mu * (h[:, None] * dFN_dv + (FN * dh)[:, None] * dvrel_dv)
            # d(B^T t)/dq = B^T dt/dd B with dt/dd = -n t^T / rho
            da_dq = -inv_rho[:, None, None] * np.einsum("pi,pj->pij", Bn, Bt)
            Kq += np.einsum("pi,pj->pij", a, dFT_dq) + FT[:, None, None] * da_dq
            Kv += np.einsum("pi,pj->pij", a, dFT_dv)
        elif law == "penalty-stick":
            # d(b)/dq = R B^T d(t/rho)/dd B,  d(t/rho)/dd = -(n t^T + t n^T)/rho^2
            db_dq = -(R * inv_rho**2)[:, None, None] * (np.einsum("pi,pj->pij", Bn, Bt)
                                                       + np.einsum("pi,pj->pij", Bt, Bn))
            # d(sd)/dq = v^T db/dq  (sd = b . v)
            dsd_dq = np.einsum("pij,pi->pj", db_dq, vl[cand])
            dtrial_dq = -w[:, None] * (p.k_T * b + p.c_T * dsd_dq)
            dtrial_dv = -w[:, None] * p.c_T * b
            sgn = np.sign(trial)[:, None]
            dFT_dq = np.where(stick[:, None], dtrial_dq, p.mu * sgn * dFN_dq)
            dFT_dv = np.where(stick[:, None], dtrial_dv, p.mu * sgn * dFN_dv)
            dFT_dq = np.where(act[:, None], dFT_dq, 0.0)
            dFT_dv = np.where(act[:, None], dFT_dv, 0.0)
            Kq += np.einsum("pi,pj->pij", b, dFT_dq) + FT[:, None, None] * db_dq
            Kv += np.einsum("pi,pj->pij", b, dFT_dv)
        rows = np.broadcast_to(idx[:, :, None], Kq.shape).ravel()
        cols = np.broadcast_to(idx[:, None, :], Kq.shape).ravel()
        res.dQdq = (rows, cols, Kq.ravel())
        res.dQdv = (rows, cols, Kv.ravel())
        return res

    def tangential_jacobian(self, q_full, pairs):
        """Rows ``a = B^T t - R e_theta`` (len(pairs), 11) and their full indices: v_rel = a . v_local.
        Used by the LCP friction."""
        ql = q_full[self.idx[pairs]]
        d = np.einsum("pij,pj->pi", self.B[pairs], ql)
        n = d / np.linalg.norm(d, axis=1)[:, None]
        t = _J(n)
        a = np.einsum("pij,pi->pj", self.B[pairs], t)
        a[:, 10] -= self.R[pairs]
        return a, self.idx[pairs]
