"""Rayleigh damping alpha, beta from modal damping ratios (docs/model.md §4.4, equation (7)).

alpha (1/s), beta (s) of the Rayleigh bending damping C = alpha M_B + beta K_M, and the parameters
of enabled effects (``hysteretic-damping``, ``added-mass``, ``tension-offset``, span:
``end-restraint``), are fitted by weighted least squares (non-negative alpha, beta) to every
(tension, mode[, sensor]) point of a damping table (docs/data.md §4). The model's damping ratios
come from a predictor ``(values, tension_N, mode, sensor) -> damping ratios``:

- ``method="modal"``: the complex eigenvalues of the linearised damped model
  (:class:`beltid.models.span_damping.SpanDampingModel`,
  :class:`beltid.models.drive_damping.DriveDampingModel`); a mode's damping ratio is the same at
  every sensor;
- ``method="frf-time"``: the published reference route, a random-force shaker test on the
  virtual rig, H1 and the circle fit (:class:`beltid.models.damping_time.ShakerDampingSolver`);
  fitted by Gauss-Newton with the modal route's Jacobian (:func:`fit_rayleigh_time_route`);
- ``method="frf"``: the same shaker test with the expected H1 (the model's receptance smoothed
  by the Hann window, :func:`beltid.models.damping_time.expected_h1`) in place of the estimated
  one: the circle fit's and the window's effect on the damping without the estimate's random
  error, in seconds instead of minutes; fitted as ``frf-time``.

Weights: 1/``damping_ratio_std`` when the table gives it (a row with std 0 or missing, e.g. a
circle fit that rested on one pair of points, gets the median std of the others); otherwise all
points weigh the same and the uncertainty is estimated from the scatter of the residuals.
Uncertainties: 1-sigma from the Jacobian (:mod:`beltid.identify.lsq`), with the alpha-beta
correlation.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from beltid.effects import EFFECTS, effect_parameters, get_effect
from beltid.errors import InputError
from beltid.identify import lsq
from beltid.identify.mode_check import mode_label_warnings
from beltid.identify.span_ei import ParamSpec
from beltid.result import FitResult, Parameter, Table

MODELS = ("span", "drive")
METHODS = ("modal", "frf", "frf-time")
#: Gauss-Newton on the frf and frf-time routes has settled at the circle fits' jitter when its last
#: STALL_ITERATES iterates lie within STALL_SIGMA 1-sigma of each other (fit_rayleigh_time_route).
STALL_ITERATES, STALL_SIGMA = 3, 1.0
#: The frf route's damping ratio more than this (relative) from the modal route's at the same
#: parameters is warned about, per (tension, mode) (:func:`_route_off_modal`).
ROUTE_OFF_MODAL = 0.10


def damping_effects(model: str) -> tuple:
    """Names of the registered effects that act on the damping ratios of ``model``: those the
    damping models apply through their hooks (a loss factor, point masses, the span force, and
    for the span also end springs and the matrix hook), from the registry, so that plugins take part."""

    hooks = ("extra_damping", "point_masses", "effective_tension") + (
        ("end_springs", "matrices") if model == "span" else ())
    return tuple(n for n in EFFECTS if model in get_effect(n).models
                 and any(getattr(get_effect(n), h) is not None for h in hooks))


#: Scales of alpha and beta (used when a start value is 0).
ALPHA_SCALE, BETA_SCALE = 1.0, 1e-4
#: Upper bounds of alpha (1/s) and beta (s).
ALPHA_MAX, BETA_MAX = 1e4, 1.0


def check_table(table, sensor_names, *, n_free: int, lines=None, need_sensor=False):
    """Checks of a :class:`~beltid.io.types.DampingTable` beyond the reader's: sensors named in
    the config, enough distinct (tension, mode) points for ``n_free`` parameters. ``lines``: the
    file line of every row (:class:`beltid.io.csvtable.RawTable`), for the messages. Returns
    warnings."""
    warnings = []
    src = table.source or None
    lines = [] if lines is None else np.asarray(lines, dtype=int)

    def row_of(i):
        return int(lines[i]) if len(lines) > i else None

    if table.sensor is not None:
        known = set(sensor_names)
        for i, s in enumerate(table.sensor):
            if s == "" or s is None:
                if need_sensor:
                    raise InputError("the sensor is empty; the frf-time route measures at the "
                                     f"config's sensors ({', '.join(sensor_names)})", path=src,
                                     column="sensor", row=row_of(i) or i + 2)
                continue
            if s not in known:
                raise InputError(f"sensor '{s}' is not in the config's rig.sensor_positions_m "
                                 f"(known: {', '.join(sorted(known)) or 'none'})", path=src,
                                 column="sensor", row=row_of(i) or i + 2)
    pts = set(zip(np.asarray(table.tension_N, float).tolist(), np.asarray(table.mode).tolist()))
    nT = len(set(np.asarray(table.tension_N, float).tolist()))
    if len(pts) <= n_free:
        what = (f"one tension only ({float(table.tension_N[0]):g} N)" if nT == 1
                else f"{nT} tensions")
        raise InputError(f"the table holds {what} and {len(pts)} distinct (tension, mode) "
                         f"point(s): {n_free} parameter(s) need at least {n_free + 1} (give more "
                         "tensions or modes)", path=src, column="tension_N", row=row_of(0) or 2)
    if nT == 1:
        warnings.append(f"{table.source or 'the table'} holds one tension only "
                        f"({float(table.tension_N[0]):g} N): alpha and beta rest on the spread of "
                        "the mode frequencies alone and are strongly correlated")
    return warnings


def parameter_specs(model: str, effects: dict, cfg, excitation_m: float,
                    transducer_kg: float) -> tuple[list[ParamSpec], dict]:
    """Free parameters (start, bounds) and fixed values of a Rayleigh fit."""
    if model not in MODELS:
        raise InputError(f"unknown model '{model}' for fit-rayleigh (known: {', '.join(MODELS)})",
                         column="--model")
    a0 = float(cfg["belt"].get("alpha_1_s", 0.0) or 0.0)
    b0 = float(cfg["belt"].get("beta_s", 0.0) or 0.0)
    specs = [ParamSpec("alpha", a0, 0.0, ALPHA_MAX, "1/s"), ParamSpec("beta", b0, 0.0, BETA_MAX, "s")]
    allowed = damping_effects(model)
    for name in effects:
        if name not in allowed:
            raise InputError(f"effect '{name}' does not act on the damping of the {model} model "
                             f"(fit-rayleigh takes: {', '.join(allowed)})", column="--effect")
    ctx = {"excitation_m": float(excitation_m), "transducer_mass_kg": float(transducer_kg)}
    free, fixed = effect_parameters(effects, ctx, None)
    specs += [ParamSpec(f.name, f.start, f.lower, f.upper, f.unit, typical=f.typical) for f in free]
    return specs, fixed


def _weights(table):
    """(sigma or None, description)."""
    u = table.uncertainty
    if u is None:
        return None, "unweighted (no damping_ratio_std column): uncertainty from the residual scatter"
    u = np.asarray(u, float)
    good = np.isfinite(u) & (u > 0)
    if not good.any():
        return None, ("unweighted (damping_ratio_std is zero or missing on every row): "
                      "uncertainty from the residual scatter")
    sig = np.where(good, u, np.median(u[good]))
    n_bad = int((~good).sum())
    return sig, ("weighted by 1/damping_ratio_std" + (
        f" ({n_bad} row(s) without a usable std given the median std {np.median(u[good]):.3g})"
        if n_bad else ""))


def linear_start(pred_x, x0, names, data, sigma, columns=None):
    """Start values of alpha and beta by non-negative linear least squares: the damping ratios
    are close to linear in alpha and beta (exactly, for proportional damping), so three model
    evaluations give a start at which the nonlinear fit needs one or two iterations. With
    ``columns(x) -> {"alpha": d xi/d alpha, "beta": d xi/d beta}`` (analytic, e.g. the drive's)
    one evaluation and its derivatives at x0 instead: xi ~ xi(x0) + A (ab - ab_0)."""
    x0 = np.array(x0, float)
    ia, ib = names.index("alpha"), names.index("beta")
    w = 1.0 / sigma if sigma is not None else np.ones_like(data)
    if columns is not None:
        m0 = pred_x(x0)
        cols = columns(x0)
        if "alpha" in cols and "beta" in cols:
            A = np.column_stack([cols["alpha"] * ALPHA_SCALE, cols["beta"] * BETA_SCALE])
            b = data - m0 + A @ np.array([x0[ia] / ALPHA_SCALE, x0[ib] / BETA_SCALE])
            if np.all(np.isfinite(A)) and np.all(np.isfinite(b)):
                coef, _ = optimize.nnls(A * w[:, None], b * w)
                x = x0.copy()
                x[ia], x[ib] = coef[0] * ALPHA_SCALE, coef[1] * BETA_SCALE
                return x
    base = x0.copy()
    base[ia] = base[ib] = 0.0
    xa, xb = base.copy(), base.copy()
    xa[ia], xb[ib] = ALPHA_SCALE, BETA_SCALE
    m0 = pred_x(base)
    A = np.column_stack([pred_x(xa) - m0, pred_x(xb) - m0])
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(m0))):
        return x0
    coef, _ = optimize.nnls(A * w[:, None], (data - m0) * w)
    x = base.copy()
    x[ia], x[ib] = coef[0] * ALPHA_SCALE, coef[1] * BETA_SCALE
    return x


def _result_parts(specs, fixed, x, std, cov, names):
    params = {s.name: Parameter.make(s.name, v, sd, unit=s.unit) for s, v, sd in zip(specs, x, std)}
    for k, v in fixed.items():
        params.setdefault(k, Parameter.make(k, v, 0.0))
    ia, ib = names.index("alpha"), names.index("beta")
    sa, sb = np.sqrt(abs(cov[ia, ia])), np.sqrt(abs(cov[ib, ib]))
    corr = float(cov[ia, ib] / (sa * sb)) if sa > 0 and sb > 0 else float("nan")
    return params, corr


def _series(table) -> dict:
    if table.uncertainty is None:
        return {}
    return {"measured": {"damping_ratio_std": np.asarray(table.uncertainty, float),
                         "_units": {"damping_ratio_std": "1"}}}


def _keys(table):
    keys = {"tension_N": np.asarray(table.tension_N, float), "mode": np.asarray(table.mode, int)}
    if table.sensor is not None:
        keys["sensor"] = np.asarray(table.sensor, dtype=object)
    return keys


def fit_rayleigh(table, predict, cfg, effects: dict | None = None, *, model: str,
                 excitation_m: float, transducer_kg: float, method="modal",
                 command="fit-rayleigh", warnings=(), jacobian=None) -> FitResult:
    """Least-squares fit of alpha, beta (and enabled effects' parameters) to a damping table.

    ``predict(values, tension_N, mode, sensor) -> damping ratios`` (module docstring).
    ``jacobian(values, tension_N, mode) -> {name: d xi/d name}``: analytic columns where the
    model has them (the drive's alpha and beta); other columns by central differences.
    """
    from beltid.identify.diagnose import residual_structure

    effects = dict(effects or {})
    specs, fixed = parameter_specs(model, effects, cfg, excitation_m, transducer_kg)
    names = [s.name for s in specs]
    F, mode, xi = np.asarray(table.tension_N, float), np.asarray(table.mode, int), table.damping_ratio
    sensor = table.sensor
    sigma, weight_note = _weights(table)

    def pred_x(x):
        return np.asarray(predict({**fixed, **dict(zip(names, x))}, F, mode, sensor), float)

    columns = None
    if jacobian is not None:
        def columns(x):
            return jacobian({**fixed, **dict(zip(names, x))}, F, mode)
    x0 = linear_start(pred_x, [s.start for s in specs], names, xi, sigma, columns)
    scale = [max(abs(v), ALPHA_SCALE if s.name == "alpha" else BETA_SCALE if s.name == "beta"
                 else (abs(s.start) or 1.0) * 1e-3 + 1e-12) for s, v in zip(specs, x0)]
    x0 = np.clip(x0, [s.lower for s in specs], [s.upper for s in specs])
    jac = None
    if jacobian is not None:
        def jac(x):
            # the drive's damping ratios: every evaluation solves complex modes per tension
            # (~0.05 s each), so differences of alpha and beta cost 4 of them per Jacobian
            v = {**fixed, **dict(zip(names, x))}
            cols = jacobian(v, F, mode)
            J = np.empty((len(xi), len(x)))
            for j, nm in enumerate(names):
                if nm in cols:
                    J[:, j] = cols[nm]
                    continue
                h = 1e-3 * scale[j]
                xp, xm = np.array(x, float), np.array(x, float)
                xp[j] += h
                xm[j] -= h
                J[:, j] = (pred_x(xp) - pred_x(xm)) / (2 * h)
            return J
    # with an analytic Jacobian the parameters are found to 1e-10 relative (far below their
    # 1-sigma; the model's complex-mode Newton converges to ~1e-13)
    res = lsq.fit(pred_x, x0, xi, names=names, sigma=sigma, lower=[s.lower for s in specs],
                  upper=[s.upper for s in specs], x_scale=scale, jac=jac,
                  **({"tol": 1e-10} if jac is not None else {}))
    ok, msg = res.success, res.message
    if not np.all(np.isfinite(res.model)):
        ok, msg = False, "model damping ratios became undefined (non-positive effective tension)"
    params, corr = _result_parts(specs, fixed, res.x, res.std, res.cov, names)
    t = Table("damping", _keys(table), xi, res.model, "1", "damping_ratio")
    warns = list(warnings)
    at_bound = [n for n, b in zip(names, res.at_bound) if b]
    if at_bound:
        warns.append("parameter(s) ended on a bound: " + ", ".join(at_bound)
                     + (" (a non-negative Rayleigh coefficient at 0: the data ask for none of it)"
                        if set(at_bound) & {"alpha", "beta"} else ""))
    extra = {"method": method,
             "fit": {"chi2": res.chi2, "dof": res.dof, "aicc": res.aic(), "bic": res.bic(),
                     "nfev": res.nfev, "gradient": res.grad.tolist(), "at_bound": at_bound,
                     "start": dict(zip(names, np.asarray(x0).tolist())), "weights": weight_note},
             "correlation_alpha_beta": corr,
             "fixed": dict(fixed),
             "noise": ({"sigma": np.asarray(sigma, float).tolist(), "source": "uncertainty column"}
                       if sigma is not None else {"sigma": None, "source": None}),
             "residual_structure": residual_structure(t)}
    extra["fit"]["n_free"] = len(names)
    return FitResult(command=command, model=model, effects=list(effects), parameters=params,
                     tables={"damping": t}, success=ok,
                     message=msg if not ok else (f"least squares over {len(xi)} (tension, mode, "
                                                 f"sensor) points, {weight_note}"),
                     warnings=warns, extra=extra, series=_series(table),
                     input_files=[table.provenance] if table.provenance else [])


def fit_rayleigh_time_route(table, modal_predict, time_predict, cfg, effects: dict | None = None,
                            *, model: str, excitation_m: float, transducer_kg: float,
                            max_iter: int = 6, warnings=(), method: str = "frf-time",
                            jacobian=None) -> FitResult:
    """alpha, beta by the frf-time (or frf) route (docs/model.md §4.4): Gauss-Newton on the route's
    residuals with the modal route's Jacobian J (the two routes agree to within the circle fit's
    error, tested; the modal one is smooth and cheap), from the modal optimum:
    x <- x + (J_w^T J_w)^-1 J_w^T w (xi_measured - xi_time(x)), until the step is below 2 % of
    the 1-sigma, or until the last STALL_ITERATES iterates lie within STALL_SIGMA 1-sigma of each
    other (the circle fits' jitter: the best of them is kept and their spread, as a uniform one,
    spread^2/12, added to the variance; said in the message). Uncertainties s^2 (J_w^T J_w)^-1
    with s^2 from the route's residuals, at the point reported, which is always one evaluated.
    ``jacobian``: the modal model's analytic columns, where it has them. The result records both
    routes and their difference at the final parameters; on the frf route (``method="frf"``) it
    names every (tension, mode) more than ROUTE_OFF_MODAL from the modal damping.
    """
    effects = dict(effects or {})
    modal = fit_rayleigh(table, modal_predict, cfg, effects, model=model, excitation_m=excitation_m,
                         transducer_kg=transducer_kg, method="modal", jacobian=jacobian)
    if not modal.success:
        return modal
    specs, fixed = parameter_specs(model, effects, cfg, excitation_m, transducer_kg)
    names = [s.name for s in specs]
    F, mode, xi = np.asarray(table.tension_N, float), np.asarray(table.mode, int), table.damping_ratio
    sensor = table.sensor
    sigma, weight_note = _weights(table)
    w = 1.0 / sigma if sigma is not None else np.ones_like(xi)
    x = np.array([modal.parameters[n].value for n in names])
    lo, hi = np.array([s.lower for s in specs]), np.array([s.upper for s in specs])

    def pm(xx):
        return np.asarray(modal_predict({**fixed, **dict(zip(names, xx))}, F, mode, sensor), float)

    def pt(xx):
        return np.asarray(time_predict({**fixed, **dict(zip(names, xx))}, F, mode, sensor), float)

    J = np.empty((len(xi), len(x)))
    # the modal model's analytic columns where it has them (the drive's alpha, beta: each
    # difference would cost a complex-mode solve per tension)
    cols = jacobian({**fixed, **dict(zip(names, x))}, F, mode) if jacobian is not None else {}
    for j, s in enumerate(specs):
        if s.name in cols:
            J[:, j] = cols[s.name]
            continue
        h = 1e-3 * max(abs(x[j]), ALPHA_SCALE if s.name == "alpha" else
                       BETA_SCALE if s.name == "beta" else 1e-3)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] = max(x[j] - h, lo[j])
        J[:, j] = (pm(xp) - pm(xm)) / (xp[j] - xm[j])
    Jw = J * w[:, None]
    history, evals = [], []
    ok, msg = False, f"Gauss-Newton on the {method} route did not converge in {max_iter} steps"
    xi_t = None
    for it in range(max_iter):
        xi_t = pt(x)
        if not np.all(np.isfinite(xi_t)):
            ok, msg = False, ("the circle fit of the simulated FRF did not give every (tension, "
                              "mode, sensor) of the table")
            break
        r = (xi - xi_t) * w
        n, p = len(xi), len(x)
        s2 = float(r @ r) / max(n - p, 1)
        if sigma is not None:
            s2 = max(1.0, s2)
        cov = np.linalg.pinv(Jw.T @ Jw) * s2
        std = np.sqrt(np.abs(np.diag(cov)))
        dx = np.linalg.lstsq(Jw, r, rcond=None)[0]
        evals.append((x.copy(), xi_t, float(r @ r), cov, std))
        history.append({"iteration": it, **dict(zip(names, x.tolist())),
                        "rms_damping_ratio": float(np.sqrt(np.mean((xi - xi_t) ** 2)))})
        x_new = np.clip(x + dx, lo, hi)
        scale = np.maximum(std, 1e-15)
        if np.all(np.abs(x_new - x) <= 0.02 * scale):
            ok, msg = True, f"Gauss-Newton on the {method} route converged in {it + 1} step(s)"
            break
        if len(evals) >= STALL_ITERATES:
            # the circle fits' bands snap to lines, so the route's damping ratios jump in small
            # steps as the parameters move and Gauss-Newton circles the optimum instead of
            # settling; when its last iterates agree within STALL_SIGMA of the 1-sigma, that is
            # the optimum to within the route's own jitter
            last = np.array([e[0] for e in evals[-STALL_ITERATES:]])
            spread = last.max(axis=0) - last.min(axis=0)
            if np.all(spread <= STALL_SIGMA * scale):
                best = min(evals[-STALL_ITERATES:], key=lambda e: e[2])
                x, xi_t, cov, std = best[0], best[1], best[3].copy(), best[4]
                # the jitter as a uniform spread over the iterates: its variance added
                cov[np.diag_indices_from(cov)] += (spread / np.sqrt(12.0)) ** 2
                std = np.sqrt(np.abs(np.diag(cov)))
                worst = float(np.max(spread / scale))
                ok, msg = True, (f"Gauss-Newton on the {method} route settled within the circle "
                                 f"fits' jitter after {it + 1} steps: its last {STALL_ITERATES} "
                                 f"iterates lie within {worst:.2f} sigma of each other; the best "
                                 "of them is kept, the jitter added to the 1-sigma")
                break
        x = x_new
    if not ok and evals:        # report the last point evaluated, not the step beyond it
        x, xi_t, cov, std = evals[-1][0], evals[-1][1], evals[-1][3], evals[-1][4]
    if xi_t is None or not np.all(np.isfinite(xi_t)):
        xi_t = np.full_like(xi, np.nan)
        cov = np.full((len(x), len(x)), np.nan)
        std = np.full(len(x), np.nan)
    params, corr = _result_parts(specs, fixed, x, std, cov, names)
    t = Table("damping", _keys(table), xi, xi_t, "1", "damping_ratio")
    from beltid.identify.diagnose import residual_structure

    r = xi - xi_t
    n, k = len(xi), len(x) + 1
    rss = max(float(r @ r), 1e-300) if np.all(np.isfinite(r)) else np.nan
    aicc = n * np.log(rss / n) + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else np.inf)
    xi_m_here = pm(x)
    route_warnings = _route_off_modal(F, mode, sensor, xi_t, xi_m_here) if method == "frf" else []
    return FitResult(
        command="fit-rayleigh", model=model, effects=list(effects), parameters=params,
        tables={"damping": t}, success=ok, message=msg,
        warnings=list(warnings) + list(modal.warnings) + route_warnings,
        extra={"method": method, "fit": {"aicc": float(aicc), "iterations": history,
                                             "weights": weight_note},
               "correlation_alpha_beta": corr, "fixed": dict(fixed),
               "residual_structure": residual_structure(t),
               "routes": {
                   "modal": {nm: modal.parameters[nm].to_dict() for nm in names}
                   | {"rms_residual": modal.rms_residual},
                   method: {nm: params[nm].to_dict() for nm in names} | {"rms_residual": t.rms},
                   ("time_minus_modal_damping_ratio_at_time_optimum" if method == "frf-time"
                    else "frf_minus_modal_damping_ratio_at_frf_optimum"): (xi_t - xi_m_here).tolist(),
               }},
        series=_series(table), input_files=[table.provenance] if table.provenance else [])


def _route_off_modal(F, mode, sensor, xi_route, xi_modal) -> list[str]:
    """Warnings for the (tension, mode) points where the frf route's circle fit of the model's
    own expected H1 is more than ROUTE_OFF_MODAL (relative) from the same model's complex-mode
    damping ratio: there the circle fit cannot separate the mode from a neighbour (on the drive,
    most often its lower-span partner), so the point measures the route, not the belt."""
    rel = (np.asarray(xi_route, float) - xi_modal) / np.where(xi_modal > 0, xi_modal, np.nan)
    out: dict = {}
    for i in np.flatnonzero(np.abs(rel) > ROUTE_OFF_MODAL):
        key = (float(F[i]), int(mode[i]))
        out.setdefault(key, []).append((sensor[i] if sensor is not None else None, rel[i],
                                        xi_route[i], xi_modal[i]))
    msgs = []
    for (Fk, mk), rows in sorted(out.items()):
        names = ", ".join(str(r[0]) for r in rows if r[0]) or "all sensors"
        worst = max(rows, key=lambda r: abs(r[1]))
        msgs.append(f"{Fk:g} N, mode {mk} ({names}): the circle fit of the model's own FRF gives "
                    f"a damping ratio {worst[2]:.3g}, its complex modes {worst[3]:.3g} "
                    f"({worst[1]:+.0%}): the circle fit does not separate this mode from a "
                    "neighbour, so the point measures the route, not the belt")
    return msgs


def rig_context(cfg, model: str) -> dict:
    """Span length, excitation point (the rule of ``beltid simulate``: a configured point at a
    span end moves to L_sp/20, with a warning), transducer mass, sensors and whole-belt material
    of a config."""
    from beltid.io.config import material, number, positions
    from beltid.models.build import default_force_point

    L = number(cfg, "rig.center_distance_m", positive=True)
    warnings: list = []
    x = default_force_point(cfg, L, warnings, None, model)
    return {"span_m": L, "excitation_m": float(x),
            "transducer_kg": number(cfg, "rig.transducer_mass_kg", nonneg=True),
            "sensors": positions(cfg, "rig.sensor_positions_m"), "material": material(cfg),
            "warnings": warnings}


def modal_model(cfg, model: str, ctx: dict, *, elements=None, jobs=1):
    """The modal-route damping model of ``model`` (span FE or linearised ANCF drive)."""
    transducer = (ctx["transducer_kg"], ctx["excitation_m"])
    mat = ctx["material"]
    if model == "span":
        from beltid.models.span_damping import N_ELEMENTS, SpanDampingModel

        return SpanDampingModel(span_m=ctx["span_m"], rho=mat["rho"], EI=mat["EI"],
                                transducer=transducer,
                                n_elements=elements if elements else N_ELEMENTS)
    from beltid.models.drive_damping import DriveDampingModel

    return DriveDampingModel(cfg, EI=mat["EI"], transducer=transducer, elements=elements, jobs=jobs)


def run_fit_rayleigh(table, cfg, *, model="span", method="modal", effects=None, elements=None,
                     jobs=1, diagnose=False, lines=None, segment_s=None, averages=None) -> FitResult:
    """The whole ``fit-rayleigh``: checks, models, the fit of ``method``, optionally the diagnosis
    (refits with each candidate effect, :func:`beltid.identify.diagnose.rank_effects`; on the
    modal route also for ``method="frf-time"``, whose evaluations take minutes)."""
    import time

    from beltid.identify.diagnose import candidates_for, rank_effects

    if method not in METHODS:
        raise InputError(f"unknown method '{method}' (known: {', '.join(METHODS)})", column="--method")
    effects = dict(effects or {})
    ctx = rig_context(cfg, model)
    n_free = len(parameter_specs(model, effects, cfg, ctx["excitation_m"], ctx["transducer_kg"])[0])
    warns = list(ctx["warnings"]) + check_table(table, list(ctx["sensors"]), n_free=n_free,
                                                lines=lines, need_sensor=method != "modal")
    # issue 23: a mode column that contradicts the model's frequencies (rank numbering past a
    # missing mode, or a record made without the transducer mass the model assumes)
    warns += mode_label_warnings(table.tension_N, table.mode, table.frequency_Hz, cfg,
                                 shaker=True, source=table.source, lines=lines)
    mm = modal_model(cfg, model, ctx, elements=None if method != "modal" and model == "span"
                     else elements, jobs=jobs)

    def modal_predict(v, F, mode, sensor):
        return mm(v, F, mode)

    ts = None
    kw = dict(model=model, excitation_m=ctx["excitation_m"], transducer_kg=ctx["transducer_kg"])
    t0 = time.perf_counter()
    try:
        def run_modal(e):
            return fit_rayleigh(table, modal_predict, cfg, e, warnings=warns,
                                jacobian=getattr(mm, "jacobian", None), **kw)

        if method == "modal":
            result = run_modal(effects)
        else:
            from beltid.models.damping_time import DEFAULT_AVERAGES, ShakerDampingSolver

            if method == "frf" and averages is not None:
                warns.append("--averages applies to --method frf-time only (the frf route uses "
                             "the expected H1, not an average of segments); ignored")
            for name in effects if method == "frf-time" else ():
                if get_effect(name).extra_damping is not None:
                    warns.append(f"{name} acts in the frequency domain only: the frf-time route's "
                                 "time integration does not include it (its Jacobian does)")
            xi_min = {}
            for F, xi in zip(np.asarray(table.tension_N, float), table.damping_ratio):
                xi_min[float(F)] = min(xi_min.get(float(F), np.inf), float(xi))
            ts = ShakerDampingSolver(cfg, model, transducer=(ctx["transducer_kg"], ctx["excitation_m"]),
                                     xi_min=xi_min, elements=elements, jobs=jobs,
                                     segment_s=segment_s,
                                     averages=averages if averages else DEFAULT_AVERAGES,
                                     route="time" if method == "frf-time" else "frequency")
            result = fit_rayleigh_time_route(table, modal_predict, ts, cfg, effects, warnings=warns,
                                             method=method, jacobian=getattr(mm, "jacobian", None),
                                             **kw)
            result.extra["frf_time_runs" if method == "frf-time" else "frf_runs"] = ts.runs
            result.warnings += [w for w in ts.warnings if w not in result.warnings]
        fit_s = time.perf_counter() - t0
        if diagnose:
            allowed = damping_effects(model)
            cands = [c for c in candidates_for(model) if (c[0] if isinstance(c, tuple) else c)
                     in allowed]
            base = result if method == "modal" else run_modal(effects)
            result.extra["diagnosis"] = rank_effects(run_modal, base, effects, cands, len(table))
            if method != "modal":
                result.extra["diagnosis"]["route"] = (f"modal (the {method} route refits "
                                                      "through the modal one)")
    finally:
        mm.close()
        if ts is not None:
            ts.close()
    mat = ctx["material"]
    result.extra["timings_s"] = {"fit": fit_s}
    result.extra["rig"] = {"span_m": ctx["span_m"], "excitation_m": ctx["excitation_m"],
                           "transducer_mass_kg": ctx["transducer_kg"],
                           "sensors_from_right_m": ctx["sensors"]}
    result.extra["material_whole_belt"] = {k: mat[k] for k in ("EA", "cA", "EI", "rho")}
    if model == "drive":
        result.extra["elements"] = int(mm.options["n_elements"])
        result.extra["worst_mode_match_mac"] = float(mm.worst_mac)
    return result


__all__ = ["MODELS", "METHODS", "damping_effects", "check_table", "parameter_specs",
           "fit_rayleigh", "fit_rayleigh_time_route", "linear_start", "rig_context", "modal_model",
           "run_fit_rayleigh"]
