"""Compiled residual kernels: the belt's element forces and the pulley contact forces in one pass.

Why this module exists
----------------------
A time integrator evaluates the residual (forces only, no tangent) once or twice per step, some
10^4 times for 0.5 s of the drive. The numpy formulation in element.py and contact.py is the
reference: vectorised over elements, Gauss points and contact points, but at 32 elements each
array holds a few hundred numbers, so its cost is the ~150 numpy calls per evaluation (~2 us
each), not arithmetic (measured: 0.45 ms per evaluation, NOTES.md). No library evaluates ANCF
cable forces with penalty-stick pulley contact, so the same equations are written here once more
as scalar loops and compiled with numba (``@njit(cache=True)``): one call per evaluation, a few
microseconds. Tangents (rarely needed by the integrators, which reuse factorisations) stay in
numpy, except the contact stiffness at rest (``contact_stiffness``): every drive solve of a fit
assembles ~10 static and modal tangents, and the contact part was 3.1 of their 4.2 ms.

The kernels compute exactly what ``ElementSet.axial_forces`` + the bending and Rayleigh terms
(docs/model.md (4)-(7)) and ``Contact.evaluate(...).Q`` / ``Contact.update_state`` compute (law (9),
the continuous or the point scheme, friction "none", "regularised" or "penalty-stick"); tests
compare the two to round-off (tests/ancf/test_kernels.py).

Compilation: on first use after installing, numba compiles the kernels and caches them next to
this file (``__pycache__``; measured: ~4 s for the forces, ~7 s more for the generalised-alpha
step, ~5 s for the contact stiffness); later processes load them in ~0.2 s.

Selection: numba is a dependency; if it cannot be imported, or the environment variable
``BELTID_KERNELS=numpy`` is set, :data:`AVAILABLE` is False and the numpy reference runs (the same
numbers, slower). ``BELTID_KERNELS`` is read once at import.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # numba is a declared dependency; the numpy reference path covers a broken install
    if os.environ.get("BELTID_KERNELS", "").strip().lower() == "numpy":
        raise ImportError("BELTID_KERNELS=numpy")
    from numba import njit
    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised only without numba
    AVAILABLE = False

    def njit(*args, **kwargs):
        def wrap(f):
            return f
        return wrap if not (args and callable(args[0])) else args[0]

LAW_CODES = {"none": 0, "regularised": 1, "penalty-stick": 2, "lcp": 0}
SCHEME_CODES = {"continuous": 0, "points": 1}


@njit(cache=True)
def belt_forces(f, q, v, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh):
    """Subtract the belt's internal forces from ``f`` (full coordinates, in place).

    Per element e (8 coordinates at ``conn[e]``) and Gauss point g: the axial (4) and
    Kelvin-Voigt (5) force ``(EA eps + cA deps/dt) wL dN_a r'``, then the bending force (6)
    ``KMe[e] e`` and, with ``use_rayleigh``, the Rayleigh force ``CRe[e] de/dt`` (7)."""
    n_el, n_g = dN.shape[0], dN.shape[1]
    e = np.empty(8)
    ed = np.empty(8)
    fe = np.empty(8)
    for j in range(n_el):
        for a in range(8):
            e[a] = q[conn[j, a]]
            ed[a] = v[conn[j, a]]
            fe[a] = 0.0
        for g in range(n_g):
            rx = 0.0
            ry = 0.0
            for a in range(4):
                rx += dN[j, g, a] * e[2 * a]
                ry += dN[j, g, a] * e[2 * a + 1]
            eps = 0.5 * (rx * rx + ry * ry - 1.0)
            s = EA[j] * wL[j, g] * eps
            if use_cd:
                rdx = 0.0
                rdy = 0.0
                for a in range(4):
                    rdx += dN[j, g, a] * ed[2 * a]
                    rdy += dN[j, g, a] * ed[2 * a + 1]
                s += cA[j] * wL[j, g] * (rx * rdx + ry * rdy)
            for a in range(4):
                fe[2 * a] += s * dN[j, g, a] * rx
                fe[2 * a + 1] += s * dN[j, g, a] * ry
        for a in range(8):
            acc = fe[a]
            for b in range(8):
                acc += KMe[j, a, b] * e[b]
            if use_rayleigh:
                for b in range(8):
                    acc += CRe[j, a, b] * ed[b]
            f[conn[j, a]] -= acc


@njit(cache=True)
def _block_far(q, conn, j, cx, cy, R, L):
    """True when no point of element j can touch the disc (centre c, radius R): a point at xi is
    within the arc length xi L |r'| of node 1 and (1 - xi) L |r'| of node 2, so with the stretch
    |r'| < 2 every point is at least (d1 + d2)/2 - L from the centre (d: node distances)."""
    x1 = q[conn[j, 0]] - cx
    y1 = q[conn[j, 1]] - cy
    x2 = q[conn[j, 4]] - cx
    y2 = q[conn[j, 5]] - cy
    return 0.5 * (math.sqrt(x1 * x1 + y1 * y1) + math.sqrt(x2 * x2 + y2 * y2)) - L > R


