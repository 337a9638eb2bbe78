"""fit-ei through the command line: formats, effects, diagnosis, store history, bad input."""

import json

import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA

FREQS = str(DATA / "span_frequencies.csv")


def run(*args, input=None):
    return CliRunner().invoke(cli, list(args), input=input)


def _eq11_fit():
    """EI per rib, its 1-sigma and the model frequencies of equation (11) fitted here to the
    published table by unweighted least squares (scipy, closed form written out): the reference
    the CLI's numbers are checked against."""
    import numpy as np
    from scipy.optimize import least_squares

    import pandas as pd

    d = pd.read_csv(FREQS, comment="#")
    F, i, f = (d[c].to_numpy(float) for c in ("tension_N", "mode", "frequency_Hz"))
    rho, L, ribs = 0.096, 0.515, 5

    def model(EI):
        return np.sqrt(EI * ribs / rho * (np.pi * i**2 / (2 * L**2)) ** 2 + F / rho * (i / (2 * L)) ** 2)

    def jac(x):   # d(f - model)/d EI in closed form: a difference Jacobian's 1e-8 error moves
        # the optimum of this badly fitting table (RMS 1.2 Hz) by ~1e-8 Hz in the residuals
        return -(ribs / rho * (np.pi * i**2 / (2 * L**2)) ** 2 / (2 * model(x[0])))[:, None]

    sol = least_squares(lambda x: f - model(x[0]), [1e-2], jac=jac, xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    EI = float(sol.x[0])
    J = sol.jac[:, 0]
    r = f - model(EI)
    std = float(np.sqrt(r @ r / (len(f) - 1) / (J @ J)))
    return EI, std, F, i, f, model(EI)


def test_span_json_and_residuals():
    r = run("fit-ei", FREQS, "--model", "span", "--format", "json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    EI, std, F, i, f, fm = _eq11_fit()
    p = d["parameters"]["EI"]
    assert p["unit"] == "N m^2/rib" and p["per_rib"] is True
    assert p["value"] == pytest.approx(EI, rel=1e-6)
    assert p["std"] == pytest.approx(std, rel=1e-4)
    assert p["whole_belt"] == pytest.approx(5 * p["value"]) and p["whole_belt_std"] == pytest.approx(5 * p["std"])
    assert d["n_points"] == 18 and len(d["residuals"]) == 18
    for row, Fk, ik, fk, mk in zip(d["residuals"], F, i, f, fm):
        assert (row["tension_N"], row["mode"]) == (Fk, ik)
        assert row["measured"] == pytest.approx(fk, rel=1e-12)
        assert row["model"] == pytest.approx(mk, rel=1e-8)
        assert row["residual"] == pytest.approx(fk - mk, abs=1e-8)
    assert d["rms_residual"]["value"] == pytest.approx(float(((f - fm) ** 2).mean() ** 0.5), rel=1e-6)


def test_loop_string_then_effects_error_history(tmp_path):
    store = str(tmp_path / "s.h5")
    assert run("fit-ei", FREQS, "--model", "string", "--store", store).exit_code == 0
    assert run("fit-ei", FREQS, "--model", "string", "--effect", "bending-stiffness", "--store", store).exit_code == 0
    r = run("fit-ei", FREQS, "--model", "span", "--set", "effects.tension-offset={dF_N=0.0}",
            "--store", store, "--plot", str(tmp_path / "ei.png"), "--diagnose")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "ei.png").stat().st_size > 10_000
    h = json.loads(run("history", store, "--format", "json").stdout)
    rms = [x["rms_residual"] for x in h]
    assert len(h) == 3 and rms[0] > rms[1] > rms[2]
    assert h[2]["effects"] == ["tension-offset"] and "tension-offset.scale" in h[2]["parameters"]


def test_stdin_pipe():
    """The table through standard input gives the file's numbers, as the documented CSV row
    name,value,std,unit,per_rib."""
    r = run("fit-ei", "-", "--format", "csv", input=open(FREQS).read())
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0] == "name,value,std,unit,per_rib"
    name, value, std, unit, per_rib = lines[1].split(",")
    EI, s, *_ = _eq11_fit()
    assert (name, unit, per_rib) == ("EI", "N m^2/rib", "true")
    assert float(value) == pytest.approx(EI, rel=1e-6) and float(std) == pytest.approx(s, rel=1e-4)
    f = json.loads(run("fit-ei", FREQS, "--format", "json").stdout)["parameters"]["EI"]
    assert float(value) == pytest.approx(f["value"], rel=1e-9)


@pytest.mark.parametrize("args,needle", [
    (["--effect", "clamp-compliance"], "does not apply to model 'span'"),
    (["--effect", "hysteretic-damping"], "does not change span natural frequencies"),
    (["--set", "belt.EJ=3"], "unknown key 'EJ'"),
])
def test_bad_options_exit_2(args, needle):
    r = run("fit-ei", FREQS, *args)
    assert r.exit_code == 2 and needle in r.stderr


def test_bad_table_exit_2(tmp_path):
    p = tmp_path / "f.csv"
    p.write_text("tension_N,mode,frequency_Hz\n198,1,45.3\n198,2,\n")
    r = run("fit-ei", str(p), "--store", str(tmp_path / "s.h5"))
    assert r.exit_code == 2 and "column 'frequency_Hz', row 3" in r.stderr
    assert not (tmp_path / "s.h5").exists()


def test_program_entry_point_exits_fast_with_everything_written(tmp_path):
    """``beltid`` (beltid.cli.main:main) ends the process without the interpreter's teardown:
    its status is the command's (0, and 2 for a missing file), standard output is complete
    through a pipe, and the store it wrote is closed and readable by ``beltid show``."""
    import subprocess
    import sys

    from tests.conftest import DATA

    prog = [sys.executable, "-c", "import sys; sys.argv[0] = 'beltid'; "
            "from beltid.cli.main import main; main()"]
    store = tmp_path / "runs.h5"
    r = subprocess.run(prog + ["fit-ei", str(DATA / "span_frequencies.csv"), "--store", str(store),
                               "--format", "csv"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[0].startswith("name,value,std,unit") and r.stdout.endswith("\n")
    assert "stored run" in r.stderr
    s = subprocess.run(prog + ["show", str(store)], capture_output=True, text=True, timeout=300)
    assert s.returncode == 0 and "fit-ei" in s.stdout, s.stderr
    bad = subprocess.run(prog + ["fit-ei", str(tmp_path / "missing.csv")], capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and "missing.csv" in bad.stderr
