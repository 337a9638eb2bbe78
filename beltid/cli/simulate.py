"""``beltid simulate``: run the planar ANCF belt models (static, modes, free, frf).

The physics and the packaging of results live in :mod:`beltid.models.simulate`; this module only
parses options, renders text and hands the result to :func:`beltid.cli.options.finish` (plot,
store, print).
"""

from __future__ import annotations

import csv
import io
import json
import math
import sys

import click

from beltid.report.writers import fmt_number
from beltid.cli.options import check_plot_path, common_options, finish, guarded

_MODELS = ("drive", "span", "belt-weight")
_INTEGRATORS = ("generalized-alpha", "rk4", "lsoda")


def model_options(f):
    """--model, --tension-N, --elements, --length-m, --mass-kg."""
    f = click.option("--mass-kg", "mass_kg", type=float, default=None,
                     help="belt-weight only: the weight in kg (default 66.4).")(f)
    f = click.option("--length-m", "length_m", type=float, default=None,
                     help="belt-weight only: free specimen length in m (default 0.3).")(f)
    f = click.option("--elements", type=int, default=None,
                     help="Belt elements (default: simulator.elements of the config).")(f)
    f = click.option("--tension-N", "tension_N", type=float, default=None,
                     help="Span force in N (default 198; not for belt-weight).")(f)
    f = click.option("--model", type=click.Choice(_MODELS), default="drive", show_default=True,
                     help="drive: two-pulley ANCF drive with contact ([simulator] options); "
                          "span: pinned-pinned ANCF span (equation (11) convention); "
                          "belt-weight: clamped specimen with a weight.")(f)
    return f


def time_options(f):
    """--integrator, --dt, --t-end."""
    f = click.option("--t-end", "t_end", type=float, default=None,
                     help="Simulated time in s (free: max(0.5, 20/f1); frf --method time: "
                          "8 Welch averages of 1/line spacing with 50 % overlap).")(f)
    f = click.option("--dt", type=float, default=None,
                     help="Time step in s (generalized-alpha default: 60 steps per period of the "
                          "highest frequency of interest, at most 2e-4; rk4 default: 0.9 of its "
                          "stability limit, often ~1e-6 s because of the Kelvin-Voigt damping; "
                          "lsoda: the output interval, its steps are adaptive).")(f)
    f = click.option("--integrator", type=click.Choice(_INTEGRATORS), default="generalized-alpha",
                     show_default=True,
                     help="generalized-alpha: implicit, second order, for stiff penalty contact "
                          "(rho_inf: simulator.rho_inf); rk4: explicit 4th order; lsoda: "
                          "scipy's variable-order Adams/BDF (slow on these stiff models).")(f)
    return f


def _fmt(x, digits=6):
    return fmt_number(x, digits)


def _header(result) -> str:
    e = result.extra
    s = f"simulate {e['solution']}: model '{result.model}'"
    if result.effects:
        s += " + effects " + ", ".join(result.effects)
    s += f" ({e['n_elements']} elements, {e['n_dof']} DOFs)"
    if e.get("tension_N") is not None:
        s += f", span force {_fmt(e['tension_N'])} N"
    return s


def _rows(header, rows, indent="  ") -> list[str]:
    widths = [max(len(h), *(len(r[j]) for r in rows)) if rows else len(h) for j, h in enumerate(header)]
    out = [indent + "  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out += [indent + "  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return out


def _footer(result) -> list[str]:
    tm = result.extra.get("timings_s", {})
    out = ["wall time: " + ", ".join(f"{k.replace('_', ' ')} {v:.3g} s" for k, v in tm.items())]
    if result.run_id:
        out.append(f"stored as run {result.run_id}")
    return out


# ---- renderings --------------------------------------------------------------------------------

def _static_items(result):
    st = result.extra["static"]
    items = [("tension_upper_N", st.get("tension_upper_N"), "N", "upper span tension"
              if result.model != "belt-weight" else "specimen axial force (mid-length)"),
             ("tension_lower_N", st.get("tension_lower_N"), "N", "lower span tension"),
             ("center_distance_m", st.get("center_distance_m"), "m", "centre distance"),
             ("residual_norm_N", st.get("residual_norm_N"), "N", "residual norm (max |f|)"),
             ("iterations", st.get("iterations"), "1", "Newton iterations (last solve)"),
             ("wall_time_s", result.extra["timings_s"]["build_and_static"], "s",
              "wall time (assembly + static solve)")]
    for key, unit, label in (("belt_length_m", "m", "belt length (unstretched)"),
                             ("max_penetration_m", "m", "largest contact penetration"),
                             ("contact_points_active", "1", "contact points in contact"),
                             ("regularisation_force_N", "N", "static regularisation force"),
                             ("weight_static_displacement_m", "m", "weight static displacement")):
        if key in st:
            items.append((key, st[key], unit, label))
    return items


def render_static(result, fmt) -> str:
    items = _static_items(result)
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["quantity", "value", "unit"])
        for k, v, u, _ in items:
            w.writerow([k, "" if v is None else repr(v), u])
        return buf.getvalue()
    width = max(len(lab) for *_, lab in items)
    out = [_header(result)]
    for k, v, u, lab in items:
        if v is None:
            continue
        out.append(f"  {lab:<{width}}  {_fmt(v, 7)} {u if u != '1' else ''}".rstrip())
    return "\n".join(out + _footer(result)) + "\n"


