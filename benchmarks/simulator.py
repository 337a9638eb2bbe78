#!/usr/bin/env python
"""Measured figures of beltid's ANCF simulator, side by side with Exudyn when it is installed.

Run ``python benchmarks/simulator.py`` (``--help`` for the options; ``--quick``: 198 N only and no
RK4, a few seconds in all). Every figure is measured in this process and printed:

(a) static equilibrium and the first 10 modes of the 32-element two-pulley drive
    (``beltid.ancf.build_drive``, ``modes``, ``upper_span_frequencies``), with wall times (build +
    static + 10 modes: best of 3);
(b) a 0.5 s free response of the drive released from a static transverse pluck of the upper span
    (0.1 mm at 0.3 L_sp, the same as in the Exudyn harness) with each of beltid's integrators
    (``rk4`` at 0.8 x its stability limit and half that, ``generalized_alpha`` at 1e-4 and 5e-5 s,
    ``lsoda`` at two tolerances): the upper-span frequencies fitted to the transverse displacement
    at 0.2 L_sp, the change under step refinement (the convergence check) and the wall times;
(c) one linearised FRF of 500 lines (``beltid.ancf.frf``) and its wall time;
(d) with Exudyn: the same drive built in Exudyn (``benchmarks/exudyn_models.py``) on beltid's
    mesh (the same element boundaries, ``path_coordinates``) in the same process -- the ratio of
    beltid's wall time to Exudyn's for the eigenvalue route (build + static + 10 modes against
    Exudyn's build + static + eigenvalues, best of 3 each; target <= 1.0, issue 12) and for
    the time integrations (generalised-alpha at h = 1e-4 and 5e-5 s in both, with each code's step
    error 4/3 (f(h) - f(h/2)) printed to show the accuracy is the same; wall times the best of 3
    identical runs on each side; RK4 per step), and the
    differences of the first three span frequencies (linearised, and from the free responses).

The compiled kernels (beltid/ancf/kernels.py) are loaded, and one drive solved, before any timing;
that one-time cost per process is printed separately.

Without Exudyn, (a)-(c) run and (d) is skipped with a note.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import exudyn_models as exm  # noqa: E402  (pure-numpy helpers; Exudyn itself is imported lazily)

try:
    import beltid.ancf as ancf
    from beltid.ancf import integrate
except ImportError as exc:  # pragma: no cover - only when the package is not importable
    print(f"beltid.ancf cannot be imported ({exc}); run from the project root with beltid installed.")
    sys.exit(0)

T_END = 0.5
SAMPLE_DT = 5e-5            # output spacing of the recorded free responses (s)
REPEATS = 3                 # the generalised-alpha runs compared with Exudyn: best of 3 on each side


def _fmt(fs, w=8, p=3):
    return "  ".join(f"{f:{w}.{p}f}" for f in fs)


def _timed(fn, *a, **kw):
    t0 = time.perf_counter()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t0


# ------------------------------------------------------------------------------------------------
# (a) statics and modes
# ------------------------------------------------------------------------------------------------

def statics_and_modes(F, n_elements=32, n_modes=10):
    # build + static solve + first 10 modes: the best of REPEATS identical runs (the figure compared
    # with Exudyn's build + static + eigenvalues in (d); single runs vary by ~30 % here)
    best = None
    for _ in range(REPEATS):
        s, t_build = _timed(ancf.build_drive, F, n_elements)
        m, t_modes = _timed(ancf.modes, s, n_modes)
        if best is None or t_build + t_modes < best[1] + best[3]:
            best = (s, t_build, m, t_modes)
    s, t_build, m, t_modes = best
    state = s.info["static_state"]
    (f_up, m40, W), t_up = _timed(ancf.upper_span_frequencies, s, 3, full_output=True)
    return dict(system=s, state=state, modes=m, build_s=t_build, modes_s=t_modes, upper_hz=f_up,
                upper_s=t_up, upper_modes=m40, upper_weights=W)


def print_statics_and_modes(F, r):
    st = r["state"].info
    print(f"  F = {F:5.0f} N: build + static solve {r['build_s']:.3f} s "
          f"(residual {r['state'].residual_norm:.1e} N, {r['state'].iterations} Newton iterations); "
          f"T_upper/T_lower = {st['tension_N']['upper']:.3f}/{st['tension_N']['lower']:.3f} N, "
          f"C = {st['center_distance_m']:.7f} m, max penetration {st['max_penetration_m']*1e6:.2f} um, "
          f"{st['contact_points_active']} contact points active")
    m = r["modes"]
    print(f"    first {m.frequency_Hz.size} modes ({r['modes_s']*1e3:.1f} ms):")
    for k, (f, kind) in enumerate(zip(m.frequency_Hz, m.kind)):
        print(f"      {k + 1:2d}  {f:9.3f} Hz  {kind}")
    print(f"    upper-span f1 f2 f3 (pair-weighted): {_fmt(r['upper_hz'])} Hz "
          f"({r['upper_s']*1e3:.1f} ms)")


def span_components(r, min_share=0.05):
    """Linearised frequencies of span orders 1-3 (the upper/lower pairs) for the response fits."""
    m, W = r["upper_modes"], r["upper_weights"]
    return [exm.merge_close(m.frequency_Hz[W[:, k] >= min_share], 0.02 / T_END) for k in range(3)]


# ------------------------------------------------------------------------------------------------
# (b) free response
# ------------------------------------------------------------------------------------------------

def initial_state(s, amplitude=exm.PLUCK_AMPLITUDE, fraction=exm.PLUCK_FRACTION):
    """Equilibrium plus the static pluck of the Exudyn harness: the linearised static deflection
    under a transverse point force on the upper-span node nearest ``fraction * L_sp``, scaled to
    ``amplitude`` (m) there (both meshes follow the same graded rule, so it is the same node).
    Returns q0, v0, the free index of the sensor coordinate (y of the upper-span node nearest
    0.2 L_sp), its equilibrium value and the sensor x."""
    qf = s.expand(s.q0)
    nn = s.mesh.n_nodes
    P = qf[: 4 * nn].reshape(nn, 4)
    up = np.flatnonzero(s.node_region == "upper-span")
    C = s.info["upper_span"]["length_m"]
    x = P[up, 0]
    kp = up[np.argmin(np.abs(x - fraction * C))]
    lin = ancf.linearise(s)
    b = ancf.point_vectors(lin, s.mesh.node_X[kp], "transverse")[0]
    dq = np.linalg.solve(lin.K, b)
    dq *= amplitude / dq[s.free_index[4 * kp + 1]]
    k = up[np.argmin(np.abs(x - exm.SENSOR_FRACTION * C))]
    sensor = int(s.free_index[4 * k + 1])
    return s.q0 + dq, np.zeros(s.n_dof), sensor, float(qf[4 * k + 1]), float(P[k, 0])


def exudyn_mesh(s):
    """beltid's element boundaries along the loop of drive ``s`` (``info["path_coordinates_m"]``),
    scaled to the loop length of the Exudyn builder (2 C + 2 pi R at the nominal C): Exudyn then
    integrates the same mesh (same element lengths and node positions relative to the tangent
    points), so both sides solve the same 32-element model."""
    pc = np.asarray(s.info["path_coordinates_m"], float)
    total = 2 * ancf.RIG["center_distance"] + 2 * math.pi * ancf.RIG["pulley_radius"]
    return pc[0] + (pc - pc[0]) * total / (pc[-1] - pc[0])


def time_drive(F, n_elements=32):
    """The drive used for the time integrations: 32 graded elements, undamped (cA = 0), as the
    Exudyn model (which gets the same mesh, :func:`exudyn_mesh`). The
    Kelvin-Voigt axial damping cA = 20.5 N s of the rig gives the linearised model a damping
    eigenvalue max eig(M^-1 C) of 4.3e7 1/s at 32 elements (1.9e9 at 96; measured), which would
    hold an explicit method below ~6e-8 s (~1.5e-9 s); it changes the span frequencies by far less than the
    differences studied here."""
    return ancf.build_drive(F, n_elements, cA=0.0)


def stiffness_limits(s):
    """omega_max of the linearised drive (rad/s), max eig(M^-1 C) (1/s), and RK4's step limit."""
    import scipy.linalg as sla
    lin = ancf.linearise(s)
    wmax = math.sqrt(float(np.abs(sla.eigvals(lin.K, lin.M)).max()))
    cmax = float(np.abs(sla.eigvals(lin.C, lin.M)).max()) if np.any(lin.C) else 0.0
    return wmax, cmax, 2.785 / max(wmax, 1e-300)


