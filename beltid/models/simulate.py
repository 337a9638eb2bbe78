"""Glue of ``beltid simulate``: build an ANCF model from a config, run one solution, package a
:class:`~beltid.identify.result.FitResult` (command ``"simulate"``). Pure: no printing, no files.

Models (MODEL.md §0) and what they are built from (whole-belt SI, per-rib values converted by
:func:`beltid.units.to_whole_belt` only):

* ``span``: pinned-pinned ANCF span of length ``rig.center_distance_m`` at the span force F,
  ``parameters="deformed"`` (rho and EI of the stretched span: the convention of equation (11)).
* ``drive``: the two-pulley drive (``beltid.ancf.build_drive``) with the options of the config's
  ``[simulator]`` section (pulleys, friction law, pulley inertia, slider mass, penalty rule,
  graded mesh), in static equilibrium at span force F with centre distance ``rig.center_distance_m``.
* ``belt-weight``: a belt specimen of length ``length_m`` with a weight ``mass_kg`` (the rig of
  MODEL.md §4.1); "tension" does not apply.

Solutions: :func:`run_static`, :func:`run_modes`, :func:`run_free`, :func:`run_frf`
(dispatcher :func:`simulate`). Every one raises :class:`~beltid.errors.InputError` for bad input
and lets :class:`~beltid.errors.ConvergenceError` of the static solve or the integrator through.

Conventions: positions along the upper span ("--force-at", "--pluck-at") are measured from the
left pulley's tangent point; sensor positions (``rig.sensor_positions_m`` for FRFs,
``rig.span_sensor_positions_m`` for free responses) from the right end, as on the rig (DATA.md).
Transverse displacements and forces act along the belt normal at equilibrium (upwards on the upper
span); on the belt-weight specimen they act along the belt axis (downwards at the weight).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from beltid import units
from beltid.errors import InputError
from beltid.identify.result import FitResult, Table

MODELS = ("span", "drive", "belt-weight")
SOLUTIONS = ("static", "modes", "free", "frf")
INTEGRATORS = ("generalized-alpha", "rk4", "lsoda")
STEP_ORDER = {"generalized-alpha": 2, "rk4": 4}   # convergence order of the fixed-step integrators
FRF_METHODS = ("linear", "time")

#: Span force when ``--tension-N`` is not given (the lowest tension of the published campaign).
DEFAULT_TENSION_N = 198.0
#: Belt-weight specimen when not given (MODEL.md §4.1: L = 0.3 m of the three, m = 66.4 kg).
DEFAULT_SPECIMEN_LENGTH_M = 0.3
DEFAULT_SPECIMEN_MASS_KG = 66.4
#: A force point closer than this fraction of the span to a span end is "at the tangent point".
END_ZONE_FRACTION = 0.02
#: Where the force goes when the configured excitation point is at a span end: L_sp/20 from the
#: left tangent point (near the left end, as the rig's shaker; modes 1-3 respond with
#: sin(k pi / 20) = 0.16, 0.31, 0.45 of their peak).
DEFAULT_FORCE_FRACTION = 0.05
#: Default pluck point: L_sp/5 from the left tangent point (modes 1-4 excited by
#: sin(k pi/5)/k^2 = 0.59, 0.24, 0.11, 0.04; no node of mode 1-4 there).
DEFAULT_PLUCK_FRACTION = 0.2
#: Default pluck amplitude (m). Small on purpose: a transverse amplitude a stretches the span and
#: raises mode 1 by about EA (pi a / L)^2 / (16 F) (Kirchhoff-Carrier), 0.25 % at a = 1 mm, 198 N;
#: at 0.1 mm this is 2.5e-5, below the integration error, so free and linearised must agree.
DEFAULT_AMPLITUDE_M = 1e-4
#: Free response: upper-span modes compared with the linearised ones when --modes is not given.
DEFAULT_FREE_MODES = 3
#: FRF band and resolution defaults (Hz, lines).
DEFAULT_FMIN_HZ = 5.0
DEFAULT_FMAX_HZ = 300.0
DEFAULT_LINES = 500
#: Time-domain FRF: Welch averages (50 % overlap, Hann) and RMS of the random force (N).
DEFAULT_AVERAGES = 8
DEFAULT_FORCE_RMS_N = 0.1
#: Simulator effects that a simulation can include (the others belong to other models).
SIM_EFFECTS = ("added-mass", "hysteretic-damping", "tension-offset")
#: Upper-span modes searched for the classification of span orders (see upper_span_frequencies).
_N_SEARCH = 40


# ------------------------------------------------------------------------------------------------
# configuration -> model
# ------------------------------------------------------------------------------------------------

def _num(cfg, dotted, *, positive=False, nonneg=False):
    sec, _, key = dotted.partition(".")
    try:
        v = cfg[sec][key]
    except KeyError:
        raise InputError(f"config key {dotted} is missing") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"config {dotted} must be a finite number, got {v!r}")
    if positive and not v > 0:
        raise InputError(f"config {dotted} must be positive, got {v!r}")
    if nonneg and not v >= 0:
        raise InputError(f"config {dotted} must be non-negative, got {v!r}")
    return float(v)


def _positions(cfg, dotted):
    sec, _, key = dotted.partition(".")
    val = cfg[sec].get(key)
    if not isinstance(val, dict) or not val:
        raise InputError(f"config {dotted} must be a table of sensor name = position in m, got {val!r}")
    out = {}
    for name, pos in val.items():
        if isinstance(pos, bool) or not isinstance(pos, (int, float)) or not math.isfinite(pos):
            raise InputError(f"config {dotted}.{name} must be a number (m), got {pos!r}")
        out[str(name)] = float(pos)
    return out


def material(cfg) -> dict:
    """Whole-belt SI material values of the config's ``[belt]`` section (per rib -> whole belt by
    :func:`beltid.units.to_whole_belt`): EA (N), cA (N s), EI (N m^2), rho (kg/m), alpha (1/s),
    beta (s)."""
    ribs = cfg["belt"].get("ribs")
    if isinstance(ribs, bool) or not isinstance(ribs, int) or ribs < 1:
        raise InputError(f"config belt.ribs must be a positive integer, got {ribs!r}")
    return {
        "EA": units.to_whole_belt(_num(cfg, "belt.EA_N_per_rib", positive=True), ribs),
        "cA": units.to_whole_belt(_num(cfg, "belt.cA_Ns_per_rib", nonneg=True), ribs),
        "EI": units.to_whole_belt(_num(cfg, "belt.EI_Nm2_per_rib", nonneg=True), ribs),
        "rho": _num(cfg, "belt.mass_per_length_kg_m", positive=True),
        "alpha": _num(cfg, "belt.alpha_1_s", nonneg=True),
        "beta": _num(cfg, "belt.beta_s", nonneg=True),
    }


def drive_rig_options(cfg) -> dict:
    """Keyword arguments of :func:`beltid.ancf.build_drive` for the rig and simulator settings of a
    config (validated; lengths m, inertia kg m^2, slider mass kg): the one place that maps the
    config's ``[rig]``/``[simulator]`` keys onto the drive builder."""
    sim = cfg["simulator"]
    return dict(graded=_bool(cfg, "simulator.graded"),
                pulleys=str(sim.get("pulleys")), friction=str(sim.get("friction")),
                pulley_inertia=_num(cfg, "simulator.pulley_inertia_kg_m2", positive=True),
                slider_mass=_num(cfg, "simulator.slider_mass_kg", positive=True),
                penetration_ratio=_num(cfg, "simulator.penetration_ratio", positive=True),
                pulley_radius=_num(cfg, "rig.pulley_radius_m", positive=True),
                center_distance=_num(cfg, "rig.center_distance_m", positive=True),
                mu=_num(cfg, "rig.friction", nonneg=True))