def render_modes(result, fmt) -> str:
    from beltid.models.simulate import modes_json

    if fmt == "json":
        return json.dumps(modes_json(result), indent=2) + "\n"
    modes = result.extra["modes"]
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["index", "frequency_Hz", "damping_ratio", "kind"])
        for m in modes:
            w.writerow([m["index"], repr(m["frequency_Hz"]), repr(m["damping_ratio"]), m["kind"]])
        return buf.getvalue()
    damped = result.extra["damped"]
    kinds = result.extra["shares"]["kinds"]
    shares = result.extra["shares"]["values"]
    out = [_header(result),
           f"  span tension {_fmt(result.extra['span_tension_N'])} N (realised); "
           + ("complex modes (M, C, K): undamped natural frequency |lambda|/2pi, "
              "damping ratio -Re(lambda)/|lambda|" if damped else
              "undamped modes (damping ratio: modal estimate phi^T C phi / (2 omega))")]
    hdr = ["index", "frequency_Hz"] + (["damped_Hz"] if damped else []) + \
        ["damping_ratio", "kind", "share_%"]
    rows = []
    for m, sh in zip(modes, shares):
        r = [str(m["index"]), _fmt(m["frequency_Hz"], 7)]
        if damped:
            r.append(_fmt(m.get("damped_frequency_Hz"), 7))
        r += [_fmt(m["damping_ratio"], 3), m["kind"], f"{100 * sh[kinds.index(m['kind'])]:.0f}"]
        rows.append(r)
    out += _rows(hdr, rows)
    return "\n".join(out + _footer(result)) + "\n"


def render_free(result, fmt) -> str:
    from beltid.report.writers import to_json

    tab = result.tables["frequencies"]
    damp = result.tables["damping"]
    unc = result.extra.get("frequency_uncertainty_Hz", [float("nan")] * len(tab.measured))
    if fmt == "json":
        return to_json(result) + "\n"
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        if result.model == "belt-weight":  # docs/data.md §1 modal table (fit-longitudinal reads it)
            st = result.extra["settings"]
            w.writerow(["length_m", "mass_kg", "frequency_Hz", "damping_ratio"])
            for i in range(len(tab.measured)):
                if math.isfinite(tab.measured[i]):
                    w.writerow([repr(st["length_m"]), repr(st["mass_kg"]), repr(float(tab.measured[i])),
                                repr(float(damp.measured[i]))])
        else:  # docs/data.md §2 frequencies table (fit-ei reads it)
            w.writerow(["tension_N", "mode", "frequency_Hz", "sensor", "uncertainty_Hz"])
            for i in range(len(tab.measured)):
                if math.isfinite(tab.measured[i]):
                    w.writerow([f"{result.extra['tension_N']:g}", int(tab.keys["mode"][i]),
                                repr(float(tab.measured[i])), str(tab.keys["sensor"][i]),
                                repr(float(unc[i]))])
        return buf.getvalue()
    e = result.extra
    rel, ig = e["release"], e["integration"]
    if rel["pluck_at_m"] is not None:
        what = (f"upper span plucked {1e3 * rel['amplitude_m']:.4g} mm at {rel['pluck_at_m']:.4g} m "
                "from the left tangent point and released")
    else:
        what = f"weight pulled {1e3 * rel['amplitude_m']:.4g} mm along the belt and released"
    out = [_header(result), f"  {what}",
           f"  {ig['integrator']}: dt {_fmt(ig['dt_s'], 4)} s, {ig['n_steps']} steps, "
           f"{ig['n_force_evals']} force evaluations, {_fmt(ig['wall_time_s'], 3)} s",
           f"  linearised reference: {e['linearised']['reference']}"
           + (f"; pair rule '{e['settings'].get('mode_pairs')}' gives "
              + ", ".join(_fmt(v, 6) for v in e["linearised"]["upper_span_Hz_by_config_rule"]) + " Hz"
              if result.model != "belt-weight" else "")]
    chk = e.get("step_check")
    if chk:
        out.append(f"  step check: dt {_fmt(chk['dt_s'], 4)} s and {_fmt(chk['dt_half_s'], 4)} s, "
                   f"step error = (f(h) - f(h/2)) 2^{chk['order']}/(2^{chk['order']} - 1) "
                   f"({_fmt(chk['wall_time_s'], 3)} s)")
    rows = []
    for i in range(len(tab.measured)):
        f, fl = tab.measured[i], tab.model[i]
        rows.append([str(tab.keys["mode"][i]), str(tab.keys["sensor"][i]), _fmt(f, 7), _fmt(fl, 7),
                     _fmt(f - fl, 3), _fmt(100 * (f / fl - 1), 3), _fmt(damp.measured[i], 3),
                     _fmt(damp.model[i], 3)] + ([_fmt(chk["step_error_Hz"][i], 3)] if chk else []))
    out += _rows(["mode", "sensor", "free_Hz", "linearised_Hz", "difference_Hz", "difference_%",
                  "xi_free", "xi_linearised"] + (["step_error_Hz"] if chk else []), rows)
    return "\n".join(out + _footer(result)) + "\n"


