"""``beltid batch``: run a campaign of fits and write every finished run into the store.

Each job runs the fitting command's own body in a worker (in-process, a local process or a Dask
worker) with :data:`beltid.cli.options.RESULT_SINK` set, so that the command hands its
:class:`~beltid.result.FitResult` back instead of storing and printing it. The coordinating
process (this one) is the only one that plots, writes the store and prints.

Test hook: ``BELTID_BATCH_TEST_SIGNAL=KILL`` (or ``INT``) makes the coordinator send itself
SIGKILL (SIGINT) right after the first run is stored; the tests use it to show that a killed or
interrupted batch leaves a readable store holding the finished runs.
"""

from __future__ import annotations

import csv
import inspect
import io
import json
import os
import signal
import sys
import time
import traceback
from pathlib import Path

import click

from beltid.cli.options import check_plot_path, guarded, undetermined
from beltid.errors import EXIT_INPUT, BeltidError, InputError

#: Exit status of a batch in which at least one job failed (each job's own status is in the
#: summary's ``status`` column: 2 bad input, 3 not converged, 1 internal error, 130 not run).
EXIT_JOBS_FAILED = 4
EXIT_INTERRUPTED = 130

#: parameters of a fitting command that name files it writes (all other paths are inputs)
_OUTPUT_PARAMS = ("store_path", "plot_path")


def fitting_commands() -> dict:
    """name -> click command of every registered ``fit-*`` subcommand."""
    from beltid.cli.main import cli

    return {n: c for n, c in sorted(cli.commands.items()) if n.startswith("fit-")}


def _param_label(p) -> str:
    return p.opts[0] if getattr(p, "opts", None) and p.opts[0].startswith("-") else p.name.upper()


def prepare_job(job, folder: Path, campaign: str, default_store):
    """Check one job before anything runs and fill ``job.payload``; InputError naming the job.

    The arguments are parsed by the command's own click parser; paths become relative to the
    campaign's folder; input files must exist; config, ``--set`` and ``--effect`` must load.
    """
    cmds = fitting_commands()
    label = f"job {job.index} '{job.name}'"
    if job.command not in cmds:
        raise InputError(f"{label}: unknown command '{job.command}' (fitting commands: "
                         f"{', '.join(cmds)})", path=campaign, column="command")
    cmd = cmds[job.command]
    try:
        ctx = cmd.make_context(job.command, list(job.args))
    except click.exceptions.Exit as exc:
        raise InputError(f"{label}: args ask for --help", path=campaign, column="args") from exc
    except click.ClickException as exc:
        raise InputError(f"{label} ({job.command} {' '.join(job.args)}): {exc.format_message()}",
                         path=campaign, column="args") from exc
    params = dict(ctx.params)
    for p in cmd.params:
        if not isinstance(p.type, click.Path) or params.get(p.name) is None:
            continue
        vals = params[p.name]
        many = isinstance(vals, (tuple, list))
        out = []
        for v in (vals if many else [vals]):
            if v == "-":
                raise InputError(f"{label}: standard input ('-') cannot be read in a batch; "
                                 "give a file", path=campaign, column=_param_label(p))
            given, v = v, str(v if Path(v).is_absolute() else folder / v)
            if p.name not in _OUTPUT_PARAMS and not Path(v).is_file():
                raise InputError(f"{label}: {_param_label(p)}: input file does not exist: "
                                 f"'{given}' ({v})", path=campaign)
            out.append(v)
        params[p.name] = tuple(out) if many else out[0]
    try:
        check_plot_path(params.get("plot_path"))
        _check_config(job.command, params)
    except InputError as exc:
        raise InputError(f"{label}: {exc}", path=campaign) from exc
    store = params.get("store_path") or default_store
    if store is None:
        raise InputError(f"{label}: no store: give `beltid batch --store FILE` (or --store in "
                         "the job's args)", path=campaign, column="--store")
    job.payload = {"command": job.command, "name": job.name, "params": params,
                   "store": str(store), "plot": params.get("plot_path")}
    return job


def _check_config(command, params):
    """The config, its ``--set`` overrides and the effects load for the command's model."""
    if "config_path" not in params and "overrides" not in params:
        return
    from beltid.effects import resolve_effects
    from beltid.io import load_config

    cfg = load_config(params.get("config_path"), params.get("overrides") or ())
    model = params.get("model") or ("belt-weight" if command == "fit-longitudinal" else None)
    if model is not None and "effects" in params:
        resolve_effects(model, params.get("effects") or (), cfg.get("effects"))