def _bool(cfg, dotted):
    sec, _, key = dotted.partition(".")
    v = cfg[sec].get(key)
    if not isinstance(v, bool):
        raise InputError(f"config {dotted} must be true or false, got {v!r}")
    return v


@dataclass
class SimModel:
    """A built model in static equilibrium and what it was built from.

    ``tension_N``: the span force the model was built with (after a tension-offset effect; None for
    the belt-weight specimen); ``span_length_m``: length of the upper span (None: belt-weight);
    ``force_at_m``: the excitation point used (m from the left tangent point; a default added mass
    sits there); ``eta``: hysteretic loss factor of the linearised model; ``settings``: everything
    the builder was given (JSON-friendly); ``build_s``: wall time of assembly + static solve.
    """

    name: str
    system: object
    state: object
    tension_N: float | None
    requested_tension_N: float | None
    n_elements: int
    span_length_m: float | None
    force_at_m: float | None
    eta: float
    effects: dict
    settings: dict
    build_s: float
    warnings: list = field(default_factory=list)
    _lin: object = None

    def linear(self):
        """The linearised model at the equilibrium (cached)."""
        if self._lin is None:
            from beltid.ancf import linearise

            self._lin = linearise(self.system, eta=self.eta)
        return self._lin

    @property
    def upper_span(self) -> bool:
        return self.name in ("span", "drive")

    def span_X(self, distance_m, what="position"):
        """Material coordinate of the point ``distance_m`` from the left tangent point."""
        from beltid.ancf import span_point

        L = self.span_length_m
        if not (0.0 <= distance_m <= L * (1 + 1e-12)):
            raise InputError(f"{what} {distance_m:g} m is outside the upper span [0, {L:.6g}] m")
        return span_point(self.system, min(distance_m, L))

    def sensor_points(self, positions_from_right: dict, key: str) -> dict:
        """name -> material coordinate of sensors given from the right end of the span."""
        L = self.span_length_m
        out = {}
        for name, pos in positions_from_right.items():
            if not 0.0 < pos < L:
                raise InputError(f"config {key}.{name} = {pos:g} m is not inside the upper span "
                                 f"(0, {L:.6g}) m (positions are measured from the right end)")
            out[name] = self.span_X(L - pos, f"sensor {name}")
        return out

    def static_summary(self) -> dict:
        """Realised static quantities (N, m) of the equilibrium."""
        info = self.state.info
        out = {"residual_norm_N": float(self.state.residual_norm),
               "iterations": int(self.state.iterations)}
        if self.name == "drive":
            out["tension_upper_N"] = float(info["tension_N"]["upper"])
            out["tension_lower_N"] = float(info["tension_N"]["lower"])
            out["center_distance_m"] = float(info["center_distance_m"])
            out["max_penetration_m"] = float(info.get("max_penetration_m", float("nan")))
            out["contact_points_active"] = int(info.get("contact_points_active", 0))
            out["belt_length_m"] = float(self.system.info["belt_length_m"])
            if "constraint_reaction" in info:
                out["regularisation_force_N"] = float(info["constraint_reaction"])
        elif self.name == "span":
            out["tension_upper_N"] = float(info["tension_N"]["span"])
            out["tension_lower_N"] = None
            out["center_distance_m"] = float(self.span_length_m)
        else:
            s = self.system
            L = s.info["length_m"]
            out["tension_upper_N"] = float(s.axial_force(self.state.q_full, [0.5 * L])[0])
            out["tension_lower_N"] = None
            out["center_distance_m"] = None
            out["weight_static_displacement_m"] = float(
                -(s.positions(self.state.q_full, [L])[0, 1] + L))
        return out

    def span_tension(self) -> float:
        """Realised span force (N): upper span of the drive, the span, or the specimen's axial force."""
        return self.static_summary()["tension_upper_N"]


def _check_model(model):
    if model not in MODELS:
        raise InputError(f"unknown model {model!r} for simulate; choose one of {', '.join(MODELS)}")


def _check_elements(elements, cfg):
    if elements is None:
        elements = cfg["simulator"].get("elements")
        where = "config simulator.elements"
    else:
        where = "--elements"
    if isinstance(elements, bool) or not isinstance(elements, (int, np.integer)) or elements < 1:
        raise InputError(f"{where} must be a positive integer (belt elements), got {elements!r}")
    return int(elements)


def _check_tension(model, tension_N, warnings):
    if tension_N is not None:
        if not (isinstance(tension_N, (int, float)) and math.isfinite(tension_N) and tension_N > 0):
            raise InputError(f"--tension-N must be a positive span force in N, got {tension_N!r}")
    if model == "belt-weight":
        if tension_N is not None:
            warnings.append("--tension-N does not apply to the belt-weight specimen (its force "
                            "comes from gravity, see simulator.gravity); ignored")
        return None
    return float(DEFAULT_TENSION_N if tension_N is None else tension_N)


def _resolve_effects(cfg, model, cli_effects, warnings):
    """name -> values (dict) of the effects in the simulation (config [effects] + --effect)."""
    from beltid.effects import resolve_effects

    eff = resolve_effects(model, tuple(cli_effects or ()), cfg.get("effects"))
    for name in eff:
        if name not in SIM_EFFECTS:
            raise InputError(f"effect '{name}' is not available in simulate (the ANCF models take "
                             f"{', '.join(SIM_EFFECTS)}); the end-restraint of the span models is "
                             "physical in --model drive (the belt wrap)")
    ho = eff.get("hysteretic-damping")
    if ho is not None and not ho.get("eta"):
        warnings.append("hysteretic-damping with eta = 0 changes nothing; set it, e.g. --set "
                        "\"effects.hysteretic-damping={eta=0.01}\"")
    to = eff.get("tension-offset")
    if to is not None and "dF_N" in to and "scale" in to:
        raise InputError("effect tension-offset: give dF_N or scale, not both")
    return eff


def default_force_point(cfg, span_length_m, warnings, force_at_m=None, model="drive"):
    """The excitation point (m from the left tangent point) of an FRF or an added mass.

    ``force_at_m`` given: checked to lie on the span; a point in the end zones (within
    ``END_ZONE_FRACTION`` of the span from either end) is warned about, and the exact pin of the
    pinned span, where the response is identically zero, is an InputError. Not given:
    ``rig.excitation_position_m``; if that lies in an end zone (the default 0.0 is exactly the
    left tangent point) the force goes to ``DEFAULT_FORCE_FRACTION * L_sp`` instead, with a warning.
    """
    L = span_length_m
    zone = END_ZONE_FRACTION * L
    if force_at_m is not None:
        x = float(force_at_m)
        if not (math.isfinite(x) and 0.0 <= x <= L):
            raise InputError(f"--force-at {force_at_m!r} m is outside the upper span [0, {L:.6g}] m "
                             "(measured from the left tangent point)")
        if model == "span" and (x <= 1e-9 * L or x >= L * (1 - 1e-9)):
            raise InputError(f"--force-at {x:g} m is a pin of the pinned span: the FRF is "
                             "identically zero there; excite inside the span")
        if x < zone or x > L - zone:
            warnings.append(f"force point {x:g} m is within {zone * 1e3:.3g} mm of a pulley tangent "
                            "point: the span barely moves there and the FRF is small")
        return x
    x = _num(cfg, "rig.excitation_position_m")
    if not 0.0 <= x <= L:
        raise InputError(f"config rig.excitation_position_m = {x:g} m is outside the upper span "
                         f"[0, {L:.6g}] m")
    if x < zone or x > L - zone:
        new = DEFAULT_FORCE_FRACTION * L
        warnings.append(f"rig.excitation_position_m = {x:g} m is at the pulley tangent point, where "
                        f"a pinned span does not move (an FRF would be ~0): the excitation point "
                        f"(force, default added mass) is placed at {new:.6g} m "
                        f"(L_sp/{1 / DEFAULT_FORCE_FRACTION:g}) from the left tangent point instead; "
                        "choose with --force-at or rig.excitation_position_m")
        x = new
    return x