@njit(cache=True)
def _block_kinematics(q, v, conn, Nc, j, ix, iy, R, gx, gy, dx, dy, ddx, ddy, rho):
    """Positions relative to the pulley centre, gaps and their rates of the m contact points of
    element j; returns whether any point penetrates."""
    m = Nc.shape[1]
    cx, cy = q[ix], q[iy]
    cvx, cvy = v[ix], v[iy]
    any_pen = False
    for i in range(m):
        x = 0.0
        y = 0.0
        xd = 0.0
        yd = 0.0
        for a in range(4):
            na = Nc[j, i, a]
            x += na * q[conn[j, 2 * a]]
            y += na * q[conn[j, 2 * a + 1]]
            xd += na * v[conn[j, 2 * a]]
            yd += na * v[conn[j, 2 * a + 1]]
        dx[i] = x - cx
        dy[i] = y - cy
        ddx[i] = xd - cvx
        ddy[i] = yd - cvy
        rho[i] = math.sqrt(dx[i] * dx[i] + dy[i] * dy[i])
        gx[i] = R - rho[i]
        gy[i] = -(dx[i] * ddx[i] + dy[i] * ddy[i]) / rho[i]   # dg/dt = -n . dd
        if gx[i] > 0.0:
            any_pen = True
    return any_pen


@njit(cache=True)
def _normal_law(G, Gd, h, w0, k_P, c_P, scheme, FN, wact, P, Hd, Ho):
    """Normal forces F_N and active tributary lengths of one block (m points): the continuous
    scheme (exact penalty integral over the linear interpolant of the gaps, contact.py) or the
    point scheme (law (9) with trapezoidal weights ``w0``). ``P``, ``Hd``, ``Ho``: scratch (m,)."""
    m = G.shape[0]
    if scheme == 1:
        for i in range(m):
            pen = k_P * G[i] + c_P * Gd[i]
            if G[i] > 0.0 and pen > 0.0:
                FN[i] = w0[i] * pen
                wact[i] = w0[i]
            else:
                FN[i] = 0.0
                wact[i] = 0.0
        return
    for i in range(m):        # Ho[s] = H[s, s+1] = H[s+1, s]
        P[i] = 0.0
        Hd[i] = 0.0
        Ho[i] = 0.0
    for s in range(m - 1):
        a = G[s]
        b = G[s + 1]
        if a > 0.0 and b > 0.0:
            P[s] += (2 * a + b) / 6
            P[s + 1] += (a + 2 * b) / 6
            Hd[s] += 1.0 / 3
            Hd[s + 1] += 1.0 / 3
            Ho[s] = 1.0 / 6
        elif a > 0.0:
            u = a / (a - b)
            P[s] += a * (u / 2 - u * u / 6)
            P[s + 1] += a * u * u / 6
            Hd[s] += u - u * u + u * u * u / 3
            Hd[s + 1] += u * u * u / 3
            Ho[s] = u * u / 2 - u * u * u / 3
        elif b > 0.0:
            u = b / (b - a)
            P[s + 1] += b * (u / 2 - u * u / 6)
            P[s] += b * u * u / 6
            Hd[s + 1] += u - u * u + u * u * u / 3
            Hd[s] += u * u * u / 3
            Ho[s] = u * u / 2 - u * u * u / 3
    for i in range(m):
        pen = k_P * h * P[i]
        wt = Hd[i]
        if c_P != 0.0:
            hg = Hd[i] * Gd[i]
            if i > 0:
                hg += Ho[i - 1] * Gd[i - 1]
            if i < m - 1:
                hg += Ho[i] * Gd[i + 1]
            pen += c_P * h * hg
        if i > 0:
            wt += Ho[i - 1]
        if i < m - 1:
            wt += Ho[i]
        wt *= h
        if wt > 0.0 and pen > 0.0:
            FN[i] = pen
            wact[i] = wt
        else:
            FN[i] = 0.0
            wact[i] = 0.0


