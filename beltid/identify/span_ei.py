"""Bending stiffness EI from span natural frequencies (docs/model.md §4.2).

EI (N m^2/rib) and the parameters of the enabled effects are fitted by weighted least squares to
every (tension, mode[, sensor]) point of a frequencies table, with the model's frequencies from

- ``string``: f_i = i/(2 L_sp) sqrt(F/rho) (no EI unless an enabled effect adds the parameter ``EI``),
- ``span``:   equation (11), or the tensioned-beam FE when end springs or point masses are on,
- ``drive``:  the upper-span frequencies of the two-pulley ANCF belt drive
  (:mod:`beltid.models.drive`), which includes the belt's wrap on the pulleys.

Uncertainties: 1-sigma from the Jacobian (see :mod:`beltid.identify.lsq`).
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from beltid import units
from beltid.effects import EffectSet, effect_parameters
from beltid.errors import ConvergenceError, InputError
from beltid.identify import discretisation, lsq, multistart
from beltid.io.config import settings_of
from beltid.result import FitResult, Parameter, Table
from beltid.models import span as span_model
from beltid.models import string as string_model

MODELS = ("string", "span", "drive")


@dataclass
class ParamSpec:
    name: str
    start: float
    lower: float
    upper: float
    unit: str
    per_rib: bool = False
    typical: float | None = None
    plausible: tuple = (-float("inf"), float("inf"))
    scan: str | None = None
    neutral: float = 0.0
    effect: bool = True          # added by an effect (False: the model's own EI)


def rig_geometry(cfg, warnings=None) -> dict:
    """Span geometry from a config: span length (m) = the pulleys' centre distance (equal pulleys,
    so the free span runs between the tangent points), rho (kg/m, whole belt), ribs, and the
    excitation point (m from the left tangent point) by the one rule that ``beltid simulate``
    uses too (:func:`beltid.models.build.default_force_point`; its warnings go to ``warnings``)."""
    from beltid.models.build import default_force_point

    s = settings_of(cfg)
    L = s.rig.center_distance_m
    w = [] if warnings is None else warnings
    return {"span_m": L,
            "rho": s.belt.mass_per_length_kg_m,
            "ribs": s.belt.ribs,
            "excitation_m": float(default_force_point(cfg, L, w, model="span"))}


def effect_context(cfg, model, warnings=None) -> dict:
    """The rig as the effects' hooks see it (beltid/effects/registry.py)."""
    g = rig_geometry(cfg, warnings)
    return {"model": model, "span_m": g["span_m"], "rho_kg_m": g["rho"], "ribs": g["ribs"],
            "excitation_m": g["excitation_m"],
            "transducer_mass_kg": float(settings_of(cfg).rig.transducer_mass_kg or 0.0),
            "EI_per_rib": settings_of(cfg).belt.EI_Nm2_per_rib}


def parameter_specs(model: str, effects: dict, cfg, ctx=None) -> tuple[list[ParamSpec], dict]:
    """Free parameters (with start values and bounds) and fixed values for a frequency fit: EI
    (span, drive) and what the enabled effects add (:func:`beltid.effects.effect_parameters`)."""
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' for fit-ei (known: {', '.join(MODELS)})",
                         column="--model")
    ctx = effect_context(cfg, model) if ctx is None else ctx
    EI0 = settings_of(cfg).belt.EI_Nm2_per_rib
    specs, fixed = [], {}
    if model in ("span", "drive"):
        specs.append(ParamSpec("EI", EI0, 0.0, 10.0, units.unit_of("EI"), True, EI0,
                               (1e-5, 1.0), "log", 0.0, effect=False))
    free, fixed = effect_parameters(effects, ctx, "frequency")
    for q in free:
        specs.append(ParamSpec(q.name, q.start, q.lower, q.upper, q.unit, units.is_per_rib(q.name),
                               q.typical, q.plausible, q.scan, q.neutral))
    return specs, fixed


def make_predictor(model: str, cfg, fixed: dict, drive_solver=None, effects=(), ctx=None,
                   n_elements=None):
    """A function (values: dict, tension_N, mode) -> frequencies in Hz for ``model``.

    ``values`` holds per-rib EI and effect parameters by their JSON names (fixed ones merged in);
    the enabled ``effects`` act through their hooks (effective tension, point masses, end
    springs, effective length; beltid/effects/registry.py). ``n_elements``: the FE span's
    elements where the span model needs it (default 24; :func:`beltid.models.span.frequencies`).
    """
    g = rig_geometry(cfg) if ctx is None else {"span_m": ctx["span_m"], "rho": ctx["rho_kg_m"],
                                               "ribs": ctx["ribs"]}
    ctx = effect_context(cfg, model) if ctx is None else ctx
    names = list(effects)

    def predict(values, F, mode):
        v = {**fixed, **values}
        es = EffectSet(names, v, ctx)
        Feff = es.effective_tension(F)
        if np.any(Feff <= 0):
            return np.full(np.shape(F), np.nan)
        EI = units.to_whole_belt(v["EI"], g["ribs"]) if "EI" in v else None
        k = es.end_springs()
        masses = es.point_masses()
        Lsp = es.effective_length(g["span_m"], Feff) if es.changes_length() else g["span_m"]
        if np.any(~(np.asarray(Lsp) > 0)):
            return np.full(np.shape(F), np.nan)
        extra = es.matrices if es.has_matrices() else None   # the effects' matrix hook
        if model == "string" and EI is None and extra is None:
            return string_model.frequencies(Feff, mode, Lsp, g["rho"])
        if model in ("string", "span"):
            return span_model.frequencies(Feff, mode, Lsp, g["rho"], EI or 0.0, k_theta=k,
                                          masses=masses, extra=extra, n_elements=n_elements)
        if drive_solver is None:
            raise InputError("the drive model needs the ANCF simulator", column="--model")
        if es.changes_length() or k:
            raise InputError("an enabled effect changes the span length or adds end springs, "
                             "which the drive model has physically (the belt wrap on the pulleys); "
                             "use it with --model span", column="--effect")
        if extra is not None:
            raise InputError("an enabled effect adds to the model's matrices (the matrix hook), "
                             "which the drive model does not apply (docs/model.md §5); use it "
                             "with --model span", column="--effect")
        return drive_solver(Feff, mode, EI, masses)

    return predict


