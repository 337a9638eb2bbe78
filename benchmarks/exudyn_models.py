#!/usr/bin/env python
"""Exudyn reference models of the rig, for comparison with beltid's ANCF simulator.

Run ``python benchmarks/exudyn_models.py`` (add ``--quick`` for one tension, ``--help`` for more).
Exudyn is an optional dependency (the ``bench`` extra: ``pip install exudyn``); it is imported
lazily, and without it the script says so and exits with status 0.

Models (whole-belt SI values of docs/model.md and the rig: rho = 0.096 kg/m, EA = 5*30400 N,
EI = 5*9.6e-3 N m^2)
------------------------------------------------------------------------------------------------
(a) :func:`build_span` -- a pinned-pinned span of ``L_sp = 0.515 m`` of Exudyn's
    ``ObjectANCFCable2D`` (the planar ANCF cable element without shear, the element of docs/model.md
    section 1), pre-stretched between two pins so that its axial force is exactly F
    (Exudyn's strain is ``|r'| - 1``, so the stretch is ``1 + F/EA``). ``parameters="deformed"``
    (default) gives the element ``rho*lambda`` so that the mass per *stretched* length is rho, the
    convention of equation (11).
(b) :func:`build_drive` -- the two-pulley drive: a closed belt round pulleys of R = 0.027 m at the
    centre distance C = 0.515 m (belt path 2C + 2 pi R = 1.1996 m, the 1.2 m belt), 32 elements
    (default graded as in beltid: ``max(2, n//6)`` elements per wrap, spans graded 3:1 towards the
    tangent points), penalty contact ``ObjectContactFrictionCircleCable2D`` between every element
    and both pulleys. Pulley 1 is held; pulley 2 sits on a slider along x loaded by 2F (how the
    rig sets the span tension F); pulley angles are held (``pulleys="fixed"``, beltid's default).
    The unstretched belt length is adjusted (2-3 static solves) so that the equilibrium centre
    distance is C, as beltid does.

    Contact: Exudyn's force per contact segment is ``k_seg * gap`` with the gap of the *chord*
    between two cable points; ``k_seg = k_P * (segment length)`` turns beltid's penalty per unit
    length ``k_P = F / (1e-4 R^2)`` into Exudyn's per-segment value (likewise the friction
    stiffness ``k_T = k_P``). Statics is frictionless with a static-only spring holding the belt
    material point on the symmetry axis at the far side of pulley 1 (the frictionless belt can
    otherwise slide round the pulleys); the dynamics (and ``friction="stick"`` eigenvalues) use
    Coulomb friction mu = 1.2 with the stick anchors set at the equilibrium.

Measurements
------------
- :func:`linear_frequencies`: the undamped eigenfrequencies of the system linearised at the
  static equilibrium: Exudyn's mass matrix and tangent stiffness (static solver Jacobian), held
  coordinates removed, ``scipy.linalg.eig``; the upper-span modes 1-3 of the drive are picked out
  by their eigenvectors (share of the upper span's transverse motion, number of half waves).
- :func:`free_response` + :func:`response_frequencies`: the upper span is released from a
  transverse displacement (sum of its first three sine modes), Exudyn integrates 0.5 s (explicit
  ``RK44`` or implicit ``GeneralizedAlpha``), the transverse displacement of the belt point at
  0.2 L_sp is recorded and its spectrum peaks (Hann window, zero padding, parabolic interpolation,
  then a nonlinear least-squares fit of three sinusoids) give the span frequencies.
- Wall times of every call (``time.perf_counter``), in the process that runs them.

The script prints every figure it measures; the figures recorded when the harness was written
(Exudyn 1.13.6, Python 3.11, 2 cores) are in ``MEASURED`` at the end of the file (``--measured``).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

RIG = dict(rho=0.096, EA=5 * 30400.0, EI=5 * 9.6e-3, span_length=0.515, center_distance=0.515,
           pulley_radius=0.027, mu=1.2, pulley_mass=0.36, pulley_inertia=1.3e-4, slider_mass=10.0,
           penetration_ratio=1e-4)
TENSIONS = (198.0, 396.0, 693.0)
SENSOR_FRACTION = 0.2          # free response sensor: 0.2 L_sp from the left end of the span


# ------------------------------------------------------------------------------------------------
# Exudyn import (lazy, optional)
# ------------------------------------------------------------------------------------------------

def exudyn_available() -> bool:
    """True when ``import exudyn`` works."""
    try:
        import exudyn  # noqa: F401
    except ImportError:
        return False
    return True


def _exu():
    try:
        import exudyn
    except ImportError as exc:  # pragma: no cover - exercised only without exudyn
        raise ImportError("exudyn is not installed: `pip install exudyn` (the 'bench' extra of "
                          "beltid) to run the Exudyn comparison") from exc
    return exudyn


@contextlib.contextmanager
def _quiet():
    """Silence Exudyn's console output and its deprecation warnings."""
    exu = _exu()
    old = exu.config.printToConsole
    exu.config.printToConsole = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            yield exu
        finally:
            exu.config.printToConsole = old


def _settings(exu, static=False):
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.active = True
    ss.solution.sensors.writePeriod = 0.0
    ss.displayStatistics = False
    ss.displayComputationTime = False
    ss.linearSolverType = exu.LinearSolverType.EigenSparse
    ss.staticSolver.verboseMode = 0
    ss.timeIntegration.verboseMode = 0
    if static:
        ss.staticSolver.useLoadFactor = False
        ss.staticSolver.newton.relativeTolerance = 1e-10
        ss.staticSolver.newton.absoluteTolerance = 1e-10
        ss.staticSolver.discontinuous.maxIterations = 50
        ss.staticSolver.discontinuous.ignoreMaxIterations = False
    return ss


# ------------------------------------------------------------------------------------------------
# model container
# ------------------------------------------------------------------------------------------------

@dataclass
class ExudynModel:
    """An assembled Exudyn system plus what the measurements need to know about it.

    ``held``: ODE2 indices held fixed in the eigenvalue analysis (pins, pulley centres/angles).
    ``upper_y`` / ``lower_y``: ODE2 indices of the transverse coordinate of the nodes strictly
    inside the upper / lower span, with their positions ``upper_x`` along the span.
    """

    kind: str
    tension: float
    SC: object
    mbs: object
    held: np.ndarray
    upper_y: np.ndarray
    upper_x: np.ndarray
    lower_y: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    span_length: float = RIG["span_length"]
    info: dict = field(default_factory=dict)


