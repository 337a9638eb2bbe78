"""``beltid discover STORE [RUN]``: re-run a stored fit-ei run from its provenance with
``--discover`` and print the discovery (beltid/identify/discover.py): which term outside the
catalogue is missing, with its value, physical reading and stability, and the exact refit.

The run is reproduced as ``beltid diagnose`` reproduces one (its command line, config text and
input files, checked by sha256; beltid/cli/diagnose.py); a missing or changed input is bad input
(exit 2) and nothing is written.
"""

from __future__ import annotations

import json

import click

from beltid.cli.options import guarded
from beltid.errors import InputError


def rerun_discovery(store, run) -> tuple[dict, dict]:
    """(the stored run, its discovery): the stored discovery if the run was made with
    --discover, else the run re-made with --discover."""
    from beltid.cli.diagnose import rerun_stored
    from beltid.store import read_run

    r = read_run(store, run)
    a = r["attrs"]
    if a.get("command") != "fit-ei":
        raise InputError(f"run {r['run_id']} is a {a.get('command')} run; discover runs on fit-ei "
                         "runs (span natural frequencies)", path=store)
    rj = a.get("result_json") or {}
    try:
        stored = (json.loads(rj) if isinstance(rj, (str, bytes)) else rj).get("discovery")
    except (json.JSONDecodeError, AttributeError):
        stored = None
    if stored:
        return r, stored
    out = rerun_stored(store, r, lambda args: [x for x in args
                                               if x not in ("--diagnose", "--discover")]
                       + ["--discover"])
    return r, out["discovery"]


@click.command("discover")
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run", default="last")
@click.option("--format", "fmt", type=click.Choice(["json", "table"]), default="json",
              show_default=True, help="The discovery object as JSON, or as a table.")
@guarded
def command(store, run, fmt):
    """Which term outside the catalogue is missing from the fit-ei run RUN of STORE (a run id, a
    unique prefix, or 'last'): a library of one-parameter perturbations of the span model
    (elastic foundation, tension-dependent or mode-dependent EI, mass per length, span length,
    tension scale and offset, end springs, a point mass), selected sparsely against pure noise,
    with bootstrap stability, then refitted exactly (docs/model.md §5)."""
    from beltid.report.discovery import discovery_table

    r, d = rerun_discovery(store, run)
    a = r["attrs"]
    d = {"run": r["run_id"], "command": a.get("command"), **d}
    if fmt == "table":
        click.echo(f"run {r['run_id']} ({a.get('command')}, model {a.get('model')})")
        click.echo(discovery_table(d), nl=False)
    else:
        from beltid.result import json_default

        click.echo(json.dumps(d, indent=2, default=json_default))