#: Grid starts polished by the reduced drive's global fits (multistart.POLISH for the others).
SCREEN_POLISH = 8

#: Relative step of the differences through the effects' hooks (cheap functions of the
#: parameters, mostly linear: the step only has to stay above round-off).
HOOK_STEP = 1e-6


def make_jacobian(model: str, cfg, fixed: dict, effects=(), ctx=None, n_elements=None):
    """A function (values, tension_N, mode, names) -> d f/d values (n_points, len(names)) in Hz
    per unit of each parameter, for the ``string`` and ``span`` models; None for the drive (its
    solver has its own) or when an effect changes the span length.

    Exact where it matters and cheap everywhere: the model's derivatives with respect to its
    physical inputs -- EI, the span force, end springs, each point mass and its position -- are
    analytic (equation (11) differentiated, or the FE span's eigenvalue sensitivities,
    :func:`beltid.models.span.derivatives`); how each parameter moves those inputs comes from
    differences of the effects' hooks alone (no model evaluation), by the chain rule."""
    if model not in ("string", "span"):
        return None
    ctx = effect_context(cfg, model) if ctx is None else ctx
    names_eff = list(effects)
    probe = EffectSet(names_eff, {}, ctx)
    if probe.changes_length() or probe.has_matrices():
        # a length or matrix effect: differences of the whole model (no sensitivities here)
        return None
    L, rho, ribs = ctx["span_m"], ctx["rho_kg_m"], ctx["ribs"]
    # the FE span's sensitivities whenever an effect can add springs or masses (even at zero:
    # the derivative of a spring or mass about to appear)
    structural = any(e.end_springs is not None or e.point_masses is not None
                     for e in EffectSet(names_eff, {}, ctx).effects)

    predict = make_predictor(model, cfg, fixed, None, effects, ctx, n_elements)

    def inputs(v, F):
        es = EffectSet(names_eff, v, ctx)
        EI = units.to_whole_belt(v["EI"], ribs) if "EI" in v else None
        return (es.effective_tension(F), EI, es.end_springs(), es.point_masses(keep_zero=True))

    def jac(values, F, mode, names):
        v = {**fixed, **values}
        Feff, EI, k, masses = inputs(v, F)
        if np.any(Feff <= 0):             # as the predictor: no model there
            return np.full((len(Feff), len(names)), np.nan)
        if model == "string" and EI is None:
            d = {"f": string_model.frequencies(Feff, mode, L, rho)}
            d["F"] = d["f"] / (2 * Feff)
            d["EI"] = np.zeros_like(d["f"])
        elif structural:
            d = span_model.derivatives(Feff, mode, L, rho, EI or 0.0, k_theta=k, masses=masses,
                                       n_elements=n_elements)
        else:
            d = span_model.eq11_derivatives(Feff, mode, L, rho, EI or 0.0)
        J = np.zeros((len(Feff), len(names)))
        for j, nm in enumerate(names):
            if nm == "EI":
                J[:, j] += d["EI"] * units.to_whole_belt(1.0, ribs)
                continue
            h = HOOK_STEP * max(abs(v.get(nm, 0.0)), 1.0)
            Fp, _, kp, mp = inputs({**v, nm: v.get(nm, 0.0) + h}, F)
            J[:, j] += d["F"] * (Fp - Feff) / h
            if kp != k:
                J[:, j] += d["k_theta"] * (kp - k) / h
            if mp != masses:
                if len(mp) != len(masses):
                    # a hook that drops its zero masses: the difference of the whole model
                    J[:, j] = (predict({**v, nm: v.get(nm, 0.0) + h}, F, mode)
                               - predict(v, F, mode)) / h
                    continue
                for i, ((m0, x0), (m1, x1)) in enumerate(zip(masses, mp)):
                    J[:, j] += d["mass"][i] * (m1 - m0) / h + d["position"][i] * (x1 - x0) / h
        return J

    return jac


def drive_starts(table, cfg, effects: dict) -> dict:
    """Start values of a drive fit: the optimum of the same fit with the span model (equation
    (11) or the span FE: milliseconds). Why: every exact drive solve costs
    ~0.1-0.3 s per tension, and from the config's EI (4.8x the optimum on the published table)
    least squares walked 9 lattice nodes (54 solves); from the span optimum it needs 2-3.
    {} when the span fit fails (the config's starts then)."""
    try:
        span = fit_ei(table, "span", cfg, effects)
    except (InputError, ConvergenceError, FloatingPointError, ValueError):
        return {}
    if not span.success:
        return {}
    out = {k: p.value for k, p in span.parameters.items() if np.isfinite(p.value)}
    if not out.get("EI", 1.0) > 0:
        out.pop("EI", None)
    return out


#: Elements of the FE span in the frequency fits (:func:`beltid.models.span.frequencies`), and
#: of the finer mesh of their discretisation check.
SPAN_ELEMENTS = 24
FINER_SPAN_ELEMENTS = 48
#: Elements of the FE span on which a global refit screens and polishes its starts
#: (:func:`beltid.identify.multistart.global_fit`; the winner is polished on SPAN_ELEMENTS).
SEARCH_ELEMENTS = 12
#: Tolerances of the search's local fits (the winner's polish on the fit's mesh goes to 1e-12).
SEARCH_TOL = 1e-5


def _span_discretisation(predict, cfg, fixed, effects, ctx, model, specs, res, F, mode, f_model):
    """The ``discretisation`` object (:mod:`beltid.identify.discretisation`) of a span fit whose
    model uses the FE span (end springs, point masses, matrix effects): one solve per tension
    on twice the elements at the optimum. None where the model is equation (11) alone."""
    values = {s.name: v for s, v in zip(specs, res.x)}
    es = EffectSet(list(effects), {**fixed, **values}, ctx)
    if not (es.end_springs() or es.point_masses() or es.has_matrices()):
        return None
    fine = make_predictor(model, cfg, fixed, None, effects, ctx, n_elements=FINER_SPAN_ELEMENTS)
    delta = fine(values, F, mode) - f_model
    return discretisation.parameter_shift(res.jac, res.weights, delta, [s.name for s in specs],
                                          res.std, elements=SPAN_ELEMENTS,
                                          finer=FINER_SPAN_ELEMENTS)


