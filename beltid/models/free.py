"""The free-response solution (docs/model.md §3, §4.2): the virtual rig's pluck release
(:func:`beltid.models.virtual_rig.pluck_release`), its natural frequencies extracted by
:func:`beltid.signal.extract_frequencies` exactly as from a measured record, compared with the
linearised modes, optionally with a Richardson estimate of the time-step error.
"""

from __future__ import annotations

import math
import time

import numpy as np

from beltid.defaults import DEFAULT_AMPLITUDE_M, DEFAULT_FREE_MODES, DEFAULT_PLUCK_FRACTION, STEP_ORDER
from beltid.errors import InputError
from beltid.io.config import number, positions
from beltid.models.build import SimModel, _result, build_model
from beltid.models.virtual_rig import pluck_release
from beltid.result import FitResult, Table

#: Upper-span modes searched for the classification of span orders (see upper_span_frequencies).
_N_SEARCH = 40
#: 1-sigma uncertainty of the period-error correction, as a fraction of the correction. The
#: dispersion of the undamped linear oscillator (integrator_frequency_ratio) agrees with the
#: Richardson estimate of --step-check to 0.05 % on the span (modes 1-3, 96 elements); 2 %
#: allows for damping, contact and the coupling of close modes in the drive.
CORRECTION_REL_UNC = 0.02


def integrator_frequency_ratio(integrator: str, omega_h, rho_inf: float = 0.8):
    """Numerical / true frequency of the undamped linear oscillator q'' + w^2 q = 0 integrated with
    a fixed step h, as a function of ``omega_h`` = w h (array): the phase of the principal
    eigenvalue of the integrator's amplification matrix divided by w h.

    generalized-alpha (Chung-Hulbert parameters of ``rho_inf``, the scheme of
    :mod:`beltid.ancf.integrate`): state (q, v, a, qdd), amplification from
    q1 = q0 + h v0 + h^2 ((1/2 - beta) a0 + beta a1), v1 = v0 + h ((1 - gamma) a0 + gamma a1),
    (1 - alpha_m) a1 + alpha_m a0 = (1 - alpha_f) qdd1 + alpha_f qdd0, qdd1 = -w^2 q1.
    rk4: lambda = 1 + z + z^2/2 + z^3/6 + z^4/24 at z = i w h. The ratio is < 1 (period
    elongation) and 1 - O((w h)^2) resp. O((w h)^4)."""
    wh = np.atleast_1d(np.asarray(omega_h, float))
    out = np.ones_like(wh)
    for k, x in enumerate(wh):
        if not (np.isfinite(x) and x > 0):
            out[k] = np.nan
            continue
        if integrator == "rk4":
            z = 1j * x
            lam = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
        else:
            rho = float(rho_inf)
            am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
            g = 0.5 + af - am
            b = 0.25 * (g + 0.5) ** 2
            A = np.array([[1, 0, -b, 0], [0, 1, -g, 0], [0, 0, 1 - am, -(1 - af)], [x * x, 0, 0, 1]])
            B = np.array([[1, 1, 0.5 - b, 0], [0, 1, 1 - g, 0], [0, 0, -am, af], [0, 0, 0, 0]])
            ev = np.linalg.eigvals(np.linalg.solve(A, B))
            lam = ev[np.argmax(np.abs(ev.imag))]
        out[k] = abs(np.angle(lam)) / x
    return out if np.ndim(omega_h) else float(out[0])