def run_integrator(F, name, t_end=T_END, repeats=1, **kw):
    """Fresh undamped drive at equilibrium, free response after the pluck, one beltid integrator.
    Returns (result, sensor displacement, wall time); with ``repeats`` > 1 the wall time is the
    best of that many identical runs (as ``timeit`` reports: the least disturbed one)."""
    best = np.inf
    for _ in range(int(repeats)):
        res, y, wall = _run_once(F, name, t_end, **kw)
        best = min(best, wall)
    return res, y, best


def _run_once(F, name, t_end, **kw):
    s = time_drive(F)
    q0, v0, k, y_eq, _ = initial_state(s)
    t0 = time.perf_counter()
    if name == "rk4":
        every = max(1, int(round(SAMPLE_DT / kw["dt"])))
        res = integrate.rk4(s, q0, v0, t_end, kw["dt"], output_every=every)
    elif name == "generalized_alpha":
        every = max(1, int(round(SAMPLE_DT / kw["dt"])))
        res = integrate.generalized_alpha(s, q0, v0, t_end, kw["dt"], rho_inf=kw.get("rho_inf", 0.9),
                                          output_every=every)
    else:
        n = s.n_dof
        atol = np.r_[np.full(n, kw["atol_q"]), np.full(n, kw["atol_v"])]
        res = integrate.lsoda(s, q0, v0, t_end, rtol=kw["rtol"], atol=atol,
                              t_eval=np.arange(0.0, t_end + 1e-12, SAMPLE_DT),
                              method=kw.get("method", "LSODA"))
    wall = time.perf_counter() - t0
    return res, res.q[:, k] - y_eq, wall


