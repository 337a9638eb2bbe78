"""``beltid effects``: the registered model effects, built-in and installed as plugins."""

from __future__ import annotations

import json

import click

from beltid.cli.options import guarded


@click.command("effects")
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table",
              show_default=True)
@guarded
def command(fmt):
    """List the model effects: name, source (built-in or plugin), models, parameters.

    Third-party effects register through the entry-point group 'beltid.effects' of their own
    package (see beltid/effects/registry.py and examples/effect-plugin/)."""
    from beltid.effects.registry import EFFECTS

    rows = [e.describe() for e in EFFECTS.values()]
    errors = list(EFFECTS.plugin_errors)
    for e in errors:
        click.echo(f"beltid: warning: {e}", err=True)
    if fmt == "json":
        click.echo(json.dumps({"effects": rows, "plugin_errors": errors}, indent=2))
        return
    for r in rows:
        click.echo(f"{r['name']}  [{r['source']}]  models: {', '.join(r['models'])}  "
                   f"changes: {', '.join(r['quantities'])}")
        click.echo(f"    {r['what']}")
        for p in r["parameters"]:
            lo, hi = p["plausible"]
            click.echo(f"    {p['name']:<38} {p['unit']:<9} start {p['start']:<8g} bounds "
                       f"[{p['bounds'][0]:g}, {p['bounds'][1]:g}]  plausible [{lo:g}, {hi:g}]")
        click.echo(f"    missing, it looks like: {r['signature']}")