def drive_discretisation(result, cfg, fine_solver) -> dict | None:
    """The ``discretisation`` object of a drive fit: the fit's optimum solved exactly on the
    finer mesh of ``fine_solver`` (one solve per tension), the parameter shift to first order
    (:mod:`beltid.identify.discretisation`). None without the fit's Jacobian."""
    got = result.artifacts.get("lsq")
    t = result.main_table
    if got is None or t is None or not result.success:
        return None
    J, w, names, std = got
    effects = dict(result.extra.get("effects_given") or {})
    ctx = effect_context(cfg, "drive")
    values = {n: result.parameters[n].value for n in names}
    pred = make_predictor("drive", cfg, dict(result.extra.get("fixed") or {}), fine_solver,
                          effects, ctx)
    with fine_solver.exact_solves():
        fine = pred(values, t.keys["tension_N"], t.keys["mode"])
    return discretisation.parameter_shift(J, w, fine - t.model, names, std,
                                          elements=fine_solver.options["n_elements"] // 2,
                                          finer=fine_solver.options["n_elements"])


def _subset(x0, free):
    """(x0, mask, full): a fit of the parameters ``free`` (a mask; None: all) with the others
    held at x0; ``full(xs)`` is x0 with the fitted ones replaced."""
    x0 = np.asarray(x0, dtype=float)
    m = np.ones(len(x0), bool) if free is None else np.asarray(free, bool)

    def full(xs):
        x = x0.copy()
        x[m] = xs
        return x

    return x0, m, full


def _coarse_search(model, cfg, fixed, effects, ctx, names, F, mode, f, table, lower, upper,
                   scales):
    """The local fit of a global search on a coarser FE span (equation (11) plus its change:
    1e-4 of the frequencies, ample to rank starts, 3.5 times cheaper); the winner is polished on
    the fit's own mesh. Returns local(x0, free=None) -> LsqResult, with ``.predict``."""
    pc = make_predictor(model, cfg, fixed, None, effects, ctx, n_elements=SEARCH_ELEMENTS)
    jc = make_jacobian(model, cfg, fixed, effects, ctx, n_elements=SEARCH_ELEMENTS)

    def local_coarse(x0, free=None):
        x0, m, full = _subset(x0, free)
        return lsq.fit(lambda xs: pc(dict(zip(names, full(xs))), F, mode), x0[m], f,
                       names=list(np.array(names)[m]), sigma=table.uncertainty_Hz,
                       lower=np.array(lower)[m], upper=np.array(upper)[m],
                       x_scale=np.array(scales)[m],
                       jac=None if jc is None else
                       (lambda xs: jc(dict(zip(names, full(xs))), F, mode, names)[:, m]),
                       tol=SEARCH_TOL)

    local_coarse.predict = pc
    return local_coarse