@njit(cache=True)
def _scratch(m):
    """Per-block work arrays (m,) of the contact kernels: gaps and rates, relative positions and
    velocities, distances, normal forces, active lengths, trapezoidal weights, and the segment
    integrals of the continuous scheme."""
    return (np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
            np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m),
            np.empty(m))


@njit(cache=True)
def _block_normal(q, v, conn, Nc, j, ix, iy, R, Lel, w_pts, k_P, c_P, scheme,
                  G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho):
    """Kinematics and normal law of block (element j, disc): returns whether a point penetrates
    (else FN, wact are left undefined)."""
    if not _block_kinematics(q, v, conn, Nc, j, ix, iy, R, G, Gd, dx, dy, ddx, ddy, rho):
        return False
    for i in range(Nc.shape[1]):
        w0[i] = Lel[j] * w_pts[i]
    _normal_law(G, Gd, Lel[j] / (Nc.shape[1] - 1), w0, k_P, c_P, scheme, FN, wact, P, Hd, Ho)
    return True


@njit(cache=True)
def _wrap_angle(phi):
    return (phi + math.pi) % (2 * math.pi) - math.pi


@njit(cache=True)
def contact_forces(f, q, v, conn, Nc, Lel, w_pts, pdofs, radii, anchor,
                   k_P, c_P, mu, law, v_reg, k_T, c_T, scheme):
    """Add the contact forces of every (pulley, element) block with a penetrating point to ``f``
    (full coordinates, in place): ``F_N B^T n + F_T b`` (contact.py, law (9)). ``law``: 0 none,
    1 regularised, 2 penalty-stick (anchors ``anchor``, pairs ordered (pulley, element, point))."""
    n_pul = pdofs.shape[0]
    n_el, m = Nc.shape[0], Nc.shape[1]
    G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho = _scratch(m)
    for p in range(n_pul):
        ix, iy, ith = pdofs[p, 0], pdofs[p, 1], pdofs[p, 2]
        R = radii[p]
        theta, omega = q[ith], v[ith]
        for j in range(n_el):
            if _block_far(q, conn, j, q[ix], q[iy], R, Lel[j]):
                continue
            if not _block_normal(q, v, conn, Nc, j, ix, iy, R, Lel, w_pts, k_P, c_P, scheme,
                                 G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho):
                continue
            for i in range(m):
                if FN[i] <= 0.0:
                    continue
                nx, ny = dx[i] / rho[i], dy[i] / rho[i]
                tx, ty = -ny, nx
                # generalised force: FN B^T n + FT (scale_t B^T t - R_t e_theta)
                fx, fy = FN[i] * nx, FN[i] * ny
                ftheta = 0.0
                if law == 1:
                    vrel = tx * ddx[i] + ty * ddy[i] - R * omega
                    FT = -mu * FN[i] * math.tanh(vrel / v_reg)
                    fx += FT * tx
                    fy += FT * ty
                    ftheta = -FT * R
                elif law == 2:
                    pair = (p * n_el + j) * m + i
                    if math.isnan(anchor[pair]):   # no anchor yet (see update_anchors): s = 0
                        s = 0.0
                    else:
                        s = R * _wrap_angle(math.atan2(dy[i], dx[i]) - theta - anchor[pair])
                    sc = R / rho[i]
                    sd = sc * (tx * ddx[i] + ty * ddy[i]) - R * omega
                    trial = -wact[i] * (k_T * s + c_T * sd)
                    cap = mu * FN[i]
                    if abs(trial) <= cap:
                        FT = trial
                    elif trial > 0.0:
                        FT = cap
                    elif trial < 0.0:
                        FT = -cap
                    else:
                        FT = 0.0
                    fx += FT * sc * tx
                    fy += FT * sc * ty
                    ftheta = -FT * R
                for a in range(4):
                    na = Nc[j, i, a]
                    f[conn[j, 2 * a]] += na * fx
                    f[conn[j, 2 * a + 1]] += na * fy
                f[ix] -= fx
                f[iy] -= fy
                f[ith] += ftheta