def build_model(cfg, model="drive", *, tension_N=None, elements=None, effects=(), length_m=None,
                mass_kg=None, force_at_m=None, need_force_point=False) -> SimModel:
    """Build ``model`` from config ``cfg`` and bring it to static equilibrium.

    ``tension_N``: span force F (N, default ``DEFAULT_TENSION_N``; not for belt-weight).
    ``elements``: belt elements (default ``simulator.elements``). ``effects``: names from
    ``--effect`` (added to the config's ``[effects]``). ``length_m``/``mass_kg``: belt-weight
    specimen. ``force_at_m``: excitation point (m from the left tangent point; see
    :func:`default_force_point`), resolved when given or when ``need_force_point`` (FRFs) or an
    added mass needs it. Raises InputError / ConvergenceError (static solve).
    """
    from beltid.ancf import build_belt_weight, build_drive, build_span, solve_static

    _check_model(model)
    warnings = []
    n_el = _check_elements(elements, cfg)
    F_req = _check_tension(model, tension_N, warnings)
    mat = material(cfg)
    gravity = _bool(cfg, "simulator.gravity")
    eff = _resolve_effects(cfg, model, effects, warnings)
    settings = {"elements": n_el, "material_whole_belt": dict(mat), "gravity": gravity}

    F = F_req
    to = eff.get("tension-offset")
    if to is not None and F is not None:
        F = F * float(to.get("scale", 1.0)) + float(to.get("dF_N", 0.0))
        if not F > 0:
            raise InputError(f"tension-offset makes the span force {F:g} N, not positive")
    eta = float(eff.get("hysteretic-damping", {}).get("eta", 0.0))
    if not eta >= 0:
        raise InputError(f"effect hysteretic-damping: eta must be >= 0, got {eta!r}")

    span_L = None
    x_force = None
    masses = []
    if model != "belt-weight":
        span_L = _num(cfg, "rig.center_distance_m", positive=True)
        am = eff.get("added-mass")
        if force_at_m is not None or need_force_point or (am is not None and "position_m" not in am):
            x_force = default_force_point(cfg, span_L, warnings, force_at_m, model)
        if am is not None:
            m_p = float(am.get("mass_kg", _num(cfg, "rig.transducer_mass_kg", nonneg=True)))
            x_p = float(am.get("position_m", x_force))
            if not (0.0 <= x_p <= span_L):
                raise InputError(f"effect added-mass: position_m = {x_p:g} m is outside the upper "
                                 f"span [0, {span_L:.6g}] m")
            if not m_p >= 0:
                raise InputError(f"effect added-mass: mass_kg must be >= 0, got {m_p!r}")
            masses.append((x_p, m_p))
            settings["added_mass"] = {"mass_kg": m_p, "position_m": x_p}
        pairs = cfg["simulator"].get("mode_pairs", "weighted")
        if pairs not in ("weighted", "dominant"):
            raise InputError(f"config simulator.mode_pairs must be 'weighted' or 'dominant', got {pairs!r}")
        settings["mode_pairs"] = pairs
    if model != "belt-weight" and (length_m is not None or mass_kg is not None):
        warnings.append("--length-m/--mass-kg apply to --model belt-weight only; ignored")

    t0 = time.perf_counter()
    if model == "span":
        system = build_span(F, span_L, n_el, EA=mat["EA"], cA=mat["cA"], EI=mat["EI"], rho=mat["rho"],
                            alpha=mat["alpha"], beta=mat["beta"], point_masses=masses, gravity=gravity)
        state = solve_static(system)
        settings.update(span_length_m=span_L, parameters="deformed (equation (11) convention)")
    elif model == "drive":
        kw = drive_rig_options(cfg)
        system = build_drive(F, n_el, EA=mat["EA"], cA=mat["cA"], EI=mat["EI"], rho=mat["rho"],
                             alpha=mat["alpha"], beta=mat["beta"], point_masses=masses,
                             gravity=gravity, **kw)
        state = system.info["static_state"]
        settings.update(kw)
        span_L = float(system.info["upper_span"]["length_m"])
    else:
        L = DEFAULT_SPECIMEN_LENGTH_M if length_m is None else length_m
        m = DEFAULT_SPECIMEN_MASS_KG if mass_kg is None else mass_kg
        for name, v in (("--length-m", L), ("--mass-kg", m)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be positive, got {v!r}")
        system = build_belt_weight(float(L), float(m), n_el, EA=mat["EA"], cA=mat["cA"], EI=mat["EI"],
                                   rho=mat["rho"], alpha=mat["alpha"], beta=mat["beta"], gravity=gravity)
        state = solve_static(system)
        settings.update(length_m=float(L), mass_kg=float(m), lateral="guided")
    build_s = time.perf_counter() - t0
    return SimModel(model, system, state, F, F_req, n_el, span_L, x_force, eta, eff, settings,
                    build_s, warnings)


# ------------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------------

def _result(sm: SimModel, solution: str, cfg, message: str) -> FitResult:
    r = FitResult(command="simulate", model=sm.name, effects=list(sm.effects), message=message,
                  warnings=list(sm.warnings))
    r.config_text = getattr(cfg, "text", "")
    r.extra = {
        "solution": solution,
        "tension_N": sm.tension_N,
        "requested_tension_N": sm.requested_tension_N,
        "n_elements": sm.n_elements,
        "n_dof": int(sm.system.n_dof),
        "settings": sm.settings,
        "static": sm.static_summary(),
        "timings_s": {"build_and_static": sm.build_s},
    }
    return r


def _normals(system, q_full, X):
    rp = system.slopes(q_full, np.atleast_1d(X))
    t = rp / np.linalg.norm(rp, axis=1)[:, None]
    return t, np.stack([-t[:, 1], t[:, 0]], axis=1)


def _measure_rows(sm: SimModel, X, direction):
    """Rows c (n_points, n_dof) with y = c (q - q_eq): displacement of material points X along
    the belt normal ("transverse") or tangent ("longitudinal") at equilibrium."""
    s = sm.system
    t, n = _normals(s, s.q_ref, X)
    d = n if direction == "transverse" else t
    rows = np.zeros((len(X), s.n_full))
    for k, x in enumerate(X):
        rows[k] = s.point_operator(x).T @ d[k]
    return rows[:, s.free]


def _path_coordinate(sm: SimModel, X):
    lam = sm.system.info.get("stretch", 1.0)
    return lam * np.asarray(X, float)


def _mode_shapes(sm: SimModel, md, n_points=241):
    """Mode shapes sampled along the belt: path coordinate (m) and the transverse/longitudinal
    displacement of every mode, each mode scaled to a largest component of 1."""
    s = sm.system
    mesh = s.mesh
    X = np.linspace(mesh.X[0], mesh.X[-1], n_points, endpoint=not mesh.closed)
    t, n = _normals(s, s.q_ref, X)
    Phi = np.zeros((s.n_full, md.shapes.shape[1]), dtype=md.shapes.dtype)
    Phi[s.free] = md.shapes
    if np.iscomplexobj(Phi):  # rotate each complex mode so that its largest entry is real
        k = np.argmax(np.abs(Phi), axis=0)
        Phi = np.real(Phi * np.exp(-1j * np.angle(Phi[k, np.arange(Phi.shape[1])]))[None, :])
    j, xi = mesh.locate(X)
    from beltid.ancf.element import shape_functions

    N, _, _ = shape_functions(xi, s.elements.L[j])                     # (n_points, 4)
    E = Phi[s.conn[j]].reshape(X.size, 4, 2, -1)                        # (pt, node-slot, xy, mode)
    U = np.einsum("pa,pakm->pkm", N, E)                                 # (pt, xy, mode)
    w = np.einsum("pk,pkm->pm", n, U)
    u = np.einsum("pk,pkm->pm", t, U)
    scale = np.maximum(np.max(np.abs(w), axis=0), np.max(np.abs(u), axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    out = {"s_m": _path_coordinate(sm, X - mesh.X[0])}
    for m in range(w.shape[1]):
        out[f"transverse_{m + 1}"] = w[:, m] / scale[m]
        out[f"longitudinal_{m + 1}"] = u[:, m] / scale[m]
    bounds = []
    for key in ("upper_span", "lower_span"):
        sp_ = s.info.get(key)
        if sp_ is not None:
            bounds += [sp_["X0"], sp_["X1"]]
    out["region_bounds_m"] = _path_coordinate(sm, np.asarray(bounds, float))
    out["_units"] = {"s_m": "m", "region_bounds_m": "m"}
    return out


# ------------------------------------------------------------------------------------------------
# solutions
# ------------------------------------------------------------------------------------------------

def run_static(cfg, model="drive", **build) -> FitResult:
    """Static equilibrium: realised span tensions (N), centre distance (m), residual, iterations."""
    sm = build_model(cfg, model, **build)
    st = sm.static_summary()
    r = _result(sm, "static", cfg,
                f"static equilibrium: residual {st['residual_norm_N']:.3g} N after "
                f"{st['iterations']} Newton iterations (last solve), {sm.build_s:.3g} s")
    s = sm.system
    X = s.mesh.node_X
    P = s.positions(s.q_ref, X)
    r.series["equilibrium"] = {"X_m": X, "x_m": P[:, 0], "y_m": P[:, 1],
                               "_units": {"X_m": "m", "x_m": "m", "y_m": "m"}}
    mesh = s.mesh
    Xc = np.linspace(mesh.X[0], mesh.X[-1], 8 * mesh.n_elements + 1)     # the cubic belt curve
    Pc = s.positions(s.q_ref, Xc)
    r.series["belt_curve"] = {"X_m": Xc, "x_m": Pc[:, 0], "y_m": Pc[:, 1],
                              "_units": {"X_m": "m", "x_m": "m", "y_m": "m"}}
    if s.pulleys:
        r.series["pulleys"] = {"x_m": np.array([s.q_ref[p.dofs[0]] for p in s.pulleys]),
                               "y_m": np.array([s.q_ref[p.dofs[1]] for p in s.pulleys]),
                               "radius_m": np.array([p.radius for p in s.pulleys])}
    return r


def run_modes(cfg, model="drive", *, n_modes=10, damped=False, **build) -> FitResult:
    """First ``n_modes`` modes (undamped, or complex with ``damped``), classified by kind."""
    from beltid.ancf import modes

    if isinstance(n_modes, bool) or int(n_modes) != n_modes or n_modes < 1:
        raise InputError(f"--modes must be a positive integer, got {n_modes!r}")
    sm = build_model(cfg, model, **build)
    t0 = time.perf_counter()
    lin = sm.linear()
    md = modes(lin, int(n_modes), damped=damped)
    t_modes = time.perf_counter() - t0
    recs = [{"index": i + 1, "frequency_Hz": float(md.frequency_Hz[i]),
             "damping_ratio": float(md.damping_ratio[i]), "kind": str(md.kind[i])}
            for i in range(md.frequency_Hz.size)]
    r = _result(sm, "modes", cfg,
                f"{len(recs)} {'complex' if damped else 'undamped'} modes of {lin.n_dof} DOFs")
    r.extra["timings_s"]["linearise_and_modes"] = t_modes
    r.extra["damped"] = bool(damped)
    r.extra["span_tension_N"] = sm.span_tension()
    r.extra["modes"] = recs
    r.extra["shares"] = {"kinds": list(_kinds()), "values": md.shares.tolist()}
    if md.damped_frequency_Hz is not None:
        for rec, fd in zip(recs, md.damped_frequency_Hz):
            rec["damped_frequency_Hz"] = float(fd)
    r.series["modes"] = {"index": np.arange(1, len(recs) + 1), "frequency_Hz": md.frequency_Hz,
                         "damping_ratio": md.damping_ratio, "kind": np.asarray(md.kind, dtype=str)}
    r.series["mode_shapes"] = _mode_shapes(sm, md)
    return r


def _kinds():
    from beltid.ancf import KINDS

    return KINDS


def modes_json(result: FitResult) -> dict:
    """The ``modes --format json`` object: span tension and the mode list (nothing else)."""
    def num(x):  # strict JSON: a non-finite value (e.g. the damping of a zero-frequency mode) is null
        return None if x is None or not math.isfinite(x) else float(x)

    return {"span_tension_N": num(result.extra["span_tension_N"]),
            "modes": [{"index": int(m["index"]), "frequency_Hz": num(m["frequency_Hz"]),
                       "damping_ratio": num(m["damping_ratio"]), "kind": str(m["kind"])}
                      for m in result.extra["modes"]]}


# ---- free response --------------------------------------------------------------------------------

def _pluck_state(sm: SimModel, amplitude_m, pluck_at_m):
    """Full coordinates of the released shape: a triangular transverse pluck of the upper span
    (apex ``amplitude_m`` at ``pluck_at_m`` from the left tangent point, zero at both tangent
    points; node positions and slopes), or for the belt-weight specimen the weight pulled along the
    belt axis by ``amplitude_m`` with the belt stretched uniformly."""
    s = sm.system
    q = s.q_ref.copy()
    nn = s.mesh.n_nodes
    Q = q[: 4 * nn].reshape(nn, 4)
    X = s.mesh.node_X
    t, n = _normals(s, s.q_ref, X)
    a = float(amplitude_m)
    if sm.name == "belt-weight":
        L = s.info["length_m"]
        Q[:, 0:2] += (a * X / L)[:, None] * t
        Q[:, 2:4] += (a / L) * t
        return q
    span = s.info["upper_span"]
    lam, L = span["stretch"], span["length_m"]
    d = lam * (X - span["X0"])
    p = float(pluck_at_m)
    inside = (np.asarray(s.node_region) == "upper-span") & (d > 0) & (d < L)
    w = np.where(d < p, a * d / p, a * (L - d) / (L - p))
    dw = np.where(d < p, a / p, -a / (L - p))
    dw = np.where(np.isclose(d, p, rtol=0, atol=1e-12), 0.5 * (a / p - a / (L - p)), dw)
    Q[inside, 0:2] += w[inside, None] * n[inside]
    Q[inside, 2:4] += (lam * dw[inside])[:, None] * n[inside]    # dr/dX = lambda dr/ds
    return q


def _state_matrix_radius(lin):
    """Largest |lambda| of the first-order form (sets the explicit step: RK4 is stable for
    |lambda| h below about 2.6-2.8). The Kelvin-Voigt damping of short elements gives a large real
    eigenvalue, often well above the highest elastic frequency."""
    import scipy.linalg as sla
    from threadpoolctl import threadpool_limits

    n = lin.n_dof
    with threadpool_limits(1):
        MK = sla.solve(lin.M, lin.K_complex.real, assume_a="pos")
        MC = sla.solve(lin.M, lin.C, assume_a="pos")
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-MK, -MC]])
        return float(np.max(np.abs(sla.eigvals(A))))


