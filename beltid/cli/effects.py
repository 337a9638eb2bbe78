"""``beltid effects``: the registered model effects, built-in and installed as plugins; ``beltid
effects new NAME --from STORE RUN``: an installable effect package from a discovered term."""

from __future__ import annotations

import json

import click

from beltid.cli.options import config_options, guarded


def _context(cfg) -> dict:
    """The rig as the effects' start and default hooks see it, from a loaded config."""
    s = cfg.settings
    return {"span_m": s.rig.center_distance_m, "rho_kg_m": s.belt.mass_per_length_kg_m,
            "ribs": s.belt.ribs, "excitation_m": s.rig.excitation_position_m,
            "transducer_mass_kg": s.rig.transducer_mass_kg,
            "EI_per_rib": s.belt.EI_Nm2_per_rib, "model": "span"}


def _starts(eff, ctx) -> dict:
    """short name -> (value, how) of each parameter's start in a fit with this config: held at a
    default (``held``), a start from the config (``config``) or the registry's own start."""
    held = (eff.defaults(ctx) or {}) if eff.defaults is not None else {}
    starts = (eff.starts(ctx) or {}) if eff.starts is not None else {}
    out = {}
    for p in eff.params:
        if p.name in held:
            out[p.name] = (float(held[p.name]), "held")
        elif p.name in starts:
            out[p.name] = (float(starts[p.name]), "config")
        else:
            out[p.name] = (float(p.start), "")
    return out


@click.group("effects", invoke_without_command=True)
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table",
              show_default=True, help="table: one block per effect; json: the registry's "
                                      "descriptions.")
@config_options
@click.pass_context
@guarded
def command(ctx, fmt, config_path, overrides):
    """List the model effects: name, source (built-in or plugin), models, parameters.

    A parameter's start is the one a fit with the config (--config, --set; default the built-in
    5PK1200 rig) begins from: "(config)" when it comes from the config (e.g. EI from
    belt.EI_Nm2_per_rib, the added mass from rig.transducer_mass_kg), "held" when the fit keeps
    it at that value unless it is given or set "free" (the added mass's position, at
    rig.excitation_position_m). Third-party effects register through the entry-point group
    'beltid.effects' of their own package (see beltid/effects/registry.py and
    examples/effect-plugin/); `beltid effects new` writes one from a discovered term."""
    if ctx.invoked_subcommand is not None:
        return
    from beltid import api
    from beltid.effects.registry import EFFECTS

    ctx = _context(api.load_config(config_path, overrides))
    rows = []
    for e in EFFECTS.values():
        d = e.describe()
        st = _starts(e, ctx)
        for p, q in zip(d["parameters"], e.params):
            p["start"], how = st[q.name]
            p["start_from"] = {"held": "held (config)", "config": "config"}.get(how, "registry")
        rows.append(d)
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
            how = {"held (config)": "held at", "config": "start"}.get(p["start_from"], "start")
            tag = " (config)" if p["start_from"] != "registry" else ""
            start = f"{how} {p['start']:g}{tag}"
            click.echo(f"    {p['name']:<38} {p['unit']:<9} {start:<24} bounds "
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