@njit(cache=True)
def _weight_slopes(G, h, scheme, S):
    """dw_i/dG_l (m, m) of the active tributary lengths w_i = h sum_j H_ij of one block (the
    continuous scheme's segment integrals, contact.py ``segment_integrals``: the sum over j of
    dH_ij/dG_l); zero for the point scheme."""
    m = G.shape[0]
    for i in range(m):
        for l in range(m):
            S[i, l] = 0.0
    if scheme == 1:
        return
    for s in range(m - 1):
        a = G[s]
        b = G[s + 1]
        if (a > 0.0) == (b > 0.0):
            continue                       # both in or both out: H is constant in the gaps
        D2 = (a - b) * (a - b)
        # u: the active fraction from the penetrating end; its row takes d(near + mid)/du = 1 - u,
        # the other end's row d(far + mid)/du = u (near = u - u^2 + u^3/3, mid = u^2/2 - u^3/3,
        # far = u^3/3: contact.py segment_integrals)
        if a > 0.0:
            u, du_da, du_db = a / (a - b), -b / D2, a / D2
            wa, wb = 1.0 - u, u
        else:
            u, du_da, du_db = b / (b - a), b / D2, -a / D2
            wa, wb = u, 1.0 - u
        S[s, s] += wa * du_da
        S[s, s + 1] += wa * du_db
        S[s + 1, s] += wb * du_da
        S[s + 1, s + 1] += wb * du_db
    for i in range(m):
        for l in range(m):
            S[i, l] *= h


