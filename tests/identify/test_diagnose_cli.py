"""``beltid diagnose STORE [RUN]``: re-runs a stored fit from its provenance; the same diagnosis
object as the fitting command's --diagnose; a changed, missing or stdin input is exit 2."""

import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.diagnose import rerun_argv
from beltid.cli.main import cli


def run(*args, input=None):
    """As from a shell: the fitting commands store sys.argv as the run's command line."""
    old = sys.argv
    sys.argv = ["beltid", *args]
    try:
        return CliRunner().invoke(cli, list(args), input=input)
    finally:
        sys.argv = old


def _write(path, scale=0.96, seed=1):
    rng = np.random.default_rng(seed)
    F = np.repeat([198.0, 297, 396, 495, 594, 693], 3)
    i = np.tile([1, 2, 3], 6)
    L, rho, EI = 0.515, 0.096, 0.048
    f = np.sqrt(EI / rho * (np.pi * i**2 / (2 * L**2)) ** 2 + scale * F / rho * (i / (2 * L)) ** 2)
    s = 2e-4 * f
    path.write_text("tension_N,mode,frequency_Hz,uncertainty_Hz\n" + "".join(
        f"{a:g},{b},{v:.5f},{u:.5f}\n" for a, b, v, u in zip(F, i, f + s * rng.standard_normal(18), s)))


def test_rerun_argv_drops_outputs_and_replaces_config():
    a = rerun_argv(["beltid", "fit-ei", "f.csv", "--store", "s.h5", "--plot=x.png", "--format",
                    "table", "--config", "c.toml", "--diagnose", "--effect", "end-restraint"], "/tmp/c2.toml")
    assert a == ["fit-ei", "f.csv", "--config", "/tmp/c2.toml", "--effect", "end-restraint",
                 "--diagnose", "--format", "json"]


def test_diagnose_store_run_matches_fit_and_checks_inputs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "f.csv")
    r = run("fit-ei", "f.csv", "--model", "string", "--effect", "bending-stiffness",
            "--store", "s.h5", "--diagnose", "--format", "json")
    assert r.exit_code == 0, r.output
    direct = json.loads(r.stdout)["diagnosis"]
    r = run("diagnose", "s.h5", "--format", "json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert {"verdict", "baseline", "candidates", "patterns"} <= set(d)
    assert set(d["baseline"]) >= {"effects", "rms_residual", "aicc", "n_points"}
    c = d["candidates"][0]
    assert {"effect", "rms_residual", "delta_aicc", "parameters", "plausible", "clearly_better",
            "note"} <= set(c)
    assert d["verdict"] == direct["verdict"] == "missing-effect" and d["best"] == "tension-offset"
    assert d["baseline"]["rms_residual"] == pytest.approx(direct["baseline"]["rms_residual"])
    t = run("diagnose", "s.h5", "last", "--format", "table")
    assert t.exit_code == 0 and "candidates (best first)" in t.stdout and "missing-effect" in t.stdout
    # a changed input is bad input
    _write(tmp_path / "f.csv", seed=2)
    r = run("diagnose", "s.h5")
    assert r.exit_code == 2 and "has changed" in r.stderr and "f.csv" in r.stderr
    (tmp_path / "f.csv").unlink()
    r = run("diagnose", "s.h5")
    assert r.exit_code == 2 and "missing" in r.stderr


def test_diagnose_of_a_stdin_run_is_exit_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "f.csv")
    r = run("fit-ei", "-", "--model", "string", "--store", "s.h5", input=(tmp_path / "f.csv").read_text())
    assert r.exit_code == 0, r.output
    r = run("diagnose", "s.h5")
    assert r.exit_code == 2 and "standard input" in r.stderr


@pytest.mark.parametrize("extra, said", [(["--no-such-option"], "cannot be run again"),
                                          (["--effect", "gone-plugin"], "unknown effect")])
def test_diagnose_of_a_run_that_no_longer_parses_is_exit_2_without_usage(tmp_path, monkeypatch,
                                                                          extra, said):
    """A stored command line with an option the program no longer has, or an effect whose
    plugin is gone: exit 2 naming what fails, not another command's usage text."""
    import h5py

    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "f.csv")
    r = run("fit-ei", "f.csv", "--model", "string", "--store", "s.h5")
    assert r.exit_code == 0, r.output
    with h5py.File(tmp_path / "s.h5", "r+") as h:
        g = h["runs"][next(iter(h["runs"]))]
        g.attrs["argv"] = json.dumps(json.loads(g.attrs["argv"]) + extra)
    for cmd in ("diagnose", "plan"):
        r = run(cmd, "s.h5")
        assert r.exit_code == 2, (cmd, r.output)
        assert said in r.stderr and "Usage:" not in r.stderr + r.stdout, (cmd, r.stderr)


def test_diagnose_of_a_run_that_is_not_a_fit_is_exit_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = run("simulate", "modes", "--model", "span", "--store", "s.h5")
    assert r.exit_code == 0, r.output
    r = run("diagnose", "s.h5")
    assert r.exit_code == 2 and "only the fits" in r.stderr, r.stderr