def fit_ei(table, model: str, cfg, effects: dict | None = None, *, drive_solver=None,
           command="fit-ei", starts: dict | None = None, baseline=None,
           multistart_search: bool = True, bounds: dict | None = None) -> FitResult:
    """Least-squares fit of EI (and enabled effects' parameters) to a :class:`FrequencyTable`.

    ``starts``: start values by parameter name (per rib for EI) instead of the config's; for
    the drive model the default is :func:`drive_starts`, and EI starts on the drive solver's
    nearest exact-solve node (``drive_solver.snap``, one node fewer to solve).
    ``baseline``: (values by name, chi^2) of the fit without the added effects (a diagnosis
    refit of the drive): when every added parameter's neutral value lies inside its bounds and
    the start's chi^2 is above the baseline's, the fit starts at the baseline's values with the
    added parameters neutral, i.e. at the baseline's model, and only goes downhill from it
    (measured: a tension offset from the span model's start had ended at EI = 0, above the
    baseline, and needed a second fit). A neutral value on a bound (a point mass of 0 kg) makes
    the Jacobian's column degenerate there, so those starts stay."""
    effects = dict(effects or {})
    ctx_warnings = []
    ctx = effect_context(cfg, model, ctx_warnings)
    specs, fixed = parameter_specs(model, effects, cfg, ctx)
    if starts is None and model == "drive":
        starts = drive_starts(table, cfg, effects)
    extra_names = any(s.name != "EI" for s in specs)
    for s in specs:
        if bounds and s.name in bounds:           # a narrower range (the reduced drive's trust)
            s.lower, s.upper = max(s.lower, bounds[s.name][0]), min(s.upper, bounds[s.name][1])
            s.start = float(np.clip(s.start, s.lower, s.upper))
        if starts and s.name in starts and s.lower <= starts[s.name] <= s.upper:
            s.start = float(starts[s.name])
        if (s.name == "EI" and model == "drive" and hasattr(drive_solver, "snap") and s.start > 0
                and not extra_names):
            s.start = units.to_per_rib(drive_solver.snap(units.to_whole_belt(s.start, ctx["ribs"])),
                                         ctx["ribs"])
    predict = make_predictor(model, cfg, fixed, drive_solver, effects, ctx)
    F, mode, f = table.tension_N, table.mode, table.frequency_Hz
    names = [s.name for s in specs]
    ribs = ctx["ribs"]
    started_at_baseline = False
    if baseline is not None and model == "drive" and hasattr(drive_solver, "exact_solves"):
        base_values, base_chi2 = baseline
        neutral = neutral_values(effects)
        added = [s for s in specs if s.name not in base_values]
        if added and all(s.lower < neutral.get(s.name, np.nan) < s.upper for s in added):
            _, w = lsq.weights(table.uncertainty_Hz, len(f))   # the fit's own chi^2
            with drive_solver.exact_solves():          # as the fit below: the solves are reused
                r0 = (f - predict({s.name: s.start for s in specs}, F, mode)) * w
            if not (np.all(np.isfinite(r0)) and float(r0 @ r0) <= base_chi2):
                for s in specs:
                    v = base_values.get(s.name, neutral.get(s.name))
                    if v is not None and s.lower <= v <= s.upper:
                        s.start = float(v)
                started_at_baseline = True

    def pred_x(x):
        return predict(dict(zip(names, x)), F, mode)

    search = None
    if specs:
        scales = [s.typical if s.typical else (abs(s.start) if s.start else 1.0) for s in specs]
        # the drive's analytic d f/d EI (eigenvalue sensitivities), when the solver offers it
        jac = (drive_solver.least_squares_jacobian(pred_x, names, ribs, scales,
                                                   x0=[s.start for s in specs],
                                                   lower=[s.lower for s in specs],
                                                   upper=[s.upper for s in specs])
               if model == "drive" and hasattr(drive_solver, "least_squares_jacobian") else None)
        jac_span = make_jacobian(model, cfg, fixed, effects, ctx)
        if jac_span is not None:
            jac = lambda x: jac_span(dict(zip(names, x)), F, mode, names)  # noqa: E731
        # drive fits with parameters besides EI: exact solves at every iterate (see
        # DriveFrequencySolver.exact_solves), stopped at their round-off; dogbox, whose
        # active set lands on a bound in one step (EI -> 0 with a tension offset) where trf
        # approaches it geometrically, one exact evaluation per step (measured on the published
        # table's diagnosis candidates: 354 exact solves against 534)
        exact = jac is not None and any(nm != "EI" for nm in names) and hasattr(drive_solver, "exact_solves")
        lower, upper = [s.lower for s in specs], [s.upper for s in specs]

        def local(x0, free=None):
            """Least squares from x0; ``free`` (mask) fits a subset, the rest held at x0."""
            x0, m, full = _subset(np.clip(np.asarray(x0, dtype=float), lower, upper), free)
            with drive_solver.exact_solves(exact) if exact else nullcontext():
                return lsq.fit(lambda xs: pred_x(full(xs)), x0[m], f, names=list(np.array(names)[m]),
                               sigma=table.uncertainty_Hz, lower=np.array(lower)[m],
                               upper=np.array(upper)[m], x_scale=np.array(scales)[m],
                               jac=None if jac is None else (lambda xs: jac(full(xs))[:, m]),
                               **({"tol": drive_solver.EXACT_TOL, "method": "dogbox"}
                                  if exact else {"tol": drive_solver.TOL} if hasattr(
                                      drive_solver, "TOL") else {}))

        x_start = np.array([s.start for s in specs])
        added = np.array([s.effect for s in specs])
        # the global search where a model evaluation is cheap: the string and span models, and
        # the reduced drive of a diagnosis' screening (models/drive_reduced.py)
        cheap = model in ("string", "span") or bool(getattr(drive_solver, "cheap", False))
        if multistart_search and cheap and added.any():
            _, w = lsq.weights(table.uncertainty_Hz, len(f))

            def chi2_of(pred):
                def chi2(x):
                    r = (f - pred(dict(zip(names, x)), F, mode)) * w
                    return float(r @ r) if np.all(np.isfinite(r)) else np.inf
                return chi2

            drive = model == "drive"
            coarse = None
            if not drive:
                coarse = _coarse_search(model, cfg, fixed, effects, ctx, names, F, mode, f, table,
                                        lower, upper, scales)
                coarse = (coarse, chi2_of(coarse.predict))

            # the span is mirror-symmetric (a point mass at x and at L - x give the same
            # frequencies); the drive is not (its pulleys turn, the slider sits on one side).
            # The reduced drive (a diagnosis' screening) polishes more grid starts: its
            # evaluations cost ~1-2 ms, and with 3 the pair mass (position free) + dF on the
            # published table ended in a worse valley (RMS 0.90 Hz against 0.74 Hz) when the
            # parameters came in another order
            res, search = multistart.global_fit(
                local, specs, x_start, chi2_of(predict), ctx.get("span_m"), mirror=not drive,
                coarse=coarse,
                polish=SCREEN_POLISH if drive else None)
        else:
            res = local(x_start)
        model_f, ok, msg = res.model, res.success, res.message
        if not np.all(np.isfinite(model_f)):
            ok, msg = False, "model frequencies became undefined (non-positive effective tension)"
        params = {}
        for s, v, sd in zip(specs, res.x, res.std):
            params[s.name] = (Parameter.make(s.name, v, sd, ribs=ribs) if s.per_rib
                              else Parameter.make(s.name, v, sd, unit=s.unit))
        extra_fit = {"chi2": res.chi2, "dof": res.dof, "aicc": res.aic(), "bic": res.bic(),
                     "gradient": res.grad.tolist(), "nfev": res.nfev,
                     "at_bound": [n for n, b in zip(names, res.at_bound) if b],
                     "stationarity_sigma": res.distance_sigma,
                     "covariance": {"names": list(names),
                                    "matrix": res.cov.tolist()}}
        if search is not None:
            extra_fit["search"] = search
    else:
        model_f = pred_x([])
        ok, msg, params = True, "no free parameters: model evaluated as given", {}
        _, w0 = lsq.weights(table.uncertainty_Hz, len(f))
        r = (f - model_f) * w0           # weighted, as every fit's criterion (lsq.LsqResult.aic)
        n = len(f)
        rss = float(r @ r)
        extra_fit = {"chi2": rss, "dof": n, "aicc": n * np.log(rss / n) + 2 + 4 / max(n - 2, 1),
                     "bic": n * np.log(rss / n) + np.log(n)}
    for k, v in fixed.items():
        params.setdefault(k, Parameter.make(k, v, 0.0, ribs=ribs) if k == "EI"
                          else Parameter.make(k, v, 0.0, unit=units.unit_of(k)))
    keys = {"tension_N": F, "mode": mode}
    if table.sensor is not None:
        keys["sensor"] = np.asarray(table.sensor, dtype=object)
    t = Table("frequency", keys, f, model_f, "Hz", "frequency_Hz")
    from beltid.identify.diagnose import residual_structure

    warnings = []
    if specs and extra_fit["at_bound"]:
        warnings.append("parameter(s) ended on a bound: " + ", ".join(extra_fit["at_bound"]))
    warnings += effect_warnings(effects, {**fixed, **{k: p.value for k, p in params.items()}},
                                ctx, ctx_warnings)
    disc = None
    if specs and model in ("string", "span") and res.jac is not None:
        disc = _span_discretisation(predict, cfg, fixed, effects, ctx, model, specs, res, F,
                                    mode, model_f)
        w_disc = discretisation.warning(disc)
        if w_disc:
            warnings.append(w_disc)
    extra_fit["n_free"] = len(specs)
    if started_at_baseline:
        extra_fit["start"] = ("the baseline's optimum, added parameters neutral (the span "
                              "model's start had a chi^2 above the baseline's)")
    return FitResult(command=command, model=model, effects=list(effects), parameters=params,
                     tables={"frequency": t}, success=ok,
                     message=msg if not ok else f"least squares over {len(f)} (tension, mode) points",
                     warnings=warnings,
                     extra={"fit": extra_fit, "fixed": dict(fixed), "effects_given": effects,
                            "noise": noise_info(table),
                            "residual_structure": residual_structure(t),
                            **({"discretisation": disc} if disc else {})},
                     artifacts=({"lsq": (res.jac, res.weights, list(names), res.std)}
                                if specs and res.jac is not None else {}),
                     input_files=[table.provenance] if table.provenance else [])


