"""``beltid effects``: the registered model effects, built-in and installed as plugins; ``beltid
effects new NAME --from STORE RUN``: an installable effect package from a discovered term."""

from __future__ import annotations

import json

import click

from beltid.cli.options import guarded


@click.group("effects", invoke_without_command=True)
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table",
              show_default=True, help="The list as a table or as JSON.")
@click.pass_context
@guarded
def command(ctx, fmt):
    """List the model effects: name, source (built-in or plugin), models, parameters.

    Third-party effects register through the entry-point group 'beltid.effects' of their own
    package (see beltid/effects/registry.py and examples/effect-plugin/); `beltid effects new`
    writes one from a discovered term."""
    if ctx.invoked_subcommand is not None:
        return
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


@command.command("new")
@click.argument("name")
@click.option("--from", "source", nargs=2, required=True, metavar="STORE RUN",
              help="The fit-ei run (id, unique prefix or 'last') of a result store whose "
                   "discovery holds the term (re-run with --discover unless stored with it).")
@click.option("--term", default=None,
              help="Which selected term (library name such as 'foundation', or its label); "
                   "default: the first selected.")
@click.option("--output", type=click.Path(file_okay=False), default=None,
              help="Folder of the package (default: ./NAME); it must not exist.")
@guarded
def new(name, source, term, output):
    """Write an installable effect package NAME from a discovered term: pyproject.toml with the
    'beltid.effects' entry point, the effect module with the term as its hook, the plausible
    range from the discovered value, its residual signature, and a test that it loads and
    applies. Then: pip install ./NAME, and --effect NAME in fit-ei and diagnose."""
    from beltid import api
    from beltid.cli.discover import rerun_discovery

    store, run = source
    r, d = rerun_discovery(store, run)
    path = api.new_effect_package(name, d, term=term, output=output,
                                  source=f"store {store} run {r['run_id']}")
    click.echo(f"beltid: wrote effect package {path} (install it: pip install ./{path})", err=True)
    click.echo(path)