def _integrate(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz, fs_min_Hz, rho_inf):
    """Run one integrator; output on a uniform grid with at least ``fs_min_Hz`` samples per s.

    Default steps: generalised-alpha min(2e-4, 1/(60 f_top)) s (at least 60 steps per period of
    the highest frequency of interest: period error ~ (w h)^2/12 < 1e-3); RK4 0.9 * 2.5/|lambda|_max
    (stability of the stiffest state-space root); LSODA adaptive, ``dt`` is its output interval.
    ``t_end`` is rounded up to a whole number of output intervals so that the output grid is
    uniform. Returns (IntegrationResult, info dict)."""
    if integrator not in INTEGRATORS:
        raise InputError(f"unknown integrator {integrator!r}; choose one of {', '.join(INTEGRATORS)}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise InputError(f"--dt must be a positive time step in s, got {dt!r}")
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"--t-end must be positive (s), got {t_end!r}")
    info = {"integrator": integrator}
    try:
        res, info = _integrate_steps(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz,
                                     fs_min_Hz, rho_inf, info)
    finally:  # the integrators move the stick anchors: put them back at the equilibrium
        sm.system.set_stick_anchors(sm.system.q_ref)
    return res, info


def _integrate_steps(sm, system, q0, v0, t_end, dt, integrator, f_top_Hz, fs_min_Hz, rho_inf, info):
    from beltid.ancf.integrate import generalized_alpha, lsoda, rk4

    dt_out_max = 1.0 / fs_min_Hz
    if integrator == "generalized-alpha":
        h = min(2e-4, 1.0 / (60.0 * f_top_Hz)) if dt is None else float(dt)
        every = max(1, int(dt_out_max / h + 1e-9))
        t_end = math.ceil(t_end / (every * h) - 1e-9) * every * h
        res = generalized_alpha(system, q0, v0, t_end, h, rho_inf=rho_inf, output_every=every)
        info["rho_inf"] = rho_inf
    elif integrator == "rk4":
        if dt is None:
            lam_max = _state_matrix_radius(sm.linear())
            h = 0.9 * 2.5 / lam_max
            info["stability_radius_1_s"] = lam_max
        else:
            h = float(dt)
        every = max(1, int(dt_out_max / h + 1e-9))
        t_end = math.ceil(t_end / (every * h) - 1e-9) * every * h
        res = rk4(system, q0, v0, t_end, h, output_every=every)
    else:
        h_out = dt_out_max if dt is None else float(dt)
        n_out = max(2, int(round(t_end / h_out)) + 1)
        t_eval = np.linspace(0.0, t_end, n_out)
        # rtol 1e-6 on coordinates of O(0.5 m); a tighter rtol multiplies the (already many)
        # steps that the Kelvin-Voigt stiffness forces on LSODA (rtol 1e-8: 5x slower)
        res = lsoda(system, q0, v0, t_end, rtol=1e-6, atol=1e-10, t_eval=t_eval)
        every = None
    info.update(dt_s=res.dt, output_every=every, n_steps=res.n_steps,
                n_force_evals=res.n_force_evals, n_factorizations=res.n_factorizations,
                wall_time_s=res.wall_time, message=res.message)
    return res, info