def _progression(n, g):
    if n <= 2 or g == 1.0:
        return np.full(n, 1.0 / n)
    half = (n + 1) // 2
    r = g ** (1.0 / max(half - 1, 1))
    w = r ** np.arange(half)
    w = np.concatenate([w, w[: n - half][::-1]])
    return w / w.sum()


def drive_path_coordinates(C, R, n_elements, mesh="graded", arc_elements=None, span_grading=3.0):
    """Path coordinates (n_el + 1,) of the element boundaries round the loop, from the left
    tangent point of the upper span (clockwise: upper span, wrap on pulley 2, lower span, wrap on
    pulley 1). ``mesh="graded"`` follows beltid's default rule; ``"uniform"``: equal elements."""
    L = [C, math.pi * R, C, math.pi * R]
    if mesh == "uniform":
        return np.linspace(0.0, sum(L), n_elements + 1)
    if mesh != "graded":
        raise ValueError(f"mesh must be 'graded' or 'uniform', got {mesh!r}")
    na = max(2, n_elements // 6) if arc_elements is None else int(arc_elements)
    ns = n_elements - 2 * na
    if ns < 2:
        raise ValueError(f"{n_elements} elements leave too few for the spans")
    counts = [ns // 2, na, ns - ns // 2, na]
    grading = [span_grading, 1.0, span_grading, 1.0]
    b = [0.0]
    for Ls, k, g in zip(L, counts, grading):
        b.extend(b[-1] + np.cumsum(Ls * _progression(k, g)))
    return np.asarray(b)


def _loop_path(s, C, R):
    """Positions (n, 2), unit tangents (n, 2) and segment ids (0 upper, 1 arc 2, 2 lower, 3 arc 1)."""
    a = math.pi * R
    b = np.array([0.0, C, C + a, 2 * C + a, 2 * C + 2 * a])
    s = np.mod(np.asarray(s, float), b[-1])
    seg = np.clip(np.searchsorted(b, s, side="right") - 1, 0, 3)
    u = s - b[seg]
    p = np.zeros((s.size, 2))
    t = np.zeros((s.size, 2))
    m = seg == 0
    p[m] = np.c_[u[m], np.full(m.sum(), R)]
    t[m] = [1.0, 0.0]
    m = seg == 1
    ph = np.pi / 2 - u[m] / R
    p[m] = np.c_[C + R * np.cos(ph), R * np.sin(ph)]
    t[m] = np.c_[np.sin(ph), -np.cos(ph)]
    m = seg == 2
    p[m] = np.c_[C - u[m], np.full(m.sum(), -R)]
    t[m] = [-1.0, 0.0]
    m = seg == 3
    ph = -np.pi / 2 - u[m] / R
    p[m] = np.c_[R * np.cos(ph), R * np.sin(ph)]
    t[m] = np.c_[np.sin(ph), -np.cos(ph)]
    return p, t, seg


# ------------------------------------------------------------------------------------------------
# (a) pinned-pinned span
# ------------------------------------------------------------------------------------------------

def build_span(tension, n_elements=16, *, rho=RIG["rho"], EA=RIG["EA"], EI=RIG["EI"],
               span_length=RIG["span_length"], parameters="deformed"):
    """Pinned-pinned pre-stretched span of Exudyn ANCFCable2D elements (already in equilibrium)."""
    with _quiet() as exu:
        from exudyn.itemInterface import (Cable2D, CoordinateConstraint, MarkerNodeCoordinate,
                                          NodePointGround, Point2DS1, SensorNode)
        F, L, n = float(tension), float(span_length), int(n_elements)
        lam = 1.0 + F / EA
        m = rho * lam if parameters == "deformed" else rho
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        nodes = [mbs.AddNode(Point2DS1(referenceCoordinates=[i * L / n, 0.0, lam, 0.0]))
                 for i in range(n + 1)]
        elems = [mbs.AddObject(Cable2D(length=L / n / lam, massPerLength=m, bendingStiffness=EI,
                                       axialStiffness=EA, nodeNumbers=[nodes[i], nodes[i + 1]]))
                 for i in range(n)]
        nG = mbs.AddNode(NodePointGround())
        mG = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nG, coordinate=0))
        for nd in (nodes[0], nodes[-1]):
            for c in (0, 1):
                mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nd, coordinate=c))
                mbs.AddObject(CoordinateConstraint(markerNumbers=[mG, mc]))
        k_s = int(round(SENSOR_FRACTION * n))
        sensor = mbs.AddSensor(SensorNode(nodeNumber=nodes[k_s], storeInternal=True,
                                          writeToFile=False,
                                          outputVariableType=exu.OutputVariableType.Position))
        mbs.Assemble()
        idx = np.array([mbs.GetNodeODE2Index(nd) for nd in nodes])
        held = np.r_[idx[0] + np.arange(2), idx[-1] + np.arange(2)]
        return ExudynModel(kind="span", tension=F, SC=SC, mbs=mbs, held=held,
                           upper_y=idx[1:-1] + 1, upper_x=np.arange(1, n) * L / n,
                           span_length=L,
                           info=dict(nodes=nodes, elements=elems, stretch=lam, n_elements=n,
                                     position_dofs=np.r_[idx, idx + 1], sensor=sensor,
                                     sensor_node=k_s, sensor_x=k_s * L / n))


# ------------------------------------------------------------------------------------------------
# (b) two-pulley drive
# ------------------------------------------------------------------------------------------------