class _Inputs:
    """A stand-in drive solver that records the inputs of one predictor call (effective span
    forces, mode numbers, EI whole belt, point masses) and solves nothing."""

    def __call__(self, tension_N, mode, EI, masses=()):
        self.call = (np.asarray(tension_N, dtype=float).copy(), np.asarray(mode, dtype=int).copy(),
                     float(EI), tuple((float(m), float(x)) for m, x in masses))
        return np.zeros(np.shape(tension_N))


def drive_inputs(table, cfg, effects: dict, values: dict, fixed: dict | None = None):
    """(effective span force per point (N), mode, EI whole belt (N m^2), point masses ((kg, m),
    ...)) of the drive model with ``effects`` at parameter ``values`` (per rib for EI) on the
    points of ``table``: what :func:`make_predictor` hands the drive solver."""
    rec = _Inputs()
    pred = make_predictor("drive", cfg, dict(fixed or {}), rec, dict(effects), effect_context(cfg, "drive"))
    pred(dict(values), table.tension_N, table.mode)
    return rec.call


def at_exact_model(screened: FitResult, table, model_f) -> FitResult:
    """A copy of ``screened`` (a fit on the reduced drive, :mod:`beltid.models.drive_reduced`)
    with the exact model's frequencies ``model_f`` (Hz, one per point of ``table``) at its
    optimum: the residuals, chi^2, AICc and BIC are the exact model's there (an upper bound on
    the exact optimum's chi^2); the parameters and their 1-sigma stay the reduced fit's.
    ``extra["screening"]`` keeps the reduced model's chi^2 and the reduced model's error at the
    optimum (weighted norm of exact - reduced frequencies, in sigmas)."""
    from copy import copy

    t0 = screened.main_table
    f = np.asarray(table.frequency_Hz, float)
    model_f = np.asarray(model_f, float)
    _, w = lsq.weights(table.uncertainty_Hz, len(f))
    r = f - model_f
    n = len(f)
    fit = dict(screened.extra.get("fit") or {})
    k = int(fit.get("n_free", 0)) + 1
    rss = float(r @ r)
    chi2 = float((r * w) @ (r * w))
    err = float(np.sqrt(np.sum(((model_f - t0.model) * w) ** 2))) if t0 is not None else np.nan
    screening = {"reduced_chi2": fit.get("chi2"), "exact_chi2": chi2,
                 "reduced_model_error_sigma": err, "search": fit.get("search")}
    fit.update(chi2=chi2, aicc=lsq.aicc(n * np.log(max(rss, 1e-300) / n), n, k),
               bic=float(n * np.log(max(rss, 1e-300) / n) + k * np.log(n)))
    fit.pop("search", None)
    out = copy(screened)
    out.tables = {t0.name: Table(t0.name, t0.keys, t0.measured, model_f, t0.unit, t0.quantity)}
    out.extra = {**screened.extra, "fit": fit, "screening": screening,
                 "residual_structure": None}
    from beltid.identify.diagnose import residual_structure

    out.extra["residual_structure"] = residual_structure(out.main_table)
    out.artifacts = {}
    return out