def _reference_modes(sm: SimModel, n):
    """Linearised reference of the first ``n`` span modes: for the upper span the mode of each span
    order that the upper span dominates (``method="dominant"``; the free response shows both
    members of a top/bottom pair, see ancf/NOTES.md) and the configured pair rule
    (``simulator.mode_pairs``); for the belt-weight specimen the first ``n`` longitudinal modes.
    Returns (order, f_ref, zeta_ref, f_config, all_mode_frequencies)."""
    from beltid.ancf import modes, upper_span_frequencies

    lin = sm.linear()
    if sm.upper_span:
        _, md, W = upper_span_frequencies(lin, n, method="dominant", n_search=_N_SEARCH,
                                          full_output=True)
        idx = np.argmax(W, axis=0)
        f_ref, z_ref = md.frequency_Hz[idx], md.damping_ratio[idx]
        f_cfg = upper_span_frequencies(lin, n, method=sm.settings["mode_pairs"], n_search=_N_SEARCH)
        return np.arange(1, n + 1), f_ref, z_ref, f_cfg, md.frequency_Hz
    md = modes(lin, min(_N_SEARCH, lin.n_dof))
    idx = [i for i, k in enumerate(md.kind) if k == "longitudinal"][:n]
    if not idx:
        raise InputError("the belt-weight model has no longitudinal mode among its lowest modes")
    idx = np.asarray(idx)
    return (np.arange(1, idx.size + 1), md.frequency_Hz[idx], md.damping_ratio[idx],
            md.frequency_Hz[idx], md.frequency_Hz)


def _match_peaks(ext, sensors, f_ref, all_f, T, warnings):
    """Per sensor and reference mode: the free-response frequency explaining that mode.

    A peak belongs to mode k when the linearised mode nearest to it lies within the record's
    resolution 1/T of f_ref[k] (so an unresolvable pair counts as one) and within 10 % of f_ref[k];
    the strongest such peak is taken. Returns {sensor: (f (n,), zeta (n,), unc (n,))}, NaN where
    nothing matched."""
    out = {}
    for name in sensors:
        m = ext.sensor == name
        pf, pz = ext.frequency_Hz[m], ext.damping_ratio[m]
        pu, pa = ext.uncertainty_Hz[m], ext.amplitude[m]
        f = np.full(f_ref.size, np.nan)
        z, u = f.copy(), f.copy()
        for k, fr in enumerate(f_ref):
            near = all_f[np.argmin(np.abs(all_f[None, :] - pf[:, None]), axis=1)] if pf.size else pf
            ok = (np.abs(near - fr) <= 1.0 / T + 1e-9 * fr) & (np.abs(pf - fr) <= 0.1 * fr)
            if ok.any():
                i = np.flatnonzero(ok)[np.argmax(np.abs(pa[ok]))]
                f[k], z[k], u[k] = pf[i], pz[i], pu[i]
            else:
                warnings.append(f"free response: no peak of mode {k + 1} ({fr:.5g} Hz linearised) "
                                f"at sensor '{name}' (a node there, or the record is too short)")
        out[name] = (f, z, u)
    return out