@njit(cache=True)
def contact_stiffness(q, conn, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, mu, law, k_T, scheme):
    """dQ/dq of the contact forces at rest (v = 0): what ``Contact.evaluate(q, 0,
    jacobians=True, velocity=False).dQdq`` computes, the same triplets in the same order (every
    pair of each (pulley, element) block with a penetrating point, 11 x 11 local coordinates:
    the element's 8, the pulley centre and angle). At rest the gap rates, the slip rates and the
    regularised law's friction vanish, so only the normal law, its tributary lengths and the
    penalty-stick spring remain. Measured at 96 elements: 0.1 ms against 3.1 ms for numpy; a
    static or modal tangent took 4.2 ms, of which this was 3.1."""
    n_pul = pdofs.shape[0]
    n_el, m = Nc.shape[0], Nc.shape[1]
    G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho = _scratch(m)
    zero = np.zeros(q.size)
    n_blk = 0
    for p in range(n_pul):
        ix, iy = pdofs[p, 0], pdofs[p, 1]
        for j in range(n_el):
            if _block_far(q, conn, j, q[ix], q[iy], radii[p], Lel[j]):
                continue
            if _block_kinematics(q, zero, conn, Nc, j, ix, iy, radii[p], G, Gd, dx, dy, ddx, ddy,
                                 rho):
                n_blk += 1
    n_c = n_blk * m
    rows = np.empty(n_c * 121, dtype=np.int64)
    cols = np.empty(n_c * 121, dtype=np.int64)
    vals = np.empty(n_c * 121)
    dFg = np.empty((m, m))
    Sw = np.empty((m, m))
    Bn = np.empty((m, 11))
    Bt = np.empty((m, 11))
    idx = np.empty(11, dtype=np.int64)
    dFq = np.empty(11)
    dwq = np.empty(11)
    b = np.empty(11)
    dFT = np.empty(11)
    k = 0
    for p in range(n_pul):
        ix, iy, ith = pdofs[p, 0], pdofs[p, 1], pdofs[p, 2]
        R = radii[p]
        theta = q[ith]
        for j in range(n_el):
            if _block_far(q, conn, j, q[ix], q[iy], R, Lel[j]):
                continue
            if not _block_normal(q, zero, conn, Nc, j, ix, iy, R, Lel, w_pts, k_P, 0.0, scheme,
                                 G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho):
                continue
            h = Lel[j] / (m - 1)
            # dF_N/dG (tridiagonal k_P h H; diagonal k_P w for points), rows of inactive points 0
            for i in range(m):
                for l in range(m):
                    dFg[i, l] = 0.0
                if wact[i] <= 0.0:
                    continue
                if scheme == 1:
                    dFg[i, i] = k_P * wact[i]
                else:
                    dFg[i, i] = k_P * h * Hd[i]
                    if i > 0:
                        dFg[i, i - 1] = k_P * h * Ho[i - 1]
                    if i < m - 1:
                        dFg[i, i + 1] = k_P * h * Ho[i]
            _weight_slopes(G, h, scheme, Sw)
            for a in range(8):
                idx[a] = conn[j, a]
            idx[8], idx[9], idx[10] = ix, iy, ith
            for i in range(m):
                nx, ny = dx[i] / rho[i], dy[i] / rho[i]
                tx, ty = -ny, nx
                for a in range(4):
                    na = Nc[j, i, a]
                    Bn[i, 2 * a], Bn[i, 2 * a + 1] = na * nx, na * ny
                    Bt[i, 2 * a], Bt[i, 2 * a + 1] = na * tx, na * ty
                Bn[i, 8], Bn[i, 9], Bn[i, 10] = -nx, -ny, 0.0
                Bt[i, 8], Bt[i, 9], Bt[i, 10] = -tx, -ty, 0.0
            for i in range(m):
                act = wact[i] > 0.0
                for c in range(11):
                    acc_f = 0.0
                    acc_w = 0.0
                    for l in range(m):
                        acc_f -= dFg[i, l] * Bn[l, c]
                        acc_w -= Sw[i, l] * Bn[l, c]
                    dFq[c] = acc_f
                    dwq[c] = acc_w if act else 0.0
                fr = FN[i] / rho[i]
                FT = 0.0
                use_T = False
                if law == 2 and act:
                    pair = (p * n_el + j) * m + i
                    if math.isnan(anchor[pair]):
                        s = 0.0
                    else:
                        s = R * _wrap_angle(math.atan2(dy[i], dx[i]) - theta - anchor[pair])
                    sc = R / rho[i]
                    for c in range(11):
                        b[c] = sc * Bt[i, c]
                    b[10] -= R
                    spring = k_T * s
                    trial = -wact[i] * spring
                    cap = mu * FN[i]
                    sgn = 1.0 if trial > 0.0 else (-1.0 if trial < 0.0 else 0.0)
                    if abs(trial) <= cap:
                        FT = trial
                        for c in range(11):
                            dFT[c] = -wact[i] * k_T * b[c] - spring * dwq[c]
                    else:
                        FT = sgn * cap
                        for c in range(11):
                            dFT[c] = mu * sgn * dFq[c]
                    use_T = True
                g2 = R / (rho[i] * rho[i])
                for r in range(11):
                    for c in range(11):
                        v = Bn[i, r] * dFq[c] + fr * Bt[i, r] * Bt[i, c]
                        if use_T:
                            v += b[r] * dFT[c] - FT * g2 * (Bn[i, r] * Bt[i, c] + Bt[i, r] * Bn[i, c])
                        rows[k] = idx[r]
                        cols[k] = idx[c]
                        vals[k] = v
                        k += 1
    return rows, cols, vals


