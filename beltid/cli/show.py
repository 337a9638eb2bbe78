"""``beltid show STORE RUN``: everything stored for one run."""

import json

import click
import numpy as np

from beltid.result import json_default

from beltid.cli.options import guarded
from beltid.store import read_run


@click.command("show")
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run", default="last")
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table", show_default=True)
@guarded
def command(store, run, fmt):
    """Print one run of STORE (RUN: a run id, a unique prefix of one, or 'last')."""
    r = read_run(store, run)
    if fmt == "json":
        r = dict(r)
        r.pop("series", None)
        click.echo(json.dumps(r, indent=2, default=json_default))
        return
    a = r["attrs"]
    click.echo(f"run {r['run_id']}: {a.get('command')}  model {a.get('model')}  effects "
               f"{', '.join(a.get('effects', [])) or '-'}")
    click.echo(f"  started {a.get('started_utc')}  finished {a.get('finished_utc')}  "
               f"beltid {a.get('beltid_version')}")
    click.echo(f"  argv: {' '.join(a.get('argv', []))}")
    for f in a.get("input_files", []):
        click.echo(f"  input {f.get('path')}  sha256 {str(f.get('sha256'))[:16]}...  rows {f.get('rows')}")
    click.echo("parameters:")
    for k, p in r["parameters"].items():
        extra = f"   whole belt {p['whole_belt']:.5g}" if p.get("per_rib") else ""
        click.echo(f"  {k:<28} {p['value']:.6g} ± {p.get('std', float('nan')):.3g} {p.get('unit', '')}{extra}")
    for name, t in r["residuals"].items():
        click.echo(f"residuals '{name}': rms {t['_rms']:.4g} {t['_unit']}")
        cols = [k for k in t if not k.startswith("_")]
        meas, mod = r["measured"].get(name, {}), r["model"].get(name, {})
        q = [c for c in cols if c in meas and c in mod and np.issubdtype(np.asarray(meas[c]).dtype, np.floating)]
        q = q[-1] if q else None
        keys = [c for c in cols if c != q]
        click.echo("  " + "  ".join(f"{c:>12}" for c in keys + ["measured", "model", "residual"]))
        for i in range(len(t[cols[0]]) if cols else 0):
            vals = [str(t[c][i]) for c in keys]
            if q:
                vals += [f"{meas[q][i]:.6g}", f"{mod[q][i]:.6g}", f"{t[q][i]:.3g}"]
            click.echo("  " + "  ".join(f"{v:>12}" for v in vals))
    if r["series"]:
        click.echo("series: " + ", ".join(r["series"]))
