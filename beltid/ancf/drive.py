"""The two-pulley belt drive of the rig: closed ANCF belt, penalty contact, slider tensioner.

Geometry: pulley 1 at (0, 0) (fixed centre), pulley 2 at (C, 0) on a slider along x carrying the
force 2F, both of radius R. The belt runs clockwise: upper span from the top of pulley 1 (path
coordinate s = 0, the left tangent point) to the top of pulley 2, round pulley 2, lower span back,
round pulley 1. Material coordinate X = s / lambda (lambda: stretch at tension F).

Static regularisation (see static.py): frictionless contact, pulley angles fixed and the x
coordinate of the belt node nearest the lower-span midpoint fixed during the solve; the slider
force 2F then sets the tension F in both spans. The dynamic model (modes, FRFs, time integration)
uses the friction law chosen (default penalty-stick, sticking about the equilibrium), no
material-point constraint, and pulley angles fixed or free (``pulleys=``).

By default (``belt_length=None``) the unstretched belt length is chosen so that the equilibrium
centre distance is exactly C (the rig's measured geometry; 2-3 static solves, secant on the belt
length). With a given ``belt_length`` the slider finds its own position (reported as
``center_distance_m``).

Mesh (``liftoff_mesh=True``, default): the belt leaves each pulley ~sqrt(EI/F) before the tangent
point; the mesh puts a node at the predicted contact edge of all four lift-off zones and grades
the elements away from it (:func:`drive_mesh_coordinates`). The nodes move smoothly with EI and F,
so the contact edge keeps its place among the contact points: with the continuous contact
scheme the span frequencies are then smooth in EI to ~1e-8 (a fixed mesh left a 1e-5 saw-tooth,
one period per contact-point spacing that the edge travels; NOTES.md).
``initial_state`` (continuation from a nearby EI) is carried over to the moved nodes by
evaluating the old cubic field at the new nodes (:func:`_transfer`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConvergenceError, InputError
from .analytic import stretch_from_tension
from .builders import RIG, _element_data, _positive
from .element import shape_functions
from .contact import ContactParameters, penalty_from_tension
from .mesh import BeltMesh, _check_count, _symmetric_progression, graded_segments
from .static import solve_static
from .system import BeltProperties, MechanicalSystem

FRICTIONS = ("penalty-stick", "regularised", "lcp", "none")
_POLISH = 1          # Newton steps past the static tolerance (kept only while the residual falls 4x)


class LoopPath:
    """Arc-length parametrisation of the belt path round two equal pulleys (centres (0,0), (C,0))."""

    def __init__(self, C, R):
        self.C, self.R = float(C), float(R)
        a = np.pi * R
        self.bounds = np.array([0.0, C, C + a, 2 * C + a, 2 * C + 2 * a])
        self.length = self.bounds[-1]

    def __call__(self, s, radius=None):
        """Positions (n, 2) and unit tangents (n, 2) at path coordinates s (wrapped)."""
        C, R = self.C, self.R
        rr = R if radius is None else radius
        s = np.mod(np.asarray(s, float), self.length)
        seg = np.clip(np.searchsorted(self.bounds, s, side="right") - 1, 0, 3)
        u = s - self.bounds[seg]
        p = np.zeros((s.size, 2))
        t = np.zeros((s.size, 2))
        # upper span: (u, R) -> +x
        m = seg == 0
        p[m] = np.stack([u[m], np.full(m.sum(), rr)], 1)
        t[m] = [1.0, 0.0]
        # arc 2: angle from +90 deg clockwise
        m = seg == 1
        ph = np.pi / 2 - u[m] / R
        p[m] = np.stack([C + rr * np.cos(ph), rr * np.sin(ph)], 1)
        t[m] = np.stack([np.sin(ph), -np.cos(ph)], 1)
        # lower span: (C - u, -R) -> -x
        m = seg == 2
        p[m] = np.stack([C - u[m], np.full(m.sum(), -rr)], 1)
        t[m] = [-1.0, 0.0]
        # arc 1: angle from -90 deg clockwise (through 180 deg)
        m = seg == 3
        ph = -np.pi / 2 - u[m] / R
        p[m] = np.stack([rr * np.cos(ph), rr * np.sin(ph)], 1)
        t[m] = np.stack([np.sin(ph), -np.cos(ph)], 1)
        return p, t, seg


_LIFTOFF = dict(outer_fraction=0.3, zone=2.0, arc_growth=0.3)


def _half_lengths(L, n, Z, alpha):
    """n element lengths over [0, L], fine at x = 0: uniform h0 on [0, Z], then growing linearly,
    h(x) = h0 + alpha (x - Z) (growth ratio ~1 + alpha per element). h0 solves
    n = Z/h0 + ln(1 + alpha (L - Z)/h0)/alpha; the node positions invert the element count
    N(x) = int_0^x dx/h, so they are smooth functions of Z."""
    L, Z, alpha = float(L), min(max(float(Z), 0.0), float(L)), float(alpha)

    def count(h0):
        return Z / h0 + math.log1p(alpha * (L - Z) / h0) / alpha

    # safeguarded Newton on ln h0 (count() falls monotonically with h0): 5-8 steps to round-off,
    # the same h0 as the former 200-step geometric bisection on [1e-9 L, L] to ~1e-15; scalar
    # math, not numpy (numpy's scalar calls made this 16 ms of a 200 ms drive solve)
    lo, hi = math.log(1e-9 * L), math.log(L)
    u = math.log(L / n)
    for _ in range(100):
        h = math.exp(u)
        g = count(h) - n
        if g > 0:
            lo = u
        else:
            hi = u
        dg = -Z / h - (L - Z) / (h + alpha * (L - Z))
        u_new = u - g / dg
        if not lo < u_new < hi:
            u_new = 0.5 * (lo + hi)
        if abs(u_new - u) <= 1e-15 * max(1.0, abs(u)):
            u = u_new
            break
        u = u_new
    h0 = math.exp(u)
    j = np.arange(n + 1, dtype=float)
    nz = Z / h0
    x = np.where(j <= nz, j * h0, Z + h0 * np.expm1(alpha * (j - nz)) / alpha)
    x = x * (L / x[-1])                    # absorb the bisection round-off
    return np.diff(x)


def liftoff_scales(EI, F, k_P, R):
    """(predicted contact edge, bending-transition length sqrt(EI/F), penalty boundary layer
    (4 EI/k_P)^(1/4)), all in m. The edge, measured from the tangent point back along the pulley,
    is predicted as sqrt(EI/F) - (4 EI/k_P)^(1/4) + 0.04 (EI/F)^(3/2)/R^2 (the last term: the
    finite wrap angle of the transition); measured to within 0.05 mm for EI = 0.005-0.1 N m^2,
    F = 198-693 N, R = 27 mm (penalty rule ratio 1e-4). For the mesh the edge is kept above
    ~0.01 R by a smooth floor (EI -> 0: no micrometre elements; +0.05 mm at the smallest edge
    of that range), so the mesh stays a smooth function of EI and F."""
    ell = float(np.sqrt(max(EI, 0.0) / F))
    ell_k = float((4.0 * max(EI, 0.0) / k_P) ** 0.25)
    x = ell - ell_k + 0.04 * ell**3 / R**2
    x_min = 0.01 * R
    return 0.5 * (x + np.sqrt(x * x + 4.0 * x_min**2)), ell, ell_k


def drive_mesh_coordinates(C, R, n_elements, graded=True, mesh_shift=0.0, arc_elements=None,
                           span_grading=10.0, arc_grading=3.0, liftoff=None):
    """Path coordinates of the element boundaries (n_el + 1,), from s0 to s0 + path length.

    ``graded``: ``arc_elements`` (default n // 4 from 64 elements up, 6 from 24, else
    max(2, n // 6)) on each pulley arc, the rest on the spans. (Measured, EI = 0.005-0.1 N m^2,
    F = 198-693 N: frequencies monotone in EI with these counts at 24-56 and >= 64 elements, within
    0.6 % below 64 and 0.06 % / 0.02 % / 0.01 % at 64 / 96 / 128; 8-12 per arc with 48-56 elements
    were not monotone at 396-693 N.) ``liftoff`` (``(x_e, ell_k, options)``, from
    :func:`build_drive` with ``liftoff_mesh=True``, used when the arcs have >= 6 elements): each
    arc gets a node at the predicted contact edge x_e of both its lift-off zones, with fine
    elements (~2 penalty boundary layers ell_k) on both sides growing away from it
    (:func:`_arc_lengths`). The spans are graded symmetrically towards their ends (middle/end
    length ratio ``span_grading``; 24 per span at 96 elements: 5.3 mm at the ends for the bending
    transition sqrt(EI/F) = 2.7-22 mm, 53 mm mid-span). Without ``liftoff`` the arcs too are
    symmetric progressions (middle/end ratio ``arc_grading``). Otherwise uniform.
    ``mesh_shift``: shift of every node along the path, in units of the element length at s = 0.
    """
    n = _check_count(n_elements)
    if n < 4:
        raise InputError(f"the drive needs at least 4 belt elements, got {n}")
    path = LoopPath(C, R)
    if graded:
        if arc_elements is None:
            na = n // 4 if n >= 64 else (6 if n >= 24 else max(2, n // 6))
        else:
            na = _check_count(arc_elements)
        ns = n - 2 * na
        if ns < 2:
            raise InputError(f"{n} elements leave too few for the spans with {na} per arc")
        nu, nl = ns // 2, ns - ns // 2
        if liftoff is None or na < 6:          # lift-off zones need >= 3 elements per half arc
            s = graded_segments(np.diff(path.bounds), [nu, na, nl, na],
                                [span_grading, arc_grading, span_grading, arc_grading])
        else:
            s = np.concatenate([[0.0], np.cumsum(np.concatenate(
                [_span_lengths(C, nu, span_grading), _arc_lengths(np.pi * R, na, liftoff),
                 _span_lengths(C, nl, span_grading), _arc_lengths(np.pi * R, na, liftoff)]))])
    else:
        s = np.linspace(0.0, path.length, n + 1)
    h0 = s[1] - s[0]
    return s + float(mesh_shift) * h0, path


def _arc_lengths(A, n, liftoff):
    """Pulley arc of length A between two tangent points, each with its lift-off zone: per half
    arc a node at the predicted contact edge x_e, ``outer_fraction`` of the elements between the
    tangent point and x_e, the rest inside the contact, both fine (~``zone`` penalty boundary
    layers) next to x_e and growing away from it. The nodes move smoothly with x_e (with EI and
    F), so the contact edge keeps its place among the contact points instead of crossing them."""
    x_e, ell_k, o = liftoff
    out = []
    for nh in (n // 2, n - n // 2):
        n_out = min(max(1, int(round(o["outer_fraction"] * nh))), nh - 1)
        xe = min(x_e, 0.7 * 0.5 * A)
        Z = float(np.hypot(o["zone"] * ell_k, 0.01 * A / np.pi))   # smooth floor 0.01 R
        outer = _half_lengths(xe, n_out, min(Z, xe), o["arc_growth"])[::-1]
        inner = _half_lengths(0.5 * A - xe, nh - n_out, Z, o["arc_growth"])
        out.append(np.concatenate([outer, inner]))
    return np.concatenate([out[0], out[1][::-1]])


def _span_lengths(C, n, grading):
    return C * _symmetric_progression(n, float(grading))


def build_drive(tension: float = 198.0, n_elements: int = 96, *, graded: bool = True,
                EA: float = RIG["EA"], cA: float = RIG["cA"], EI: float = RIG["EI"], rho: float = RIG["rho"],
                alpha: float = 0.0, beta: float = 0.0,
                pulley_radius: float = RIG["pulley_radius"], center_distance: float = RIG["center_distance"],
                belt_length: float | None = None, mu: float = RIG["mu"], friction: str = "penalty-stick",
                contact_stiffness: float | None = None, penetration_ratio: float = 1e-4,
                contact_damping: float = 0.0, tangential_stiffness: float | None = None,
                v_reg: float = 1e-3, pulleys: str = "fixed", pulley_mass: float = 0.36,
                pulley_inertia: float = 1.3e-4, slider_mass: float = 10.0, slider: str = "free",
                point_masses=(), parameters: str = "unstretched", mesh_shift: float = 0.0,
                arc_elements: int | None = None, span_grading: float = 10.0, arc_grading: float = 3.0,
                gravity: bool = False,
                solve: bool = True, contact_scheme: str = "continuous",
                contact_points: int = 9, initial_state=None, liftoff_mesh: bool = True,
                mesh_EI: float | None = None) -> MechanicalSystem:
    """Closed belt round two pulleys, pre-tensioned by a slider force 2F; returns the system at its
    static equilibrium (``solve=True``; ``system.info["static_state"]``) ready to linearise.

    Units: tension F (N), lengths (m), EA (N), cA (N s), EI (N m^2), rho (kg/m), masses (kg),
    inertia (kg m^2), contact_stiffness k_P (N/m^2 per unit belt length, default from the penalty rule
    with ``penetration_ratio``), contact_damping c_P (N s/m^2), tangential_stiffness k_T (N/m^2,
    default k_P), v_reg (m/s, regularised law).
    ``friction``: "penalty-stick" (default), "regularised", "lcp" (time integration reference) or
    "none". ``pulleys``: "fixed" (angles held) or "free" (rotating with ``pulley_inertia``).
    ``slider``: "free" (force-controlled, mass ``slider_mass``) or "fixed" (held at its equilibrium).
    ``point_masses``: (distance from the left end of the upper span (m), mass (kg)) pairs, e.g. the
    20 g transducer at the excitation point.
    ``contact_scheme``: "continuous" (default) or "points" (docs/model.md reference), ``contact_points``
    per element (see contact.py). Mesh: ``graded`` with ``arc_elements`` per pulley arc (default
    n // 4) graded towards the tangent points (``arc_grading``, middle/end element length) and the
    spans graded towards their ends (``span_grading``); see :func:`drive_mesh_coordinates`.
    ``initial_state``: the ``static_state`` of a drive built with the same mesh options (e.g. at a
    nearby EI; any object with its ``q_full`` and ``info``): its equilibrium and belt length start the static solve (continuation; 2-3x fewer
    Newton iterations). The result does not depend on it beyond the solver tolerance.
    ``mesh_EI``: the EI (N m^2) that places the lift-off mesh (default: ``EI``); set it to hold the
    mesh while EI varies (fixed-geometry derivatives, :mod:`beltid.models.drive_sensitivity`).
    """
    F = _positive("tension", tension)
    R = _positive("pulley_radius", pulley_radius)
    C = _positive("center_distance", center_distance)
    if friction not in FRICTIONS:
        raise InputError(f"unknown friction law {friction!r}; choose one of {FRICTIONS}")
    if pulleys not in ("fixed", "free"):
        raise InputError(f"unknown pulleys option {pulleys!r}; use 'fixed' or 'free'")
    if slider not in ("free", "fixed"):
        raise InputError(f"unknown slider option {slider!r}; use 'free' or 'fixed'")
    lam = stretch_from_tension(F, EA)
    kw = dict(F=F, R=R, EA=EA, cA=cA, EI=EI, rho=rho, alpha=alpha, beta=beta, lam=lam, mu=mu,
              friction=friction, k_P=contact_stiffness or penalty_from_tension(F, R, penetration_ratio),
              c_P=contact_damping, k_T=tangential_stiffness, v_reg=v_reg, pulleys=pulleys,
              pulley_mass=pulley_mass, pulley_inertia=pulley_inertia, slider_mass=slider_mass,
              slider=slider, point_masses=point_masses, parameters=parameters, gravity=gravity,
              n_elements=n_elements, graded=graded, mesh_shift=mesh_shift, arc_elements=arc_elements,
              span_grading=span_grading, arc_grading=arc_grading, C_target=C, contact_scheme=contact_scheme,
              contact_points=contact_points, liftoff_mesh=liftoff_mesh,
              mesh_EI=None if mesh_EI is None else _positive("mesh_EI", mesh_EI))
    L_geom = (2 * C + 2 * np.pi * R) / lam
    if belt_length is None:
        L_ref, match = L_geom, True
    else:
        L_ref, match = _positive("belt_length", belt_length), False
    if not solve:
        return _assemble(L_ref, **kw)
    if initial_state is not None:
        q_start = np.asarray(initial_state.q_full, float)
        L_start = float(initial_state.info.get("belt_length_m", L_ref)) if match else L_ref
        try:
            sysm = _assemble(L_start, **kw)
            if q_start.shape != sysm.q_ref.shape:
                raise InputError(f"initial_state has {q_start.size} coordinates, the drive "
                                 f"{sysm.q_ref.size} (build it with the same mesh options)")
            X_old = initial_state.info.get("mesh_X")
            if X_old is not None and not np.allclose(X_old / X_old[-1], sysm.mesh.X / sysm.mesh.X[-1],
                                                     rtol=0, atol=1e-12):
                q_start = _transfer(q_start, np.asarray(X_old, float), sysm)
            sysm = _solve_drive(sysm, q_start, L_start, match, kw, F, C, lam, L_geom, warm=True)
            sysm.info["assembly"]["penalty"] = (contact_stiffness, penetration_ratio)
            return sysm
        except ConvergenceError:
            pass          # continuation failed (or found an implausible state): cold start
    sysm = _solve_drive(_assemble(L_ref, **kw), None, L_ref, match, kw, F, C, lam, L_geom)
    sysm.info["assembly"]["penalty"] = (contact_stiffness, penetration_ratio)
    return sysm


def tension_changes(system):
    """(changes(d), step) for :func:`drive_variant`: the span force F + d (N) with what follows
    from it (stretch, penalty stiffness by the penalty rule, slider force, lift-off mesh), for
    tension sensitivities."""
    rec = system.info["assembly"]
    kw = rec["kw"]
    F, EA, R = kw["F"], kw["EA"], kw["R"]
    k_given, ratio = rec.get("penalty", (None, 1e-4))

    def changes(d):
        Fd = F + d
        return {"F": Fd, "lam": stretch_from_tension(Fd, EA),
                "k_P": k_given or penalty_from_tension(Fd, R, ratio)}

    return changes, 1e-4 * F


def _solve_drive(sysm, q_start, L_ref, match, kw, F, C, lam, L_geom, warm=False):
    """Static equilibrium of an assembled drive; with ``match`` the belt length is adjusted until
    the centre distance is C. Raises ConvergenceError; from a ``warm`` start also for an
    implausible equilibrium (span tension off F by > 1 %, or a matched belt length off the
    geometric one by > 1 %: a warm start far from the solution on a mesh that had moved, before
    :func:`_transfer`, ended once in a folded belt 10 % too long), so that the caller can restart cold."""
    # the equilibrium is polished to the round-off floor and the centre distance matched to 1e-12 C
    # (secant on the belt length): the frequencies are then smooth in EI down to the round-off
    # noise of the statics (~5e-9 relative, see NOTES.md); with the solver tolerance alone
    # (residual ~1e-8 N, dC ~ 1e-9 C) they carried more.
    state = solve_static(sysm, q_start, polish=_POLISH)
    L_prev = C_prev = None
    for _ in range(10 if match else 0):
        C_now = state.info["center_distance_m"]
        dC = C - C_now
        if abs(dC) <= 1e-11 * C:
            break
        slope = 0.5 * lam                                  # dC/dL of an inextensible loop
        if L_prev is not None and L_ref != L_prev:
            sec = (C_now - C_prev) / (L_ref - L_prev)
            if 0.2 * slope < sec < 5.0 * slope:
                slope = sec
        q_prev = state.q_full
        L_prev, C_prev = L_ref, C_now
        L_ref = L_ref + dC / slope
        sysm = _assemble(L_ref, **kw)
        # the belt length moved by ~dC: the last factorised tangent serves (chord steps)
        state = solve_static(sysm, _rescale_state(sysm, q_prev, dC), polish=_POLISH,
                             chord=state.info.get("tangent_lu"))
    if match and abs(C - state.info["center_distance_m"]) > 1e-9 * C:
        raise ConvergenceError(f"drive: could not match the centre distance {C} m "
                               f"(off by {C - state.info['center_distance_m']:.3e} m)")
    T = state.info["tension_N"]
    if warm and ((match and abs(L_ref / L_geom - 1) > 0.01)
                 or max(abs(T["upper"] / F - 1), abs(T["lower"] / F - 1)) > 1e-2):
        raise ConvergenceError(f"drive: implausible equilibrium (span tensions {T['upper']:.4f}, "
                               f"{T['lower']:.4f} N for {F} N; belt length {L_ref:.5f} m)")
    state.info.pop("tangent_lu", None)              # not picklable, and of no use further on
    state.info["belt_length_m"] = float(L_ref)
    state.info["mesh_X"] = sysm.mesh.X.copy()
    sysm.info["static_state"] = state
    sysm.info["assembly"] = {"belt_length_m": float(L_ref), "match": bool(match), "kw": dict(kw)}
    return sysm


def drive_variant(system, *, belt_length=None, **changes) -> MechanicalSystem:
    """The drive ``system`` (from :func:`build_drive`) assembled again, *not* solved, with some
    build parameters changed (``EI``, ``mesh_EI``, ``point_masses``, ...) and/or another unstretched
    ``belt_length`` (m; default the one of ``system``). Same topology and DOF numbering, so that
    forces and tangents of the variant can be evaluated at ``system``'s equilibrium: the
    fixed-configuration parameter derivatives of the sensitivities
    (:mod:`beltid.models.drive_sensitivity`)."""
    rec = system.info.get("assembly")
    if rec is None:
        raise InputError("drive_variant needs a drive built and solved by build_drive")
    kw = dict(rec["kw"])
    unknown = set(changes) - set(kw)
    if unknown:
        raise InputError(f"drive_variant: unknown build parameter(s) {sorted(unknown)}")
    kw.update(changes)
    return _assemble(rec["belt_length_m"] if belt_length is None else float(belt_length), **kw)


def _transfer(q_old, X_old, sysm):
    """Belt coordinates of a solution on the mesh ``X_old`` (element boundaries of the closed
    belt) carried over to the nodes of ``sysm`` (same element count; the lift-off mesh moves its
    nodes with EI and F): position and slope of the old cubic Hermite field at each new node's
    material point, matched by relative position along the belt. Rigid DOFs are copied."""
    q = q_old.copy()
    n_el = X_old.size - 1
    Xn = sysm.mesh.node_X / sysm.mesh.X[-1] * X_old[-1]
    Xn = X_old[0] + np.mod(Xn - X_old[0], X_old[-1] - X_old[0])
    L = np.diff(X_old)
    j = np.clip(np.searchsorted(X_old, Xn, side="right") - 1, 0, n_el - 1)
    xi = np.clip((Xn - X_old[j]) / L[j], 0.0, 1.0)
    N, dN, _ = shape_functions(xi, L[j])
    nodes = sysm.mesh.element_nodes()[j]                        # the old mesh has the same topology
    E = q_old[: 4 * sysm.mesh.n_nodes].reshape(-1, 4)
    Ee = np.stack([E[nodes[:, 0], 0:2], E[nodes[:, 0], 2:4], E[nodes[:, 1], 0:2], E[nodes[:, 1], 2:4]], 1)
    P = q[: 4 * sysm.mesh.n_nodes].reshape(-1, 4)
    P[:, 0:2] = np.einsum("na,nak->nk", N, Ee)
    P[:, 2:4] = np.einsum("na,nak->nk", dN, Ee)
    return q


def _rescale_state(sysm, q_prev, dC):
    """Initial guess after a change of belt length: shift everything right of the centre line."""
    q = q_prev.copy()
    nn = sysm.mesh.n_nodes
    P = q[: 4 * nn].reshape(nn, 4)
    P[:, 0] += np.clip(P[:, 0] / sysm.info["center_distance_target_m"], 0.0, 1.0) * dC
    q[sysm.pulleys[1].dofs[0]] += dC
    return q


def _assemble(L_ref, *, F, R, EA, cA, EI, rho, alpha, beta, lam, mu, friction, k_P, c_P, k_T, v_reg,
              pulleys, pulley_mass, pulley_inertia, slider_mass, slider, point_masses, parameters,
              gravity, n_elements, graded, mesh_shift, arc_elements, span_grading, arc_grading, C_target,
              contact_scheme, contact_points, liftoff_mesh, mesh_EI):
    C_geom = 0.5 * (lam * L_ref - 2 * np.pi * R)
    if C_geom <= 2 * R:
        raise InputError(f"belt of length {L_ref} m is too short for pulleys of radius {R} m")
    rho_e, EI_e = _element_data(parameters, rho, EI, lam)
    liftoff = None
    if liftoff_mesh:
        EI_mesh = EI if mesh_EI is None else mesh_EI          # None: the mesh follows EI
        x_e, _, ell_k = liftoff_scales(_element_data(parameters, rho, EI_mesh, lam)[1], F, k_P, R)
        liftoff = (x_e, ell_k, dict(_LIFTOFF))
    s, path = drive_mesh_coordinates(C_geom, R, n_elements, graded, mesh_shift, arc_elements, span_grading,
                                     arc_grading, liftoff)
    # scale path coordinates so that they span exactly the stretched belt (= path length here)
    X = s / lam
    mesh = BeltMesh(X, closed=True)
    g0 = F / (k_P * R)                                   # expected penetration
    p, t, seg = path(s[:-1], radius=R - g0)
    q = np.zeros((mesh.n_nodes, 4))
    q[:, 0:2] = p
    q[:, 2:4] = lam * t
    sysm = MechanicalSystem(mesh, BeltProperties(EA, cA, EI_e, rho_e, alpha, beta), q.ravel())
    free_theta = pulleys == "free"
    p1 = sysm.add_pulley((0.0, 0.0), R, mass=pulley_mass, inertia=pulley_inertia, fix_theta=not free_theta)
    p2 = sysm.add_pulley((C_geom, 0.0), R, mass=pulley_mass + slider_mass, inertia=pulley_inertia,
                         fix_x=(slider == "fixed"), fix_theta=not free_theta)
    sysm.add_dof_force(p2.dofs[0], 2.0 * F)       # on a held slider (slider="fixed") it acts in statics only
    sysm.set_contact(ContactParameters(k_P=k_P, c_P=c_P, mu=mu, friction=friction, v_reg=v_reg, k_T=k_T,
                                       scheme=contact_scheme, points_per_element=contact_points))
    sysm.add_span_point_masses(point_masses, C_geom, lam)
    if gravity:
        sysm.set_gravity()
    region = np.array(["upper-span", "arc", "lower-span", "arc"], dtype=object)[seg]
    s_node = np.mod(s[:-1], path.length)
    region[(seg == 0) & ((s_node <= 1e-12) | (s_node >= C_geom - 1e-12))] = "arc"
    region[(seg == 2) & ((s_node <= path.bounds[2] + 1e-12) | (s_node >= path.bounds[3] - 1e-12))] = "arc"
    sysm.node_region = region
    # static regularisation: frictionless, pulley angles fixed, and a static-only spring holding the
    # tangential (y) coordinate of the belt point at the far side of pulley 1 at 0 (true by symmetry)
    s_far = path.bounds[3] + 0.5 * np.pi * R
    s_far = s_far + np.ceil((s[0] - s_far) / path.length) * path.length     # inside [s0, s0 + length)
    sysm.add_point_spring(s_far / lam, (0.0, 1.0), EA / L_ref, 0.0, static_only=True)
    fix = [p1.dofs[2], p2.dofs[2]] if free_theta else []
    release = [p2.dofs[0]] if slider == "fixed" else []
    sysm.info.update(
        model="drive", tension_N=F, stretch=lam, belt_length_m=L_ref, pulley_radius_m=R,
        center_distance_target_m=C_target, contact_stiffness_N_per_m2=k_P,
        upper_span=dict(X0=0.0, X1=C_geom / lam, stretch=lam, length_m=C_geom),
        lower_span=dict(X0=path.bounds[2] / lam, X1=path.bounds[3] / lam, stretch=lam, length_m=C_geom),
        static=dict(fix=fix, release=release, friction="none"),
        measure_static=_measure_drive,
        slider_force_N=2.0 * F,
        path_coordinates_m=s.copy(),   # element boundaries along the reference path (n_el + 1,)
        path_length_m=float(path.length),
    )
    return sysm.finalize()


def _measure_drive(system, q_full):
    up, lo = system.info["upper_span"], system.info["lower_span"]
    Xu = 0.5 * (up["X0"] + up["X1"])
    Xl = 0.5 * (lo["X0"] + lo["X1"])
    T = system.axial_force(q_full, [Xu, Xl])
    p2 = system.pulleys[1]
    out = {"tension_N": {"upper": float(T[0]), "lower": float(T[1])},
           "center_distance_m": float(q_full[p2.dofs[0]] - q_full[system.pulleys[0].dofs[0]])}
    if system.contact is not None:
        g = system.contact.gaps(q_full)
        out["max_penetration_m"] = float(g.max())
        out["contact_points_active"] = int((g > 0).sum())
    return out