@njit(cache=True)
def update_anchors(anchor, q, v, conn, Nc, Lel, w_pts, pdofs, radii, k_P, c_P, mu, k_T, scheme):
    """Penalty-stick anchors after an accepted step (Contact.update_state, the same rule): sliding
    points are dragged to the friction cone, points out of contact get NaN ("no anchor"), a point
    in contact without an anchor gets one at its current angle. Blocks that cannot touch the disc
    (``_block_far``) are not evaluated."""
    n_pul = pdofs.shape[0]
    n_el, m = Nc.shape[0], Nc.shape[1]
    G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho = _scratch(m)
    for p in range(n_pul):
        ix, iy, ith = pdofs[p, 0], pdofs[p, 1], pdofs[p, 2]
        R = radii[p]
        theta = q[ith]
        for j in range(n_el):
            if _block_far(q, conn, j, q[ix], q[iy], R, Lel[j]):
                for i in range(m):
                    anchor[(p * n_el + j) * m + i] = np.nan
                continue
            pen_any = _block_normal(q, v, conn, Nc, j, ix, iy, R, Lel, w_pts, k_P, c_P, scheme,
                                    G, Gd, dx, dy, ddx, ddy, rho, FN, wact, w0, P, Hd, Ho)
            for i in range(m):
                pair = (p * n_el + j) * m + i
                if not pen_any or FN[i] <= 0.0:
                    anchor[pair] = np.nan
                    continue
                phi_now = math.atan2(dy[i], dx[i]) - theta
                if math.isnan(anchor[pair]):
                    anchor[pair] = phi_now
                    continue
                s = R * _wrap_angle(phi_now - anchor[pair])
                wk = wact[i] * k_T
                FT = -wk * s
                cap = mu * FN[i]
                if abs(FT) > cap:
                    sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
                    s = sgn * cap / wk
                anchor[pair] = phi_now - s / R


@njit(cache=True)
def free_forces(out, q, v, base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
                has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law, v_reg, k_T,
                c_T, scheme):
    """``out`` = f at the free DOFs (MechanicalSystem.forces): the free-DOF state ``q``, ``v``
    expanded over ``base`` (fixed DOFs keep its values, zero rates), the external force ``Q``
    (full), minus the belt forces, plus the contact forces -- in one call."""
    n = base.shape[0]
    qf = base.copy()
    vf = np.zeros(n)
    for k in range(free.shape[0]):
        qf[free[k]] = q[k]
        vf[free[k]] = v[k]
    f = Q.copy()
    belt_forces(f, qf, vf, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh)
    if has_contact:
        contact_forces(f, qf, vf, conn, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law,
                       v_reg, k_T, c_T, scheme)
    for k in range(free.shape[0]):
        out[k] = f[free[k]]


# contact arguments of free_forces for a system without pulleys (typed like the real ones)
NO_CONTACT = (np.zeros((1, 2, 4)), np.ones(1), np.ones(2), np.zeros((0, 3), dtype=np.int64),
              np.ones(0), np.zeros(0), 0.0, 0.0, 0.0, 0, 1.0, 0.0, 0.0, 0)


# ------------------------------------------------------------------------------------------------
# the Newton evaluation of the implicit integrators: residual, sparse LU solve, scaled norm
# ------------------------------------------------------------------------------------------------

def lu_arrays(lu):
    """The factors of a scipy ``SuperLU`` (``Pr A Pc = L U``) as flat arrays for
    :func:`lu_solve`: perm_r, perm_c, strictly lower L (CSC; unit diagonal), strictly upper U (CSC)
    and U's diagonal. SuperLU's own solve costs ~10 us of call overhead at 130 DOFs; the
    triangular sweeps themselves are ~2 us."""
    import scipy.sparse as sp

    Lc = sp.tril(lu.L, k=-1, format="csc")
    Uc = sp.triu(lu.U, k=1, format="csc")
    return (np.ascontiguousarray(lu.perm_r, dtype=np.int64), np.ascontiguousarray(lu.perm_c, dtype=np.int64),
            Lc.indptr.astype(np.int64), Lc.indices.astype(np.int64), Lc.data.astype(float),
            Uc.indptr.astype(np.int64), Uc.indices.astype(np.int64), Uc.data.astype(float),
            np.ascontiguousarray(lu.U.diagonal(), dtype=float))


