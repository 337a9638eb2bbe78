"""The words of the command line agree with the tool (issue 25): no '%%' in any help, the
top-level help lists batch's exit 4, -v counts after the subcommand too, `show STORE -1` as
docs/data.md writes it, and `beltid effects` gives the start a fit really uses."""

import click
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA
from tests.structure.test_documented import _commands

FREQS = str(DATA / "span_frequencies.csv")


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


@pytest.mark.parametrize("path", [p for p, _ in _commands(cli)], ids=" ".join)
def test_help_has_no_doubled_percent(path):
    r = run(*path, "--help")
    assert r.exit_code == 0 and "%%" not in r.output


def test_top_level_help_lists_every_exit_status():
    out = " ".join(run("--help").output.split())
    for s in ("0 success", "2 bad input", "3 fit/solver not converged", "1 internal error",
              "130 interrupted", "4: at least one job failed"):
        assert s in out, s


def test_verbose_after_the_subcommand():
    before = run("-v", "fit-ei", FREQS, "--model", "span")
    after = run("fit-ei", FREQS, "--model", "span", "-v")
    assert before.exit_code == after.exit_code == 0
    assert "INFO beltid.api: fit-ei: 18 point(s)" in after.stderr
    assert before.stdout == after.stdout
    assert "INFO" not in run("fit-ei", FREQS, "--model", "span").stderr


def test_show_minus_one(tmp_path):
    store = tmp_path / "s.h5"
    assert run("fit-ei", FREQS, "--model", "string", "--store", store).exit_code == 0
    assert run("fit-ei", FREQS, "--model", "span", "--store", store).exit_code == 0
    last, minus = run("show", store, "last"), run("show", store, "-1")
    assert minus.exit_code == 0 and minus.stdout == last.stdout and "model span" in minus.stdout


def test_effects_lists_the_start_a_fit_uses():
    out = run("effects").stdout
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("EI  "))
    assert "start 0.0096 (config)" in line          # belt.EI_Nm2_per_rib of the built-in rig
    out = run("effects", "--set", "belt.EI_Nm2_per_rib=5e-3").stdout
    assert "start 0.005 (config)" in next(ln for ln in out.splitlines()
                                          if ln.strip().startswith("EI  "))
    assert "held at 0.0258 (config)" in out          # added-mass position: the excitation point
