"""``beltid compare STORE [RUN_A RUN_B]``: two runs side by side — parameters, RMS residual, and
the residual at every point before and after; ``--plot``: residual heat maps (mode x tension) on
one colour scale. Default: the last two runs of the same command on the same data (same input
sha256s)."""

from __future__ import annotations

import json

import click

from beltid.cli.options import check_plot_path, guarded
from beltid.errors import InputError


def _inputs(run):
    return tuple(sorted(str(f.get("sha256")) for f in run["attrs"].get("input_files", [])))


def default_pair(store):
    """The last two runs of the same command on the same inputs (newest last)."""
    from beltid.store import list_runs, read_run

    runs = [read_run(store, r["run_id"]) for r in list_runs(store)]
    for j in range(len(runs) - 1, 0, -1):
        b = runs[j]
        for i in range(j - 1, -1, -1):
            a = runs[i]
            if a["attrs"].get("command") == b["attrs"].get("command") and _inputs(a) == _inputs(b):
                return a, b
    raise InputError("no two runs of the same command on the same data to compare; give RUN_A "
                     "RUN_B", path=store)


@click.command("compare")
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run_a", required=False)
@click.argument("run_b", required=False)
@click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table", show_default=True)
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Residual heat maps of both runs, one colour scale (PNG, PDF, SVG).")
@guarded
def command(store, run_a, run_b, fmt, plot_path):
    """Compare RUN_A and RUN_B of STORE (default: the last two runs of the same command on the
    same data): parameters, RMS, residuals per point."""
    from beltid.report.stored_run import comparison
    from beltid.store import read_run

    check_plot_path(plot_path)
    if (run_a is None) != (run_b is None):
        raise InputError("give both RUN_A and RUN_B, or neither", column="RUN_B")
    a, b = (read_run(store, run_a), read_run(store, run_b)) if run_a else default_pair(store)
    cmp = comparison(a, b)
    params = cmp["parameters"]
    if plot_path:
        from beltid.report.plot_compare import plot_compare

        try:
            plot_compare(cmp, plot_path)
        except ValueError as exc:
            raise InputError(f"cannot write the plot: {exc}", path=plot_path) from exc
        click.echo(f"beltid: wrote figure {plot_path}", err=True)
    if fmt == "json":
        click.echo(json.dumps(cmp, indent=2, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
        return
    ra, rb = cmp["runs"]
    click.echo(f"{'':<34} {'A ' + ra['run_id']:>28} {'B ' + rb['run_id']:>28}")
    click.echo(f"{'effects':<34} {'+'.join(ra['effects']) or '-':>28} {'+'.join(rb['effects']) or '-':>28}")
    click.echo(f"{'rms residual (' + ra['rms_unit'] + ')':<34} {ra['rms_residual']:>28.4g} {rb['rms_residual']:>28.4g}")

    def pv(p):
        return "-" if p is None else f"{p['value']:.5g} ± {p.get('std', float('nan')):.2g}"

    for n, p in params.items():
        click.echo(f"{n:<34} {pv(p['a']):>28} {pv(p['b']):>28}")
    P = cmp["points"]
    keys = [k for k in P if k not in ("measured", "residual_a", "residual_b")]
    click.echo(f"residuals '{cmp['table']}' ({cmp['unit']}), A -> B:")
    click.echo("  " + "  ".join(f"{k:>10}" for k in keys + ["measured", "A", "B"]))
    for i in range(len(P["measured"])):
        click.echo("  " + "  ".join(f"{str(P[k][i]):>10}" for k in keys)
                   + f"  {P['measured'][i]:>10.6g}  {P['residual_a'][i]:>10.3g}  {P['residual_b'][i]:>10.3g}")