@njit(cache=True)
def lu_solve(b, x, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud):
    """x = A^-1 b with ``Pr A Pc = L U`` (scipy's SuperLU convention: y[perm_r] = b, forward
    and backward sweeps, x = w[perm_c])."""
    n = b.shape[0]
    y = np.empty(n)
    for k in range(n):
        y[perm_r[k]] = b[k]
    for j in range(n):
        yj = y[j]
        if yj != 0.0:
            for k in range(Lp[j], Lp[j + 1]):
                y[Li[k]] -= Lx[k] * yj
    for j in range(n - 1, -1, -1):
        y[j] /= Ud[j]
        yj = y[j]
        if yj != 0.0:
            for k in range(Up[j], Up[j + 1]):
                y[Ui[k]] -= Ux[k] * yj
    for k in range(n):
        x[k] = y[perm_c[k]]


@njit(cache=True)
def newton_correction(r, weight, dq, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud):
    """dq = -A^-1 r; returns the scaled size max_i |dq_i| weight_i (inf when not finite)."""
    lu_solve(r, dq, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud)
    err = 0.0
    for k in range(dq.shape[0]):
        dq[k] = -dq[k]
        e = abs(dq[k]) * weight[k]
        if not (e <= err):          # also catches NaN
            err = e if e == e else np.inf
    return err


@njit(cache=True)
def ga_residual_correction(qq, q_hat, v_hat, cM, cC, weight, r, dq, Mp, Mi, Mx,
                           perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud,
                           base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
                           has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law,
                           v_reg, k_T, c_T, scheme):
    """One Newton evaluation of the generalised-alpha step (integrate._GAStepper): the residual
    ``r = M cM (qq - q_hat) - f(qq, v_hat + cC (qq - q_hat))`` (M in CSC: Mp, Mi, Mx), the
    correction ``dq = -A^-1 r`` with the factorised iteration matrix, and its scaled size."""
    n = qq.shape[0]
    dqh = qq - q_hat
    vv = v_hat + cC * dqh
    f = np.empty(n)
    free_forces(f, qq, vv, base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
                has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law, v_reg, k_T,
                c_T, scheme)
    for k in range(n):
        r[k] = -f[k]
    for j in range(n):
        a = cM * dqh[j]
        for k in range(Mp[j], Mp[j + 1]):
            r[Mi[k]] += Mx[k] * a
    return newton_correction(r, weight, dq, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud)


# the state arithmetic of one generalised-alpha step (Arnold-Bruls form, integrate._GAStepper),
# written as array expressions: numba fuses them into one loop each; without numba they run as
# the same numpy code
@njit(cache=True)
def ga_predict(q, v, acc, a_aux, h, am, af, beta, gamma, cM, atol, rtol):
    """``w``, ``q_hat``, ``v_hat`` (the parts of q_{n+1}, v_{n+1} known at t_n), the predictor
    ``q1`` (qdd_{n+1} = qdd_n) and the Newton weights 1/(atol + rtol max(|q|, |q1|))."""
    w = (af * acc - am * a_aux) / (1.0 - am)
    q_hat = q + h * v + h * h * ((0.5 - beta) * a_aux + beta * w)
    v_hat = v + h * ((1.0 - gamma) * a_aux + gamma * w)
    q1 = q_hat + acc / cM
    weight = 1.0 / (atol + rtol * np.maximum(np.abs(q), np.abs(q1)))
    return w, q_hat, v_hat, q1, weight


