"""``beltid history STORE``: the runs of a result store, oldest first, with their RMS errors."""

import json

import click

from beltid.cli.options import guarded


def _fmt(x):
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def _rerun_key(r):
    """Runs with the same command line (argv after the program name), the same input bytes (sha256
    of every input file) and the same config are reruns of one another."""
    return (r.get("command"), tuple(r.get("argv", [])[1:]), tuple(r.get("input_sha256", [])),
            r.get("config_sha256"))


def mark_reruns(runs):
    """Set ``rerun_of`` on every run that repeats an earlier one (see :func:`_rerun_key`): e.g. a
    run stored although an interrupt came right after the store took it, then run again."""
    first = {}
    for r in runs:
        key = _rerun_key(r)
        r["rerun_of"] = first.get(key)
        first.setdefault(key, r["run_id"])
    return runs


@click.command("history")
@click.argument("store", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["table", "json", "csv"]), default="table",
              show_default=True)
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="RMS residual of each run (log axis), each step labelled with the effect it "
                   "added, with the ranked candidates of runs made with --diagnose.")
@guarded
def command(store, fmt, plot_path):
    """List the runs of STORE oldest first: command, model, effects, RMS residual, key parameters.

    A run that repeats an earlier one (same command line, same input files by sha256, same
    config) is marked 'rerun of <run_id>'.
    """
    from beltid.store import list_runs   # h5py and filelock: ~70 ms of every command's start

    runs = mark_reruns(list_runs(store))
    if plot_path:
        from beltid.cli.options import check_plot_path
        from beltid.report.plot_history import plot_history
        from beltid.store import read_run

        check_plot_path(plot_path)
        diag = {}
        for r in runs:
            d = (read_run(store, r["run_id"])["attrs"].get("result_json") or {}).get("diagnosis")
            if d:
                diag[r["run_id"]] = d
        plot_history(runs, plot_path, diag)
        click.echo(f"beltid: wrote figure {plot_path}", err=True)
    if fmt == "json":
        click.echo(json.dumps(runs, indent=2))
        return
    if fmt == "csv":
        click.echo("run_id,command,model,effects,rms_residual,rms_unit,parameters,rerun_of")
        for r in runs:
            ps = ";".join(f"{k}={v['value']:.6g}" for k, v in r["parameters"].items())
            click.echo(f"{r['run_id']},{r['command']},{r['model']},{'+'.join(r['effects'])},"
                       f"{r['rms_residual']:.6g},{r['rms_unit']},{ps},{r['rerun_of'] or ''}")
        return
    if not runs:
        click.echo(f"{store}: no runs")
        return
    rows = []
    prev = None
    for r in runs:
        ps = ", ".join(f"{k}={v['value']:.4g}±{v['std']:.2g} {v['unit']}" for k, v in
                       list(r["parameters"].items())[:4])
        if r["rerun_of"]:
            ps += f"  [rerun of {r['rerun_of']}]"
        trend = ""
        if prev is not None and prev["command"] == r["command"] and prev["rms_unit"] == r["rms_unit"]:
            trend = "(down)" if r["rms_residual"] < prev["rms_residual"] else (
                "(up)" if r["rms_residual"] > prev["rms_residual"] else "")
        rows.append([r["run_id"], r["command"], r["model"], "+".join(r["effects"]) or "-",
                     f"{r['rms_residual']:.4g} {r['rms_unit']}".strip(), trend, ps])
        prev = r
    head = ["run_id", "command", "model", "effects", "rms", "", "parameters"]
    # widths from the contents, so that '(down)'/'(up)' and long effect lists keep columns aligned
    w = [max(len(str(x[i])) for x in rows + [head]) for i in range(len(head) - 1)]
    right = {4}
    for row in [head] + rows:
        cells = [f"{row[i]:>{w[i]}}" if i in right else f"{row[i]:<{w[i]}}" for i in range(len(w))]
        click.echo("  ".join(cells) + "  " + row[-1])