def render_frf(result, fmt) -> str:
    import numpy as np

    from beltid.models.simulate import frf_records
    from beltid.report.writers import to_json

    recs = frf_records(result)
    if fmt == "json":
        return to_json(result) + "\n"
    if fmt == "csv":  # docs/data.md §3 frf table (receptance, m/N)
        lines = ["frequency_Hz,re,im,tension_N,sensor"]
        for f, H, t, s in recs:
            ts = "" if t is None else f"{t:g}"
            lines += [f"{fi!r},{h.real!r},{h.imag!r},{ts},{s}" for fi, h in
                      zip(f.tolist(), H.tolist())]
        return "\n".join(lines) + "\n"
    e = result.extra
    ex = e["excitation"]
    at = (f"force at {_fmt(ex['force_at_m'], 5)} m from the left tangent point"
          if ex.get("force_at_m") is not None else "force on the weight")
    out = [_header(result), f"  {result.message}", f"  {at}, {ex['direction']}; receptance (m/N)"]
    rows = []
    checks = {c["sensor"]: c for c in e.get("h1_vs_linearised", [])}
    for f, H, t, s in recs:
        mag = np.abs(H)
        i = int(np.argmax(mag))
        r = [s, str(len(f)), _fmt(f[0], 5), _fmt(f[-1], 5), _fmt(f[i], 6), _fmt(mag[i], 4)]
        if checks:
            c = checks.get(s, {})
            r += [str(c.get("lines_coherence_ge_0.9", "-")), _fmt(c.get("rms_dB"), 3)]
        rows.append(r)
    hdr = ["sensor", "lines", "f_min_Hz", "f_max_Hz", "peak_Hz", "|H|max_m/N"]
    if checks:
        hdr += ["lines_coh>=0.9", "H1-vs-linearised_rms_dB"]
    out += _rows(hdr, rows)
    return "\n".join(out + _footer(result)) + "\n"


_RENDER = {"static": render_static, "modes": render_modes, "free": render_free, "frf": render_frf}


def _finish(result, fmt, store_path, plot_path, cfg, started):
    """Plot, store (both by :func:`finish`), then print the rendering (after the store, so that
    the table shows the run_id)."""
    from beltid.report.plot_simulate import plot_simulate

    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_simulate,
           argv=["beltid"] + sys.argv[1:], config_text=cfg.text, started_utc=started,
           stdout_data="")
    click.echo(_RENDER[result.extra["solution"]](result, fmt), nl=False)


def _run(solution, *, model, tension_N, elements, length_m, mass_kg, config_path, overrides, effects,
         fmt, store_path, plot_path, **options):
    from beltid.io import load_config
    from beltid.models.simulate import simulate
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    cfg = load_config(config_path, overrides)
    result = simulate(solution, cfg, model, tension_N=tension_N, elements=elements, effects=effects,
                      length_m=length_m, mass_kg=mass_kg, **options)
    _finish(result, fmt, store_path, plot_path, cfg, started)


# ---- commands ----------------------------------------------------------------------------------

@click.group("simulate")
def command():
    """Simulate the planar ANCF belt models (docs/model.md §1-§3) with the config's belt, rig and
    [simulator] values (per-rib EA, cA, EI converted to the whole belt).

    \b
    static  static equilibrium: realised span tensions, centre distance, residual
    modes   first N modes (undamped or --damped), classified by kind
    free    release of a plucked upper span, integrated; free-response vs linearised frequencies
    frf     receptance FRFs, linearised or (--method time) H1 from a random-force response

    Positions along the span (--force-at, --pluck-at) are measured from the left pulley's tangent
    point, sensor positions (rig.sensor_positions_m, rig.span_sensor_positions_m) from the right
    end. Exit status 2 for bad input, 3 when the static solve or an integration fails (nothing is
    stored then).
    """


