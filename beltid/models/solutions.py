"""Solutions of a built model (docs/model.md §3): static equilibrium, modes (undamped or complex),
receptance FRFs (linearised, or by the virtual rig's shaker test through the signal layer's H1),
each packaged as a :class:`~beltid.result.FitResult` of command ``"simulate"``. Pure: no printing,
no files. Every function raises :class:`~beltid.errors.InputError` for bad input and lets
:class:`~beltid.errors.ConvergenceError` of the static solve or the integrator through.
"""

from __future__ import annotations

import math
import time

import numpy as np

from beltid.defaults import (DEFAULT_AVERAGES, DEFAULT_FMAX_HZ, DEFAULT_FMIN_HZ, DEFAULT_FORCE_RMS_N,
                             DEFAULT_LINES, DEFAULT_LINES_LINEAR, FRF_METHODS)
from beltid.errors import InputError
from beltid.io.config import number, positions
from beltid.models.virtual_rig import shaker_test
from beltid.models.build import SimModel, _normals, _path_coordinate, _result, at_pin, build_model
from beltid.result import FitResult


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


def _solver_text(info) -> str:
    """One phrase on how a linearised FRF was solved (the ``full_output`` of frf_vectors)."""
    if info["solver"] == "reduced":
        return (f"reduced basis of {info['n_basis']} of {info['n_dof']} degrees of freedom, "
                f"measured error {info['max_measured_error']:.1e} of the peak")
    if "reduced_declined" in info:
        return f"complete complex-mode expansion ({info['reduced_declined']})"
    return {"modal": "complete complex-mode expansion", "direct": "direct solves"}[info["solver"]]


def _kinds():
    from beltid.ancf import KINDS

    return KINDS