def build_drive(tension, n_elements=32, *, path_coordinates=None, mesh="graded", arc_elements=None,
                span_grading=3.0, n_segments=8, rho=RIG["rho"], EA=RIG["EA"], EI=RIG["EI"],
                pulley_radius=RIG["pulley_radius"], center_distance=RIG["center_distance"],
                mu=RIG["mu"], contact_stiffness=None, friction_stiffness=None,
                friction_damping=0.0, contact_damping=0.0, pulley_mass=RIG["pulley_mass"],
                pulley_inertia=RIG["pulley_inertia"], slider_mass=RIG["slider_mass"],
                pulleys="fixed", point_masses=(), point_mass_stiffness=1e9):
    """Closed ANCF belt on two pulleys with penalty contact and a slider force 2F (not yet solved:
    call :func:`solve_static`).

    ``point_masses``: [(x, m)] point masses m (kg) on the upper span at x (m along the stretched
    span from its left tangent point, path coordinate x): each an Exudyn ``MassPoint2D`` tied to
    the belt's material point there by a stiff ``CartesianSpringDamper``
    (``point_mass_stiffness`` N/m in x and y; 1e9 N/m puts the tie's own mode of a 10 g mass at
    ~50 kHz, so it shifts the span modes below 300 Hz by ~(f/f_tie)^2 x the mass effect, < 1e-6
    relative). No gravity: the statics do not see the masses.

    ``contact_stiffness`` k_P and ``friction_stiffness`` k_T per unit belt length (N/m^2; default
    k_P = F/(1e-4 R^2), k_T = k_P), ``friction_damping`` c_T and ``contact_damping`` c_P per unit
    length (N s/m^2). ``path_coordinates``: element boundaries along the loop (n_el + 1,) starting
    at the left tangent point of the upper span (default from ``mesh``).
    """
    if pulleys not in ("fixed", "free"):
        raise ValueError(f"pulleys must be 'fixed' or 'free', got {pulleys!r}")
    with _quiet() as exu:
        from exudyn.itemInterface import (Cable2D, CartesianSpringDamper, CoordinateConstraint,
                                          LoadCoordinate, MarkerBodyCable2DShape,
                                          MarkerBodyPosition, MarkerBodyRigid,
                                          MarkerNodeCoordinate, MarkerNodePosition,
                                          NodeGenericData, NodePointGround, NodeRigidBody2D,
                                          ObjectContactFrictionCircleCable2D, ObjectRigidBody2D,
                                          Point2DS1, SensorNode)
        from exudyn.itemInterface import MassPoint2D, NodePoint2D
        F, R, C = float(tension), float(pulley_radius), float(center_distance)
        lam = 1.0 + F / EA
        kP = F / (RIG["penetration_ratio"] * R**2) if contact_stiffness is None else contact_stiffness
        kT = kP if friction_stiffness is None else friction_stiffness
        s = (drive_path_coordinates(C, R, n_elements, mesh, arc_elements, span_grading)
             if path_coordinates is None else np.asarray(path_coordinates, float))
        n = s.size - 1
        total = 2 * C + 2 * math.pi * R
        if abs(s[-1] - s[0] - total) > 1e-9 * total:
            raise ValueError("path_coordinates must span the loop length 2C + 2 pi R")
        p, t, seg = _loop_path(s[:-1], C, R)
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        nodes = [mbs.AddNode(Point2DS1(referenceCoordinates=[p[i, 0], p[i, 1],
                                                             lam * t[i, 0], lam * t[i, 1]]))
                 for i in range(n)]
        elems = [mbs.AddObject(Cable2D(length=(s[i + 1] - s[i]) / lam, massPerLength=rho,
                                       bendingStiffness=EI, axialStiffness=EA,
                                       nodeNumbers=[nodes[i], nodes[(i + 1) % n]]))
                 for i in range(n)]
        nG = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        mGc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nG, coordinate=0))
        mGp = mbs.AddMarker(MarkerNodePosition(nodeNumber=nG))
        pulley_nodes, pulley_markers, constraints = [], [], []
        for k, cx in enumerate((0.0, C)):
            nP = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[cx, 0.0, 0.0]))
            oP = mbs.AddObject(ObjectRigidBody2D(mass=pulley_mass + (slider_mass if k else 0.0),
                                                 inertia=pulley_inertia, nodeNumber=nP))
            held_c = ([0, 1] if k == 0 else [1]) + ([2] if pulleys == "fixed" else [])
            for c in held_c:
                mc = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nP, coordinate=c))
                constraints.append(mbs.AddObject(CoordinateConstraint(markerNumbers=[mGc, mc])))
            if k == 1:
                mx = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nP, coordinate=0))
                mbs.AddLoad(LoadCoordinate(markerNumber=mx, load=2.0 * F))
            pulley_nodes.append((nP, held_c))
            pulley_markers.append((mbs.AddMarker(MarkerBodyRigid(bodyNumber=oP)), cx))
        contacts = []
        for i, e in enumerate(elems):
            mC = mbs.AddMarker(MarkerBodyCable2DShape(bodyNumber=e, numberOfSegments=n_segments))
            lseg = (s[i + 1] - s[i]) / n_segments
            ss_ = np.linspace(s[i], s[i + 1], n_segments + 1)
            pm, _, _ = _loop_path(0.5 * (ss_[:-1] + ss_[1:]), C, R)
            for mP, cx in pulley_markers:
                d = np.hypot(pm[:, 0] - cx, pm[:, 1])
                gap0 = np.where(d < R * (1 + 1e-6) + 1e-9, -1e-9, 0.1)  # initial contact state
                nD = mbs.AddNode(NodeGenericData(
                    initialCoordinates=list(gap0) + [-2.0] * n_segments + [0.0] * n_segments,
                    numberOfDataCoordinates=3 * n_segments))
                contacts.append(mbs.AddObject(ObjectContactFrictionCircleCable2D(
                    markerNumbers=[mP, mC], nodeNumber=nD, numberOfContactSegments=n_segments,
                    contactStiffness=kP * lseg, contactDamping=contact_damping * lseg,
                    frictionVelocityPenalty=friction_damping * lseg,
                    frictionStiffness=kT * lseg, frictionCoefficient=mu, circleRadius=R,
                    useSegmentNormals=False)))
        # static-only regulariser: the material point on the symmetry axis behind pulley 1
        # (path coordinate 2C + 3 pi R / 2) held at y = 0 by a y-spring (zero force by symmetry)
        s_far = 2 * C + 1.5 * math.pi * R
        j = int(np.clip(np.searchsorted(s, s_far, side="right") - 1, 0, n - 1))
        xi_loc = (s_far - s[j]) / lam
        mF = mbs.AddMarker(MarkerBodyPosition(bodyNumber=elems[j], localPosition=[xi_loc, 0.0, 0.0]))
        reg = mbs.AddObject(CartesianSpringDamper(markerNumbers=[mGp, mF],
                                                  stiffness=[0.0, EA / total, 0.0],
                                                  damping=[0.0, 0.0, 0.0]))
        mass_nodes = []
        for x_m, m_kg in point_masses:
            if not 0.0 < x_m < C:
                raise ValueError(f"point mass position {x_m} m outside the upper span (0, {C})")
            jm = int(np.clip(np.searchsorted(s, x_m, side="right") - 1, 0, n - 1))
            mB = mbs.AddMarker(MarkerBodyPosition(bodyNumber=elems[jm],
                                                  localPosition=[(x_m - s[jm]) / lam, 0.0, 0.0]))
            nM = mbs.AddNode(NodePoint2D(referenceCoordinates=[float(x_m), R]))
            mbs.AddObject(MassPoint2D(physicsMass=float(m_kg), nodeNumber=nM))
            mM = mbs.AddMarker(MarkerNodePosition(nodeNumber=nM))
            mbs.AddObject(CartesianSpringDamper(markerNumbers=[mB, mM],
                                                stiffness=[point_mass_stiffness] * 2 + [0.0],
                                                damping=[0.0, 0.0, 0.0]))
            mass_nodes.append(nM)
        s_nodes = s[:-1]
        upper = (seg == 0) & (s_nodes > 1e-12)
        k_s = int(np.flatnonzero(upper)[np.argmin(np.abs(s_nodes[upper] - SENSOR_FRACTION * C))])
        sensor = mbs.AddSensor(SensorNode(nodeNumber=nodes[k_s], storeInternal=True,
                                          writeToFile=False,
                                          outputVariableType=exu.OutputVariableType.Position))
        mbs.Assemble()
        idx = np.array([mbs.GetNodeODE2Index(nd) for nd in nodes])
        held = []
        for nP, held_c in pulley_nodes:
            held += [mbs.GetNodeODE2Index(nP) + c for c in held_c]
        lower = (seg == 2) & (s_nodes > C + math.pi * R + 1e-12)
        return ExudynModel(
            kind="drive", tension=F, SC=SC, mbs=mbs, held=np.array(held),
            upper_y=idx[upper] + 1, upper_x=s_nodes[upper], lower_y=idx[lower] + 1,
            span_length=C,
            info=dict(nodes=nodes, elements=elems, contacts=contacts, regulariser=reg,
                      path=s, stretch=lam, mu=mu, kT=kT, friction_damping=friction_damping,
                      pulley_radius=R,
                      n_segments=n_segments, pulley2_x=mbs.GetNodeODE2Index(pulley_nodes[1][0]),
                      reference_lengths=np.diff(s) / lam, n_elements=n,
                      position_dofs=np.r_[idx, idx + 1], sensor=sensor, sensor_node=k_s,
                      sensor_x=float(s_nodes[k_s]),
                      contact_stiffness_per_length=kP))