@command.command("static")
@model_options
@common_options
@guarded
def static(model, tension_N, elements, length_m, mass_kg, config_path, overrides, effects, fmt,
           store_path, plot_path):
    """Static equilibrium: upper/lower span tension (N), centre distance (m), residual, iterations."""
    _run("static", **locals())


@command.command("modes")
@click.option("--modes", "n_modes", type=int, default=10, show_default=True,
              help="Number of modes (lowest first).")
@click.option("--damped", is_flag=True,
              help="Complex modes of the damped model (else undamped modes with the modal "
                   "damping estimate).")
@model_options
@common_options
@guarded
def modes(n_modes, damped, model, tension_N, elements, length_m, mass_kg, config_path, overrides,
          effects, fmt, store_path, plot_path):
    """First N modes: frequency (Hz), damping ratio, kind (upper-span-transverse,
    lower-span-transverse, longitudinal, pulley, other). --format json prints
    {"span_tension_N": ..., "modes": [{"index", "frequency_Hz", "damping_ratio", "kind"}]}."""
    _run("modes", **locals())


@command.command("free")
@click.option("--modes", "n_modes", type=int, default=None,
              help="Upper-span modes to compare (default 3; belt-weight: 1 longitudinal).")
@click.option("--amplitude-m", "amplitude_m", type=float, default=1e-4, show_default=True,
              help="Pluck amplitude in m (belt-weight: pull of the weight along the belt). Small, "
                   "so that the span's stretching (~EA (pi a/L)^2/(16 F) on f1) stays negligible.")
@click.option("--pluck-at", "pluck_at_m", type=float, default=None,
              help="Pluck point in m from the left tangent point (default L_sp/5).")
@click.option("--step-check", "step_check", is_flag=True,
              help="Integrate again with half the step and report each frequency's time-step "
                   "error (Richardson: (f(h) - f(h/2)) 2^p/(2^p - 1), p = 2 generalized-alpha, "
                   "4 rk4); warns above 0.1 %. Doubles+ the run time.")
@time_options
@model_options
@common_options
@guarded
def free(n_modes, amplitude_m, pluck_at_m, step_check, integrator, dt, t_end, model, tension_N,
         elements, length_m, mass_kg, config_path, overrides, effects, fmt, store_path, plot_path):
    """Free response after a triangular transverse pluck of the upper span: integrate, extract the
    natural frequencies at the sensors (rig.span_sensor_positions_m) and compare them with the
    linearised model (the mode of each span order that the upper span dominates). --format csv
    writes the frequencies table (tension_N,mode,frequency_Hz,sensor,uncertainty_Hz) that fit-ei
    reads; belt-weight: the modal table for fit-longitudinal."""
    _run("free", **locals())


@command.command("frf")
@click.option("--force-at", "force_at_m", type=float, default=None,
              help="Force point in m from the left tangent point (default "
                   "rig.excitation_position_m; at a tangent point, where a pinned span does not "
                   "move, L_sp/20 is used instead with a warning).")
@click.option("--fmin", type=float, default=5.0, show_default=True, help="Lowest line (Hz).")
@click.option("--fmax", type=float, default=300.0, show_default=True, help="Highest line (Hz).")
@click.option("--lines", type=int, default=500, show_default=True,
              help="Frequency lines (time method: sets the line spacing (fmax-fmin)/(lines-1)).")
@click.option("--method", type=click.Choice(["linear", "time"]), default="linear", show_default=True,
              help="linear: linearised model (exact, fast); time: random force, time "
                   "integration, H1 = S_fx/S_ff (Welch, Hann, 50 % overlap).")
@click.option("--force-rms-N", "force_rms_N", type=float, default=0.1, show_default=True,
              help="time method: RMS of the random force (N), band-limited to 1.25 fmax.")
@click.option("--seed", type=int, default=0, show_default=True, help="time method: random seed.")
@time_options
@model_options
@common_options
@guarded
def frf(force_at_m, fmin, fmax, lines, method, force_rms_N, seed, integrator, dt, t_end, model,
        tension_N, elements, length_m, mass_kg, config_path, overrides, effects, fmt, store_path,
        plot_path):
    """Receptance FRFs (m/N) from a transverse force on the upper span to the transverse
    displacement at the sensors (rig.sensor_positions_m, from the right end); belt-weight: axial,
    at the weight. --format csv writes the frf table (frequency_Hz,re,im,tension_N,sensor)."""
    _run("frf", **locals())
