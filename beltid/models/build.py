"""A model built from a config and brought to static equilibrium (docs/model.md §0, §3): the one
place that maps a config, a span force and the enabled effects onto :mod:`beltid.ancf` builders.

Models (whole-belt SI; per-rib values converted by :func:`beltid.units.to_whole_belt` only):

* ``span``: pinned-pinned ANCF span of length ``rig.center_distance_m`` at the span force F,
  ``parameters="deformed"`` (rho and EI of the stretched span: the convention of equation (11)).
* ``drive``: the two-pulley drive (``beltid.ancf.build_drive``) with the options of the config's
  ``[simulator]`` section (pulleys, friction law, pulley inertia, slider mass, penalty rule,
  graded mesh), in static equilibrium at span force F with centre distance ``rig.center_distance_m``.
* ``belt-weight``: a belt specimen of length ``length_m`` with a weight ``mass_kg`` (the rig of
  docs/model.md §4.1), always under gravity (the weight is its load; ``simulator.gravity`` is for
  the other models); "tension" does not apply. The static stretch under the weight raises the
  longitudinal tangent stiffness of the (St Venant-Kirchhoff) belt to EA (3 lambda^2 - 1)/2.

Conventions: positions along the upper span ("--force-at", "--pluck-at") are measured from the
left pulley's tangent point; sensor positions (``rig.sensor_positions_m`` for FRFs,
``rig.span_sensor_positions_m`` for free responses) from the right end, as on the rig
(docs/data.md). Transverse displacements and forces act along the belt normal at equilibrium
(upwards on the upper span); on the belt-weight specimen along the belt axis (down at the weight).
"""

from __future__ import annotations

import logging

import math
import time
from dataclasses import dataclass, field

import numpy as np

from beltid.defaults import (DEFAULT_FORCE_FRACTION, DEFAULT_SPECIMEN_LENGTH_M,  # noqa: F401
                             DEFAULT_SPECIMEN_MASS_KG, DEFAULT_TENSION_N, END_ZONE_FRACTION, MODELS)
from beltid.errors import InputError
from beltid.io.config import drive_rig_options, flag, material, number, settings_of
from beltid.effects import EffectSet, get_effect
from beltid.result import FitResult

_log = logging.getLogger(__name__)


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
        elements = settings_of(cfg).simulator.elements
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
                            "is the weight under gravity); ignored")
        return None
    return float(DEFAULT_TENSION_N if tension_N is None else tension_N)


def _resolve_effects(cfg, model, cli_effects, warnings):
    """name -> values (dict) of the effects in the simulation (config [effects] + --effect)."""
    from beltid.effects import resolve_effects

    eff = resolve_effects(model, tuple(cli_effects or ()), settings_of(cfg).effects_table())
    for name, vals in eff.items():
        for k, v in (vals or {}).items():
            if isinstance(v, str):
                raise InputError(f"effect {name}: {k} = {v!r}: a simulation takes the effect's "
                                 "values, not fitted ones; give a number (or leave it out for "
                                 "the default)")
    for name, vals in eff.items():
        e = get_effect(name)
        if not simulable(e):
            raise InputError(f"effect '{name}' is not available in simulate: the ANCF models take "
                             "effects that change the span force, place point masses or add "
                             f"damping ({', '.join(simulable_effects())}); an end spring is "
                             "physical in --model drive (the belt wrap)")
        both = [q for q in e.exclusive if q in (vals or {})]
        if len(both) > 1:
            raise InputError(f"effect {name}: give {' or '.join(both)}, not both")
    return eff


def simulable(effect) -> bool:
    """Whether an effect acts on the ANCF models through the hooks they apply (effective tension,
    point masses, extra damping); end springs and effective lengths belong to other models."""
    return (any(h is not None for h in (effect.effective_tension, effect.point_masses,
                                         effect.extra_damping))
            and effect.end_springs is None and effect.effective_length is None)