def run_free(cfg, model="drive", *, integrator="generalized-alpha", dt=None, t_end=None,
             amplitude_m=DEFAULT_AMPLITUDE_M, pluck_at_m=None, n_modes=None, step_check=False,
             **build) -> FitResult:
    """Release the upper span from a transverse pluck (belt-weight: the weight from an axial pull),
    integrate, extract the natural frequencies of the free response at the sensors
    (``rig.span_sensor_positions_m``; belt-weight: the weight) with
    :func:`beltid.identify.sinusoids.extract_frequencies` and compare them with the linearised
    ones. Table ``frequencies``: measured = free response, model = linearised (Hz); table
    ``damping``: damping ratios (free response vs the modal estimate of the linearised model).
    Series ``free_response`` (time_s, disp_<sensor>_m) and ``free_spectrum``.

    ``step_check`` (fixed-step integrators): integrate once more with half the step and report,
    per row, the time-step error of the frequencies by Richardson's estimate
    ``(f(h) - f(h/2)) 2^p / (2^p - 1)`` (p = 2 generalised-alpha, 4 RK4) in
    ``extra["step_check"]``, with a warning where it exceeds 0.1 % of the frequency."""
    from beltid.identify.sinusoids import extract_frequencies

    if not (isinstance(amplitude_m, (int, float)) and math.isfinite(amplitude_m) and amplitude_m != 0):
        raise InputError(f"--amplitude-m must be a non-zero length in m, got {amplitude_m!r}")
    n = (1 if model == "belt-weight" else DEFAULT_FREE_MODES) if n_modes is None else n_modes
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"--modes must be a positive integer, got {n_modes!r}")
    n = int(n)
    if step_check and integrator not in STEP_ORDER:
        raise InputError(f"--step-check needs a fixed-step integrator ({', '.join(STEP_ORDER)}); "
                         f"{integrator} controls its own error")
    sm = build_model(cfg, model, **build)
    warnings = sm.warnings
    if sm.eta:
        warnings.append("hysteretic-damping acts on the linearised model only; the time "
                        "integration does not include it")
    rho_inf = _num(cfg, "simulator.rho_inf")
    if not 0.0 <= rho_inf <= 1.0:
        raise InputError(f"config simulator.rho_inf must be in [0, 1], got {rho_inf:g}")
    s = sm.system
    t0 = time.perf_counter()
    order, f_ref, z_ref, f_cfg, all_f = _reference_modes(sm, n)
    t_lin = time.perf_counter() - t0
    if sm.upper_span:
        L = sm.span_length_m
        p = DEFAULT_PLUCK_FRACTION * L if pluck_at_m is None else float(pluck_at_m)
        if not (math.isfinite(p) and 0.0 < p < L):
            raise InputError(f"--pluck-at {p:g} m must be inside the upper span (0, {L:.6g}) m "
                             "(from the left tangent point)")
        if abs(amplitude_m) > 0.02 * L:
            warnings.append(f"pluck amplitude {amplitude_m:g} m is large (> 2 % of the span): the "
                            "stretching raises the frequencies above the linearised ones")
        sensors = sm.sensor_points(_positions(cfg, "rig.span_sensor_positions_m"),
                                   "rig.span_sensor_positions_m")
        direction = "transverse"
    else:
        p = None
        if pluck_at_m is not None:
            warnings.append("--pluck-at does not apply to the belt-weight specimen; ignored")
        sensors = {"weight": s.info["length_m"]}
        direction = "longitudinal"
    if t_end is None:
        t_end = max(0.5, 20.0 / float(f_ref[0]))
    elif not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end * f_ref[0] >= 3.0):
        raise InputError(f"--t-end {t_end!r} s is too short: the frequencies of a free response need "
                         f"at least 3 periods of mode 1 ({3.0 / f_ref[0]:.3g} s; default "
                         f"{max(0.5, 20.0 / float(f_ref[0])):.3g} s)")
    f_top = float(np.max(f_ref))
    q_full0 = _pluck_state(sm, amplitude_m, p)
    C = _measure_rows(sm, list(sensors.values()), direction)
    names = list(sensors)

    def response(h):
        """Integrate with step h (None: the default), extract and match the frequencies."""
        res, info = _integrate(sm, s, q_full0[s.free], np.zeros(s.n_dof), float(t_end), h,
                               integrator, f_top, max(2000.0, 10.0 * f_top), rho_inf)
        Y = (res.q - s.q_ref[s.free][None, :]) @ C.T                 # (n_t, n_sensors)
        fs = 1.0 / float(np.median(np.diff(res.t)))
        t1 = time.perf_counter()
        ext = extract_frequencies(res.t, {nm: Y[:, k] for k, nm in enumerate(names)},
                                  fmax=min(0.45 * fs, max(2.0 * f_top, f_top + 20.0)))
        t_ext = time.perf_counter() - t1
        w = [f"free response: {x}" for x in ext.warnings]
        matched = _match_peaks(ext, names, f_ref, all_f, res.t[-1] - res.t[0], w)
        return res, info, Y, fs, ext, t_ext, w, matched

    res, info, Y, fs, ext, t_ext, w, matched = response(dt)
    warnings += w
    T = res.t[-1] - res.t[0]
    keys_mode = np.tile(order, len(names))
    keys_sensor = np.repeat(np.asarray(names, dtype=object), order.size)
    f_free = np.concatenate([matched[nm][0] for nm in names])
    z_free = np.concatenate([matched[nm][1] for nm in names])
    u_free = np.concatenate([matched[nm][2] for nm in names])
    check = None
    if step_check:
        res2, info2, *_, matched2 = response(info["dt_s"] / 2.0)
        f_half = np.concatenate([matched2[nm][0] for nm in names])
        p_ord = STEP_ORDER[integrator]
        est = (f_free - f_half) * 2.0**p_ord / (2.0**p_ord - 1.0)
        check = {"dt_s": info["dt_s"], "dt_half_s": info2["dt_s"], "order": p_ord,
                 "frequency_half_Hz": f_half.tolist(), "step_error_Hz": est.tolist(),
                 "wall_time_s": res2.wall_time}
        rel_err = np.abs(est) / np.abs(f_free)
        if np.any(rel_err > 1e-3):
            k = int(np.nanargmax(rel_err))
            warnings.append(f"time step {info['dt_s']:.3g} s: the estimated step error of mode "
                            f"{keys_mode[k]} ({keys_sensor[k]}) is {est[k]:+.3g} Hz "
                            f"({100 * rel_err[k]:.2g} % > 0.1 %); use a smaller --dt "
                            f"(the error scales with dt^{p_ord})")
    r = _result(sm, "free", cfg, "")
    r.tables["frequencies"] = Table("frequencies", {"mode": keys_mode, "sensor": keys_sensor},
                                    f_free, np.tile(f_ref, len(names)), "Hz", "frequency_Hz")
    r.tables["damping"] = Table("damping", {"mode": keys_mode, "sensor": keys_sensor},
                                z_free, np.tile(z_ref, len(names)), "1", "damping_ratio")
    ok = np.isfinite(f_free)
    worst = float(np.max(np.abs(f_free[ok] / np.tile(f_ref, len(names))[ok] - 1))) if ok.any() else float("nan")
    r.message = (f"free response of {T:.3g} s by {integrator} ({res.n_steps} steps, "
                 f"{res.wall_time:.3g} s): largest |free/linearised - 1| = {100 * worst:.3g} %")
    r.extra["timings_s"].update(linearise_and_modes=t_lin, integrate=res.wall_time, extract=t_ext)
    r.extra["integration"] = info
    if check is not None:
        r.extra["step_check"] = check
        r.extra["timings_s"]["step_check"] = check["wall_time_s"]
    r.extra["release"] = {"amplitude_m": float(amplitude_m), "pluck_at_m": p,
                          "sensors_X_m": {k: float(v) for k, v in sensors.items()},
                          "direction": direction}
    r.extra["linearised"] = {"frequency_Hz": f_ref.tolist(), "damping_ratio": z_ref.tolist(),
                             "upper_span_Hz_by_config_rule": f_cfg.tolist(),
                             "reference": ("dominant pair member" if sm.upper_span
                                           else "longitudinal modes")}
    r.extra["frequency_uncertainty_Hz"] = u_free.tolist()     # 1-sigma, rows of the table
    r.extra["free_peaks"] = ext.records()
    r.extra["max_relative_difference"] = worst
    r.series["free_response"] = {"time_s": res.t, **{f"disp_{nm}_m": Y[:, k] for k, nm in enumerate(names)},
                                 "_units": {"time_s": "s"}}
    spec = {}
    fmax_plot = min(0.45 * fs, 1.5 * f_top + 20.0)
    for nm in names:
        sp_ = ext.spectra.get(nm)
        if sp_ is None:
            continue
        sel = sp_.frequency_Hz <= fmax_plot
        spec.setdefault("frequency_Hz", sp_.frequency_Hz[sel])
        spec[f"amplitude_{nm}_m"] = sp_.amplitude[sel]
    if spec:
        spec["linearised_Hz"] = f_ref
        spec["_units"] = {"frequency_Hz": "Hz", "linearised_Hz": "Hz"}
        r.series["free_spectrum"] = spec
    return r


