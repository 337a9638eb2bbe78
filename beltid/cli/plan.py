"""``beltid plan STORE [RUN]``: the measurement that best separates the leading explanations of a
stored fit's diagnosis (docs/model.md §5, 'The measurement that separates them').

The run is re-run with ``--diagnose`` exactly as ``beltid diagnose`` does (same checks of the
inputs), and the diagnosis' ``next_measurement`` is printed: for the tied explanations (or the
best and the runner-up), the points not in the data (higher modes, other tensions) where their
predictions differ most in units of the expected noise and their own uncertainty.
"""

from __future__ import annotations

import json

import click

from beltid.cli.diagnose import rerun_diagnosis
from beltid.cli.options import guarded, parse_range


@click.command("plan")
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run", default="last")
@click.option("--tensions", "tensions", default=None, metavar="LO:HI",
              help="Tension range (N) the plan may ask for (default: half the smallest to 1.5 "
                   "times the largest measured tension).")
@click.option("--format", "fmt", type=click.Choice(["json", "table"]), default="table",
              show_default=True, help="The plan as JSON, or as lines of text.")
@guarded
def command(store, run, tensions, fmt):
    """Which measurement separates the explanations of the fit RUN of STORE best (fit-ei with
    the string or span model)."""
    extra = []
    if tensions is not None:
        lo, hi = parse_range(tensions, "--tensions")
        extra = ["--plan-tensions", f"{lo:.17g}:{hi:.17g}"]
    r, d = rerun_diagnosis(store, run, extra)
    plan = d.get("next_measurement")
    out = {"run": d["run"], "command": d["command"], "verdict": d.get("verdict"),
           "ambiguous": d.get("ambiguous") or [], "next_measurement": plan}
    if fmt == "json":
        click.echo(json.dumps(out, indent=2))
        return
    click.echo(f"run {d['run']} ({d['command']}): diagnosis {d.get('verdict')}")
    if not plan:
        why = ("the model is adequate: no explanation to separate" if d.get("verdict") == "adequate"
               else "no two explanations to separate, or no plan for this fit's model "
                    "(fit-ei --model string|span)")
        click.echo(f"  no measurement plan: {why}")
        return
    click.echo(f"  explanations: {', '.join(plan['explanations'])}")
    click.echo(f"  searched: {plan['grid']}")
    for k, s in enumerate(plan["suggestions"], 1):
        click.echo(f"  {k}. {s['text']}")
