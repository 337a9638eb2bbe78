"""``beltid show STORE RUN``: everything stored for one run."""

import json

import click

from beltid.cli.options import guarded


@click.command("show", context_settings={"ignore_unknown_options": True})
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run", default="last")
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table", show_default=True,
              help="table: provenance and the command's summary table; json: the command's JSON "
                   "object of the run (parameters, residual rows, groups) with run_id and provenance.")
@guarded
def command(store, run, fmt):
    """Print one run of STORE (RUN: a run id, a unique prefix of one, 'last' or -1)."""
    from beltid.report.stored_run import show_json, show_table
    from beltid.report.writers import _strict
    from beltid.result import json_default
    from beltid.store import read_run

    r = read_run(store, run)
    if fmt == "json":
        click.echo(json.dumps(_strict(show_json(r)), indent=2, default=json_default, allow_nan=False))
        return
    click.echo(show_table(r), nl=False)