# ---- FRF -------------------------------------------------------------------------------------------

class _Forced:
    """The system protocol plus a point force ``F(t)`` along a fixed direction (generalised force
    vector ``b`` over the free DOFs); the force does not depend on the state, so the Jacobians are
    the system's."""

    def __init__(self, system, b, force):
        self.system, self.b, self.force = system, b, force
        self.n_dof = system.n_dof
        self._b_full = system.expand_v(b) if hasattr(system, "expand_v") else None

    def kernel_args(self, t):
        """The compiled-residual arguments of the system with the point force added (so the
        implicit integrators take their compiled path, see ancf/kernels.py), or None."""
        ka = getattr(self.system, "kernel_args", None)
        if not callable(ka) or self._b_full is None:
            return None
        return ka(t, extra_force=self._b_full * self.force(t))

    def mass_matrix(self):
        return self.system.mass_matrix()

    def forces(self, q, v, t):
        return self.system.forces(q, v, t) + self.b * self.force(t)

    def force_jacobians(self, q, v, t):
        return self.system.force_jacobians(q, v, t)

    def update_state(self, q, v, t):
        """Commit the system's history variables (penalty-stick anchors) after a step."""
        hook = getattr(self.system, "update_state", None)
        if callable(hook):
            hook(q, v, t)