def run_job(payload: dict) -> dict:
    """Worker side: run the command's body with the result sink set; never raises (except on
    Ctrl-C). Returns the fields of :class:`beltid.identify.batch.Outcome`."""
    from beltid.cli.options import RESULT_SINK
    from beltid.store import utc_now

    got = {}

    def sink(result, plotter):
        got["result"], got["plotter"] = result, plotter

    started, t0 = utc_now(), time.perf_counter()
    out = {"started_utc": started}
    from beltid.errors import CLI

    token = RESULT_SINK.set(sink)
    speaks = CLI.set(True)             # a job's errors name its options, as on the command line
    try:
        cmd = fitting_commands()[payload["command"]]
        body = inspect.unwrap(cmd.callback)  # past @guarded: errors come back as exceptions
        with click.Context(cmd, info_name=payload["command"]) as ctx:
            ctx.invoke(body, **payload["params"])
    except BeltidError as exc:
        out.update(status=exc.exit_status, error=str(exc))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
        out.update(status=code or 1, error=f"the command exited with status {exc.code}")
    except Exception as exc:  # noqa: BLE001 - a bug in one job must not lose the others
        out.update(status=1, error=f"internal error: {type(exc).__name__}: {exc}",
                   traceback=traceback.format_exc())
    finally:
        CLI.reset(speaks)
        RESULT_SINK.reset(token)
    out["elapsed_s"] = time.perf_counter() - t0
    if "status" in out:
        return out
    result = got.get("result")
    if result is None:
        return {**out, "status": 1, "error": "internal error: the command produced no result"}
    if not result.success:
        return {**out, "status": 3, "error": f"not converged: {result.message or 'the fit did not converge'}"}
    bad = undetermined(result)      # the rule the command alone applies (cli/options.finish)
    if bad is not None:
        return {**out, "status": bad.exit_status, "error": str(bad)}
    return {**out, "status": 0, "result": result, "plotter": got.get("plotter")}


def _summary_rows(outcomes) -> list[dict]:
    rows = []
    for o in outcomes:
        r = o.result if o.ok else None
        t = r.main_table if r is not None else None
        rows.append({
            "job": o.job.index, "name": o.job.name, "command": o.job.command,
            "status": o.status, "run_id": o.run_id,
            "rms_residual": (r.rms_residual if r is not None else None),
            "rms_unit": (t.unit if t is not None else ""),
            "elapsed_s": (o.elapsed_s if o.elapsed_s == o.elapsed_s else None),
            "message": o.error,
        })
    return rows


def render_summary(outcomes, fmt: str) -> str:
    from beltid.report.writers import fmt_number

    rows = _summary_rows(outcomes)
    if fmt == "json":
        return json.dumps(rows, indent=2, allow_nan=False,
                          default=lambda v: None) + "\n"
    cols = ["job", "name", "command", "status", "run_id", "rms_residual", "rms_unit",
            "elapsed_s", "message"]
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.DictWriter(buf, cols, lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: ("" if v is None else v) for k, v in row.items()})
        return buf.getvalue()
    text = [[str(r["job"]), r["name"], r["command"], "ok" if r["status"] == 0 else str(r["status"]),
             r["run_id"] or "-", fmt_number(r["rms_residual"]) + (" " + r["rms_unit"] if r["rms_unit"] else ""),
             fmt_number(r["elapsed_s"], 3), r["message"]] for r in rows]
    head = ["job", "name", "command", "status", "run", "rms residual", "time s", "message"]
    widths = [max(len(h), *(len(t[i]) for t in text)) for i, h in enumerate(head[:-1])]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head[:-1], widths)) + "  " + head[-1]]
    for t in text:
        lines.append("  ".join(c.ljust(w) for c, w in zip(t[:-1], widths)) + "  " + t[-1])
    n_ok = sum(1 for r in rows if r["status"] == 0 and r["run_id"])
    lines.append(f"{n_ok} of {len(rows)} jobs stored")
    return "\n".join(lines) + "\n"


@click.command("batch")
@click.argument("campaign", type=click.Path(dir_okay=False))
@click.option("--jobs", type=int, default=1, show_default=True,
              help="Jobs run at once in local processes (1: in this process, one after another).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run the jobs on a Dask distributed cluster, e.g. tcp://host:8786 "
                   "(pip install 'beltid[distributed]').")
@click.option("--scheduler-file", "scheduler_file", type=click.Path(dir_okay=False), default=None,
              help="Dask scheduler file (as written by `dask scheduler --scheduler-file`).")
@click.option("--scheduler-timeout", "scheduler_timeout", type=float, default=30.0,
              show_default=True, metavar="S",
              help="Seconds to wait for the Dask scheduler to answer before giving up (exit 2).")
