"""``beltid history STORE``: the runs of a result store, oldest first, with their RMS errors."""

import json

import click

from beltid.cli.options import guarded
from beltid.store import list_runs


def _fmt(x):
    return f"{x:.4g}" if isinstance(x, float) else str(x)


@click.command("history")
@click.argument("store", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["table", "json", "csv"]), default="table",
              show_default=True)
@guarded
def command(store, fmt):
    """List the runs of STORE oldest first: command, model, effects, RMS residual, key parameters."""
    runs = list_runs(store)
    if fmt == "json":
        click.echo(json.dumps(runs, indent=2))
        return
    if fmt == "csv":
        click.echo("run_id,command,model,effects,rms_residual,rms_unit,parameters")
        for r in runs:
            ps = ";".join(f"{k}={v['value']:.6g}" for k, v in r["parameters"].items())
            click.echo(f"{r['run_id']},{r['command']},{r['model']},{'+'.join(r['effects'])},"
                       f"{r['rms_residual']:.6g},{r['rms_unit']},{ps}")
        return
    if not runs:
        click.echo(f"{store}: no runs")
        return
    click.echo(f"{'run_id':<22} {'command':<17} {'model':<12} {'effects':<24} {'rms':>10}  parameters")
    prev = None
    for r in runs:
        ps = ", ".join(f"{k}={v['value']:.4g}±{v['std']:.2g} {v['unit']}" for k, v in
                       list(r["parameters"].items())[:4])
        trend = ""
        if prev is not None and prev["command"] == r["command"] and prev["rms_unit"] == r["rms_unit"]:
            trend = " (down)" if r["rms_residual"] < prev["rms_residual"] else (
                " (up)" if r["rms_residual"] > prev["rms_residual"] else "")
        rms = f"{r['rms_residual']:.4g} {r['rms_unit']}"
        click.echo(f"{r['run_id']:<22} {r['command']:<17} {r['model']:<12} "
                   f"{'+'.join(r['effects']) or '-':<24} {rms:>10}{trend}  {ps}")
        prev = r