def simulable_effects() -> list:
    """Names of the registered effects that a simulation can include."""
    from beltid.effects import EFFECTS, get_effect

    return [n for n in EFFECTS if simulable(get_effect(n))]


def effect_values(eff: dict, ctx: dict) -> dict:
    """Full-JSON-name values of the enabled effects of a simulation: each parameter as given,
    else from the effect's ``defaults`` hook, else its ``starts`` hook (e.g. the transducer mass
    at the excitation point), else its start value."""
    from beltid.effects import get_effect

    out = {}
    for name, given in eff.items():
        e = get_effect(name)
        fill = {**({p.name: p.start for p in e.params}),
                **((e.starts(ctx) or {}) if e.starts is not None else {}),
                **((e.defaults(ctx) or {}) if e.defaults is not None else {}),
                **(given or {})}
        out.update({e.json_name(k): float(v) for k, v in fill.items()})
    return out


def default_force_point(cfg, span_length_m, warnings, force_at_m=None, model="drive"):
    """The excitation point (m from the left tangent point): where an FRF's force acts and where a
    default added mass sits, in ``beltid simulate`` and in the fits alike (one rule).

    ``force_at_m`` if given, else ``rig.excitation_position_m``; either must lie on the span
    [0, L_sp] (InputError) and is used as it is, never moved. A point within ``END_ZONE_FRACTION``
    of the span from either end is at a support (a pulley tangent point): it is warned about, as
    the span barely moves there (a force there gives a small FRF, a mass there hardly changes the
    modes). A force exactly at a pin of the pinned span is refused by :func:`run_frf` (the FRF is
    identically zero there).
    """
    L = span_length_m
    zone = END_ZONE_FRACTION * L
    if force_at_m is not None:
        x, what = float(force_at_m), "--force-at"
        if not (math.isfinite(x) and 0.0 <= x <= L):
            raise InputError(f"--force-at {force_at_m!r} m is outside the upper span [0, {L:.6g}] m "
                             "(measured from the left tangent point)")
    else:
        x, what = number(cfg, "rig.excitation_position_m"), "rig.excitation_position_m"
        if not 0.0 <= x <= L:
            raise InputError(f"config rig.excitation_position_m = {x:g} m is outside the upper span "
                             f"[0, {L:.6g}] m (measured from the left tangent point)")
    if x < zone or x > L - zone:
        warnings.append(f"{what} = {x:g} m is within {zone * 1e3:.3g} mm of a pulley tangent point "
                        "(a support): the span barely moves there, so a force there gives a small "
                        "FRF and an added mass there hardly changes the modes; the rig's shaker "
                        f"sits near L_sp/{1 / DEFAULT_FORCE_FRACTION:g} = "
                        f"{DEFAULT_FORCE_FRACTION * L:.4g} m (configs/5pk1200.toml)")
    return x


def at_pin(x, span_length_m) -> bool:
    """Whether ``x`` (m from the left tangent point) is a pin of the pinned span."""
    L = span_length_m
    return x <= 1e-9 * L or x >= L * (1 - 1e-9)


