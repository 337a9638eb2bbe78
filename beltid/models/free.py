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

    ``step_check`` (fixed-step integrators): integrate once more with half the step and report,
    per row, the time-step error of the frequencies by Richardson's estimate
    ``(f(h) - f(h/2)) 2^p / (2^p - 1)`` (p = 2 generalised-alpha, 4 RK4) in
    ``extra["step_check"]``, with a warning where it exceeds 0.1 % of the frequency."""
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
        warnings.append("hysteretic-damping acts on the linearised model only; the time "
                        "integration does not include it")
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
        return ts, info, fs, ext, t_ext, w, matched

    ts, info, fs, ext, t_ext, w, matched = response(dt)
    warnings += w
    T = ts.time_s[-1] - ts.time_s[0]
    keys_mode = np.tile(order, len(names))
    keys_sensor = np.repeat(np.asarray(names, dtype=object), order.size)
    f_free = np.concatenate([matched[nm][0] for nm in names])
    z_free = np.concatenate([matched[nm][1] for nm in names])
    u_free = np.concatenate([matched[nm][2] for nm in names])
    check = None
    if step_check:
        _, info2, *_, matched2 = response(info["dt_s"] / 2.0)
        f_half = np.concatenate([matched2[nm][0] for nm in names])
        p_ord = STEP_ORDER[integrator]
        est = (f_free - f_half) * 2.0**p_ord / (2.0**p_ord - 1.0)
        check = {"dt_s": info["dt_s"], "dt_half_s": info2["dt_s"], "order": p_ord,
                 "frequency_half_Hz": f_half.tolist(), "step_error_Hz": est.tolist(),
                 "wall_time_s": info2["wall_time_s"]}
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
