"""``beltid fit-frf``: EI, alpha, beta (and enabled effects) fitted directly to complex FRFs."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import check_plot_path, common_options, echo_diagnosis, finish, guarded


@click.command("fit-frf")
@click.argument("frfs", nargs=-1, required=True, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--model", type=click.Choice(["span", "drive"]), default="span", show_default=True,
              help="span: the tensioned FE span with Rayleigh damping (beta on the bending "
                   "stiffness); drive: the two-pulley ANCF drive linearised about its static "
                   "equilibrium (as simulate frf --model drive). Force at "
                   "rig.excitation_position_m, sensors at rig.sensor_positions_m.")
@click.option("--elements", type=int, default=None,
              help="Belt elements of the drive (default simulator.elements; each static "
                   "equilibrium costs ~0.3 s at 96), or FE elements of the span model (default "
                   "24; the fit's discretisation check says when more are needed).")
@click.option("--jobs", type=int, default=1, show_default=True,
              help="Drive: tensions prepared and evaluated in parallel processes. The span fit "
                   "runs in one process (more jobs change nothing).")
@click.option("--start-from", "start_from", metavar="STORE[:RUN]", multiple=True,
              help="Start EI from a stored fit-ei run and alpha, beta from a stored fit-rayleigh "
                   "run (RUN, or the latest successful ones of STORE) instead of the circle-fit "
                   "estimates; repeatable (e.g. one fit-ei and one fit-rayleigh run).")
@click.option("--band", "bands", multiple=True, metavar="LO:HI",
              help="Fit only the lines inside this band in Hz (repeatable: the union). Lines "
                   "used outside the force spectrum's band (the force_band column of beltid "
                   "frf) are warned about. Default: every line.")
@click.option("--min-coherence", type=click.FloatRange(0, 1), default=None,
              help="Leave out lines of lower coherence (FRFs with a coherence column; default "
                   "0.5; 0 keeps every line). The lines kept are weighted by "
                   "sqrt(gamma^2/(1 - gamma^2)).")
@click.option("--diagnose", is_flag=True,
              help="Refit with each candidate effect added and rank them on the FRF misfit.")
@common_options
@guarded
def command(frfs, model, elements, jobs, start_from, bands, min_coherence, diagnose, config_path,
            overrides, effects, fmt, store_path, plot_path):
    """Fit EI (N m^2/rib), alpha (1/s), beta (s) to receptance FRFs over all tensions and sensors.

    FRFS are FRF tables (frequency_Hz,re,im,tension_N,sensor[,coherence]) or UFF 58 files; '-'
    reads standard input. The residual is the complex logarithm of H (every resonance weighs
    alike), lines weighted by the coherence where given; start values from circle fits or from
    stored fit-ei / fit-rayleigh runs (--start-from).
    """
    from beltid import api
    from beltid.errors import InputError
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    if sum(1 for p in frfs if p == "-") > 1:
        raise InputError("standard input '-' can be read only once", column="FRFS")
    result = api.fit_frf(list(frfs), model=model, diagnose=diagnose, config=config_path,
                         set=overrides, effects=effects, elements=elements, jobs=jobs,
                         start_from=start_from, bands=bands, min_coherence=min_coherence)
    for p, src in (result.extra["start"].get("sources", {}) if start_from else {}).items():
        click.echo(f"beltid: start of {p} from {src}", err=True)
    if diagnose:
        echo_diagnosis(result, notes=False)
    for g in result.groups:
        click.echo(f"beltid: {g['name']}: RMS misfit {g['rms_dB']:.3g} dB, "
                   f"{g['rms_phase_deg']:.3g} deg over {g['n_lines']} lines", err=True)
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot,
           argv=["beltid"] + sys.argv[1:], config_text=result.config_text, started_utc=started)


def plot(result, path):
    """The figure of a fit-frf result (matplotlib imported only when a figure is asked for)."""
    from beltid.report.plot_fit_frf import plot_fit_frf

    plot_fit_frf(result, path)