@njit(cache=True)
def ga_finish(q1, dq, q_hat, v_hat, w, cM, cC, af, am):
    """The converged step: q_{n+1} = q1 + dq, its acceleration, velocity and auxiliary
    acceleration, and whether all are finite."""
    qn = q1 + dq
    acc1 = cM * (qn - q_hat)
    v1 = v_hat + cC * (qn - q_hat)
    a1 = w + (1.0 - af) / (1.0 - am) * acc1
    ok = bool(np.all(np.isfinite(qn))) and bool(np.all(np.isfinite(v1)))
    return ok, qn, v1, acc1, a1


@njit(cache=True)
def free_accel(a, q, v, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud,
               base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
               has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law, v_reg, k_T,
               c_T, scheme):
    """Accelerations ``a = M^-1 f(q, v)`` of the explicit integrators (M factorised: the LU
    arrays of :func:`lu_arrays`), in one call."""
    f = np.empty(q.shape[0])
    free_forces(f, q, v, base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
                has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law, v_reg, k_T,
                c_T, scheme)
    lu_solve(f, a, perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud)


@njit(cache=True)
def ga_step(q, v, acc, a_aux, h, am, af, beta, gamma, cM, cC, atol, rtol, theta_refresh,
            max_newton, q1_out, v1_out, acc1_out, a1_out, Mp, Mi, Mx,
            perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud,
            base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
            has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu, law, v_reg, k_T,
            c_T, scheme):
    """The common case of one generalised-alpha step in one call: simplified Newton with the
    current (stale) factorisation, full corrections, while each one contracts by at most
    ``theta_refresh`` -- exactly the branch integrate._GAStepper.step takes then, with the same
    stopping rules. Returns ``(status, n_eval, err)``: status 1 converged (the new state is in
    the ``*_out`` arrays), 0 when the step needs what only the Python driver does (a new
    factorisation, a damped correction, a failure); the caller then redoes the step there."""
    n = q.shape[0]
    w, q_hat, v_hat, q1, weight = ga_predict(q, v, acc, a_aux, h, am, af, beta, gamma, cM, atol, rtol)
    r = np.empty(n)
    dq = np.empty(n)
    err = ga_residual_correction(q1, q_hat, v_hat, cM, cC, weight, r, dq, Mp, Mi, Mx,
                                 perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud,
                                 base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd, use_rayleigh,
                                 has_contact, Nc, Lel, w_pts, pdofs, radii, anchor, k_P, c_P, mu,
                                 law, v_reg, k_T, c_T, scheme)
    n_eval = 1
    converged = err <= 1.0          # False for inf / NaN
    if not (err < np.inf):
        return 0, n_eval, err
    dq_bar = np.empty(n)
    while not converged:
        if n_eval >= max_newton:
            return 0, n_eval, err
        q_try = q1 + dq
        err_bar = ga_residual_correction(q_try, q_hat, v_hat, cM, cC, weight, r, dq_bar, Mp, Mi, Mx,
                                         perm_r, perm_c, Lp, Li, Lx, Up, Ui, Ux, Ud,
                                         base, free, Q, conn, dN, wL, EA, cA, KMe, CRe, use_cd,
                                         use_rayleigh, has_contact, Nc, Lel, w_pts, pdofs, radii,
                                         anchor, k_P, c_P, mu, law, v_reg, k_T, c_T, scheme)
        n_eval += 1
        if not (err_bar < np.inf):
            return 0, n_eval, err_bar
        theta = err_bar / err
        if not (theta < 0.75):      # the monotonicity test fails: a new matrix is needed
            return 0, n_eval, err_bar
        q1 = q_try
        dq[:] = dq_bar
        err = err_bar
        if err <= 1.0 or (theta < 0.5 and theta / (1.0 - theta) * err <= 1.0):
            converged = True
        elif theta > theta_refresh:
            return 0, n_eval, err
    ok, qn, v1, acc1, a1 = ga_finish(q1, dq, q_hat, v_hat, w, cM, cC, af, am)
    if not ok:
        return 0, n_eval, np.inf
    q1_out[:] = qn
    v1_out[:] = v1
    acc1_out[:] = acc1
    a1_out[:] = a1
    return 1, n_eval, err