def free_responses(F, comps, quick=False, full_explicit=False):
    """(b): generalised-alpha over the full 0.5 s (h = 1e-4, 5e-5 and, unless quick, 2.5e-5 s);
    unless quick, RK4 over the full 0.5 s at 0.8 x its stability limit and half that (~20 and
    ~40 s), and LSODA (two tolerances) over 1 ms and 0.5 ms only, unless ``full_explicit``: it
    resolves the undamped contact oscillations (~1e-6 s steps, ~400-800 s per simulated second,
    printed) -- compared with the finest generalised-alpha run on that window."""
    rows = []
    plan = [("generalized_alpha", dict(dt=1e-4)), ("generalized_alpha", dict(dt=5e-5))]
    if not quick:
        plan.append(("generalized_alpha", dict(dt=2.5e-5)))
    for name, kw in plan:
        try:
            res, y, wall = run_integrator(F, name, repeats=REPEATS if kw["dt"] >= 5e-5 else 1, **kw)
        except Exception as exc:   # a solver failure is a result too: report it and go on
            rows.append(dict(name=name, kw=kw, error=f"{type(exc).__name__}: {exc}"))
            continue
        fit = exm.fit_mode_frequencies(res.t, y, comps)
        rows.append(dict(name=name, kw=kw, res=res, y=y, wall=wall, fit=fit, t_end=T_END,
                         centre=tuple(m["centre_hz"] for m in fit)))
    if quick:
        return rows
    wmax, cmax, h_lim = stiffness_limits(time_drive(F))
    rows.append(dict(name="limits", wmax=wmax, cmax=cmax, h_lim=h_lim,
                     cmax_damped=stiffness_limits(ancf.build_drive(F, 32))[1]))
    for name, kw, window in (("rk4", dict(dt=0.8 * h_lim), T_END),
                             ("rk4", dict(dt=0.4 * h_lim), T_END),
                             ("lsoda", dict(rtol=1e-4, atol_q=1e-9, atol_v=1e-6), 1e-3),
                             ("lsoda", dict(rtol=1e-6, atol_q=1e-11, atol_v=1e-8), 5e-4)):
        t_win = T_END if full_explicit else window
        try:
            res, y, wall = run_integrator(F, name, t_end=t_win, **kw)
        except Exception as exc:
            rows.append(dict(name=name, kw=kw, error=f"{type(exc).__name__}: {exc}"))
            continue
        row = dict(name=name, kw=kw, res=res, y=y, wall=wall, t_end=t_win)
        if t_win >= T_END:
            row["fit"] = exm.fit_mode_frequencies(res.t, y, comps)
            row["centre"] = tuple(m["centre_hz"] for m in row["fit"])
        rows.append(row)
    return rows