def build_model(cfg, model="drive", *, tension_N=None, elements=None, effects=(), length_m=None,
                mass_kg=None, force_at_m=None, need_force_point=False, point_masses=()) -> SimModel:
    """Build ``model`` from config ``cfg`` and bring it to static equilibrium.

    ``tension_N``: span force F (N, default ``DEFAULT_TENSION_N``; not for belt-weight).
    ``elements``: belt elements (default ``simulator.elements``). ``effects``: names from
    ``--effect`` (added to the config's ``[effects]``). ``length_m``/``mass_kg``: belt-weight
    specimen. ``force_at_m``: excitation point (m from the left tangent point; see
    :func:`default_force_point`), resolved when given or when ``need_force_point`` (FRFs) or an
    effect places point masses (they default to the excitation point). Raises InputError / ConvergenceError (static solve).
    ``point_masses``: rig parts [(kg, m from the left tangent point)] placed directly
    (e.g. the transducer of a fit's virtual shaker). Effects act through their hooks
    (:class:`beltid.effects.EffectSet`); none is named here.
    """
    from beltid.ancf import build_belt_weight, build_drive, build_span, solve_static

    _check_model(model)
    warnings = []
    n_el = _check_elements(elements, cfg)
    F_req = _check_tension(model, tension_N, warnings)
    mat = material(cfg)
    # the belt-weight specimen's load is its weight: it always hangs under gravity (otherwise its
    # axial force would be ~0, docs/model.md §4.1); simulator.gravity applies to span and drive
    gravity = True if model == "belt-weight" else flag(cfg, "simulator.gravity")
    eff = _resolve_effects(cfg, model, effects, warnings)
    settings = {"elements": n_el, "material_whole_belt": dict(mat), "gravity": gravity}

    span_L = None
    x_force = None
    masses = []
    F = F_req
    ctx = {"transducer_mass_kg": number(cfg, "rig.transducer_mass_kg", nonneg=True)}
    probe = EffectSet(list(eff), {}, ctx)
    if model != "belt-weight":
        span_L = number(cfg, "rig.center_distance_m", positive=True)
        ctx["span_m"] = span_L
        if force_at_m is not None or need_force_point or probe.places_masses():
            x_force = default_force_point(cfg, span_L, warnings, force_at_m, model)
            ctx["excitation_m"] = x_force
    values = effect_values(eff, ctx)
    es = EffectSet(list(eff), values, ctx)
    for e in es.effects:
        own = e.own_values(values)
        if all(own[q.name] == q.neutral for q in e.params):
            warnings.append(f"effect {e.name} with "
                            f"{', '.join(f'{k} = {v:g}' for k, v in own.items())} changes "
                            f"nothing; set its values, e.g. --set \"effects.{e.name}={{...}}\"")
        for q in e.params:
            if not q.lower <= own[q.name] <= q.upper:
                raise InputError(f"effect {e.name}: {q.name} = {own[q.name]:g} {q.unit} is outside "
                                 f"[{q.lower:g}, {q.upper:g}]")
    if F is not None:
        F = float(es.effective_tension(F))
        if not F > 0:
            raise InputError(f"the enabled effects make the span force {F:g} N, not positive")
    eta = es.extra_damping()
    if not eta >= 0:
        raise InputError(f"the enabled effects give a negative loss factor {eta!r}")
    settings["effects"] = {e.name: e.own_values(values) for e in es.effects}
    if model != "belt-weight":
        for m_p, x_p in es.point_masses():
            if not (0.0 <= x_p <= span_L):
                raise InputError(f"a point mass of the enabled effects at {x_p:g} m is outside "
                                 f"the upper span [0, {span_L:.6g}] m")
            masses.append((x_p, m_p))
        for m_p, x_p in point_masses:   # rig parts given directly (kg, m from the left end)
            if not (0.0 <= x_p <= span_L and m_p >= 0):
                raise InputError(f"point mass {m_p:g} kg at {x_p:g} m: outside the upper span "
                                 f"[0, {span_L:.6g}] m or negative")
            masses.append((float(x_p), float(m_p)))
        warnings += es.warnings()
        settings["mode_pairs"] = settings_of(cfg).simulator.mode_pairs   # validated there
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
    _log.info("built %s model: %d elements, %d DOFs, span force %s N, static solve %.3g s", model,
              n_el, system.n_dof, "-" if F is None else f"{F:g}", build_s)
    return SimModel(model, system, state, F, F_req, n_el, span_L, x_force, eta, eff, settings,
                    build_s, warnings)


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
    from beltid.ancf.frf import point_rows

    return point_rows(sm.system, sm.system.q_ref, X, direction)


def _path_coordinate(sm: SimModel, X):
    lam = sm.system.info.get("stretch", 1.0)
    return lam * np.asarray(X, float)
