"""fit-longitudinal, history and show through click's runner and one real subprocess."""

import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA, write_csv

MODAL = str(DATA / "longitudinal_modal.csv")


def run(*args, input=None):
    return CliRunner().invoke(cli, list(args), input=input, catch_exceptions=False)


def _reference_joint_fit():
    """EA, cA (whole belt) and their 1-sigma for the published table, computed here: one EA and cA
    by weighted least squares of f_i = sqrt(EA/(m L_i))/(2 pi) and delta_i = cA/(2 sqrt(EA m L_i))
    (equation (10)), each group weighted by the RMS of its own residuals with n - 1 = 2 degrees of
    freedom (docs/model.md §4.1), covariance (J_w^T J_w)^-1 with a central-difference Jacobian."""
    from scipy.optimize import least_squares

    L, m = np.array([0.2, 0.3, 0.39]), 66.4
    f, z = np.array([16.9, 13.7, 12.5]), np.array([0.007, 0.0065, 0.005])

    def pred(x):
        return np.sqrt(x[0] / (m * L)) / (2 * np.pi), x[1] / (2 * np.sqrt(x[0] * m * L))

    def fun(x, sf=1.0, sz=1.0):
        fm, zm = pred(x)
        return np.r_[(f - fm) / sf, (z - zm) / sz]

    x = least_squares(lambda x: fun(x, 0.01, 1e-4), [1.5e5, 20.0], x_scale=[1e5, 10.0],
                      xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    fm, zm = pred(x)
    sf, sz = np.sqrt(np.sum((f - fm) ** 2) / 2), np.sqrt(np.sum((z - zm) ** 2) / 2)
    x = least_squares(lambda x: fun(x, sf, sz), x, x_scale=[1e5, 10.0], xtol=1e-15, ftol=1e-15,
                      gtol=1e-15).x
    J = np.column_stack([(fun(x + h, sf, sz) - fun(x - h, sf, sz)) / (2 * h[j])
                         for j, h in enumerate(np.diag(1e-6 * x))])
    std = np.sqrt(np.diag(np.linalg.inv(J.T @ J)))
    return x, std, L, m, f, z


def test_modal_table_json():
    r = run("fit-longitudinal", MODAL, "--format", "json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    x, std, L, m, f, z = _reference_joint_fit()
    EA, cA = d["parameters"]["EA"], d["parameters"]["cA"]
    assert EA["unit"] == "N/rib" and cA["unit"] == "N s/rib"
    assert EA["whole_belt"] == pytest.approx(x[0], rel=1e-8) and EA["value"] == pytest.approx(x[0] / 5, rel=1e-8)
    assert cA["whole_belt"] == pytest.approx(x[1], rel=1e-8)
    assert EA["whole_belt_std"] == pytest.approx(std[0], rel=1e-4)
    assert cA["whole_belt_std"] == pytest.approx(std[1], rel=1e-4)
    # per specimen: equation (10) itself, EA = omega0^2 m L, cA = 2 delta m L omega0 (per rib)
    assert len(d["groups"]) == 3
    for g, Li, fi, zi in zip(d["groups"], L, f, z):
        w0 = 2 * np.pi * fi
        assert g["parameters"]["EA"]["value"] == pytest.approx(w0**2 * m * Li / 5, rel=1e-12)
        assert g["parameters"]["cA"]["value"] == pytest.approx(2 * zi * m * Li * w0 / 5, rel=1e-12)
    assert d["n_points"] == 3 and len(d["residuals"]) == 3
    fm = np.sqrt(x[0] / (m * L)) / (2 * np.pi)
    assert np.array([row["residual"] for row in d["residuals"]]) == pytest.approx(f - fm, abs=1e-7)


def test_csv_format():
    r = run("fit-longitudinal", MODAL, "--format", "csv")
    lines = r.stdout.strip().splitlines()
    assert lines[0] == "name,value,std,unit,per_rib"
    assert lines[1].startswith("EA,") and lines[1].endswith(",N/rib,true")


def test_decay_files_store_history_and_plot(tmp_path, decay_files):
    store = tmp_path / "res.h5"
    args = ["fit-longitudinal"]
    for p, L in decay_files:
        args.append(str(p))
    for _, L in decay_files:
        args += ["--length-m", str(L)]
    args += ["--mass-kg", "66.4", "--ribs", "5", "--store", str(store)]
    r1 = run(*args, "--plot", str(tmp_path / "fig.png"))
    assert r1.exit_code == 0, r1.output
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    r2 = run(*args, "--effect", "clamp-compliance", "--format", "json")
    assert r2.exit_code == 0
    assert json.loads(r2.stdout)["run_id"]
    h = run("history", str(store))
    lines = [ln for ln in h.stdout.splitlines() if "fit-longitudinal" in ln]
    assert len(lines) == 2 and "clamp-compliance" in lines[1]
    s = run("show", str(store), "last")
    assert "clamp-compliance.dL_m" in s.stdout and "sha256" in s.stdout


def test_manifest(tmp_path, decay_files):
    m = tmp_path / "m.toml"
    m.write_text("ribs = 5\n" + "".join(
        f'[[specimen]]\nfile = "{p.name}"\nlength_m = {L}\nmass_kg = 66.4\n' for p, L in decay_files))
    r = run("fit-longitudinal", "--manifest", str(m), "--format", "json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["parameters"]["EA"]["value"] == pytest.approx(30400, rel=2e-3)


def test_stdin():
    r = run("fit-longitudinal", "-", "--format", "json", input=open(MODAL).read())
    assert r.exit_code == 0 and json.loads(r.stdout)["n_points"] == 3


@pytest.mark.parametrize("content,needle", [
    ("", "is empty"),
    ("length_m,mass_kg,frequency_Hz\n0.2,66.4,16.9\n", "neither a decay"),
    ("length_m,mass_kg,frequency_Hz,damping_ratio\n0.2,66.4,nan,0.007\n", "column 'frequency_Hz', row 2"),
    ("time_s,displacement_m\n0,1\n0.1,2\n0.1,3\n0.3,1\n0.4,1\n0.5,2\n0.6,1\n0.7,3\n0.8,1\n", "time_s"),
])
def test_bad_input_exit_2_nothing_stored(tmp_path, content, needle):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    store = tmp_path / "s.h5"
    r = CliRunner().invoke(cli, ["fit-longitudinal", str(p), "--length-m", "0.2", "--mass-kg", "66.4",
                                 "--store", str(store)])
    assert r.exit_code == 2, r.output
    assert needle in r.stderr and str(p) in r.stderr
    assert not store.exists()


def test_unknown_effect_exit_2():
    r = CliRunner().invoke(cli, ["fit-longitudinal", MODAL, "--effect", "magic"])
    assert r.exit_code == 2 and "unknown effect 'magic'" in r.stderr
    r = CliRunner().invoke(cli, ["fit-longitudinal", MODAL, "--effect", "end-restraint"])
    assert r.exit_code == 2 and "does not apply to model 'belt-weight'" in r.stderr


def test_non_decaying_record_exit_3(tmp_path):
    t = np.arange(4000) / 2000.0
    y = np.exp(0.2 * t) * np.cos(2 * np.pi * 15 * t)  # grows: not a free decay
    p = write_csv(tmp_path / "grow.csv", {"time_s": t, "displacement_m": y})
    store = tmp_path / "s.h5"
    r = CliRunner().invoke(cli, ["fit-longitudinal", str(p), "--length-m", "0.2", "--mass-kg", "66.4",
                                 "--store", str(store)])
    assert r.exit_code == 3, r.output
    assert "not converged" in r.stderr and not store.exists()


def test_installed_console_script_subprocess(tmp_path):
    exe = str(__import__("pathlib").Path(sys.executable).with_name("beltid"))  # this venv's script
    store = tmp_path / "s.h5"
    for _ in range(2):
        p = subprocess.run([exe, "fit-longitudinal", MODAL, "--format", "json", "--store", str(store)],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        assert "EA" in json.loads(p.stdout)["parameters"]
    h = subprocess.run([exe, "history", str(store), "--format", "json"], capture_output=True, text=True)
    assert len(json.loads(h.stdout)) == 2
    bad = subprocess.run([exe, "fit-longitudinal", str(tmp_path / "missing.csv")], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "does not exist" in bad.stderr