class DriveScreen:
    """The screening of a drive diagnosis (docs/model.md §5, "Screening on the drive";
    :func:`beltid.identify.diagnose.rank_effects`' ``screen``).

    The reduced drive (:mod:`beltid.models.drive_reduced`) is built at the baseline's optimum,
    one reduction per tension through ``drive_solver``
    (:meth:`beltid.models.drive.DriveFrequencySolver.reductions`). :meth:`screen` fits every
    candidate on it (global: multistart over the added parameters' plausible ranges, a position
    scan along the whole span; EI within TRUST of the reduction's), evaluates the exact model at
    all those optima in one batch, and, for a candidate whose EI ended on the edge of that range
    or whose exact chi^2 there differs from the reduced one by more than CORRECTED_AGREEMENT,
    corrects the reduced model by the exact-minus-reduced frequencies at that point (an additive
    correction per point: the corrected model is exact there) and fits again with EI within
    TRUST of the new point, at most CORRECTIONS times (each one exact solve per tension, no
    derivatives). :meth:`refit` is the exact fit (``refit_from(effects, starts)``: the caller's)
    started at the last optimum."""

    #: the smallest EI (whole belt, N m^2) a reduction is built at: its EI sensitivity needs
    #: EI > 0, and below it bending changes the drive's frequencies by < 1e-4 (96 elements)
    EI_MIN = 1e-6
    #: the reduced fits keep EI within this factor of the EI where the reduced model is exact
    #: (measured at 96 elements, 198 and 693 N, uncorrected: frequency errors <= 5e-4 over
    #: EI x0.5-1.5, 1.5e-3 at x2.5; the exact check at every reduced optimum measures the error
    #: where it matters)
    TRUST = 3.0
    #: corrected refits of one candidate at most
    CORRECTIONS = 2
    #: EI range factor of a corrected refit about its starting point (halved in ln EI after a
    #: step that did not lower the exact chi^2)
    STEP_TRUST = 1.5
    #: no further correction once the exact and the (corrected) reduced chi^2 at the optimum
    #: agree to this fraction and EI is inside its range
    CORRECTED_AGREEMENT = 0.05

    def __init__(self, table, cfg, baseline: FitResult, drive_solver, refit_from):
        from beltid.models.drive_reduced import ReducedDrive, ReducedDriveSolver

        self.table, self.cfg, self.solver = table, cfg, drive_solver
        self.refit_from = refit_from
        self.fixed = dict(baseline.extra.get("fixed") or {})
        self.base_effects = dict(baseline.extra.get("effects_given") or {})
        self.base_values = {k: p.value for k, p in baseline.parameters.items()
                            if k not in self.fixed}
        Feff, _, EI, masses = drive_inputs(table, cfg, self.base_effects, self.base_values,
                                           self.fixed)
        nominal = np.asarray(table.tension_N, float)
        Fs = list(dict.fromkeys(nominal.tolist()))
        # a baseline whose EI collapsed onto its bound (a point mass the model lacks pulls it
        # there) is not where the candidates' optima lie: the reduction is then built at the
        # configured EI (the exact check at every reduced optimum says how far off it is)
        self.EI_ref = (EI if EI > self.EI_MIN
                       else units.to_whole_belt(float(cfg["belt"]["EI_Nm2_per_rib"]), int(cfg["belt"]["ribs"])))
        points = [(float(Feff[np.flatnonzero(nominal == F)[0]]), self.EI_ref, masses) for F in Fs]
        self.reduced_drive = ReducedDrive(drive_solver.reductions(points), nominal=Fs)
        self.pairs = drive_solver.pairs
        self.nominal = nominal
        self.ribs = int(cfg["belt"]["ribs"])

    def _solver(self, offset=None):
        from beltid.models.drive_reduced import ReducedDriveSolver

        sv = ReducedDriveSolver(self.reduced_drive, self.pairs).for_points(self.nominal)
        sv.offset = offset
        return sv

    def fit(self, effects, start=None, offset=None, EI_center=None, trust=None) -> FitResult:
        """The fit with ``effects`` on the reduced drive (plus ``offset``, Hz per point), from
        ``start`` (values by name; default the baseline's optimum, with the multistart's grid),
        EI within TRUST of ``EI_center`` (per rib; default the reduction's EI);
        ``extra["screening_trust"]`` says whether EI ended on that range's edge."""
        from beltid.threads import one_blas_thread

        EI0 = units.to_per_rib(self.EI_ref, self.ribs) if EI_center is None else EI_center
        tr = self.TRUST if trust is None else trust
        lo = 0.0 if units.to_whole_belt(EI0, self.ribs) <= self.EI_MIN * (1 + 1e-9) else EI0 / tr
        hi = max(EI0, units.to_per_rib(self.EI_MIN, self.ribs)) * tr
        # small dense eigenproblems: multithreaded BLAS was measured 100x slower on them
        L = float(self.cfg["rig"]["center_distance_m"])
        bounds = {"EI": (lo, hi)}
        for eff in effects:                      # positions inside the span, off its ends
            bounds[f"{eff}.position_m"] = (1e-3 * L, (1 - 1e-3) * L)
        with one_blas_thread():
            res = fit_ei(self.table, "drive", self.cfg, effects, drive_solver=self._solver(offset),
                         starts=self.base_values if start is None else start, command="fit-ei",
                         bounds=bounds, multistart_search=start is None)
        res.extra["reduced"] = True
        EI = res.parameters["EI"].value if "EI" in res.parameters else EI0
        edge = (lo > 0 and EI <= lo * (1 + 1e-6)) or EI >= hi * (1 - 1e-6)
        res.extra["screening_trust"] = {"EI_range_per_rib": [lo, hi], "at_edge": bool(edge)}
        return res

    def _values(self, res):
        return {k: p.value for k, p in res.parameters.items()
                if k not in (res.extra.get("fixed") or {})}

    def check(self, items) -> list:
        """[(effects, reduced fit)] -> the exact model at each reduced optimum
        (:func:`at_exact_model`), all solved in one executor map."""
        calls = [drive_inputs(self.table, self.cfg, eff, self._values(red),
                              red.extra.get("fixed") or {}) for eff, red in items]
        values = self.solver.exact_values(calls)
        return [at_exact_model(red, self.table, v) for (_, red), v in zip(items, values)]

    def screen(self, effects_list, undecided=None) -> list:
        """[effects] -> [(reduced fit, the exact model at its optimum) or the BeltidError it
        raised], the corrections of the class docstring included (``at.extra["screening"]``
        records them) for the candidates ``undecided(reduced, at)`` names (default: EI on the
        edge of its range, or exact and reduced chi^2 apart by more than CORRECTED_AGREEMENT):
        a corrected fit is kept only if the exact chi^2 at its optimum is lower
        than at the point it corrected from (else the step's EI range is halved in ln EI), so the
        exact chi^2 reported never rises."""
        from beltid.errors import BeltidError

        out, live = [], []
        for i, eff in enumerate(effects_list):
            try:
                red = self.fit(eff)
            except BeltidError as exc:
                out.append(exc)
                continue
            red.extra["screening_offset"] = None
            out.append(red)
            live.append(i)
        ats = self.check([(effects_list[i], out[i]) for i in live])
        state = {i: [out[i], at, self.STEP_TRUST] for i, at in zip(live, ats)}
        history = {i: [] for i in live}
        for _ in range(self.CORRECTIONS):
            todo = [i for i in live if (undecided(*state[i][:2]) if undecided is not None
                                        else self._needs_correction(*state[i][:2]))]
            if not todo:
                break
            redo = []
            for i in todo:
                red, at, trust = state[i]
                prev = red.extra.get("screening_offset")
                off = at.main_table.model - (red.main_table.model - (0.0 if prev is None else prev))
                try:
                    new = self.fit(effects_list[i], start=self._values(red), offset=off,
                                   EI_center=self._values(red).get("EI"), trust=trust)
                except BeltidError:
                    continue
                new.extra["screening_offset"] = off
                redo.append((i, new))
            for (i, new), at_new in zip(redo, self.check([(effects_list[i], n) for i, n in redo])):
                red, at, trust = state[i]
                ok = at_new.extra["screening"]["exact_chi2"] < at.extra["screening"]["exact_chi2"]
                history[i].append({"EI_per_rib": self._values(new).get("EI"),
                                   "exact_chi2": at_new.extra["screening"]["exact_chi2"],
                                   "accepted": bool(ok)})
                if ok:
                    state[i] = [new, at_new, trust]
                else:
                    # keep the better point; its own trust flag no longer applies (a smaller
                    # step from it was tried)
                    red.extra["screening_trust"] = dict(red.extra["screening_trust"], at_edge=False)
                    state[i] = [red, at, np.sqrt(trust)]
        for i in live:
            red, at, _ = state[i]
            at.extra["screening"]["corrections"] = history[i]
            out[i] = (red, at)
        return out

    def _needs_correction(self, red, at) -> bool:
        sc = at.extra["screening"]
        if (red.extra.get("screening_trust") or {}).get("at_edge"):
            return True
        a, b = sc["exact_chi2"], sc["reduced_chi2"]
        return not (np.isfinite(a) and np.isfinite(b)
                    and abs(a - b) <= self.CORRECTED_AGREEMENT * max(a, b))

    def refit(self, effects, red) -> FitResult:
        """The exact fit with ``effects`` started at the (corrected) reduced optimum ``red``."""
        res = self.refit_from(effects, self._values(red))
        res.extra.setdefault("fit", {})["start"] = "the optimum of the same fit on the reduced drive"
        return res