def print_free_responses(rows):
    prev = {}
    ref = None
    for r in rows:
        if r["name"] == "limits":
            print(f"    stiffness of the undamped drive: omega_max = {r['wmax']:.3e} rad/s -> RK4 step "
                  f"limit 2.785/omega_max = {r['h_lim']:.3e} s (with the rig's cA = 20.5 N s: "
                  f"max eig(M^-1 C) = {r['cmax_damped']:.2e} 1/s, limit ~{2.785 / r['cmax_damped']:.1e} s)")
            continue
        label = r["name"] + " " + ", ".join(f"{k}={v:.3g}" for k, v in r["kw"].items())
        if "error" in r:
            print(f"    {label:44s} FAILED: {r['error']}")
            continue
        res = r["res"]
        per_s = r["wall"] / r["t_end"]
        if "centre" in r:
            pairs = "; ".join("[" + ", ".join(f"{f:.3f}" for f in m["hz"]) + "]" for m in r["fit"])
            line = (f"    {label:44s} {_fmt(r['centre'])}   {pairs}   {res.n_steps} steps, "
                    f"{res.n_force_evals} force evals, {r['wall']:.2f} s")
            if r["name"] in prev:
                d = np.array(r["centre"]) - np.array(prev[r["name"]])
                line += "   change vs previous: " + ", ".join(f"{v:+.4f}" for v in d) + " Hz"
            prev[r["name"]] = r["centre"]
            if r["name"] == "generalized_alpha":
                ref = r
        else:
            line = (f"    {label:44s} window {r['t_end']} s: {res.n_steps} steps, "
                    f"{res.n_force_evals} force evals, {r['wall']:.2f} s = {per_s:.0f} s per simulated "
                    f"second (0.5 s: ~{per_s * T_END / 60:.0f} min)")
            if ref is not None:
                m = ref["res"].t <= r["t_end"] + 1e-12
                yi = np.interp(ref["res"].t[m], res.t, r["y"])
                amp = np.abs(ref["y"][m]).max()
                line += (f"; max |y - y_GA(h={ref['res'].dt:.1e})| on the window = "
                         f"{np.abs(yi - ref['y'][m]).max() / amp:.1e} of the amplitude")
        print(line)


# ------------------------------------------------------------------------------------------------
# (c) FRF
# ------------------------------------------------------------------------------------------------

