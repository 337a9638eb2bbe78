"""``beltid fit-rayleigh``: Rayleigh damping alpha, beta from modal damping ratios."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import (check_plot_path, common_options, echo_diagnosis, finish,
                                guarded, lazy_plotter)


@click.command("fit-rayleigh")
@click.argument("damping", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--model", type=click.Choice(["span", "drive"]), default="span", show_default=True,
              help="span (tensioned beam FE with the transducer mass); drive (two-pulley ANCF model).")
@click.option("--method", type=click.Choice(["modal", "frf", "frf-time"]), default="modal",
              show_default=True,
              help="modal: complex eigenvalues of the linearised model; frf: circle fits of the "
                   "model's expected H1 on the virtual rig's lines (seconds); frf-time: "
                   "random-force shaker test on the virtual rig, H1 and circle fit (slow).")
@click.option("--from-store", "from_store", metavar="STORE[:RUN]", default=None,
              help="EA, cA, EI from a result store: the latest fit-longitudinal and fit-ei runs, "
                   "or the parameters of RUN.")
@click.option("--elements", type=int, default=None,
              help="Belt elements (drive: default simulator.elements; frf, frf-time span: 16).")
@click.option("--jobs", type=int, default=1, show_default=True,
              help="Tensions solved in parallel processes (drive, frf, frf-time).")
@click.option("--segment-s", type=float, default=None,
              help="frf, frf-time: Welch segment length (s); default: 6 lines per half-power "
                   "band.")
@click.option("--averages", type=int, default=None,
              help="frf-time: Hann segments (50 % overlap) per record (default 6).")
@click.option("--diagnose", is_flag=True,
              help="Refit with each candidate effect added and rank them (docs/model.md §5).")
@common_options
@guarded
def command(damping, model, method, from_store, elements, jobs, segment_s, averages, diagnose,
            config_path, overrides, effects, fmt, store_path, plot_path):
    """Fit alpha (1/s) and beta (s) of the Rayleigh bending damping C = alpha M + beta K_M to a
    damping table (tension_N,sensor,mode,damping_ratio[,damping_ratio_std][,frequency_Hz]).

    DAMPING may be '-' (standard input), e.g. the CSV of `beltid circle-fit --format csv`.
    Sensors are matched by name to rig.sensor_positions_m of the config.
    """
    from beltid import api
    plot_rayleigh = lazy_plotter("beltid.report.plot_rayleigh", "plot_rayleigh")
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    result = api.fit_rayleigh(damping, model=model, method=method, config=config_path,
                              set=overrides, effects=effects, from_store=from_store,
                              elements=elements, jobs=jobs, diagnose=diagnose,
                              segment_s=segment_s, averages=averages)
    corr = result.extra.get("correlation_alpha_beta")
    click.echo(f"beltid: correlation of alpha and beta {corr:.3f}; "
               f"{result.extra.get('fit', {}).get('weights', '')}", err=True)
    for p, src in result.extra.get("material_source", {}).items():
        if not src["source"].startswith("config"):
            click.echo(f"beltid: {p} = {src['value_per_rib']:.6g} per rib from {src['source']}",
                       err=True)
    if diagnose:
        echo_diagnosis(result)
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_rayleigh,
           argv=["beltid"] + sys.argv[1:], config_text=result.config_text, started_utc=started)