def neutral_values(effects: dict) -> dict:
    """{JSON name: the value at which the parameter does nothing} of the enabled effects'
    parameters (the registry's ``neutral``)."""
    from beltid.effects import get_effect

    out = {}
    for name in effects:
        eff = get_effect(name)
        for p in eff.params:
            out[eff.json_name(p.name)] = float(p.neutral)
    return out


def noise_info(table) -> dict:
    """The measurement uncertainty the table carries, for the diagnosis (beltid/identify/diagnose.py)."""
    u = table.uncertainty_Hz
    if u is not None and np.all(np.isfinite(u)) and np.all(np.asarray(u) > 0):
        return {"sigma": np.asarray(u, dtype=float).tolist(), "source": "uncertainty_Hz column"}
    return {"sigma": None, "source": None}


def effect_warnings(effects, values, ctx, ctx_warnings) -> list:
    """Warnings of the enabled effects' ``check`` hooks, and those of the excitation-point rule
    when an effect places something there."""
    es = EffectSet(list(effects), values, ctx)
    out = es.warnings()
    if any(e.point_masses is not None for e in es.effects):
        out = list(ctx_warnings) + out
    return out


def _time_route_std(J, r, w, known):
    """1-sigma of the time route's Gauss-Newton optimum: sqrt(diag(s^2 (J^T W J)^-1)), W = w^2,
    s^2 the covariance scale of :func:`beltid.identify.lsq.covariance_scale` (the Birge ratio
    with stated uncertainties, RSS/(n - p) without)."""
    rw = r * w
    s2 = lsq.covariance_scale(float(rw @ rw), len(r) - J.shape[1], known)
    Jw = J * w[:, None]
    return np.sqrt(np.abs(np.diag(np.linalg.pinv(Jw.T @ Jw))) * s2)


def fit_ei_time_route(table, cfg, effects: dict | None, linear_solver, time_solver,
                      *, max_iter=4) -> FitResult:
    """EI by the reference free-response route of docs/model.md §4.2 (``fit-ei --model drive
    --method time``), as a Gauss–Newton iteration on the time-route residuals that uses the
    linearised route's Jacobian.

    Why not plain least squares on the time route: every evaluation is one integration per
    tension (seconds each), and a finite-difference Jacobian of frequencies extracted from
    integrated responses is noisy. The linearised route has the same frequencies to about 0.1 %
    (tested), so its Jacobian J is an accurate, smooth stand-in; the iteration
    x <- x + (J^T W J)^-1 J^T W (f_measured - f_time(x)) (W = 1/sigma^2 from the table's
    ``uncertainty_Hz``, else 1) converges in two or three steps from the linearised optimum to
    the point where J^T W r_time = 0. Uncertainties: s^2 (J^T W J)^-1, s^2 the Birge ratio
    max(1, chi2/(n - p)) with stated uncertainties, RSS_time/(n - p) without. The result records both routes and their difference.
    """
    effects = dict(effects or {})
    lin = fit_ei(table, "drive", cfg, effects, drive_solver=linear_solver)
    if not lin.success:
        return lin
    ctx = effect_context(cfg, "drive")
    specs, fixed = parameter_specs("drive", effects, cfg, ctx)
    names = [s.name for s in specs]
    F, mode, f = table.tension_N, table.mode, table.frequency_Hz
    p_lin = make_predictor("drive", cfg, fixed, linear_solver, effects, ctx)
    p_time = make_predictor("drive", cfg, fixed, time_solver, effects, ctx)
    x = np.array([lin.parameters[nm].value for nm in names])
    lo, hi = np.array([s.lower for s in specs]), np.array([s.upper for s in specs])
    J = np.empty((len(f), len(x)))
    for j in range(len(x)):
        h = 1e-3 * max(abs(x[j]), 1e-6)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (p_lin(dict(zip(names, xp)), F, mode) - p_lin(dict(zip(names, xm)), F, mode)) / (2 * h)
    # weighted by the table's stated uncertainties as the linear route is (lsq.fit)
    known, w = lsq.weights(table.uncertainty_Hz, len(f))
    history = []
    ok, msg = False, "Gauss-Newton on the time route did not converge"
    for it in range(max_iter):
        f_t = p_time(dict(zip(names, x)), F, mode)
        if not np.all(np.isfinite(f_t)):  # no std yet at it == 0: not a result, exit 3
            raise ConvergenceError("fit-ei --method time: the free response did not show every "
                                   "(tension, mode) of the table (a sensor at a node, or a record "
                                   f"too short) at iteration {it + 1}")
        r = f - f_t
        dx = np.linalg.lstsq(J * w[:, None], r * w, rcond=None)[0]
        history.append({"iteration": it, **dict(zip(names, x.tolist())),
                        "rms_Hz": float(np.sqrt(np.mean(r**2)))})
        x_new = np.clip(x + dx, lo, hi)
        std = _time_route_std(J, r, w, known)
        if np.all(np.abs(x_new - x) <= 0.02 * np.maximum(std, 1e-12)):
            ok, msg = True, f"Gauss-Newton on the time route converged in {it + 1} steps"
            break
        x = x_new
    else:
        f_t = p_time(dict(zip(names, x)), F, mode)
        r = f - f_t
        std = _time_route_std(J, r, w, known)
    ribs = ctx["ribs"]
    params = {}
    for s, v, sd in zip(specs, x, std):
        params[s.name] = (Parameter.make(s.name, v, sd, ribs=ribs) if s.per_rib
                          else Parameter.make(s.name, v, sd, unit=s.unit))
    keys = {"tension_N": F, "mode": mode}
    if table.sensor is not None:
        keys["sensor"] = np.asarray(table.sensor, dtype=object)
    t = Table("frequency", keys, f, f_t, "Hz", "frequency_Hz")
    f_lin_here = p_lin(dict(zip(names, x)), F, mode)
    from beltid.identify.diagnose import residual_structure

    rw = (f - f_t) * w                   # the criterion on the residuals the fit weighs
    n, k = len(f), len(x) + 1
    aicc = lsq.aicc(n * np.log(max(float(rw @ rw), 1e-300) / n), n, k)
    return FitResult(
        command="fit-ei", model="drive", effects=list(effects), parameters=params,
        tables={"frequency": t}, success=ok, message=msg,
        extra={"method": "time", "fit": {"aicc": float(aicc), "iterations": history,
                                         "n_free": len(names)},
               "fixed": dict(fixed), "effects_given": effects, "noise": noise_info(table),
               "residual_structure": residual_structure(t),
               "routes": {
                   "linear": {nm: lin.parameters[nm].to_dict() for nm in names}
                   | {"rms_residual_Hz": lin.rms_residual},
                   "time": {nm: params[nm].to_dict() for nm in names}
                   | {"rms_residual_Hz": t.rms},
                   "time_minus_linear_frequency_Hz_at_time_optimum": (f_t - f_lin_here).tolist(),
                   "max_relative_route_difference": float(np.max(np.abs(f_t / f_lin_here - 1))),
               }},
        input_files=[table.provenance] if table.provenance else [])


