"""Every command-line option has a help text, every public API function documents each of its
parameters, and ``-v`` turns on real logging on standard error."""

from __future__ import annotations

import inspect
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

import beltid
from beltid.cli.main import cli

DATA = Path(__file__).resolve().parents[2] / "data" / "paper-5pk1200"


def _commands(group, prefix=()):
    for name, cmd in group.commands.items():
        yield prefix + (name,), cmd
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, prefix + (name,))


@pytest.mark.parametrize("path, cmd", list(_commands(cli)), ids=lambda x: " ".join(x)
                         if isinstance(x, tuple) else "")
def test_every_option_has_help(path, cmd):
    assert (cmd.help or "").strip(), f"beltid {' '.join(path)} has no help text"
    ctx = click.Context(cmd, info_name=path[-1])
    undocumented = [p.opts[0] for p in cmd.params
                    if isinstance(p, click.Option) and not p.hidden
                    and not (p.get_help_record(ctx) or ("", ""))[1].strip()]
    assert not undocumented, f"beltid {' '.join(path)}: options without help: {undocumented}"


@pytest.mark.parametrize("name", beltid.api.__all__)
def test_every_api_parameter_is_documented(name):
    fn = getattr(beltid.api, name)
    doc = inspect.getdoc(fn) or ""
    assert doc, f"beltid.{name} has no docstring"
    missing = [p for p in inspect.signature(fn).parameters
               if p not in ("options",) and f"``{p}``" not in doc and f"{p}" not in doc.split()]
    assert not missing, f"beltid.{name}: parameters not named in the docstring: {missing}"


def test_verbose_logs_on_stderr_only():
    args = ["fit-ei", str(DATA / "span_frequencies.csv"), "--model", "span", "--format", "json"]
    quiet = CliRunner().invoke(cli, args)
    loud = CliRunner().invoke(cli, ["-v", *args])
    assert quiet.exit_code == loud.exit_code == 0
    assert quiet.stdout == loud.stdout                     # data unchanged by -v
    assert "INFO beltid.api" not in quiet.stderr
    assert "INFO beltid.api: fit-ei: 18 point(s)" in loud.stderr