def run_frf(cfg, model="drive", *, fmin=DEFAULT_FMIN_HZ, fmax=DEFAULT_FMAX_HZ, lines=None,
            method="linear", force_at_m=None, integrator="generalized-alpha", dt=None, t_end=None,
            force_rms_N=DEFAULT_FORCE_RMS_N, seed=0, frf_solver="auto", **build) -> FitResult:
    """Receptance FRFs (m/N) between a transverse force at ``force_at_m`` (m from the left tangent
    point; :func:`default_force_point`) and the transverse displacement at the sensors
    ``rig.sensor_positions_m`` (from the right end); belt-weight: axial force and displacement at
    the weight.

    ``lines`` default: ``DEFAULT_LINES_LINEAR`` (linear), ``DEFAULT_LINES`` (time).
    ``method="linear"``: the linearised model at ``lines`` equally spaced lines in [fmin, fmax]
    (complete complex-mode expansion). ``method="time"``: a Gaussian random force band-limited to
    1.25 fmax (RMS ``force_rms_N``), integrated from equilibrium, H1 = S_fx/S_ff
    (:func:`beltid.signal.h1.estimate_frf`, Hann, 50 % overlap) with line spacing
    (fmax - fmin)/(lines - 1) and ``DEFAULT_AVERAGES`` averages unless ``t_end`` sets the record;
    the linearised FRF at the same lines is kept for comparison. Series ``frf_<sensor>``.
    ``frf_solver``: how the linearised FRF is solved (:func:`beltid.ancf.frf_vectors`: "auto",
    "reduced", "modal", "direct"); extra ``frf_solver`` says which ran, with the reduced sweep's
    basis size and measured error."""
    from beltid.ancf import frf as ancf_frf
    from beltid.ancf import point_vectors
    from beltid.ancf.frf import FRF_SOLVERS

    for name, v in (("--fmin", fmin), ("--fmax", fmax)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"{name} must be a non-negative frequency in Hz, got {v!r}")
    if not fmax > fmin:
        raise InputError(f"need --fmax > --fmin, got {fmin:g} and {fmax:g} Hz")
    if lines is None:
        lines = DEFAULT_LINES if method == "time" else DEFAULT_LINES_LINEAR
    if isinstance(lines, bool) or int(lines) != lines or lines < 2:
        raise InputError(f"--lines must be an integer >= 2, got {lines!r}")
    if method not in FRF_METHODS:
        raise InputError(f"unknown FRF method {method!r}; choose one of {', '.join(FRF_METHODS)}")
    if frf_solver not in FRF_SOLVERS:
        raise InputError(f"unknown FRF solver {frf_solver!r}; choose one of {', '.join(FRF_SOLVERS)}")
    lines = int(lines)
    sm = build_model(cfg, model, force_at_m=force_at_m if model != "belt-weight" else None,
                     need_force_point=(model != "belt-weight"), **build)
    warnings = sm.warnings
    if model == "belt-weight" and force_at_m is not None:
        warnings.append("--force-at does not apply to the belt-weight specimen (the force acts on "
                        "the weight); ignored")
    s = sm.system
    if model == "span" and at_pin(sm.force_at_m, sm.span_length_m):
        what = "--force-at" if force_at_m is not None else "config rig.excitation_position_m"
        raise InputError(f"{what} = {sm.force_at_m:g} m is a pin of the pinned span: the FRF is "
                         "identically zero there; excite inside the span")
    if sm.upper_span:
        X_f = sm.span_X(sm.force_at_m, "--force-at")
        sensors = sm.sensor_points(positions(cfg, "rig.sensor_positions_m"), "rig.sensor_positions_m")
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
        H, solver = ancf_frf(lin, freqs, X_f, X_s, direction=direction, method=frf_solver,
                             full_output=True)                      # (n_f, n_s)
        t_frf = time.perf_counter() - t1
        r.extra["timings_s"].update(linearise=t_lin, frf=t_frf)
        r.extra["frf_solver"] = solver
        r.message = (f"linearised receptance, {lines} lines in [{fmin:g}, {fmax:g}] Hz, "
                     f"{len(names)} sensor(s), {_solver_text(solver)}, {t_frf:.3g} s")
        coh = [None] * len(names)
        H_lin = H
    else:
        from beltid.signal.h1 import estimate_frf, welch_settings

        if sm.eta:
            warnings.append("the loss factor of the enabled effects acts on the linearised model "
                         "only; the time integration does not include it")
        if not (isinstance(force_rms_N, (int, float)) and math.isfinite(force_rms_N) and force_rms_N > 0):
            raise InputError(f"--force-rms-N must be positive, got {force_rms_N!r}")
        df = (float(fmax) - float(fmin)) / (lines - 1)
        seg = 1.0 / df
        if t_end is None:
            t_end = seg * (1.0 + (DEFAULT_AVERAGES - 1) * 0.5)
        rho_inf = number(cfg, "simulator.rho_inf")
        fs_min = max(2000.0, 8.0 * float(fmax))
        f_hi = 1.25 * float(fmax)
        b = point_vectors(lin, X_f, direction)[0]
        ts, info = shaker_test(sm, b, sensors, direction=direction, t_end=float(t_end), dt=dt,
                               integrator=integrator, f_hi_Hz=f_hi, fs_min_Hz=fs_min,
                               force_rms_N=float(force_rms_N), seed=seed, rho_inf=rho_inf)
        force = ts.channels["force_N"]
        resp = ts.sensors()
        fs = ts.fs_Hz
        settings = welch_settings(ts.time_s.size, fs, segment_s=seg, overlap=0.5, window="hann")
        est = [estimate_frf(force, resp[nm], fs, settings=settings, f_min_Hz=float(fmin),
                            f_max_Hz=float(fmax), tension_N=sm.tension_N, sensor=nm)
               for k, nm in enumerate(names)]
        freqs = est[0].frequency_Hz
        H = np.stack([e.H for e in est], axis=1)
        coh = [e.coherence for e in est]
        H_lin, solver = ancf_frf(lin, freqs, X_f, X_s, direction=direction, method=frf_solver,
                                 full_output=True)
        r.extra["frf_solver"] = solver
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
        r.extra["timings_s"].update(linearise=t_lin, integrate=info["wall_time_s"])
        r.series["force_response"] = {"time_s": ts.time_s, **ts.channels}
        r.message = (f"H1 of a random-force response of {ts.time_s[-1]:.3g} s by {integrator} "
                     f"({info['n_steps']} steps, {info['wall_time_s']:.3g} s), {settings.n_segments} segments, "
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
