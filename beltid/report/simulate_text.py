"""Text renderings of ``beltid simulate`` results (:mod:`beltid.models.solutions`,
:mod:`beltid.models.free`): a human table, the JSON object and the CSV tables that the measurement
commands read (docs/data.md §1-§3). :func:`render_simulate` is what the command prints.
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from beltid.report.writers import fmt_number, to_json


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


def static_json(result) -> dict:
    """The ``static --format json`` object: the static quantities (name -> value, None where a
    quantity does not apply or is not finite), their units, and the model/settings/warnings."""
    items = _static_items(result)

    def num(v):
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        return None if v is None or not math.isfinite(v) else float(v)

    return {"command": "simulate", "solution": "static",
            "model": {"name": result.model, "effects": list(result.effects)},
            "tension_N": result.extra.get("tension_N"),
            "n_elements": result.extra["n_elements"], "n_dof": result.extra["n_dof"],
            "static": {k: num(v) for k, v, _, _ in items},
            "units": {k: u for k, _, u, _ in items},
            "message": result.message, "warnings": list(result.warnings),
            **({"run_id": result.run_id} if result.run_id else {})}


def render_static(result, fmt) -> str:
    items = _static_items(result)
    if fmt == "json":
        return json.dumps(static_json(result), indent=2, allow_nan=False) + "\n"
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
    corr = e.get("period_error_correction_Hz")
    if corr is not None and any(c for c in corr if c is not None and math.isfinite(c)):
        out.append("  free_Hz: free-response frequency corrected for the integrator's period error "
                   "(period_corr_Hz, from the step's dispersion of an undamped oscillator)")
    else:
        corr = None
    rows = []
    for i in range(len(tab.measured)):
        f, fl = tab.measured[i], tab.model[i]
        rows.append([str(tab.keys["mode"][i]), str(tab.keys["sensor"][i]), _fmt(f, 7), _fmt(fl, 7),
                     _fmt(f - fl, 3), _fmt(100 * (f / fl - 1), 3), _fmt(damp.measured[i], 3),
                     _fmt(damp.model[i], 3)]
                    + ([_fmt(corr[i], 3)] if corr is not None else [])
                    + ([_fmt(chk["step_error_Hz"][i], 3)] if chk else []))
    out += _rows(["mode", "sensor", "free_Hz", "linearised_Hz", "difference_Hz", "difference_%",
                  "xi_free", "xi_linearised"] + (["period_corr_Hz"] if corr is not None else [])
                 + (["step_error_Hz"] if chk else []), rows)
    return "\n".join(out + _footer(result)) + "\n"


def render_frf(result, fmt) -> str:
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




def records_csv(result) -> str:
    """The virtual rig's records of a ``free`` or time-method ``frf`` result in the input format of
    ``beltid frequencies`` / ``beltid frf`` (docs/data.md): ``time_s,disp_<sensor>_m...`` (pluck
    release) or ``time_s,force_N,disp_<sensor>_m...`` (shaker test), after '#' comment lines
    that say where they come from. Raises KeyError if the result has no records."""
    name = "free_response" if "free_response" in result.series else "force_response"
    ser = result.series[name]
    cols = ["time_s"] + (["force_N"] if "force_N" in ser else []) + \
        [c for c in ser if c.startswith("disp_")]
    e = result.extra
    what = ("pluck release (free response)" if name == "free_response"
            else f"shaker test, random force {e.get('force_rms_N', float('nan')):g} N rms, seed "
                 f"{e.get('seed')}")
    head = [f"# beltid simulate {e['solution']}: virtual rig {what}; model '{result.model}', "
            f"{e['n_elements']} elements"
            + (f", span force {e['tension_N']:g} N" if e.get("tension_N") is not None else ""),
            "# displacements in m about the static equilibrium (transverse on the span, "
            "positive upwards), force in N"]
    arrs = [np.asarray(ser[c], float) for c in cols]
    if result.model == "belt-weight":
        # the decay time series of docs/data.md §1, which fit-longitudinal reads as it is (issue
        # 23): the weight's motion is its displacement_m column, length and mass in a comment
        rig = e.get("settings", {}) or {}
        head[1] = ("# displacement of the weight in m about its static equilibrium (vertical); "
                   + ", ".join(f"{k} = {rig[k]:g}" for k in ("length_m", "mass_kg") if k in rig)
                   + " (fit-longitudinal --length-m, --mass-kg)")
        cols = ["time_s", "displacement_m"]
        arrs = [arrs[0], arrs[1]]
    buf = io.StringIO()
    buf.write("\n".join(head) + "\n" + ",".join(cols) + "\n")
    fmts = ["%.10g"] + ["%.8g"] * (len(cols) - 1)
    np.savetxt(buf, np.column_stack(arrs), fmt=fmts, delimiter=",")
    return buf.getvalue()


def render_simulate(result, fmt: str) -> str:
    """The text of a simulate result in ``fmt`` (table, json or csv)."""
    return _RENDER[result.extra["solution"]](result, fmt)


# ---- serialisation of simulate results (moved here from models/solutions.py: the writers'
# business, not the models') ----

def modes_json(result) -> dict:
    """The ``modes --format json`` object: span tension and the mode list (nothing else)."""
    def num(x):  # strict JSON: a non-finite value (e.g. the damping of a zero-frequency mode) is null
        return None if x is None or not math.isfinite(x) else float(x)

    return {"span_tension_N": num(result.extra["span_tension_N"]),
            "modes": [{"index": int(m["index"]), "frequency_Hz": num(m["frequency_Hz"]),
                       "damping_ratio": num(m["damping_ratio"]), "kind": str(m["kind"])}
                      for m in result.extra["modes"]]}


def frf_records(result):
    """(frequency_Hz, H, tension_N, sensor) per FRF of an frf result, in sensor order."""
    out = []
    for fr in result.extra["frfs"]:
        ser = result.series[f"frf_{fr['sensor']}"]
        out.append((np.asarray(ser["frequency_Hz"]), np.asarray(ser["H"]), fr["tension_N"], fr["sensor"]))
    return out