@click.option("--store", "store_path", type=click.Path(dir_okay=False), default=None,
              help="HDF5 result store for every job (a job's own --store overrides it).")
@click.option("--format", "fmt", type=click.Choice(["table", "json", "csv"]), default="table",
              show_default=True, help="Format of the summary on standard output.")
@guarded
def command(campaign, jobs, scheduler, scheduler_file, scheduler_timeout, store_path, fmt):
    """Run the fits of CAMPAIGN (TOML: [[job]] tables with command, args, optional name).

    Every job is checked before any runs (unknown command, missing input file, bad option: exit
    2 naming the job). Finished runs are stored as they arrive, by this process only; a failing
    job is reported and the others go on. Prints a summary table; exit status 0 if every job was
    stored, 4 if any job failed, 130 on Ctrl-C (the store then holds the runs that finished).
    """
    from tqdm import tqdm

    from beltid.executor_dask import make_executor
    from beltid.identify.batch import CampaignInterrupted, read_campaign, run_campaign
    from beltid.store import write_run

    if jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}", column="--jobs")
    if not 0 < scheduler_timeout <= 3600:
        raise InputError(f"{scheduler_timeout:g} is outside its range (0, 3600] s",
                         column="--scheduler-timeout")
    if jobs != 1 and (scheduler or scheduler_file):
        raise InputError("--jobs applies to local processes; with --scheduler the cluster's "
                         "workers run the jobs", column="--jobs")
    folder, job_list = read_campaign(campaign)
    for job in job_list:
        prepare_job(job, folder, campaign, store_path)

    kill_after = os.environ.get("BELTID_BATCH_TEST_SIGNAL", "").upper()
    stored = []
    bar = tqdm(total=len(job_list), desc="beltid batch", unit="job", file=sys.stderr,
               disable=not sys.stderr.isatty(), leave=False, dynamic_ncols=True)

    def on_done(out):
        job = out.job
        label = f"job {job.index} '{job.name}'"
        if out.ok:
            r = out.result
            for w in r.warnings:
                bar.write(f"beltid: {label}: warning: {w}", file=sys.stderr)
            try:
                if job.payload["plot"]:
                    out.plotter(r, job.payload["plot"])
                r.extra["batch"] = {"campaign": str(Path(campaign).resolve()), "job": job.name,
                                    "index": job.index}

                def committed(path, run_id):
                    # called by the store with SIGINT held back across the swap and this call:
                    # "stored" is recorded exactly when the run is in the store
                    out.run_id = r.run_id = run_id
                    stored.append(run_id)

                write_run(job.payload["store"], r, argv=["beltid", job.command, *job.args],
                          started_utc=out.started_utc, config_text=r.config_text,
                          input_files=r.input_files, on_commit=committed)
            except KeyboardInterrupt:
                if out.run_id is None:     # interrupted before its run was in the store
                    out.status, out.error = 130, "interrupted while its run was being stored; not stored"
                raise
            except (BeltidError, ValueError, OSError) as exc:
                out.status = exc.exit_status if isinstance(exc, BeltidError) else EXIT_INPUT
                out.error = f"not stored: {exc}"
        if not out.ok:
            bar.write(f"beltid: {label} ({job.command}) failed with status {out.status}: "
                      f"{out.error}", file=sys.stderr)
        else:
            bar.write(f"beltid: {label}: stored run {out.run_id} in {job.payload['store']}",
                      file=sys.stderr)
        bar.update()
        if kill_after in ("KILL", "INT") and len(stored) == 1:
            os.kill(os.getpid(), signal.SIGKILL if kill_after == "KILL" else signal.SIGINT)
            time.sleep(5)  # the signal arrives; KeyboardInterrupt is raised from here on INT

    executor = make_executor(jobs, scheduler, scheduler_file, timeout_s=scheduler_timeout)
    try:
        outcomes = run_campaign(executor, run_job, job_list, on_done)
    except CampaignInterrupted as exc:
        bar.close()
        executor.close()
        click.echo(render_summary(exc.outcomes, fmt), nl=False)
        click.echo(f"beltid: interrupted; the store holds the {len(stored)} run(s) that finished.",
                   err=True)
        sys.exit(EXIT_INTERRUPTED)
    finally:
        bar.close()
        executor.close()
    click.echo(render_summary(outcomes, fmt), nl=False)
    failed = [o for o in outcomes if not o.ok]
    if failed:
        click.echo(f"beltid: {len(failed)} of {len(outcomes)} job(s) failed: "
                   + ", ".join(f"'{o.job.name}' ({o.status})" for o in failed), err=True)
        sys.exit(EXIT_JOBS_FAILED)
