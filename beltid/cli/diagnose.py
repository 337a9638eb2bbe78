"""``beltid diagnose STORE [RUN]``: re-run a stored fit from its provenance with each candidate
effect added, and print the diagnosis (beltid/identify/diagnose.py).

The run is reproduced from what the store kept: its command line (the same command, model,
options and ``--effect``/``--set``), its config text (written to a temporary file in place of
``--config``), and its input files, read again by path (relative to the current folder, as on
the command line) after checking each one's sha256 against the stored one. A missing or changed
input, or an input that was standard input, is bad input (exit 2); nothing is written.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import tempfile
from pathlib import Path

import click

from beltid.cli.options import guarded
from beltid.errors import InputError

#: Options of a fitting command that the re-run drops (it prints JSON and stores nothing).
_DROP_WITH_VALUE = ("--store", "--plot", "--format")
_DROP_FLAGS = ("--diagnose",)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def rerun_argv(argv, config_file=None) -> list:
    """The stored command line without --store/--plot/--format/--diagnose (and with --config
    replaced by ``config_file``), plus --diagnose --format json."""
    args = list(argv[1:] if argv and Path(str(argv[0])).name in ("beltid", "beltid.exe") else argv)
    out, i = [], 0
    had_config = False
    while i < len(args):
        a = str(args[i])
        name = a.split("=", 1)[0]
        if name in _DROP_WITH_VALUE:
            i += 1 if "=" in a else 2
            continue
        if name in _DROP_FLAGS:
            i += 1
            continue
        if name == "--config":
            had_config = True
            if config_file is not None:
                out += ["--config", str(config_file)]
            else:
                out += [a] if "=" in a else [a, str(args[i + 1])]
            i += 1 if "=" in a else 2
            continue
        out.append(a)
        i += 1
    if not had_config and config_file is not None:
        out[1:1] = ["--config", str(config_file)]
    return out + ["--diagnose", "--format", "json"]


def check_inputs(input_files) -> None:
    """Every stored input still at its path with the same sha256 (InputError otherwise)."""
    for f in input_files:
        path = str(f.get("path", ""))
        if path in ("-", "", "<stdin>"):
            raise InputError("the run read standard input, which cannot be read again; re-run "
                             "the fit with the data in a file", path=path or "-")
        p = Path(path)
        if not p.is_file():
            raise InputError("input of the stored run is missing (paths are relative to the "
                             "folder the run was made in)", path=path)
        if f.get("sha256") and _sha256(p) != f["sha256"]:
            raise InputError(f"input of the stored run has changed since (sha256 "
                             f"{str(f['sha256'])[:12]}... stored, {_sha256(p)[:12]}... now)",
                             path=path)


def _config_args(argv) -> str | None:
    """The --config path of a command line, if any."""
    args = [str(a) for a in argv]
    for i, a in enumerate(args):
        if a == "--config" and i + 1 < len(args):
            return args[i + 1]
        if a.startswith("--config="):
            return a.split("=", 1)[1]
    return None


def rerun_stored(store, r, edit) -> dict:
    """Re-run the stored command line of run ``r`` (a :func:`beltid.store.read_run` record; its
    config text in a temporary file), changed by ``edit(args) -> args``, in this process with
    its standard output captured; returns the JSON it printed. A stored command line that no
    longer parses is bad input naming the run (exit 2), not the command's usage text; so is a
    run without a command line, or whose input files are missing or changed."""
    from beltid.cli.main import cli

    a = r["attrs"]
    argv = list(a.get("argv") or [])
    command = str(a.get("command") or "")
    if not argv:
        raise InputError(f"run {r['run_id']} has no stored command line to re-run", path=store)
    check_inputs(a.get("input_files") or [])
    tmp = None
    try:
        if _config_args(argv) is not None:
            fd, tmp = tempfile.mkstemp(prefix="beltid-rerun-", suffix=".toml")
            with os.fdopen(fd, "w") as fh:
                fh.write(a.get("config") or "")
        args = edit(rerun_argv(argv, tmp))
        click.echo(f"beltid: re-running run {r['run_id']}: beltid {' '.join(args)}", err=True)
        buf = io.StringIO()
        status = 0
        with contextlib.redirect_stdout(buf):
            try:
                cli.main(args=args, prog_name="beltid", standalone_mode=False)
            except SystemExit as exc:
                status = exc.code if isinstance(exc.code, int) else 1
            except click.ClickException as exc:
                raise InputError(f"the stored command line of run {r['run_id']} cannot be run "
                                 f"again ({' '.join(args)}): {exc.format_message()}",
                                 path=store) from None
        if status:
            raise SystemExit(status)
    finally:
        if tmp is not None:
            os.unlink(tmp)
    try:
        return json.loads(buf.getvalue())
    except json.JSONDecodeError:
        raise InputError(f"the re-run of '{command}' printed no JSON result",
                         path=store) from None


def rerun_diagnosis(store, run, extra_args=()) -> tuple[dict, dict]:
    """Re-run the fit RUN of STORE with --diagnose (and ``extra_args``), as the module docstring
    says; returns (the stored run, the diagnosis object with its run and command)."""
    from beltid.store import read_run

    r = read_run(store, run)
    command = str(r["attrs"].get("command") or "")
    if command not in _DIAGNOSABLE:
        raise InputError(f"run {r['run_id']} is a '{command or 'unknown'}' run; only the fits "
                         f"({', '.join(_DIAGNOSABLE)}) have a diagnosis", path=store)
    out = rerun_stored(store, r, lambda args: args + list(extra_args))
    d = out.get("diagnosis")
    if d is None:
        raise InputError(f"command '{command}' has no --diagnose", path=store)
    return r, {"run": r["run_id"], "command": command, **d}


#: The fitting commands, which have --diagnose.
_DIAGNOSABLE = ("fit-longitudinal", "fit-ei", "fit-rayleigh", "fit-frf")


@click.command("diagnose")
@click.argument("store", type=click.Path(dir_okay=False))
@click.argument("run", default="last")
@click.option("--format", "fmt", type=click.Choice(["json", "table"]), default="table",
              show_default=True, help="The diagnosis object as JSON, or its ranking as a table.")
@guarded
def command(store, run, fmt):
    """Re-run the fit RUN of STORE (a run id, a unique prefix, or 'last') with each candidate
    effect added; print the verdict (adequate | missing-effect | unexplained) and the ranking."""
    from beltid.report.diagnosis import diagnosis_table

    r, d = rerun_diagnosis(store, run)
    a = r["attrs"]
    if fmt == "table":
        click.echo(f"run {r['run_id']} ({a.get('command')}, model {a.get('model')})")
        click.echo(diagnosis_table(d), nl=False)
    else:
        click.echo(json.dumps(d, indent=2))
