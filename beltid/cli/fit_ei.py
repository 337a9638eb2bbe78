"""``beltid fit-ei``: bending stiffness EI from span natural frequencies."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import check_plot_path, common_options, finish, guarded
from beltid.errors import InputError


@click.command("fit-ei")
@click.argument("freqs", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--model", type=click.Choice(["string", "span", "drive"]), default="span",
              show_default=True, help="string; span (equation (11)); drive (two-pulley ANCF model).")
@click.option("--method", type=click.Choice(["linear", "time"]), default="linear", show_default=True,
              help="drive only: linearised modes, or free response after a transverse release.")
@click.option("--elements", type=int, default=None, help="drive only: belt elements (default: config).")
@click.option("--jobs", type=int, default=1, show_default=True,
              help="drive only: tensions solved in parallel processes.")
@click.option("--diagnose", is_flag=True,
              help="Refit with each candidate effect added and rank them (docs/model.md §5).")
@common_options
@guarded
def command(freqs, model, method, elements, jobs, diagnose, config_path, overrides, effects, fmt,
            store_path, plot_path):
    """Fit EI (N m^2/rib) to a frequencies table (tension_N,mode,frequency_Hz[,sensor][,uncertainty_Hz]).

    FREQS may be '-' (standard input), e.g. the CSV of `beltid frequencies` or `beltid circle-fit`.
    """
    from beltid.effects import resolve_effects
    from beltid.identify.diagnose import candidates_for, rank_effects
    from beltid.identify.span_ei import fit_ei, fit_ei_time_route
    from beltid.io import load_config, read_frequencies
    from beltid.report.plot_ei import plot_ei
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    cfg = load_config(config_path, overrides)
    eff = resolve_effects(model, effects, cfg.get("effects"))
    table = read_frequencies(freqs)
    if method == "time" and model != "drive":
        raise InputError("--method time applies to --model drive only", column="--method")
    solver = time_solver = None
    if model == "drive":
        from beltid.models.drive import DriveFrequencySolver

        solver = DriveFrequencySolver(cfg, elements=elements, jobs=jobs)
        if method == "time":
            from beltid.models.drive_time import FreeResponseSolver

            time_solver = FreeResponseSolver(cfg, elements=elements, jobs=jobs)

    def run_fit(e):
        if time_solver is not None:
            return fit_ei_time_route(table, cfg, e, solver, time_solver)
        return fit_ei(table, model, cfg, e, drive_solver=solver)

    try:
        result = run_fit(eff)
        if diagnose:
            cands = candidates_for(model, exclude=("hysteretic-damping",))
            result.extra["diagnosis"] = rank_effects(
                run_fit, result, eff, cands,
                len(table))
            for note in result.extra["residual_structure"]["notes"]:
                click.echo("beltid: " + note, err=True)
            click.echo("beltid: " + result.extra["diagnosis"]["verdict"], err=True)
    finally:
        for sv in (solver, time_solver):
            if sv is not None:
                sv.close()
    result.config_text = cfg.text
    if model == "drive":
        result.extra["method"] = method
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_ei,
           argv=["beltid"] + sys.argv[1:], config_text=cfg.text, started_utc=started)
