"""Belt-pulley contact: penalty normal contact (9) and tangential friction, with analytic tangents.

Contact points and the two integration schemes (``scheme=``)
------------------------------------------------------------
Every element carries ``m`` contact points equally spaced in xi (docs/model.md §2: m = 5, xi = 0, 1/4,
1/2, 3/4, 1; the default here is m = 9 with the continuous scheme, which halves the point spacing
at little cost and cut the remaining wiggle of the frequencies vs EI 3x). The penalty parameters
are *per unit length* (independent of the mesh); the scheme decides how the penalty integral
U = k_P/2 * integral max(0, g_N)^2 dx  over the element is evaluated from the point gaps
g_i = R - |r_i - c|:

``"points"`` (the docs/model.md reference)
    point law (9) at every point with the trapezoidal tributary length
    ``w = L_el (1/8, 1/4, 1/4, 1/4, 1/8)`` (so a node shared by two elements stands for L/4 like the
    interior points):  ``F_N = w max(0, k_P g_N + c_P dg_N/dt)  if g_N > 0``.
    A point's contribution to the tangent, ``w k_P n n^T``, switches on and off in one piece when
    g_N crosses zero. With the stiff penalty of the rule below each point is effectively a rigid
    support, so the end of the supported length -- the lift-off point of the belt, which clamps the
    free span -- moves in jumps of one point spacing when a parameter (EI, F) changes. The span
    frequencies then jump by ~2 h / L_span (2 % at 32 elements) and are not monotone in EI
    (measured, see NOTES.md). Kept as the reference: ``build_drive(contact_scheme="points",
    contact_points=5)``.

``"continuous"`` (default)
    the same points, but U is integrated *exactly* for the piecewise-linear interpolant of the
    point gaps on the m - 1 segments of the element (segment length h = L_el/(m - 1)):
    ``U = k_P h sum_seg Phi(g_a, g_b)``,  ``Phi = int_0^1 max(0, g_a (1 - t) + g_b t)^2 / 2 dt``,
    i.e. ``(g_a^2 + g_a g_b + g_b^2)/6`` when both points penetrate and ``g_a^3 / (6 (g_a - g_b))``
    when only a does. The point forces are ``F_i = dU/dg_i = k_P int max(0, g) phi_i dx`` (phi_i:
    hat functions) and the penalty stiffness ``dF_i/dg_j = k_P int_{g > 0} phi_i phi_j dx``.
    U is C^2 in the gaps, so forces *and tangent* are continuous: inside a partly penetrating
    segment the contact edge sits at the root of the interpolant and moves continuously with the
    state; a point starts carrying load (and stiffness) gradually as the edge approaches it.
    Where all points penetrate it is the consistent (hat-function) version of the same
    quadrature -- both converge to the same continuum law (9), at O(h^2).
    Damping uses the same matrix: ``F_i += c_P int_{g > 0} phi_i phi_j dx  dg_j/dt``.
    Friction (below) uses the active tributary length ``w_i = int_{g > 0} phi_i dx`` (continuous
    in the state), which equals the trapezoidal weight where the whole element penetrates.

All (point, pulley) pairs are evaluated at once, element by element as (pulley, element, point)
arrays; no Python loop over points or elements.

Penalty-value rule
------------------
``k_P`` (N/m^2, force per unit belt length per metre of penetration) is chosen from a target
penetration ``g* = penetration_ratio * R`` (default 1e-4 R) at the wrap pressure ``p = F/R`` of a
belt of tension F on a pulley of radius R:  ``k_P = F / (penetration_ratio R^2)``
(:func:`penalty_from_tension`). On the rig (F = 198 N, R = 27 mm) that is 2.7e9 N/m^2, i.e. a
penetration of 2.7 um, while the pulley contact springs stay far stiffer than the span: with the
continuous scheme (96 elements, pulleys free) ratios 1e-5 ... 3e-4 change the span frequencies by
<= 0.05 % relative to 1e-4, 1e-3 by <= 0.17 % (odd modes at 198 N)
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
                 (sliding drags it; a point out of contact has none, NaN, and one that lands gets
                 it where it is at the end of that step -- the slip counts as zero until then);
                 :meth:`Contact.set_anchors` puts every anchor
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
from . import kernels
from .element import S_matrix, shape_functions

CONTACT_XI = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
CONTACT_W = np.array([0.125, 0.25, 0.25, 0.25, 0.125])
FRICTION_LAWS = ("none", "regularised", "penalty-stick", "lcp")
CONTACT_SCHEMES = ("continuous", "points")


def penalty_from_tension(tension: float, radius: float, penetration_ratio: float = 1e-4) -> float:
    """Penalty stiffness per unit length k_P (N/m^2) giving a penetration of ``penetration_ratio * R``
    under the wrap pressure F/R."""
    if not (tension > 0 and radius > 0 and penetration_ratio > 0):
        raise InputError("penalty rule needs positive tension, radius and penetration ratio")
    return float(tension) / (penetration_ratio * radius**2)


def contact_points(m: int = 5):
    """Local coordinates xi (m,) and trapezoidal tributary weights (fractions of L_el) of m equally
    spaced contact points per element (m = 5: docs/model.md's xi = 0, 1/4, 1/2, 3/4, 1)."""
    if isinstance(m, (bool, np.bool_)) or int(m) != m or int(m) < 2:
        raise InputError(f"contact points per element must be an integer >= 2, got {m!r}")
    m = int(m)
    if m == 5:
        return CONTACT_XI.copy(), CONTACT_W.copy()
    xi = np.linspace(0.0, 1.0, m)
    w = np.full(m, 1.0 / (m - 1))
    w[[0, -1]] *= 0.5
    return xi, w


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
    scheme: str = "continuous"       # "continuous" (default) | "points" (docs/model.md reference)
    points_per_element: int = 9      # 5 in the docs/model.md reference

    def __post_init__(self):
        if self.friction not in FRICTION_LAWS:
            raise InputError(f"unknown friction law {self.friction!r}; choose one of {FRICTION_LAWS}")
        if self.scheme not in CONTACT_SCHEMES:
            raise InputError(f"unknown contact scheme {self.scheme!r}; choose one of {CONTACT_SCHEMES}")
        if not self.k_P > 0:
            raise InputError(f"contact penalty k_P must be positive, got {self.k_P!r}")
        contact_points(self.points_per_element)
        self.points_per_element = int(self.points_per_element)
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


def segment_integrals(G, jacobians=False):
    """Exact integrals of the penalty over the linear interpolant of the point gaps, per segment.

    ``G`` (nb, m): gaps of the m points of nb (pulley, element) blocks. With a, b the gaps at the
    ends of a segment and g(t) = a (1 - t) + b t, returns per point

    * ``P`` (nb, m): sum over the adjacent segments of int max(0, g) phi_i dt (phi_i: hat function),
    * ``H`` (nb, m, m): int_{g > 0} phi_i phi_j dt (tridiagonal; dP/dG = H),

    and with ``jacobians`` also ``dH`` (nb, m, m, m) = dH_ij / dG_l. All are per unit segment
    length (multiply by h). Continuous in G (P and H; dH is bounded but jumps where a point gap
    crosses 0)."""
    nb, m = G.shape
    a, b = G[:, :-1], G[:, 1:]
    pa, pb = a > 0, b > 0
    both = pa & pb
    only_a = pa & ~pb
    only_b = pb & ~pa
    # u: active fraction of the segment, measured from the penetrating end
    with np.errstate(divide="ignore", invalid="ignore"):
        ua = np.where(only_a, a / (a - b), 0.0)
        ub = np.where(only_b, b / (b - a), 0.0)
    Pa = np.where(both, (2 * a + b) / 6, 0.0) + np.where(only_a, a * (ua / 2 - ua**2 / 6), 0.0) \
        + np.where(only_b, b * ub**2 / 6, 0.0)
    Pb = np.where(both, (a + 2 * b) / 6, 0.0) + np.where(only_b, b * (ub / 2 - ub**2 / 6), 0.0) \
        + np.where(only_a, a * ua**2 / 6, 0.0)
    # int_0^u (1-t)^2 = (1 - (1-u)^3)/3 = u - u^2 + u^3/3, int_0^u t (1-t) = u^2/2 - u^3/3, int_0^u t^2 = u^3/3
    near = lambda u: u - u**2 + u**3 / 3           # noqa: E731  (weight of the penetrating end)
    mid = lambda u: u**2 / 2 - u**3 / 3            # noqa: E731
    far = lambda u: u**3 / 3                       # noqa: E731
    Haa = np.where(both, 1 / 3, 0.0) + np.where(only_a, near(ua), 0.0) + np.where(only_b, far(ub), 0.0)
    Hbb = np.where(both, 1 / 3, 0.0) + np.where(only_b, near(ub), 0.0) + np.where(only_a, far(ua), 0.0)
    Hab = np.where(both, 1 / 6, 0.0) + np.where(only_a, mid(ua), 0.0) + np.where(only_b, mid(ub), 0.0)
    P = np.zeros((nb, m))
    P[:, :-1] += Pa
    P[:, 1:] += Pb
    s = np.arange(m - 1)
    H = np.zeros((nb, m, m))
    H[:, s, s] += Haa
    H[:, s + 1, s + 1] += Hbb
    H[:, s, s + 1] = Hab
    H[:, s + 1, s] = Hab
    if not jacobians:
        return P, H, None
    # derivatives: d/du of near, mid, far, and du/da, du/db
    dnear = lambda u: (1 - u) ** 2                  # noqa: E731
    dmid = lambda u: u - u**2                       # noqa: E731
    dfar = lambda u: u**2                           # noqa: E731
    with np.errstate(divide="ignore", invalid="ignore"):
        D2 = np.where(only_a | only_b, (a - b) ** 2, 1.0)
    dua_da, dua_db = np.where(only_a, -b / D2, 0.0), np.where(only_a, a / D2, 0.0)
    dub_db, dub_da = np.where(only_b, -a / D2, 0.0), np.where(only_b, b / D2, 0.0)
    dHaa_da = dnear(ua) * dua_da + dfar(ub) * dub_da
    dHaa_db = dnear(ua) * dua_db + dfar(ub) * dub_db
    dHbb_da = dnear(ub) * dub_da + dfar(ua) * dua_da
    dHbb_db = dnear(ub) * dub_db + dfar(ua) * dua_db
    dHab_da = dmid(ua) * dua_da + dmid(ub) * dub_da
    dHab_db = dmid(ua) * dua_db + dmid(ub) * dub_db
    dH = np.zeros((nb, m, m, m))
    dH[:, s, s, s] += dHaa_da
    dH[:, s, s, s + 1] += dHaa_db
    dH[:, s + 1, s + 1, s] += dHbb_da
    dH[:, s + 1, s + 1, s + 1] += dHbb_db
    dH[:, s, s + 1, s] = dHab_da
    dH[:, s, s + 1, s + 1] = dHab_db
    dH[:, s + 1, s, s] = dHab_da
    dH[:, s + 1, s, s + 1] = dHab_db
    return P, H, dH


class Contact:
    """All contact pairs (belt contact point x pulley) of a belt, evaluated at once."""

    def __init__(self, elements, conn, pulleys, params: ContactParameters, n_full: int):
        self.params = params
        self.pulleys = list(pulleys)
        self.n_full = n_full
        n_el = conn.shape[0]
        xi_pts, w_pts = contact_points(params.points_per_element)
        n_pt = xi_pts.size
        n_pul = len(self.pulleys)
        self.n_pt, self.n_el, self.n_pul = n_pt, n_el, n_pul
        xi = np.broadcast_to(xi_pts, (n_el, n_pt))
        N, _, _ = shape_functions(xi, elements.L[:, None])
        S = S_matrix(N)                                                   # (n_el, m, 2, 8)
        w = elements.L[:, None] * w_pts[None, :]                          # (n_el, m)
        # pairs ordered (pulley, element, point); blocks (pulley, element) hold m consecutive pairs
        self.n_pairs = n_pul * n_el * n_pt
        self.n_blocks = n_pul * n_el
        self.elem = np.tile(np.repeat(np.arange(n_el), n_pt), n_pul)
        self.xi = np.tile(np.tile(xi_pts, n_el), n_pul)
        self.w = np.tile(w.ravel(), n_pul)
        self.h_block = np.tile(elements.L / (n_pt - 1), n_pul)            # segment length per block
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
        # the same geometry for the compiled residual kernels (kernels.py)
        self._k_Nc = np.ascontiguousarray(N, dtype=float)                 # (n_el, m, 4)
        self._k_conn = np.ascontiguousarray(conn, dtype=np.int64)
        self._k_L = np.ascontiguousarray(elements.L, dtype=float)
        self._k_wpts = np.ascontiguousarray(w_pts, dtype=float)
        self._k_pdofs = np.ascontiguousarray(pdofs, dtype=np.int64)
        self._k_R = np.array([p.radius for p in self.pulleys], dtype=float)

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

    def _candidates(self, g):
        """Pairs of the (pulley, element) blocks with at least one penetrating point, (nb * m,)."""
        blk = np.nonzero((g.reshape(self.n_blocks, self.n_pt) > 0).any(axis=1))[0]
        return blk, (blk[:, None] * self.n_pt + np.arange(self.n_pt)[None, :]).ravel()

    def _normal_law(self, blk, g, gd, jacobians=False):
        """Normal forces of the candidate pairs (nb, m): F_N, the active tributary lengths w (the
        friction weights) and, with ``jacobians``, dF_N/dg, dF_N/d(dg/dt), dw/dg (nb, m, m)."""
        p = self.params
        nb, m = blk.size, self.n_pt
        G, Gd = g.reshape(nb, m), gd.reshape(nb, m)
        if p.scheme == "points":
            w0 = self.w.reshape(self.n_blocks, m)[blk]
            pen = p.k_P * G + p.c_P * Gd
            act = (G > 0) & (pen > 0)
            FN = np.where(act, w0 * pen, 0.0)
            wact = np.where(act, w0, 0.0)
            if not jacobians:
                return FN, wact, act, None
            eye = np.eye(m)[None]
            jac = (eye * (p.k_P * wact)[:, :, None], eye * (p.c_P * wact)[:, :, None], np.zeros((nb, m, m)))
            return FN, wact, act, jac
        h = self.h_block[blk][:, None]
        P, H, dH = segment_integrals(G, jacobians)
        damp = p.c_P != 0.0
        pen = p.k_P * h * P
        if damp:
            pen = pen + p.c_P * h * np.einsum("bij,bj->bi", H, Gd)
        w_tr = h * H.sum(axis=2)
        act = (w_tr > 0) & (pen > 0)
        FN = np.where(act, pen, 0.0)
        wact = np.where(act, w_tr, 0.0)
        if not jacobians:
            return FN, wact, act, None
        hh = h[:, :, None]
        dFN_dg = p.k_P * hh * H
        if damp:
            dFN_dg = dFN_dg + p.c_P * hh * np.einsum("bijl,bj->bil", dH, Gd)
        dFN_dgd = p.c_P * hh * H
        dw_dg = hh * dH.sum(axis=2)
        a3 = act[:, :, None]
        return FN, wact, act, (np.where(a3, dFN_dg, 0.0), np.where(a3, dFN_dgd, 0.0), np.where(a3, dw_dg, 0.0))

    def set_anchors(self, q_full):
        """Put every stick anchor at the current position (zero tangential spring force)."""
        _, _, d, _, _ = self._kinematics(q_full, np.zeros_like(q_full))
        theta = q_full[self.idx[:, 10]]
        self.anchor = np.arctan2(d[:, 1], d[:, 0]) - theta

    def _slip(self, d, theta, sel):
        """Slip R (phi - theta - anchor) of the pairs ``sel``; a NaN anchor (the point was out of
        contact at the last committed step) counts as zero slip."""
        phi = np.arctan2(d[:, 1], d[:, 0]) - theta - self.anchor[sel]
        phi = (phi + np.pi) % (2 * np.pi) - np.pi
        return self.R[sel] * np.nan_to_num(phi, nan=0.0)

    def add_forces(self, f, q_full, v_full, *, friction=None):
        """Add the contact forces to ``f`` (full coordinates, in place): ``evaluate(...).Q``
        computed by the compiled kernel when it is available (kernels.py), else by evaluate."""
        p = self.params
        law = p.friction if friction is None else friction
        if not kernels.AVAILABLE:
            f += self.evaluate(q_full, v_full, friction=law).Q
            return f
        kernels.contact_forces(f, np.ascontiguousarray(q_full, dtype=float),
                               np.ascontiguousarray(v_full, dtype=float), self._k_conn, self._k_Nc,
                               self._k_L, self._k_wpts, self._k_pdofs, self._k_R, self.anchor,
                               float(p.k_P), float(p.c_P), float(p.mu), kernels.LAW_CODES[law],
                               float(p.v_reg), float(p.k_T), float(p.c_T),
                               kernels.SCHEME_CODES[p.scheme])
        return f

    def stiffness_triplets(self, q_full):
        """dQ/dq at rest (v = 0) as COO triplets (full numbering): ``evaluate(q_full, 0,
        jacobians=True, velocity=False).dQdq`` by the compiled kernel
        (:func:`beltid.ancf.kernels.contact_stiffness`; the static and modal tangents of every
        drive solve, ~10 per solve)."""
        p = self.params
        return kernels.contact_stiffness(np.ascontiguousarray(q_full, dtype=float), self._k_conn,
                                         self._k_Nc, self._k_L, self._k_wpts, self._k_pdofs,
                                         self._k_R, self.anchor, float(p.k_P), float(p.mu),
                                         kernels.LAW_CODES[p.friction], float(p.k_T),
                                         kernels.SCHEME_CODES[p.scheme])

    def update_state(self, q_full, v_full, *, compiled=None):
        """Commit the penalty-stick anchors after an accepted time step (sliding drags the anchor to
        the friction cone, lift-off removes it, landing sets it). No-op for the other laws.
        ``compiled``: use the kernel (default: when available)."""
        p = self.params
        if p.friction != "penalty-stick":
            return
        if kernels.AVAILABLE if compiled is None else compiled:
            anchor = np.array(self.anchor, dtype=float)   # a new array: variants share the old one
            kernels.update_anchors(anchor, np.ascontiguousarray(q_full, dtype=float),
                                   np.ascontiguousarray(v_full, dtype=float),
                                   self._k_conn, self._k_Nc, self._k_L, self._k_wpts, self._k_pdofs,
                                   self._k_R, float(p.k_P), float(p.c_P), float(p.mu), float(p.k_T),
                                   kernels.SCHEME_CODES[p.scheme])
            self.anchor = anchor
            return
        _, vl, d, dd, rho = self._kinematics(q_full, v_full)
        theta = q_full[self.idx[:, 10]]
        g = self.R - rho
        n = d / rho[:, None]
        gd = -np.einsum("pi,pi->p", n, dd)
        FN = np.zeros(self.n_pairs)
        wact = np.zeros(self.n_pairs)
        blk, cand = self._candidates(g)
        if cand.size:
            FNc, wc, _, _ = self._normal_law(blk, g[cand], gd[cand])
            FN[cand], wact[cand] = FNc.ravel(), wc.ravel()
        phi_now = np.arctan2(d[:, 1], d[:, 0]) - theta
        sel = np.arange(self.n_pairs)
        s = self._slip(d, theta, sel)
        on = FN > 0
        wk = np.where(on, wact, 1.0) * p.k_T
        FT = -wk * s
        cap = p.mu * FN
        slide = np.abs(FT) > cap
        s_new = np.where(slide, np.sign(s) * cap / wk, s)
        new_anchor = phi_now - s_new / self.R
        self.anchor = np.where(on, new_anchor, np.nan)

    # ------------------------------------------------------------------------------------------
    def evaluate(self, q_full, v_full, *, jacobians=False, friction=None,
                 velocity=True) -> ContactResult:
        """Contact forces Q (full coordinates) of every pair, and with ``jacobians`` their
        derivatives dQ/dq and (with ``velocity``; else None) dQ/dv as COO triplets."""
        p = self.params
        law = p.friction if friction is None else friction
        ql, vl, d, dd, rho = self._kinematics(q_full, v_full)
        g = self.R - rho
        blk, cand = self._candidates(g)
        Q = np.zeros(self.n_full)
        res = ContactResult(Q)
        if cand.size == 0:
            if jacobians:
                e = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
                res.dQdq, res.dQdv = e, e
            res.info = {"n_active": 0, "max_penetration": float(max(g.max(initial=-np.inf), 0.0))}
            return res
        nb, m = blk.size, self.n_pt
        d, dd, rho, g = d[cand], dd[cand], rho[cand], g[cand]
        B = self.B[cand]
        idx = self.idx[cand]
        R = self.R[cand]
        n = d / rho[:, None]
        t = _J(n)
        gd = -np.einsum("pi,pi->p", n, dd)
        FN, w, act, jac = self._normal_law(blk, g, gd, jacobians)
        FN, w, act = FN.ravel(), w.ravel(), act.ravel()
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
            spring = p.k_T * s + p.c_T * sd
            trial = -w * spring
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
        dFN_dg, dFN_dgd, dw_dg = jac
        inv_rho = 1.0 / rho
        ddt = np.einsum("pi,pi->p", dd, t)
        ddn = np.einsum("pi,pi->p", dd, n)
        # dg/dq = -B^T n,  d(dg/dt)/dq = -(dd.t/rho) B^T t,  d(dg/dt)/dv = -B^T n ; the points of a
        # block share the local coordinates, so the couplings dF_i/dg_j stay inside the block
        Bn_b = Bn.reshape(nb, m, 11)
        dgd_dq = (-(ddt * inv_rho)[:, None] * Bt).reshape(nb, m, 11)
        dFN_dq = (-np.einsum("bij,bjk->bik", dFN_dg, Bn_b) + np.einsum("bij,bjk->bik", dFN_dgd, dgd_dq)).reshape(-1, 11)
        dFN_dv = (-np.einsum("bij,bjk->bik", dFN_dgd, Bn_b)).reshape(-1, 11) if velocity else None
        dw_dq = (-np.einsum("bij,bjk->bik", dw_dg, Bn_b)).reshape(-1, 11)
        # normal part: B^T [ n dFN/dd + FN t t^T / rho ] B
        Kq = np.einsum("pi,pj->pij", Bn, dFN_dq) + (FN * inv_rho)[:, None, None] * np.einsum("pi,pj->pij", Bt, Bt)
        Kv = np.einsum("pi,pj->pij", Bn, dFN_dv) if velocity else None
        if law == "regularised":
            sech2 = 1.0 - h * h
            dh = sech2 / p.v_reg
            dvrel_dq = -(ddn * inv_rho)[:, None] * Bt          # (dd . dt/dd) B
            dvrel_dv = a
            dFT_dq = -p.mu * (h[:, None] * dFN_dq + (FN * dh)[:, None] * dvrel_dq)
            if velocity:
                dFT_dv = -p.mu * (h[:, None] * dFN_dv + (FN * dh)[:, None] * dvrel_dv)
            # d(B^T t)/dq = B^T dt/dd B with dt/dd = -n t^T / rho
            da_dq = -inv_rho[:, None, None] * np.einsum("pi,pj->pij", Bn, Bt)
            Kq += np.einsum("pi,pj->pij", a, dFT_dq) + FT[:, None, None] * da_dq
            if velocity:
                Kv += np.einsum("pi,pj->pij", a, dFT_dv)
        elif law == "penalty-stick":
            # d(b)/dq = R B^T d(t/rho)/dd B,  d(t/rho)/dd = -(n t^T + t n^T)/rho^2
            db_dq = -(R * inv_rho**2)[:, None, None] * (np.einsum("pi,pj->pij", Bn, Bt)
                                                       + np.einsum("pi,pj->pij", Bt, Bn))
            # d(sd)/dq = v^T db/dq  (sd = b . v)
            dsd_dq = np.einsum("pij,pi->pj", db_dq, vl[cand])
            dtrial_dq = -w[:, None] * (p.k_T * b + p.c_T * dsd_dq) - spring[:, None] * dw_dq
            dtrial_dv = -w[:, None] * p.c_T * b
            sgn = np.sign(trial)[:, None]
            dFT_dq = np.where(stick[:, None], dtrial_dq, p.mu * sgn * dFN_dq)
            if velocity:
                dFT_dv = np.where(stick[:, None], dtrial_dv, p.mu * sgn * dFN_dv)
                dFT_dv = np.where(act[:, None], dFT_dv, 0.0)
            dFT_dq = np.where(act[:, None], dFT_dq, 0.0)
            Kq += np.einsum("pi,pj->pij", b, dFT_dq) + FT[:, None, None] * db_dq
            if velocity:
                Kv += np.einsum("pi,pj->pij", b, dFT_dv)
        rows = np.broadcast_to(idx[:, :, None], Kq.shape).ravel()
        cols = np.broadcast_to(idx[:, None, :], Kq.shape).ravel()
        res.dQdq = (rows, cols, Kq.ravel())
        res.dQdv = (rows, cols, Kv.ravel()) if velocity else None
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