#: Modes beyond the highest measured one that a plan may ask for.
PLAN_EXTRA_MODES = 3
#: Tensions a plan may ask for: from this fraction of the smallest measured tension to this
#: multiple of the largest (``beltid plan --tension-range`` sets the range).
PLAN_TENSION_RANGE = (0.5, 1.5)


class FrequencyPlanner:
    """The measurements not in a frequencies table that a diagnosis may ask for, and what a
    fitted model predicts there (docs/model.md §5, 'The measurement that separates them'):
    every mode from 1 to the highest measured + ``PLAN_EXTRA_MODES``, at the measured tensions
    and at 5 more across ``tension_range`` (N; default ``PLAN_TENSION_RANGE`` of the measured
    ones), less the (tension, mode) points already measured. ``noise`` is the 1-sigma a new
    point would carry: the larger of the table's median stated uncertainty and its median
    relative uncertainty times the predicted frequency (else the diagnosis' noise level).
    For the ``string`` and ``span`` models; the drive's predictions would cost one drive solve
    per tension and explanation (not offered)."""

    unit = "Hz"
    digits = 2

    def __init__(self, table, cfg, model, tension_range=None, sigma_rms=None):
        if model not in ("string", "span"):
            raise InputError(f"a measurement plan is offered for the string and span models, "
                             f"not '{model}'", column="--model")
        self.cfg, self.model = cfg, model
        Fm = np.unique(np.asarray(table.tension_N, dtype=float))
        lo, hi = (tension_range if tension_range is not None
                  else (PLAN_TENSION_RANGE[0] * Fm.min(), PLAN_TENSION_RANGE[1] * Fm.max()))
        if not (0 < lo < hi):
            raise InputError(f"tension range {lo:g}:{hi:g} N must be positive and increasing",
                             column="--tension-range")
        Fs = np.unique(np.round(np.concatenate([Fm, np.linspace(lo, hi, 5)]), 6))
        n_modes = int(np.max(table.mode)) + PLAN_EXTRA_MODES
        F, m = np.meshgrid(Fs, np.arange(1, n_modes + 1), indexing="ij")
        F, m = F.ravel(), m.ravel()
        have = set(zip(np.round(np.asarray(table.tension_N, dtype=float), 6).tolist(),
                       np.asarray(table.mode, dtype=int).tolist()))
        keep = np.array([(a, b) not in have for a, b in zip(F.tolist(), m.tolist())], bool)
        self.keys = {"tension_N": F[keep], "mode": m[keep]}
        u = table.uncertainty_Hz
        if u is not None and np.all(np.isfinite(u)) and np.all(np.asarray(u) > 0):
            self._abs = float(np.median(u))
            self._rel = float(np.median(np.asarray(u) / np.asarray(table.frequency_Hz)))
        else:
            self._abs, self._rel = float(sigma_rms or 0.0), 0.0
        self.noise = np.full(int(keep.sum()), self._abs)
        self.grid_text = (f"modes 1-{n_modes} at {len(Fs)} tensions from {Fs.min():.4g} to "
                          f"{Fs.max():.4g} N, {int(keep.sum())} points not in the data")

    def predict(self, result):
        """(frequencies, 1-sigma) in Hz of the fitted ``result`` at the plan's points; the
        1-sigma from the fit's covariance through the model's exact derivatives."""
        effects = dict(result.extra.get("effects_given") or {})
        ctx = effect_context(self.cfg, self.model)
        values = {k: p.value for k, p in result.parameters.items()}
        F, mode = self.keys["tension_N"], self.keys["mode"]
        pred = make_predictor(self.model, self.cfg, {}, None, effects, ctx)
        f = np.full(F.shape, np.nan)
        for Fk in np.unique(F):
            # tension by tension: where a model's span force would not be positive (a large
            # negative offset at a low tension) it has no prediction, the others still do
            sel = F == Fk
            f[sel] = pred(values, F[sel], mode[sel])
        ok = np.isfinite(f)
        cov = (result.extra.get("fit") or {}).get("covariance") or {}
        names, C = cov.get("names") or [], np.asarray(cov.get("matrix") or [], dtype=float)
        std = np.zeros_like(f)
        jac = make_jacobian(self.model, self.cfg, {}, effects, ctx)
        if names and jac is not None and C.shape == (len(names), len(names)) and ok.any():
            J = jac(values, F[ok], mode[ok], list(names))
            C = np.where(np.isfinite(C), C, 0.0)
            std[ok] = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", J, C, J), 0.0))
        self.noise = np.maximum(self._abs, self._rel * f)
        return f, std

    def describe(self, i: int) -> str:
        return f"mode {int(self.keys['mode'][i])} at {self.keys['tension_N'][i]:.4g} N"