def _set_friction(model, on):
    """Switch the drive's Coulomb friction (mu, stick stiffness, tangential damping) on or off."""
    mbs, info = model.mbs, model.info
    for c in info["contacts"]:
        # the per-segment values are the per-length ones times the segment length
        seg = mbs.GetObjectParameter(c, "contactStiffness") / info["contact_stiffness_per_length"]
        mbs.SetObjectParameter(c, "frictionCoefficient", info["mu"] if on else 0.0)
        mbs.SetObjectParameter(c, "frictionStiffness", info["kT"] * seg if on else 0.0)
        mbs.SetObjectParameter(c, "frictionVelocityPenalty",
                               info["friction_damping"] * seg if on else 0.0)


def solve_static(model, match_center_distance=True, max_solves=6):
    """Static equilibrium (updates the initial state of the model).

    Drive: frictionless with the regulariser; with ``match_center_distance`` the unstretched belt
    length is corrected until the equilibrium centre distance is C (to 1e-8 relative). Afterwards
    the regulariser is switched off and friction restored. Returns a dict with ``wall_time_s``,
    ``solves``, ``center_distance_m``, ``tension_upper_N``, ``tension_lower_N`` (axial force at
    mid-span) and ``regulariser_force_N``.
    """
    with _quiet() as exu:
        mbs = model.mbs
        t0 = time.perf_counter()
        ss = _settings(exu, static=True)
        if model.kind == "span":
            ok = exu.SolveStatic(mbs, ss, updateInitialValues=True)
            return dict(success=bool(ok), wall_time_s=time.perf_counter() - t0, solves=1)
        info = model.info
        _set_friction(model, False)
        mbs.SetObjectParameter(info["regulariser"], "activeConnector", True)
        C = model.span_length
        lam = info["stretch"]
        Lref = info["reference_lengths"].copy()
        solves, dC = 0, np.inf
        for _ in range(max_solves):
            ok = exu.SolveStatic(mbs, ss, updateInitialValues=True)
            solves += 1
            if not ok:
                break
            q = np.asarray(mbs.systemData.GetODE2Coordinates())
            dC = C - (C + q[info["pulley2_x"]])
            if not match_center_distance or abs(dC) < 1e-8 * C:
                break
            # lengthen the belt by 2 dC / lambda (unstretched), spread in proportion
            Lref *= 1.0 + (2.0 * dC / lam) / Lref.sum()
            for e, L in zip(info["elements"], Lref):
                mbs.SetObjectParameter(e, "length", float(L))
        info["reference_lengths"] = Lref
        out = dict(success=bool(ok), wall_time_s=time.perf_counter() - t0, solves=solves,
                   center_distance_m=float(C - dC),
                   unstretched_belt_length_m=float(Lref.sum()),
                   regulariser_force_N=float(np.asarray(mbs.GetObjectOutput(
                       info["regulariser"], exu.OutputVariableType.Force))[1]))
        out.update(_span_tensions(model))
        mbs.SetObjectParameter(info["regulariser"], "activeConnector", False)
        _set_friction(model, True)
        return out


def _span_tensions(model):
    """Axial force (N) at the middle of the upper and lower span."""
    exu = _exu()
    mbs, info = model.mbs, model.info
    s, C, R = info["path"], model.span_length, info["pulley_radius"]
    out = {}
    for name, s_mid in (("tension_upper_N", 0.5 * C), ("tension_lower_N", 1.5 * C + math.pi * R)):
        j = int(np.searchsorted(s, s_mid, side="right") - 1)
        xloc = (s_mid - s[j]) / info["stretch"]
        out[name] = float(mbs.GetObjectOutputBody(info["elements"][j],
                                                  exu.OutputVariableType.ForceLocal,
                                                  localPosition=[xloc, 0.0, 0.0]))
    return out


# ------------------------------------------------------------------------------------------------
# linearised frequencies
# ------------------------------------------------------------------------------------------------

def _linear_matrices(model):
    """Mass matrix and tangent stiffness (dense) at the model's initial state."""
    with _quiet() as exu:
        mbs = model.mbs
        ss = _settings(exu, static=True)
        solver = exu.MainSolverStatic()
        solver.InitializeSolver(mbs, ss)
        solver.ComputeMassMatrix(mbs)
        M = np.array(solver.GetSystemMassMatrix())
        solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1.0, scalarFactor_ODE2_t=0.0,
                                      scalarFactor_ODE1=0.0)
        n = M.shape[0]
        K = np.array(solver.GetSystemJacobian())[:n, :n]
        solver.FinalizeSolver(mbs, ss)
        return M, K


