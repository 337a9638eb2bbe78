"""Builders of the rig models: ``span`` and ``belt_weight`` (the drive is in drive.py).

All parameters are whole-belt SI: EA (N), cA (N s), EI (N m^2), rho (kg/m), alpha (1/s), beta (s),
lengths (m), masses (kg), tensions (N).

Stretch convention (``parameters=``)
------------------------------------
A belt carrying a tension F is stretched by lambda with EA (lambda^2 - 1)/2 * lambda = F (the Green
strain law of the element; the physical axial force is EA eps |r'|). In the stretched span the mass
per unit length is rho/lambda and the bending stiffness about the deformed arc length is EI lambda^3.

* ``"unstretched"``: rho and EI are properties of the unstretched belt (physical material values;
  default of the drive, whose belt length is the unstretched length).
* ``"deformed"``: rho and EI are the values in the stretched span, the convention of equation (11)
  (default of the span model, so that its frequencies converge to (11) exactly); the element data are
  rho*lambda and EI/lambda^3. The difference is ~eps/2 in frequency: 0.07 % at 198 N, 0.23 % at 693 N
  with EA = 152 kN.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .analytic import stretch_from_tension
from .mesh import uniform_mesh
from .system import BeltProperties, MechanicalSystem

# Rig defaults (docs/model.md, data/paper-5pk1200/README.md), whole belt of 5 ribs.
RIG = dict(EA=5 * 30400.0, cA=5 * 4.1, EI=5 * 9.6e-3, rho=0.096, pulley_radius=0.027,
           center_distance=0.515, belt_length=1.2, mu=1.2, transducer_mass=0.020)


def _positive(name, value):
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{name} must be positive, got {value!r}")
    return float(value)


def _element_data(parameters, rho, EI, lam):
    if parameters == "deformed":
        return rho * lam, EI / lam**3
    if parameters == "unstretched":
        return rho, EI
    raise InputError(f"unknown parameters convention {parameters!r}; use 'deformed' or 'unstretched'")


def build_span(tension: float = 198.0, span_length: float = 0.515, n_elements: int = 16, *,
               EA: float = RIG["EA"], cA: float = RIG["cA"], EI: float = RIG["EI"], rho: float = RIG["rho"],
               alpha: float = 0.0, beta: float = 0.0, parameters: str = "deformed",
               tension_mode: str = "prestretch", point_masses=(), gravity: bool = False) -> MechanicalSystem:
    """Tensioned belt span between two pins at distance ``span_length`` (m), along +x.

    ``tension_mode="prestretch"``: both end positions fixed and the belt pre-stretched so that its axial
    force is exactly ``tension`` (N). ``"end-force"``: the right end slides along x under the force
    ``tension`` (exact also with gravity sag). Slopes are free at both ends (pinned).
    ``point_masses``: iterable of (distance from the left pin along the span (m), mass (kg)).
    """
    F = _positive("tension", tension)
    Lsp = _positive("span_length", span_length)
    lam = stretch_from_tension(F, EA)
    rho_e, EI_e = _element_data(parameters, rho, EI, lam)
    mesh = uniform_mesh(Lsp / lam, n_elements)
    X = mesh.node_X
    q = np.zeros((mesh.n_nodes, 4))
    q[:, 0] = lam * X
    q[:, 2] = lam
    sysm = MechanicalSystem(mesh, BeltProperties(EA, cA, EI_e, rho_e, alpha, beta), q.ravel())
    last = 4 * (mesh.n_nodes - 1)
    sysm.fix([0, 1, last + 1])
    if tension_mode == "prestretch":
        sysm.fix([last])
    elif tension_mode == "end-force":
        sysm.add_dof_force(last, F)
    else:
        raise InputError(f"unknown tension_mode {tension_mode!r}; use 'prestretch' or 'end-force'")
    sysm.add_span_point_masses(point_masses, Lsp, lam)
    if gravity:
        sysm.set_gravity()
    sysm.node_region[:] = "upper-span"
    sysm.info.update(model="span", tension_N=F, stretch=lam, span_length_m=Lsp,
                     upper_span=dict(X0=0.0, X1=mesh.total_length, stretch=lam, length_m=Lsp),
                     measure_static=_measure_span)
    return sysm.finalize()


def _measure_span(system, q_full):
    span = system.info["upper_span"]
    Xm = 0.5 * (span["X0"] + span["X1"])
    return {"tension_N": {"span": float(system.axial_force(q_full, [Xm])[0])}}


def span_point(system, distance: float) -> float:
    """Material coordinate (m) of the point ``distance`` (m) from the left end of the upper span
    (measured along the stretched span)."""
    span = system.info["upper_span"]
    if not 0 <= distance <= span["length_m"] + 1e-12:
        raise InputError(f"distance {distance!r} m is outside the upper span [0, {span['length_m']:.4f}] m")
    return span["X0"] + distance / span["stretch"]


def build_belt_weight(length: float = 0.3, mass: float = 66.4, n_elements: int = 4, *,
                      EA: float = RIG["EA"], cA: float = RIG["cA"], EI: float = RIG["EI"],
                      rho: float = RIG["rho"], alpha: float = 0.0, beta: float = 0.0,
                      gravity: bool = False, lateral: str = "guided") -> MechanicalSystem:
    """Vertical belt specimen of unstretched ``length`` (m) clamped at the top (position, slope direction),
    with a point mass ``mass`` (kg) at the bottom; the full version of the 1-DOF model (10).

    ``gravity``: the weight (and belt) under gravity -- solve_static then stretches the specimen by
    about m g L / EA, which stiffens it by ~3 m g / EA (the Green-strain tangent).
    ``lateral="guided"``: the weight cannot swing sideways (bottom x fixed); ``"free"``: it can.
    """
    L = _positive("length", length)
    m = _positive("mass", mass)
    mesh = uniform_mesh(L, n_elements)
    X = mesh.node_X
    q = np.zeros((mesh.n_nodes, 4))
    q[:, 1] = -X
    q[:, 3] = -1.0
    sysm = MechanicalSystem(mesh, BeltProperties(EA, cA, EI, rho, alpha, beta), q.ravel())
    # clamp: position and slope *direction* fixed (x, y, x'); y' (the stretch at the clamp) stays free,
    # otherwise the clamp would also forbid axial strain at the top
    sysm.fix([0, 1, 2])
    last = 4 * (mesh.n_nodes - 1)
    if lateral == "guided":
        sysm.fix([last])
    elif lateral != "free":
        raise InputError(f"unknown lateral option {lateral!r}; use 'guided' or 'free'")
    sysm.add_point_mass(L, m)
    if gravity:
        sysm.set_gravity()
    sysm.node_region[:] = "specimen"
    sysm.info.update(model="belt-weight", length_m=L, mass_kg=m, weight_dof=last + 1)
    return sysm.finalize()
