"""``beltid simulate``: run the planar ANCF belt models (static, modes, free, frf).

The physics and the packaging of results live in :mod:`beltid.models.simulate`, the text
renderings (table, JSON, CSV, --records) in :mod:`beltid.report.simulate_text`; this module only
parses options, calls them and hands the result to :func:`beltid.cli.options.finish` (plot,
store, print).
"""

from __future__ import annotations

import sys

import click

from beltid import defaults

from beltid.cli.options import check_plot_path, common_options, finish, guarded, lazy_plotter
from beltid.errors import InputError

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


def _finish(result, fmt, store_path, plot_path, cfg, started):
    """Plot, store (both by :func:`finish`), then print the rendering (after the store, so that
    the table shows the run_id)."""
    plot_simulate = lazy_plotter("beltid.report.plot_simulate", "plot_simulate")
    from beltid.report.simulate_text import render_simulate

    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_simulate,
           argv=["beltid"] + sys.argv[1:], config_text=cfg.text, started_utc=started,
           stdout_data="")
    click.echo(render_simulate(result, fmt), nl=False)


def _check_records_path(records_path, solution, options):
    """--records: a CSV file to write, only for the virtual rig's time records."""
    if records_path is None:
        return
    from pathlib import Path

    if solution == "frf" and options.get("method") != "time":
        raise InputError("--records needs --method time (the linear FRF has no time records)",
                         column="--records")
    if records_path == "-":
        raise InputError("--records needs a file name: standard output carries the command's own "
                         "table", column="--records")
    folder = Path(records_path).parent
    if str(folder) and not folder.is_dir():
        raise InputError("folder of the records file does not exist", path=records_path,
                         column="--records")


def _run(solution, *, model, tension_N, elements, length_m, mass_kg, config_path, overrides, effects,
         fmt, store_path, plot_path, records_path=None, **options):
    from beltid import api
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    _check_records_path(records_path, solution, options)
    cfg = api.load_config(config_path, overrides)
    result = api.simulate(solution, model=model, config=cfg, tension_N=tension_N,
                          elements=elements, effects=effects, length_m=length_m, mass_kg=mass_kg,
                          **options)
    _finish(result, fmt, store_path, plot_path, cfg, started)
    if records_path is not None:   # after a successful run only (finish exits on a failed one)
        from beltid.report.simulate_text import records_csv

        with open(records_path, "w", encoding="utf-8") as fh:
            fh.write(records_csv(result))
        click.echo(f"beltid: wrote records {records_path}", err=True)


def records_option(f):
    return click.option(
        "--records", "records_path", type=click.Path(dir_okay=False), default=None,
        metavar="FILE.csv",
        help="Also write the virtual rig's time records in the input format: free: "
             "time_s,disp_<sensor>_m... (for `beltid frequencies`); frf --method time: "
             "time_s,force_N,disp_<sensor>_m... (for `beltid frf`).")(f)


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
@click.option("--amplitude-m", "amplitude_m", type=float, default=defaults.DEFAULT_AMPLITUDE_M, show_default=True,
              help="Pluck amplitude in m (belt-weight: pull of the weight along the belt). Small, "
                   "so that the span's stretching (~EA (pi a/L)^2/(16 F) on f1) stays negligible.")
@click.option("--pluck-at", "pluck_at_m", type=float, default=None,
              help="Pluck point in m from the left tangent point (default L_sp/5).")
@click.option("--step-check", "step_check", is_flag=True,
              help="Integrate again with half the step and report each frequency's time-step "
                   "error (Richardson: (f(h) - f(h/2)) 2^p/(2^p - 1), p = 2 generalized-alpha, "
                   "4 rk4); warns above 0.1 %. Doubles+ the run time.")
@records_option
@time_options
@model_options
@common_options
@guarded
def free(n_modes, amplitude_m, pluck_at_m, step_check, records_path, integrator, dt, t_end, model,
         tension_N, elements, length_m, mass_kg, config_path, overrides, effects, fmt, store_path,
         plot_path):
    """Free response after a triangular transverse pluck of the upper span: integrate, extract the
    natural frequencies at the sensors (rig.span_sensor_positions_m) and compare them with the
    linearised model (the mode of each span order that the upper span dominates). --format csv
    writes the frequencies table (tension_N,mode,frequency_Hz,sensor,uncertainty_Hz) that fit-ei
    reads; belt-weight: the modal table for fit-longitudinal."""
    _run("free", **locals())


@command.command("frf")
@click.option("--force-at", "force_at_m", type=float, default=None,
              help="Force point in m from the left tangent point (default "
                   "rig.excitation_position_m, also where a default added mass sits; a point "
                   "near a tangent point, where the span barely moves, is warned about).")
@click.option("--fmin", type=float, default=defaults.DEFAULT_FMIN_HZ, show_default=True, help="Lowest line (Hz).")
@click.option("--fmax", type=float, default=defaults.DEFAULT_FMAX_HZ, show_default=True, help="Highest line (Hz).")
@click.option("--lines", type=int, default=None,
              help=f"Frequency lines (default: linear {defaults.DEFAULT_LINES_LINEAR}, ~0.1 Hz "
                   "over 5-300 Hz, fine enough for circle-fit; time "
                   f"{defaults.DEFAULT_LINES}, which sets the line spacing (fmax-fmin)/(lines-1)).")
@click.option("--method", type=click.Choice(["linear", "time"]), default="linear", show_default=True,
              help="linear: linearised model (exact, fast); time: random force, time "
                   "integration, H1 = S_fx/S_ff (Welch, Hann, 50 % overlap).")
@click.option("--force-rms-N", "force_rms_N", type=float, default=defaults.DEFAULT_FORCE_RMS_N, show_default=True,
              help="time method: RMS of the random force (N), band-limited to 1.25 fmax.")
@click.option("--seed", type=int, default=0, show_default=True, help="time method: random seed.")
@click.option("--frf-solver", type=click.Choice(["auto", "reduced", "modal", "direct"]),
              default="auto", show_default=True,
              help="How the linearised FRF is solved: modal = complete complex-mode expansion "
                   "(exact, one eigendecomposition of the 2n state matrix); reduced = rational "
                   "Krylov sweep in a small basis of exact responses, its error measured by exact "
                   "solves (falls back to modal where it would not pay); direct = a dense solve a "
                   "line (the check); auto = reduced from "
                   f"{defaults.FRF_REDUCED_MIN_DOF} degrees of freedom, else modal.")
@records_option
@time_options
@model_options
@common_options
@guarded
def frf(force_at_m, fmin, fmax, lines, method, force_rms_N, seed, frf_solver, records_path,
        integrator, dt, t_end, model, tension_N, elements, length_m, mass_kg, config_path,
        overrides, effects, fmt, store_path, plot_path):
    """Receptance FRFs (m/N) from a transverse force on the upper span to the transverse
    displacement at the sensors (rig.sensor_positions_m, from the right end); belt-weight: axial,
    at the weight. --format csv writes the frf table (frequency_Hz,re,im,tension_N,sensor)."""
    _run("frf", **locals())