def _stick_state(model):
    """Let Exudyn set the stick anchors at the current state: one dynamic step of 1e-12 s."""
    with _quiet() as exu:
        mbs = model.mbs
        ss = _settings(exu)
        ss.timeIntegration.endTime = 1e-12
        ss.timeIntegration.numberOfSteps = 1
        ss.timeIntegration.generalizedAlpha.spectralRadius = 1.0
        exu.SolveDynamic(mbs, ss, solverType=exu.DynamicSolverType.GeneralizedAlpha)
        state = mbs.systemData.GetSystemState(configuration=exu.ConfigurationType.Current)
        mbs.systemData.SetSystemState(state, configuration=exu.ConfigurationType.Initial)


def linear_frequencies(model, n_modes=3, friction="none", method="weighted"):
    """Undamped eigenfrequencies (Hz) linearised about the model's (static) initial state.

    Each mode r gets the span order k of the sine ``sin(k pi x / L_sp)`` that carries most of its
    upper-span transverse displacement and the weight s_r, the share of its kinetic energy in the
    upper span's transverse (y, y') coordinates. ``method="weighted"`` (beltid's default, the
    same definition as ``beltid.ancf.upper_span_frequencies``): f_k is the s_r-weighted mean over
    the modes of order k with at least half the largest weight -- in the symmetric drive each
    span mode comes as a pair (upper and lower span moving in and out of phase, ~50/50), and this
    is the pair's centre; ``"dominant"``: the mode of order k with the largest s_r.

    Returns ``dict(span_hz=(f_1, .., f_n_modes), share=(summed weights), all_hz, all_share,
    all_order, wall_time_s)``. ``friction="stick"`` (drive only) linearises with the belt sticking to the
    pulleys (Exudyn's friction stiffness, anchors at the equilibrium); ``"none"``: frictionless
    contact (the sticking spring is then absent and the belt's sliding round the pulleys is a
    zero-frequency mode, which is skipped).
    """
    import scipy.linalg as sla

    t0 = time.perf_counter()
    if model.kind == "drive" and friction == "stick":
        _stick_state(model)
    elif model.kind == "drive":
        _set_friction(model, False)
    M, K = _linear_matrices(model)
    if model.kind == "drive" and friction != "stick":
        _set_friction(model, True)
    keep = np.setdiff1d(np.arange(M.shape[0]), model.held)
    w2, V = sla.eig(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)])
    order = np.argsort(w2.real)
    w2, V = w2.real[order], V[:, order].real
    f_all = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    pos = {g: i for i, g in enumerate(keep)}
    Mk = M[np.ix_(keep, keep)]
    up = np.array([pos[g] for g in model.upper_y])
    up_slope = np.array([pos[g] for g in model.upper_y + 2])
    fmin = 0.5  # Hz: below are the zero modes (frictionless sliding of the belt round the pulleys)
    sel = np.flatnonzero(f_all > fmin)[: 4 * n_modes + 12]
    Vs = V[:, sel]
    MV = Mk @ Vs
    P = np.r_[up, up_slope]
    share = np.einsum("ij,ij->j", Vs[P], MV[P]) / np.einsum("ij,ij->j", Vs, MV)
    # order of each mode: the sine sin(k pi x / L) carrying most of the upper-span displacement,
    # fitted to the nodal displacements and slopes (dy/dX = lam dy/dx) -- on a graded mesh the
    # few span nodes alone would alias low orders onto high ones
    x = np.r_[0.0, model.upper_x, model.span_length] / model.span_length
    n_int = len(model.upper_x)
    K = min(12, 2 * n_int)
    k = np.arange(1, K + 1)
    U = np.vstack([np.zeros(len(sel)), Vs[up], np.zeros(len(sel)), Vs[up_slope]])
    lam = float(model.info.get("stretch", 1.0))
    B = np.vstack([np.sin(np.pi * np.outer(x, k)),
                   lam * (np.pi * k / model.span_length) * np.cos(np.pi * np.outer(x[1:-1], k))])
    coef = np.linalg.lstsq(B, U, rcond=None)[0]
    order = np.argmax(coef**2, axis=0) + 1
    # a mode of a high order that the few span nodes of a graded mesh do not resolve can alias
    # onto a low one; a span mode of order k lies near the string value k c / (2 L) (within a
    # factor 1.5: the bending stiffness and the end conditions raise it by a few per cent), so
    # modes far from it are left unclassified
    f_string = np.sqrt(model.tension / RIG["rho"]) / (2 * model.span_length)
    fit_ok = np.abs(f_all[sel] / (order * f_string) - 1.0) < 0.5
    f_sel = f_all[sel]
    picks, shares = [], []
    for k in range(1, n_modes + 1):
        w = np.where((order == k) & (share >= 0.05) & fit_ok, share, 0.0)
        if not np.any(w > 0):
            picks.append(np.nan)
            shares.append(np.nan)
            continue
        if method == "dominant":
            j = int(np.argmax(w))
            picks.append(f_sel[j])
            shares.append(w[j])
        else:
            m_ = w >= 0.5 * w.max()
            picks.append(float((w[m_] * f_sel[m_]).sum() / w[m_].sum()))
            shares.append(float(w[m_].sum()))
    return dict(span_hz=tuple(float(f) for f in picks), share=tuple(float(v) for v in shares),
                all_hz=f_sel, all_share=share, all_order=np.where(fit_ok, order, 0),
                wall_time_s=time.perf_counter() - t0)


# ------------------------------------------------------------------------------------------------
# free response
# ------------------------------------------------------------------------------------------------

PLUCK_FRACTION = 0.3            # the free response starts from a static pluck at 0.3 L_sp
PLUCK_AMPLITUDE = 1e-5          # m (0.01 mm): small enough for the linear regime of both models


def pluck_displacement(model, amplitude=PLUCK_AMPLITUDE, fraction=PLUCK_FRACTION):
    """Initial displacement for a free response: the static deflection of the linearised model
    under a transverse point force on the upper-span node nearest ``fraction * L_sp``, scaled so
    that this node moves by ``amplitude`` (m). Consistent with the contact and the axial
    equilibrium, so it excites the span modes in proportion to their static flexibility and
    hardly any of the stiff contact and axial modes. Returns (ODE2 displacement, node index)."""
    if model.kind == "drive":
        _stick_state(model)            # stick anchors at the equilibrium, as in the dynamics
    M, K = _linear_matrices(model)
    keep = np.setdiff1d(np.arange(M.shape[0]), model.held)
    k = int(np.argmin(np.abs(model.upper_x - fraction * model.span_length)))
    f = np.zeros(M.shape[0])
    f[model.upper_y[k]] = 1.0
    dq = np.zeros(M.shape[0])
    dq[keep] = np.linalg.solve(K[np.ix_(keep, keep)], f[keep])
    return dq * (amplitude / dq[model.upper_y[k]]), k