def frf_benchmark(F, n_lines=500, alpha=3.0, beta=3e-5):
    s, t_build = _timed(ancf.build_drive, F, alpha=alpha, beta=beta)
    C = s.info["upper_span"]["length_m"]
    Xf = ancf.span_point(s, 0.05)            # shaker near the left end of the span
    Xr = ancf.span_point(s, 0.75 * C)        # laser at L/4 from the right end
    freqs = np.linspace(0.5, 250.0, n_lines)
    lin, t_lin = _timed(ancf.linearise, s)
    H, t_frf = _timed(ancf.frf, lin, freqs, Xf, Xr)
    mag = np.abs(H)
    peaks = [freqs[i] for i in range(1, n_lines - 1) if mag[i] > mag[i - 1] and mag[i] > mag[i + 1]
             and mag[i] > 0.05 * mag.max()]
    return dict(build_s=t_build, lin_s=t_lin, frf_s=t_frf, peaks=peaks, n=n_lines, alpha=alpha,
                beta=beta)


# ------------------------------------------------------------------------------------------------
# (d) Exudyn side by side
# ------------------------------------------------------------------------------------------------

def exudyn_side(F, beltid_eig, beltid_eig_s, rows, quick, mesh):
    """(d) for one tension: eigenvalue route and free responses, Exudyn vs beltid, both on the
    beltid mesh ``mesh`` (path coordinates, :func:`exudyn_mesh`)."""
    out = {}
    times = []
    for _ in range(REPEATS):                      # best of REPEATS, as on beltid's side
        t0 = time.perf_counter()
        r = exm.drive_frequencies(F, friction="stick", path_coordinates=mesh)
        times.append(time.perf_counter() - t0)
    out["eig_s"] = min(times)
    out["eig_hz"] = r["span_hz"]
    print(f"  F = {F:5.0f} N, linearised upper-span f1 f2 f3 (pair centres): beltid {_fmt(beltid_eig)} |"
          f" Exudyn {_fmt(out['eig_hz'])} | beltid - Exudyn "
          + ", ".join(f"{a - b:+.3f} ({(a / b - 1) * 100:+.2f} %)" for a, b in zip(beltid_eig, out["eig_hz"]))
          + " Hz")
    ratio = beltid_eig_s / out["eig_s"]
    print(f"      wall time build + static + eigenvalues, best of {REPEATS}: beltid (static + 10 "
          f"modes) {beltid_eig_s:.3f} s, Exudyn (static + all eigenvalues) {out['eig_s']:.3f} s -> "
          f"ratio beltid/Exudyn {ratio:.2f} (target <= 1.0: {'met' if ratio <= 1.0 else 'NOT met'})")
    out["eig_ratio"] = ratio
    comps = [list(c) for c in exm.mode_components(r["linear"], t_end=T_END)]
    ok_rows = [row for row in rows if "error" not in row and row["name"] != "limits"]
    mine = {row["kw"]["dt"]: row for row in ok_rows if row["name"] == "generalized_alpha"}
    # implicit: generalised-alpha over 0.5 s at the same two steps in both codes
    ex = {}
    for h in (1e-4, 5e-5):
        runs = [exm.drive_free_response(F, solver="GeneralizedAlpha", h=h, components=comps,
                                        path_coordinates=mesh) for _ in range(REPEATS)]
        e = dict(runs[-1])
        if all(r["success"] for r in runs):
            e["wall_time_s"] = min(r["wall_time_s"] for r in runs)
        ex[h] = e
        if not e["success"]:
            print(f"      Exudyn GeneralizedAlpha h = {h:g} s FAILED: {e['message']}")
            continue
        line = (f"      free response, generalised-alpha h = {h:g} s, rho_inf = 0.9, 0.5 s, best of "
                f"{REPEATS}: Exudyn "
                f"{_fmt(e['span_hz'])} Hz in {e['wall_time_s']:.2f} s")
        if h in mine:
            b = mine[h]
            line += (f" | beltid {_fmt(b['centre'])} Hz in {b['wall']:.2f} s | beltid - Exudyn "
                     + ", ".join(f"{v:+.3f}" for v in np.array(b["centre"]) - np.array(e["span_hz"]))
                     + f" Hz | wall-time ratio beltid/Exudyn {b['wall'] / e['wall_time_s']:.2f}")
        print(line)
    # same accuracy: the time-step error of each code at h = 1e-4 s, estimated from its own
    # refinement to 5e-5 s (second order: err(h) ~ 4/3 (f(h) - f(h/2))), and the distance of
    # the free-response frequencies from each code's own linearised frequencies
    if all(ex[h]["success"] for h in ex) and all(h in mine for h in ex):
        err_e = 4.0 / 3.0 * (np.array(ex[1e-4]["span_hz"]) - np.array(ex[5e-5]["span_hz"]))
        err_b = 4.0 / 3.0 * (np.array(mine[1e-4]["centre"]) - np.array(mine[5e-5]["centre"]))
        lin_e = np.array(ex[1e-4]["span_hz"]) - np.array(out["eig_hz"])
        lin_b = np.array(mine[1e-4]["centre"]) - np.array(beltid_eig)
        same = bool(np.all(np.abs(err_b) <= np.abs(err_e) * 1.05 + 2e-3))
        ratio = mine[1e-4]["wall"] / ex[1e-4]["wall_time_s"]
        print("      accuracy at h = 1e-4 s, step error 4/3 (f(h) - f(h/2)) of f1 f2 f3: beltid "
              + ", ".join(f"{v:+.4f}" for v in err_b) + " Hz, Exudyn "
              + ", ".join(f"{v:+.4f}" for v in err_e) + " Hz; free response - own linearisation: beltid "
              + ", ".join(f"{v:+.3f}" for v in lin_b) + " Hz, Exudyn "
              + ", ".join(f"{v:+.3f}" for v in lin_e) + " Hz")
        print(f"      => time-domain free response at the same step and "
              f"{'no worse' if same else 'WORSE'} step accuracy: wall-time ratio beltid/Exudyn "
              f"{ratio:.2f} (target <= 1.0: {'met' if ratio <= 1.0 and same else 'NOT met'})")
        out["ratio"] = ratio
    if quick:
        return out
    # explicit: Exudyn RK44 over 0.5 s at 0.8 x its stability limit; beltid RK4 at 0.8 x its own
    e = exm.drive_free_response(F, solver="RK44", components=comps, path_coordinates=mesh)
    if not e["success"]:
        print(f"      Exudyn RK44 FAILED: {e['message']}")
        return out
    line = (f"      free response, explicit RK4, 0.5 s: Exudyn RK44 h = {e['h']:.3e} s: "
            f"{_fmt(e['span_hz'])} Hz, {e['n_steps']} steps in {e['wall_time_s']:.2f} s "
            f"({e['wall_time_s'] / e['n_steps'] * 1e6:.0f} us/step)")
    mine = [row for row in ok_rows if row["name"] == "rk4"]
    if mine:
        b = mine[0]
        per_step = b["wall"] / b["res"].n_steps
        per_s_b = b["wall"] / b["t_end"]
        per_s_e = e["wall_time_s"] / T_END
        line += (f" | beltid rk4 h = {b['res'].dt:.3e} s: {per_step * 1e6:.0f} us/step, "
                 f"{per_s_b:.0f} s per simulated second"
                 + (f", {_fmt(b['centre'])} Hz" if "centre" in b else f" (window {b['t_end']} s)")
                 + f" | ratio beltid/Exudyn: per step {per_step / (e['wall_time_s'] / e['n_steps']):.2f}, "
                 f"per simulated second {per_s_b / per_s_e:.1f}")
    print(line)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description="Measured figures of beltid's simulator (and Exudyn's).")
    ap.add_argument("--quick", action="store_true", help="198 N only; no RK4 runs (minutes -> seconds)")
    ap.add_argument("--tensions", type=float, nargs="*", default=None)
    ap.add_argument("--no-exudyn", action="store_true", help="skip the Exudyn comparison")
    ap.add_argument("--full-explicit", action="store_true",
                    help="run LSODA over the full 0.5 s too (~10 min on this model)")
    args = ap.parse_args(argv)
    tensions = tuple(args.tensions) if args.tensions else ((198.0,) if args.quick else exm.TENSIONS)
    have_exu = exm.exudyn_available() and not args.no_exudyn
    print(f"beltid simulator benchmark; tensions {tensions} N; drive: 32 graded elements, rig data "
          f"(rho = {ancf.RIG['rho']} kg/m, EA = {ancf.RIG['EA']:.0f} N, EI = {ancf.RIG['EI']:.4g} N m^2,"
          f" R = {ancf.RIG['pulley_radius']} m, C = {ancf.RIG['center_distance']} m)")

    t0 = time.perf_counter()
    warm = time_drive(tensions[0])
    integrate.generalized_alpha(warm, warm.q0, np.zeros(warm.n_dof), 2e-4, 1e-4)
    from beltid.ancf import kernels
    print(f"compiled kernels (numba {'on' if kernels.AVAILABLE else 'OFF: numpy reference path'}): "
          f"loaded and one drive solved in {time.perf_counter() - t0:.2f} s before the timings "
          "(a one-time cost per process; the first run after installing also compiles them)")

    print("\n(a) static equilibrium and first 10 modes of the drive")
    static = {}
    for F in tensions:
        r = statics_and_modes(F)
        print_statics_and_modes(F, r)
        static[F] = r

    print(f"\n(b) {T_END} s free response of the drive released from a static transverse pluck of "
          f"the upper span ({exm.PLUCK_AMPLITUDE * 1e6:.0f} um at {exm.PLUCK_FRACTION} L_sp); "
          "frequencies fitted to the displacement at 0.2 L_sp: pair centres f1 f2 f3 (Hz), the "
          "fitted pairs in brackets")
    free = {}
    for i, F in enumerate(tensions):
        comps = span_components(static[F])
        print(f"  F = {F:5.0f} N (linearised pairs: "
              + "; ".join("[" + ", ".join(f"{f:.3f}" for f in c) + "]" for c in comps) + ")")
        rows = free_responses(F, comps, quick=args.quick or i > 0, full_explicit=args.full_explicit)
        print_free_responses(rows)
        free[F] = rows

    print("\n(c) linearised FRF, 500 lines 0.5-250 Hz (force at 0.05 m from the left end of the span,"
          " response at 0.75 L_sp; Rayleigh alpha = 3 1/s, beta = 3e-5 s)")
    for F in tensions:
        r = frf_benchmark(F)
        print(f"  F = {F:5.0f} N: build {r['build_s']:.3f} s, linearise {r['lin_s']*1e3:.1f} ms, "
              f"FRF ({r['n']} lines) {r['frf_s']*1e3:.1f} ms; peaks at "
              + ", ".join(f"{p:.1f}" for p in r["peaks"]) + " Hz")

    print("\n(d) side by side with Exudyn (same drive, same process)")
    if not have_exu:
        print("  NOTE: skipped -- " + ("--no-exudyn given" if args.no_exudyn else
              "exudyn is not installed (`pip install exudyn`, the 'bench' extra)"))
        return 0
    import exudyn
    print(f"  Exudyn {exudyn.__version__}: ObjectANCFCable2D + ObjectContactFrictionCircleCable2D, "
          "stick friction in the linearisation (beltid: penalty-stick)")
    for i, F in enumerate(tensions):
        b = static[F]
        exudyn_side(F, b["upper_hz"], b["build_s"] + b["modes_s"], free[F], quick=args.quick or i > 0,
                    mesh=exudyn_mesh(b["system"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
