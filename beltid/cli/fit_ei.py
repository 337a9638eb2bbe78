"""``beltid fit-ei``: bending stiffness EI from span natural frequencies."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import (check_plot_path, common_options, echo_diagnosis, finish,
                                guarded, lazy_plotter, parse_range)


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
@click.option("--plan-tensions", "plan_tensions", default=None, metavar="LO:HI",
              help="With --diagnose: tension range (N) of the measurements the plan may ask for "
                   "(default: half the smallest to 1.5 times the largest measured tension).")
@click.option("--discover", is_flag=True,
              help="string/span: find the missing term outside the catalogue (library of model "
                   "perturbations, sparse selection, exact refit; docs/model.md §5).")
@common_options(quantities=("frequency",))
@guarded
def command(freqs, model, method, elements, jobs, diagnose, plan_tensions, discover, config_path,
            overrides,
            effects, fmt, store_path, plot_path):
    """Fit EI (N m^2/rib) to a frequencies table (tension_N,mode,frequency_Hz[,sensor][,uncertainty_Hz]).

    FREQS may be '-' (standard input), e.g. the CSV of `beltid frequencies` or `beltid circle-fit`.
    """
    from beltid import api
    plot_ei = lazy_plotter("beltid.report.plot_ei", "plot_ei")
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    if discover and model == "drive":
        from beltid.errors import InputError

        raise InputError("--discover is defined for --model string and span (the library "
                         "perturbs the span FE's matrices; docs/model.md §5)", column="--discover")
    result = api.fit_ei(freqs, model=model, method=method, elements=elements, jobs=jobs,
                        diagnose=diagnose, config=config_path, set=overrides, effects=effects,
                        plan_tensions=parse_range(plan_tensions, "--plan-tensions"))
    if diagnose:
        echo_diagnosis(result)
    if discover and result.success:
        result.extra["discovery"] = api.discover(result, config=config_path, set=overrides)
        click.echo("beltid: discovery: " + result.extra["discovery"]["summary"], err=True)
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_ei,
           argv=["beltid"] + sys.argv[1:], config_text=result.config_text, started_utc=started)