def free_response(model, t_end=0.5, h=2e-5, solver="RK44", initial="pluck",
                  amplitude=PLUCK_AMPLITUDE, sine_amplitudes=(1e-4, 5e-5, 3e-5), rho_inf=0.9):
    """Free response of the (statically solved) model released from a transverse displacement of
    the upper span, integrated ``t_end`` s by Exudyn's ``solver`` ("RK44" explicit,
    "GeneralizedAlpha" implicit with ``rho_inf``) at the fixed step ``h``.

    ``initial="pluck"`` (default): :func:`pluck_displacement` with ``amplitude``; ``"sine"``:
    ``y = sum_i a_i sin(i pi x / L_sp)`` on the upper-span nodes (and slopes) only -- not in
    equilibrium with the contact, so it also rings the stiff contact modes. The sensor is the
    belt node nearest 0.2 L_sp on the span (set by the builder). Returns ``dict(t, y (transverse
    displacement at the sensor), wall_time_s, n_steps, solver, h, success, sensor_x)``."""
    with _quiet() as exu:
        mbs = model.mbs
        info = model.info
        nodes = info["nodes"]
        if initial == "pluck":
            dq, _ = pluck_displacement(model, amplitude)
        elif initial == "sine":
            if model.kind == "drive":
                _stick_state(model)
            L, x, lam = model.span_length, model.upper_x, info["stretch"]
            i_modes = np.arange(1, len(sine_amplitudes) + 1)
            a = np.asarray(sine_amplitudes, float)
            dq = np.zeros(len(mbs.systemData.GetODE2Coordinates()))
            dq[model.upper_y] = (a * np.sin(np.pi * np.outer(x, i_modes) / L)).sum(1)
            dq[model.upper_y + 2] = lam * (a * (np.pi * i_modes / L)
                                           * np.cos(np.pi * np.outer(x, i_modes) / L)).sum(1)
        else:
            raise ValueError(f"initial must be 'pluck' or 'sine', got {initial!r}")
        q0 = np.asarray(mbs.systemData.GetODE2Coordinates(
            configuration=exu.ConfigurationType.Initial)).copy()
        mbs.systemData.SetODE2Coordinates((q0 + dq).tolist(),
                                          configuration=exu.ConfigurationType.Initial)
        ss = _settings(exu)
        n_steps = int(round(t_end / h))
        ss.timeIntegration.endTime = t_end
        ss.timeIntegration.numberOfSteps = n_steps
        ss.timeIntegration.generalizedAlpha.spectralRadius = rho_inf
        ss.timeIntegration.newton.useModifiedNewton = True
        ss.timeIntegration.explicitIntegration.computeEndOfStepAccelerations = False
        ss.solution.sensors.writePeriod = 0.0
        stype = {"RK44": exu.DynamicSolverType.RK44,
                 "GeneralizedAlpha": exu.DynamicSolverType.GeneralizedAlpha}[solver]
        t0 = time.perf_counter()
        try:
            ok = exu.SolveDynamic(mbs, ss, solverType=stype)
        finally:
            wall = time.perf_counter() - t0
            # restore the equilibrium as initial state for further runs
            mbs.systemData.SetODE2Coordinates(q0.tolist(),
                                              configuration=exu.ConfigurationType.Initial)
        data = np.asarray(mbs.GetSensorStoredData(info["sensor"]))
        k = info["sensor_node"]
        y0 = q0[mbs.GetNodeODE2Index(nodes[k]) + 1] + float(
            mbs.GetNodeParameter(nodes[k], "referenceCoordinates")[1])
        return dict(t=data[:, 0], y=data[:, 2] - y0, wall_time_s=wall, n_steps=n_steps,
                    solver=solver, h=h, success=bool(ok), sensor_x=info["sensor_x"])


def _node_of_ode2(model, ode2_index):
    for i, nd in enumerate(model.info["nodes"]):
        if model.mbs.GetNodeODE2Index(nd) == ode2_index:
            return i
    raise KeyError(ode2_index)


def response_frequencies(t, y, f_guess, fft_refine=True, pad=16):
    """Frequencies (Hz) of a free response, by a nonlinear least-squares fit of
    ``c + sum_i A_i cos(2 pi f_i t) + B_i sin(2 pi f_i t)`` to the record.

    ``f_guess``: starting frequencies, one per sinusoid. ``fft_refine``: first replace each guess
    by the nearest peak of the Hann-windowed, zero-padded spectrum (parabolic interpolation) --
    for well separated modes; pass ``False`` with the linearised frequencies as guesses to fit
    close pairs that one record cannot resolve by its spectrum (the drive's upper/lower span
    pairs). Returns ``(frequencies, amplitudes sqrt(A_i^2 + B_i^2))``.
    """
    from scipy.optimize import least_squares

    t = np.asarray(t, float)
    y = np.asarray(y, float)
    f0 = np.asarray(f_guess, float)
    if fft_refine:
        yy = (y - y.mean()) * np.hanning(len(y))
        dt = float(np.median(np.diff(t)))
        nfft = int(2 ** math.ceil(math.log2(len(y) * pad)))
        Y = np.abs(np.fft.rfft(yy, nfft))
        fr = np.fft.rfftfreq(nfft, dt)
        for i, f in enumerate(f0):
            band = np.flatnonzero(np.abs(fr - f) < 0.15 * f)
            k = band[np.argmax(Y[band])]
            la, lb, lc = np.log(Y[k - 1:k + 2] + 1e-300)
            f0[i] = fr[k] + 0.5 * (la - lc) / (la - 2 * lb + lc) * (fr[1] - fr[0])

    def basis(f):
        return np.column_stack([g(2 * np.pi * fi * t) for fi in f for g in (np.cos, np.sin)]
                               + [np.ones_like(t)])

    def resid(f):  # variable projection: amplitudes by linear least squares for given f
        B = basis(f)
        return B @ np.linalg.lstsq(B, y, rcond=None)[0] - y

    sol = least_squares(resid, f0, x_scale=np.maximum(f0, 1.0) * 1e-3, xtol=1e-14, ftol=1e-14)
    c = np.linalg.lstsq(basis(sol.x), y, rcond=None)[0]
    amp = np.hypot(c[0:-1:2], c[1:-1:2])
    return sol.x, amp


# ------------------------------------------------------------------------------------------------
# the measurements of the comparison
# ------------------------------------------------------------------------------------------------