def _random_force(n, dt, f_hi, rms, seed):
    """Gaussian random force on a grid of step ``dt`` (s), band-limited to (0, f_hi] Hz by zeroing
    FFT bins, scaled to ``rms`` N."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n)
    X = np.fft.rfft(x)
    f = np.fft.rfftfreq(n, dt)
    X[(f <= 0) | (f > f_hi)] = 0.0
    y = np.fft.irfft(X, n)
    sd = float(np.std(y))
    return y * (rms / sd) if sd > 0 else y


def run_frf(cfg, model="drive", *, fmin=DEFAULT_FMIN_HZ, fmax=DEFAULT_FMAX_HZ, lines=DEFAULT_LINES,
            method="linear", force_at_m=None, integrator="generalized-alpha", dt=None, t_end=None,
            force_rms_N=DEFAULT_FORCE_RMS_N, seed=0, **build) -> FitResult:
    """Receptance FRFs (m/N) between a transverse force at ``force_at_m`` (m from the left tangent
    point; :func:`default_force_point`) and the transverse displacement at the sensors
    ``rig.sensor_positions_m`` (from the right end); belt-weight: axial force and displacement at
    the weight.

    ``method="linear"``: the linearised model at ``lines`` equally spaced lines in [fmin, fmax]
    (complete complex-mode expansion). ``method="time"``: a Gaussian random force band-limited to
    1.25 fmax (RMS ``force_rms_N``), integrated from equilibrium, H1 = S_fx/S_ff
    (:func:`beltid.identify.h1.estimate_frf`, Hann, 50 % overlap) with line spacing
    (fmax - fmin)/(lines - 1) and ``DEFAULT_AVERAGES`` averages unless ``t_end`` sets the record;
    the linearised FRF at the same lines is kept for comparison. Series ``frf_<sensor>``."""
    from beltid.ancf import frf as ancf_frf
    from beltid.ancf import point_vectors

    for name, v in (("--fmin", fmin), ("--fmax", fmax)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"{name} must be a non-negative frequency in Hz, got {v!r}")
    if not fmax > fmin:
        raise InputError(f"need --fmax > --fmin, got {fmin:g} and {fmax:g} Hz")
    if isinstance(lines, bool) or int(lines) != lines or lines < 2:
        raise InputError(f"--lines must be an integer >= 2, got {lines!r}")
    if method not in FRF_METHODS:
        raise InputError(f"unknown FRF method {method!r}; choose one of {', '.join(FRF_METHODS)}")
    lines = int(lines)
    sm = build_model(cfg, model, force_at_m=force_at_m if model != "belt-weight" else None,
                     need_force_point=(model != "belt-weight"), **build)
    warnings = sm.warnings
    if model == "belt-weight" and force_at_m is not None:
        warnings.append("--force-at does not apply to the belt-weight specimen (the force acts on "
                        "the weight); ignored")
    s = sm.system
    if sm.upper_span:
        X_f = sm.span_X(sm.force_at_m, "--force-at")
        sensors = sm.sensor_points(_positions(cfg, "rig.sensor_positions_m"), "rig.sensor_positions_m")
        direction = "transverse"
    else:
        X_f = s.info["length_m"]
        sensors = {"weight": X_f}
        direction = "longitudinal"
    names = list(sensors)
    X_s = np.array([sensors[nm] for nm in names])
    t0 = time.perf_counter()
    lin = sm.linear()
    t_lin = time.perf_counter() - t0
    r = _result(sm, "frf", cfg, "")
    r.extra["excitation"] = {"force_at_m": sm.force_at_m, "force_X_m": float(X_f),
                             "sensors_X_m": {k: float(v) for k, v in sensors.items()},
                             "direction": direction, "quantity": "receptance", "unit": "m/N"}
    r.extra["method"] = method
    if method == "linear":
        freqs = np.linspace(float(fmin), float(fmax), lines)
        t1 = time.perf_counter()
        H = ancf_frf(lin, freqs, X_f, X_s, direction=direction)          # (n_f, n_s)
        t_frf = time.perf_counter() - t1
        r.extra["timings_s"].update(linearise=t_lin, frf=t_frf)
        r.message = (f"linearised receptance, {lines} lines in [{fmin:g}, {fmax:g}] Hz, "
                     f"{len(names)} sensor(s), {t_frf:.3g} s")
        coh = [None] * len(names)
        H_lin = H
    else:
        from beltid.identify.h1 import estimate_frf, welch_settings

        if sm.eta:
            warnings.append("hysteretic-damping acts on the linearised model only; the time "
                            "integration does not include it")
        if not (isinstance(force_rms_N, (int, float)) and math.isfinite(force_rms_N) and force_rms_N > 0):
            raise InputError(f"--force-rms-N must be positive, got {force_rms_N!r}")
        df = (float(fmax) - float(fmin)) / (lines - 1)
        seg = 1.0 / df
        if t_end is None:
            t_end = seg * (1.0 + (DEFAULT_AVERAGES - 1) * 0.5)
        rho_inf = _num(cfg, "simulator.rho_inf")
        fs_min = max(2000.0, 8.0 * float(fmax))
        f_hi = 1.25 * float(fmax)
        b = point_vectors(lin, X_f, direction)[0]
        # force samples on a fine grid (<= the integration step), linearly interpolated in time
        h_grid = min(1.0 / (20.0 * f_hi), 1.0 / fs_min) if dt is None else min(float(dt), 1.0 / fs_min)
        n_grid = int(math.ceil(float(t_end) / h_grid)) + 2
        t_grid = np.arange(n_grid) * h_grid
        f_grid = _random_force(n_grid, h_grid, f_hi, float(force_rms_N), seed)
        forced = _Forced(s, b, lambda t: float(np.interp(t, t_grid, f_grid)))
        res, info = _integrate(sm, forced, s.q0, np.zeros(s.n_dof), float(t_end), dt, integrator,
                               f_hi, fs_min, rho_inf)
        C = _measure_rows(sm, list(X_s), direction)
        Y = (res.q - s.q_ref[s.free][None, :]) @ C.T
        force = np.interp(res.t, t_grid, f_grid)
        fs = 1.0 / float(np.median(np.diff(res.t)))
        settings = welch_settings(res.t.size, fs, segment_s=seg, overlap=0.5, window="hann")
        est = [estimate_frf(force, Y[:, k], fs, settings=settings, f_min_Hz=float(fmin),
                            f_max_Hz=float(fmax), tension_N=sm.tension_N, sensor=nm)
               for k, nm in enumerate(names)]
        freqs = est[0].frequency_Hz
        H = np.stack([e.H for e in est], axis=1)
        coh = [e.coherence for e in est]
        H_lin = ancf_frf(lin, freqs, X_f, X_s, direction=direction)
        check = []
        for k, nm in enumerate(names):
            good = (coh[k] >= 0.9) & (np.abs(H_lin[:, k]) > 0)
            d_dB = 20 * np.log10(np.abs(H[good, k]) / np.abs(H_lin[good, k])) if good.any() else np.array([])
            check.append({"sensor": nm, "lines_coherence_ge_0.9": int(good.sum()),
                          "rms_dB": float(np.sqrt(np.mean(d_dB**2))) if d_dB.size else None,
                          "median_dB": float(np.median(d_dB)) if d_dB.size else None})
        r.extra["h1_vs_linearised"] = check
        r.extra["welch"] = settings.to_dict()
        r.extra["integration"] = info
        r.extra["force_rms_N"] = float(force_rms_N)
        r.extra["seed"] = int(seed)
        r.extra["timings_s"].update(linearise=t_lin, integrate=res.wall_time)
        r.series["force_response"] = {"time_s": res.t, "force_N": force,
                                      **{f"disp_{nm}_m": Y[:, k] for k, nm in enumerate(names)}}
        r.message = (f"H1 of a random-force response of {res.t[-1]:.3g} s by {integrator} "
                     f"({res.n_steps} steps, {res.wall_time:.3g} s), {settings.n_segments} segments, "
                     f"line spacing {settings.df_Hz:.4g} Hz")
    frfs = []
    for k, nm in enumerate(names):
        ser = {"frequency_Hz": freqs, "H": H[:, k], "_units": {"frequency_Hz": "Hz", "H": "m/N"}}
        if coh[k] is not None:
            ser["coherence"] = coh[k]
            ser["H_linearised"] = H_lin[:, k]
            ser["_units"]["H_linearised"] = "m/N"
        r.series[f"frf_{nm}"] = ser
        frfs.append({"sensor": nm, "tension_N": sm.tension_N, "kind": "receptance", "unit": "m/N",
                     "frequency_Hz": freqs.tolist(), "re": H[:, k].real.tolist(),
                     "im": H[:, k].imag.tolist()})
    r.extra["frfs"] = frfs
    return r


def frf_records(result: FitResult):
    """(frequency_Hz, H, tension_N, sensor) per FRF of an frf result, in sensor order."""
    out = []
    for fr in result.extra["frfs"]:
        ser = result.series[f"frf_{fr['sensor']}"]
        out.append((np.asarray(ser["frequency_Hz"]), np.asarray(ser["H"]), fr["tension_N"], fr["sensor"]))
    return out


def simulate(solution, cfg, model="drive", **options) -> FitResult:
    """Run ``solution`` (static, modes, free, frf) of ``model`` with ``options`` (see run_*)."""
    runners = {"static": run_static, "modes": run_modes, "free": run_free, "frf": run_frf}
    if solution not in runners:
        raise InputError(f"unknown solution {solution!r}; choose one of {', '.join(SOLUTIONS)}")
    return runners[solution](cfg, model, **options)


__all__ = ["MODELS", "SOLUTIONS", "INTEGRATORS", "FRF_METHODS", "SimModel", "build_model", "material",
           "default_force_point", "run_static", "run_modes", "run_free", "run_frf", "simulate",
           "modes_json", "frf_records"]


# ---- for the fits: upper-span frequencies by the free-response route ------------------------------

def free_response_frequencies(cfg, tension_N, EI_Nm2, masses=(), n_modes=3, t_end=0.3):
    """First ``n_modes`` upper-span frequencies (Hz) of the drive by the reference method of
    MODEL.md §4.2: displace the upper span, release, integrate (generalised-alpha), extract the
    frequencies of the free response at the span sensors. ``EI_Nm2`` whole belt; ``masses``
    [(kg, m from the left tangent point)]. Per mode the sensor with the smallest frequency
    uncertainty is taken; a mode no sensor shows is NaN (the fit then reports failure)."""
    import copy

    from beltid.io.config import Config

    c = Config(copy.deepcopy(dict(cfg)), getattr(cfg, "text", ""))
    c["belt"]["EI_Nm2_per_rib"] = units.to_per_rib(float(EI_Nm2), c["belt"]["ribs"])
    c["effects"] = {}
    if masses:
        (m, x), = masses  # the added-mass effect places one mass
        c["effects"]["added-mass"] = {"mass_kg": float(m), "position_m": float(x)}
    r = run_free(c, "drive", tension_N=float(tension_N), n_modes=int(n_modes), t_end=float(t_end))
    t = r.tables["frequencies"]
    u = np.asarray(r.extra["frequency_uncertainty_Hz"], dtype=float)
    out = np.full(int(n_modes), np.nan)
    for k in range(1, int(n_modes) + 1):
        sel = (t.keys["mode"] == k) & np.isfinite(t.measured) & np.isfinite(u)
        if sel.any():
            i = np.flatnonzero(sel)[np.argmin(u[sel])]
            out[k - 1] = t.measured[i]
    return out


def _free_task(task):
    cfg, F, EI, masses, n = task
    return free_response_frequencies(cfg, F, EI, masses, n)


class FreeResponseSolver:
    """Callable (tension_N, mode, EI_Nm2 whole belt, masses) -> frequencies (Hz) of the drive by
    the free-response route, one integration per tension through the executor seam (cached)."""

    def __init__(self, cfg, elements=None, jobs=1):
        import copy

        from beltid.executor import Executor
        from beltid.io.config import Config

        self.cfg = Config(copy.deepcopy(dict(cfg)), getattr(cfg, "text", ""))
        if elements is not None:
            self.cfg["simulator"]["elements"] = int(elements)
        self.executor = Executor(jobs, desc="drive free response")
        self.cache = {}
        self.n_solves = 0

    def __call__(self, tension_N, mode, EI, masses=()):
        F = np.asarray(tension_N, dtype=float)
        mode = np.asarray(mode, dtype=int)
        n = int(mode.max())
        masses = tuple((float(m), float(x)) for m, x in masses)
        todo = [Fk for Fk in dict.fromkeys(F.tolist()) if (Fk, float(EI), masses, n) not in self.cache]
        if todo:
            res = self.executor.map(_free_task, [(self.cfg, Fk, float(EI), masses, n) for Fk in todo])
            for Fk, f in zip(todo, res):
                self.cache[(Fk, float(EI), masses, n)] = np.asarray(f)
            self.n_solves += len(todo)
        return np.array([self.cache[(Fk, float(EI), masses, n)][m - 1] for Fk, m in zip(F.tolist(), mode)])

    def close(self):
        self.executor.close()
