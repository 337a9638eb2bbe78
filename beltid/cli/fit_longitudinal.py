"""``beltid fit-longitudinal``: EA and cA from belt–weight free decays or a modal table."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import (check_plot_path, common_options, echo_diagnosis, finish,
                                guarded, lazy_plotter)


@click.command("fit-longitudinal")
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--manifest", type=click.Path(dir_okay=False), default=None,
              help="TOML manifest listing decay files with length_m and mass_kg per specimen.")
@click.option("--length-m", "length_m", type=float, multiple=True,
              help="Free specimen length in m (once for all files, or once per file).")
@click.option("--mass-kg", "mass_kg", type=float, multiple=True,
              help="Weight in kg (once for all files, or once per file).")
@click.option("--diagnose", is_flag=True,
              help="Refit with each candidate effect added and rank them (docs/model.md §5).")
@click.option("--ribs", type=int, default=None, help="Number of ribs (default: from the manifest, "
              "the modal table or the config).")
@common_options(models=("belt-weight",))
@guarded
def command(files, manifest, length_m, mass_kg, diagnose, ribs, config_path, overrides, effects, fmt,
            store_path, plot_path):
    """Fit EA (N/rib) and cA (N s/rib) by equation (10) from belt–weight free decays.

    FILES are decay time series (time_s + displacement_m | velocity_m_s | acceleration_m_s2)
    or modal tables (length_m,mass_kg,frequency_Hz,damping_ratio[,ribs]); '-' reads stdin.
    """
    from beltid import api
    plot_longitudinal = lazy_plotter("beltid.report.plot_longitudinal", "plot_longitudinal")
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    result = api.fit_longitudinal(files, manifest=manifest, length_m=length_m, mass_kg=mass_kg,
                                  ribs=ribs, config=config_path, set=overrides, effects=effects,
                                  diagnose=diagnose)
    if diagnose:
        echo_diagnosis(result, notes=False)
    cfg_text, provenance = result.config_text, result.input_files
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_longitudinal,
           argv=["beltid"] + sys.argv[1:], config_text=cfg_text, input_files=provenance,
           started_utc=started)