def pinned_span_frequencies(EI, rho, tension, span_length, modes=(1, 2, 3)):
    """docs/model.md equation (11)."""
    i = np.asarray(modes, float)
    return np.sqrt(EI / rho * (np.pi * i**2 / (2 * span_length**2)) ** 2
                   + tension / rho * (i / (2 * span_length)) ** 2)


def span_frequencies(tension, n_elements=16):
    """Span model: build, eigenfrequencies 1-3 and wall times (s)."""
    t0 = time.perf_counter()
    m = build_span(tension, n_elements)
    t1 = time.perf_counter()
    lf = linear_frequencies(m)
    return dict(span_hz=lf["span_hz"], build_s=t1 - t0, eigen_s=lf["wall_time_s"],
                eq11_hz=tuple(float(f) for f in pinned_span_frequencies(
                    RIG["EI"], RIG["rho"], tension, RIG["span_length"])))


def drive_frequencies(tension, n_elements=32, friction="stick", method="weighted", **kw):
    """Drive model: build, static solve, upper-span eigenfrequencies 1-3 and wall times (s)."""
    t0 = time.perf_counter()
    m = build_drive(tension, n_elements, **kw)
    t1 = time.perf_counter()
    st = solve_static(m)
    lf = linear_frequencies(m, friction=friction, method=method)
    return dict(span_hz=lf["span_hz"], share=lf["share"], build_s=t1 - t0,
                static_s=st["wall_time_s"], eigen_s=lf["wall_time_s"], static=st,
                linear=lf, model=m)


def rk4_stable_step(model, safety=0.8):
    """``safety`` times RK4's stability limit 2.785/omega_max of the linearised model (s)."""
    import scipy.linalg as sla

    if model.kind == "drive":
        _stick_state(model)
    M, K = _linear_matrices(model)
    keep = np.setdiff1d(np.arange(M.shape[0]), model.held)
    w2 = sla.eigvals(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)])
    return safety * 2.785 / math.sqrt(float(np.abs(w2).max()))


def mode_components(linear, n_modes=3, t_end=0.5, min_share=0.05):
    """Starting frequencies for :func:`response_frequencies` from :func:`linear_frequencies`: per
    span order k = 1..n_modes the linearised modes of that order (the upper/lower pair), merged
    into one when closer than 0.02/t_end (a record of length t_end cannot tell them apart)."""
    return [merge_close(linear["all_hz"][(linear["all_order"] == k) & (linear["all_share"] >= min_share)],
                        0.02 / t_end) for k in range(1, n_modes + 1)]


def merge_close(frequencies, tol):
    """Sorted frequencies with neighbours closer than ``tol`` (Hz) merged into their mean."""
    f = np.sort(np.asarray(frequencies, float))
    merged = [float(f[0])]
    for fi in f[1:]:
        if fi - merged[-1] < tol:
            merged[-1] = 0.5 * (merged[-1] + float(fi))
        else:
            merged.append(float(fi))
    return merged


def fit_mode_frequencies(t, y, components):
    """Fit the sinusoids of ``components`` (list per mode of starting frequencies) to a record;
    returns per mode the fitted frequencies, amplitudes and their amplitude-weighted centre."""
    guesses = [f for c in components for f in c]
    f, a = response_frequencies(t, y, guesses, fft_refine=False)
    out, i = [], 0
    for c in components:
        fi, ai = f[i:i + len(c)], a[i:i + len(c)]
        out.append(dict(hz=tuple(float(v) for v in fi), amplitude_m=tuple(float(v) for v in ai),
                        centre_hz=float((fi * ai).sum() / ai.sum())))
        i += len(c)
    return out


def drive_free_response(tension, solver="GeneralizedAlpha", h=None, t_end=0.5,
                        initial="pluck", rho_inf=0.9, components=None, **kw):
    """0.5 s free response of the drive after a transverse pluck of the upper span, with
    Exudyn's ``solver`` at step ``h`` (default: 1e-4 s for GeneralizedAlpha, 0.8 x the RK4
    stability limit for RK44); returns the fitted span frequencies per mode (pairs and centre),
    the wall time of the integration and the step count."""
    m = build_drive(tension, **kw)
    st = solve_static(m)
    if components is None:
        components = mode_components(linear_frequencies(m, friction="stick"), t_end=t_end)
        m = build_drive(tension, **kw)
        solve_static(m)
    if h is None:
        h = 1e-4 if solver == "GeneralizedAlpha" else rk4_stable_step(m)
        if solver != "GeneralizedAlpha":
            m = build_drive(tension, **kw)
            solve_static(m)
    exu = _exu()
    try:
        r = free_response(m, t_end=t_end, h=h, solver=solver, initial=initial, rho_inf=rho_inf)
    except (exu.SolverError, RuntimeError) as exc:   # e.g. Newton failure in Exudyn's solver
        return dict(solver=solver, h=h, n_steps=int(round(t_end / h)), wall_time_s=float("nan"),
                    success=False, message=str(exc), modes=[], span_hz=(float("nan"),) * 3,
                    static=st, t=None, y=None, components=components)
    modes_ = fit_mode_frequencies(r["t"], r["y"], components)
    return dict(solver=solver, h=h, n_steps=r["n_steps"], wall_time_s=r["wall_time_s"],
                success=r["success"], message="", modes=modes_,
                span_hz=tuple(m_["centre_hz"] for m_ in modes_),
                static=st, t=r["t"], y=r["y"], components=components)