def correct_period_error(f_Hz, u_Hz, integrator, h, rho_inf):
    """Free-response frequencies (Hz) of a fixed-step integration corrected for the integrator's
    period error: f / ratio(2 pi f h) (:func:`integrator_frequency_ratio`, fixed point of two
    passes), and their 1-sigma uncertainties with the correction's own uncertainty
    (``CORRECTION_REL_UNC`` of it) added in quadrature. Returns (f, u, correction), NaN kept."""
    f = np.asarray(f_Hz, float)
    u = np.asarray(u_Hz, float)
    if integrator not in STEP_ORDER:
        return f, u, np.zeros_like(f)
    fc = f.copy()
    for _ in range(2):
        fc = f / integrator_frequency_ratio(integrator, 2 * np.pi * np.where(np.isfinite(fc), fc, 0) * h,
                                            rho_inf)
    corr = fc - f
    return fc, np.hypot(u, CORRECTION_REL_UNC * corr), corr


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
    :func:`beltid.signal.extract_frequencies` and compare them with the linearised
    ones. Table ``frequencies``: measured = free response, model = linearised (Hz); table
    ``damping``: damping ratios (free response vs the modal estimate of the linearised model).
    Series ``free_response`` (time_s, disp_<sensor>_m) and ``free_spectrum``.

    Fixed-step integrators lengthen the period of a mode of angular frequency w by a known
    factor of w h (:func:`integrator_frequency_ratio`): the table's free-response frequencies
    are corrected for it (:func:`correct_period_error`; raw values in
    ``extra["frequency_raw_Hz"]``, corrections in ``extra["period_error_correction_Hz"]``) and
    their uncertainties (``extra["frequency_uncertainty_Hz"]``, the csv's ``uncertainty_Hz``)
    include 2 % of the correction. Without it the default step (60 per period of the highest
    mode) leaves -0.1 % on mode 3, 2.5 % on EI from a span round trip (~800 x the extraction's
    uncertainty).

    ``step_check`` (fixed-step integrators): integrate once more with half the step and report,
    per row, the time-step error of the raw frequencies by Richardson's estimate
    ``(f(h) - f(h/2)) 2^p / (2^p - 1)`` (p = 2 generalised-alpha, 4 RK4) and that of the
    corrected ones in ``extra["step_check"]``, with a warning where the corrected error exceeds
    1e-4 of the frequency or 3 x its uncertainty."""
    from beltid.signal import extract_frequencies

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
        warnings.append("the loss factor of the enabled effects acts on the linearised model "
                         "only; the time integration does not include it")
    rho_inf = number(cfg, "simulator.rho_inf")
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
        sensors = sm.sensor_points(positions(cfg, "rig.span_sensor_positions_m"),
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
    names = list(sensors)

    def response(h):
        """Pluck and release with step h (None: the default), extract and match the frequencies
        from the record as from a measured one."""
        ts, info = pluck_release(sm, sensors, amplitude_m=amplitude_m, pluck_at_m=p,
                                 direction=direction, t_end=float(t_end), dt=h,
                                 integrator=integrator, f_top_Hz=f_top, rho_inf=rho_inf)
        fs = ts.fs_Hz
        t1 = time.perf_counter()
        ext = extract_frequencies(ts.time_s, ts.sensors(),
                                  fmax=min(0.45 * fs, max(2.0 * f_top, f_top + 20.0)))
        t_ext = time.perf_counter() - t1
        w = [f"free response: {x}" for x in ext.warnings]
        matched = _match_peaks(ext, names, f_ref, all_f, ts.time_s[-1] - ts.time_s[0], w)
        corrected = {nm: correct_period_error(fm, um, integrator, info["dt_s"], rho_inf) + (fm,)
                     for nm, (fm, _, um) in matched.items()}
        matched = {nm: (corrected[nm][0], matched[nm][1], corrected[nm][1], corrected[nm][2],
                        corrected[nm][3]) for nm in matched}
        return ts, info, fs, ext, t_ext, w, matched

    ts, info, fs, ext, t_ext, w, matched = response(dt)
    warnings += w
    T = ts.time_s[-1] - ts.time_s[0]
    keys_mode = np.tile(order, len(names))
    keys_sensor = np.repeat(np.asarray(names, dtype=object), order.size)
    f_free = np.concatenate([matched[nm][0] for nm in names])
    z_free = np.concatenate([matched[nm][1] for nm in names])
    u_free = np.concatenate([matched[nm][2] for nm in names])
    corr = np.concatenate([matched[nm][3] for nm in names])
    f_raw = np.concatenate([matched[nm][4] for nm in names])
    check = None
    if step_check:
        _, info2, *_, matched2 = response(info["dt_s"] / 2.0)
        raw_half = np.concatenate([matched2[nm][4] for nm in names])
        f_half = np.concatenate([matched2[nm][0] for nm in names])
        p_ord = STEP_ORDER[integrator]
        est = (f_raw - raw_half) * 2.0**p_ord / (2.0**p_ord - 1.0)
        est_c = (f_free - f_half) * 2.0**p_ord / (2.0**p_ord - 1.0)
        check = {"dt_s": info["dt_s"], "dt_half_s": info2["dt_s"], "order": p_ord,
                 "frequency_half_Hz": raw_half.tolist(), "step_error_Hz": est.tolist(),
                 "corrected_frequency_half_Hz": f_half.tolist(),
                 "corrected_step_error_Hz": est_c.tolist(),
                 "wall_time_s": info2["wall_time_s"]}
        rel_err = np.abs(est_c) / np.abs(f_free)
        if np.any(rel_err > 1e-4) or np.any(np.abs(est_c) > 3 * u_free):
            k = int(np.nanargmax(np.abs(est_c) / u_free))
            warnings.append(f"time step {info['dt_s']:.3g} s: the estimated step error of mode "
                            f"{keys_mode[k]} ({keys_sensor[k]}) after the period-error correction "
                            f"is {est_c[k]:+.3g} Hz ({100 * rel_err[k]:.2g} %, {abs(est_c[k]) / u_free[k]:.2g} "
                            f"x its uncertainty {u_free[k]:.2g} Hz); use a smaller --dt "
                            f"(the raw error {est[k]:+.3g} Hz scales with dt^{p_ord})")
    r = _result(sm, "free", cfg, "")
    r.tables["frequencies"] = Table("frequencies", {"mode": keys_mode, "sensor": keys_sensor},
                                    f_free, np.tile(f_ref, len(names)), "Hz", "frequency_Hz")
    r.tables["damping"] = Table("damping", {"mode": keys_mode, "sensor": keys_sensor},
                                z_free, np.tile(z_ref, len(names)), "1", "damping_ratio")
    ok = np.isfinite(f_free)
    worst = float(np.max(np.abs(f_free[ok] / np.tile(f_ref, len(names))[ok] - 1))) if ok.any() else float("nan")
    r.message = (f"free response of {T:.3g} s by {integrator} ({info['n_steps']} steps, "
                 f"{info['wall_time_s']:.3g} s): largest |free/linearised - 1| = {100 * worst:.3g} %")
    r.extra["timings_s"].update(linearise_and_modes=t_lin, integrate=info["wall_time_s"], extract=t_ext)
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
    # the table's free-response frequencies are corrected for the integrator's period error
    r.extra["frequency_raw_Hz"] = f_raw.tolist()
    r.extra["period_error_correction_Hz"] = corr.tolist()
    r.extra["free_peaks"] = ext.records()
    r.extra["max_relative_difference"] = worst
    r.series["free_response"] = {"time_s": ts.time_s, **ts.channels,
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