MEASURED = """\
Recorded with this script (Exudyn 1.13.6, Python 3.11, 2 cores shared with other jobs, so wall
times carry some +-30 % load noise).

(a) span, 16 elements, eigenfrequencies f1 f2 f3 (Hz) and relative difference to eq. (11):
    198 N:  44.291  89.763 137.549   (+5.8e-06 +2.3e-05 +5.6e-05)
    396 N:  62.496 125.834 190.836   (+5.9e-06 +2.3e-05 +5.5e-05)
    693 N:  82.595 165.829 250.333   (+5.9e-06 +2.3e-05 +5.4e-05)
    32 elements change them by < 1e-5 relative; build ~1 ms, eigenvalues 2-20 ms.
(b) drive, 32 graded elements, upper-span eigenfrequencies (Hz); pair centre (weighted) and the
    upper/lower pairs; stick friction (mu = 1.2, k_T = k_P) / frictionless:
    198 N stick: 48.539  89.636 148.689   pairs [48.038, 49.067] [89.637] [148.543, 148.837]
          none : 46.596  89.760 142.868
    396 N stick: 64.096 125.353 194.613   pairs [63.858, 64.338] [125.352] [194.552, 194.672]
          none : 63.217 125.368 192.107
    693 N stick: 82.975 165.408 251.113   pairs [82.920, 83.029] [165.407] [251.112]
          none : 82.671 165.404 250.246
    statics: 3 solves (belt length matched to C = 0.515 m to 1e-8), 0.03-0.07 s; span tensions
    198.02/198.02, 396.02/396.01, 693.02/693.01 N; regulariser force ~1e-2 N; eigenvalues
    0.02-0.09 s. omega_max of the linearised drive 4.46e5 rad/s -> RK4 limit 6.2e-6 s.
(c) 0.5 s free response after a 10 um pluck at 0.3 L_sp, fitted at 0.2 L_sp: every fitted
    frequency equals the linearised one to <= 0.001 Hz for RK44 (h = 0.8 x limit ~ 5e-6 s, and
    h/2 at 198 N) and GeneralizedAlpha (rho_inf = 0.9, h = 1e-4, 5e-5, 2.5e-5 s). Wall times:
    RK44 18.6-19.6 s (100-111k steps, ~190 us/step; h/2 at 198 N: 38.3 s), GeneralizedAlpha
    h = 1e-4 s 0.6-0.8 s, 5e-5 s 1.0-1.2 s, 2.5e-5 s 2.1 s.
    Amplitude matters: after a 1 mm sine-shaped release (modes 1-3) f2 came out 0.6 % low
    (89.09 vs 89.64 Hz), 0.1 mm: agrees with the linearisation to 0.001 Hz -- the wrap contact
    near the tangent points makes the drive softening at larger amplitude.
    Exudyn's GeneralizedAlpha failed (Newton, at t = 0.03 s) at h = 2.5e-5 s after the 1 mm
    sine release (contact/stick switching); it did not fail after the 10 um pluck.
"""


def _fmt(fs):
    return "  ".join(f"{f:8.3f}" for f in fs)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Exudyn reference models of the rig (span, drive).")
    ap.add_argument("--quick", action="store_true", help="198 N only, no RK44 step refinement")
    ap.add_argument("--no-time-integration", action="store_true", help="eigenvalues only")
    ap.add_argument("--tensions", type=float, nargs="*", default=None)
    ap.add_argument("--measured", action="store_true", help="print the recorded figures and exit")
    args = ap.parse_args(argv)
    if args.measured:
        print(MEASURED)
        return 0
    if not exudyn_available():
        print("NOTE: exudyn is not installed, so the Exudyn reference models are skipped.\n"
              "      Install it with `pip install exudyn` (beltid's optional 'bench' extra).")
        return 0
    exu = _exu()
    tensions = tuple(args.tensions) if args.tensions else (TENSIONS[:1] if args.quick else TENSIONS)
    print(f"Exudyn {exu.__version__}; tensions {tensions} N; whole-belt rho = {RIG['rho']} "
          f"kg/m, EA = {RIG['EA']:.0f} N, EI = {RIG['EI']:.4g} N m^2")

    print("\n(a) pinned-pinned span L_sp = 0.515 m, ANCFCable2D: eigenfrequencies f1 f2 f3 (Hz)")
    for F in tensions:
        for n in (16, 32):
            r = span_frequencies(F, n)
            rel = np.array(r["span_hz"]) / np.array(r["eq11_hz"]) - 1
            print(f"  F = {F:5.0f} N, {n:2d} el: {_fmt(r['span_hz'])}   eq. (11): {_fmt(r['eq11_hz'])}"
                  f"   rel. diff {', '.join(f'{d:+.1e}' for d in rel)}   build {r['build_s']*1e3:5.1f} ms,"
                  f" eigen {r['eigen_s']*1e3:5.1f} ms")

    print("\n(b) two-pulley drive, 32 elements (graded), penalty contact: upper-span eigenfrequencies"
          " f1 f2 f3 (Hz)\n    [weighted = centre of the upper/lower pair, dominant = the mode with"
          " the largest upper-span share]")
    for F in tensions:
        for fr in ("stick", "none"):
            r = drive_frequencies(F, friction=fr)
            dom = linear_frequencies(r["model"], friction=fr, method="dominant")["span_hz"]
            st = r["static"]
            print(f"  F = {F:5.0f} N, friction {fr:5s}: weighted {_fmt(r['span_hz'])} | dominant "
                  f"{_fmt(dom)}")
            if fr == "stick":
                pairs = mode_components(r["linear"])
                print("      linearised pairs: " + "; ".join(
                    "[" + ", ".join(f"{f:.3f}" for f in c) + "]" for c in pairs))
                print(f"      static: {st['solves']} solves {st['wall_time_s']:.3f} s, C = "
                      f"{st['center_distance_m']:.7f} m, T_upper/T_lower = {st['tension_upper_N']:.2f}"
                      f"/{st['tension_lower_N']:.2f} N, regulariser {st['regulariser_force_N']:.1e} N;"
                      f" build {r['build_s']:.3f} s, eigen {r['eigen_s']:.3f} s")

    if args.no_time_integration:
        return 0
    print("\n(c) drive: 0.5 s free response after a static transverse pluck of the upper span "
          f"({PLUCK_AMPLITUDE * 1e6:.0f} um at {PLUCK_FRACTION} L_sp); frequencies fitted to the "
          "displacement at 0.2 L_sp (Hz, pair centre; pairs in brackets)")
    for F in tensions:
        runs = [("GeneralizedAlpha", 1e-4), ("GeneralizedAlpha", 5e-5), ("RK44", None)]
        if F == tensions[0] and not args.quick:
            runs += [("GeneralizedAlpha", 2.5e-5), ("RK44", "half")]
        h_rk = None
        for solver, h in runs:
            if h == "half":
                h = 0.5 * h_rk
            r = drive_free_response(F, solver=solver, h=h)
            if solver == "RK44" and h_rk is None:
                h_rk = r["h"]
            if not r["success"]:
                print(f"  F = {F:5.0f} N, {solver:16s} h = {r['h']:.3e} s: FAILED in Exudyn "
                      f"({r['message']})")
                continue
            pairs = "; ".join("[" + ", ".join(f"{f:.3f}" for f in m_["hz"]) + "]" for m_ in r["modes"])
            print(f"  F = {F:5.0f} N, {solver:16s} h = {r['h']:.3e} s: {_fmt(r['span_hz'])}   {pairs}"
                  f"   {r['n_steps']} steps, {r['wall_time_s']:.2f} s"
)
    return 0


if __name__ == "__main__":
    sys.exit(main())
