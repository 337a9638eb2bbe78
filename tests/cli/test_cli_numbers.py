"""The main numbers the commands print, against closed forms computed here with numpy from the
published tables (not by the code under test): fit-ei's EI by the least squares of equation (11),
fit-longitudinal's per-specimen and joint EA and cA by equation (10), the clamp-compliance run by
the linearised form of (10) with L + dL; the drive model through the command line (small element
counts), with --jobs 2, and the time route's non-convergence as exit status 3."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA

SPAN = DATA / "span_frequencies.csv"
MODAL = DATA / "longitudinal_modal.csv"
L_SP, RHO, RIBS = 0.515, 0.096, 5
BELTID = Path(sys.executable).with_name("beltid")  # this venv's console script


def run_json(*args):
    r = CliRunner().invoke(cli, [*map(str, args), "--format", "json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def _table(path):
    lines = [ln for ln in Path(path).read_text().splitlines() if ln and not ln.startswith("#")]
    names = lines[0].split(",")
    vals = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    return {n: vals[:, j] for j, n in enumerate(names)}


def test_fit_ei_span_EI_is_the_least_squares_of_equation_11():
    """EI minimising sum (f - f11(EI))^2, by Newton on the normal equation with the analytic
    derivative df/dEI = a / (2 f), a = (pi i^2 / (2 L^2))^2 / rho; 1-sigma = sqrt(s^2 / sum J^2),
    s^2 = RSS / (n - 1)."""
    t = _table(SPAN)
    F, i, f = t["tension_N"], t["mode"], t["frequency_Hz"]
    a = (np.pi * i**2 / (2 * L_SP**2)) ** 2 / RHO
    b = F / RHO * (i / (2 * L_SP)) ** 2
    EI = 0.05
    for _ in range(50):
        fm = np.sqrt(a * EI + b)
        J = a / (2 * fm)
        EI += np.sum(J * (f - fm)) / np.sum(J * J)
    fm = np.sqrt(a * EI + b)
    J = a / (2 * fm)
    std = np.sqrt(np.sum((f - fm) ** 2) / (f.size - 1) / np.sum(J * J))
    d = run_json("fit-ei", SPAN, "--model", "span")
    p = d["parameters"]["EI"]
    assert p["whole_belt"] == pytest.approx(EI, rel=1e-6)
    assert p["value"] == pytest.approx(EI / RIBS, rel=1e-6)
    assert p["whole_belt_std"] == pytest.approx(std, rel=1e-3)
    assert d["rms_residual"]["value"] == pytest.approx(np.sqrt(np.mean((f - fm) ** 2)), rel=1e-6)


def test_fit_longitudinal_per_specimen_and_joint_against_equation_10():
    t = _table(MODAL)
    L, m, f, z = t["length_m"], t["mass_kg"], t["frequency_Hz"], t["damping_ratio"]
    w = 2 * np.pi * f
    d = run_json("fit-longitudinal", MODAL)
    for g, Li, mi, wi, zi in zip(d["groups"], L, m, w, z):
        assert g["parameters"]["EA"]["whole_belt"] == pytest.approx(wi**2 * mi * Li, rel=1e-12)
        assert g["parameters"]["cA"]["whole_belt"] == pytest.approx(2 * zi * mi * Li * wi, rel=1e-12)
    # joint: f_i = sqrt(EA) c_i, c_i = 1/(2 pi sqrt(m L_i)) -> EA = (sum c f / sum c^2)^2; then
    # delta_i = cA d_i, d_i = 1/(2 sqrt(EA m L_i)) -> cA = sum d delta / sum d^2
    c = 1 / (2 * np.pi * np.sqrt(m * L))
    EA = (np.sum(c * f) / np.sum(c * c)) ** 2
    dd = 1 / (2 * np.sqrt(EA * m * L))
    cA = np.sum(dd * z) / np.sum(dd * dd)
    assert d["parameters"]["EA"]["whole_belt"] == pytest.approx(EA, rel=2e-3)
    assert d["parameters"]["cA"]["whole_belt"] == pytest.approx(cA, rel=2e-3)
    # the published averages (docs/model.md §4.1): EA ~ 3.0e4 N/rib, cA ~ 4.1 N s/rib
    assert d["parameters"]["EA"]["value"] == pytest.approx(3.0e4, rel=0.03)
    assert d["parameters"]["cA"]["value"] == pytest.approx(4.1, rel=0.05)


def test_clamp_compliance_run_against_equation_10_with_extra_length():
    """The clamp-compliance run: its model frequencies are (10) with L + dL evaluated here from the
    reported EA and dL; EA and dL near where the linearised form of (10),
    1/(omega^2 m) = (L + dL)/EA (a straight line in L), puts them (the joint fit also weighs the damping ratios, which depend on
    EA (L + dL): 4 % on EA, 21 against 35 mm on dL for the published table); the fit beats the one
    without."""
    t = _table(MODAL)
    L, m, f = t["length_m"], t["mass_kg"], t["frequency_Hz"]
    y = 1 / ((2 * np.pi * f) ** 2 * m)
    slope, icpt = np.polyfit(L, y, 1)
    d = run_json("fit-longitudinal", MODAL, "--effect", "clamp-compliance")
    assert d["success"]
    EA = d["parameters"]["EA"]["whole_belt"]
    dL = d["parameters"]["clamp-compliance.dL_m"]["value"]
    model = [row["model"] for row in d["residuals"]]
    np.testing.assert_allclose(model, np.sqrt(EA / (m * (L + dL))) / (2 * np.pi), rtol=1e-9)
    assert EA == pytest.approx(1 / slope, rel=0.06)
    assert 0.0 < dL < icpt / slope  # positive; the damping ratios pull it below the line's 35 mm
    assert d["rms_residual"]["value"] < run_json("fit-longitudinal", MODAL)["rms_residual"]["value"]


# ----------------------------------------------------------------------------- drive model
def _short_table(tmp_path, tensions):
    t = _table(SPAN)
    sel = np.isin(t["tension_N"], tensions)
    p = tmp_path / "sub.csv"
    rows = [f"{F:g},{int(i)},{f:g}" for F, i, f in zip(t["tension_N"][sel], t["mode"][sel],
                                                      t["frequency_Hz"][sel])]
    p.write_text("tension_N,mode,frequency_Hz\n" + "\n".join(rows) + "\n")
    return p


@pytest.mark.slow
def test_fit_ei_drive_linear_route_through_cli_jobs_2_equals_serial(tmp_path):
    """16-element drive, two tensions: --jobs 2 gives the same EI as one job, and the fitted
    model frequencies are those of the reported residual table."""
    p = _short_table(tmp_path, [198.0, 693.0])
    one = run_json("fit-ei", p, "--model", "drive", "--elements", 16)
    two = run_json("fit-ei", p, "--model", "drive", "--elements", 16, "--jobs", 2)
    assert one["parameters"]["EI"] == two["parameters"]["EI"]
    r = one["residuals"]
    assert len(r) == 6
    for row in r:
        assert row["residual"] == pytest.approx(row["measured"] - row["model"], abs=1e-9)
    # the optimum, checked outside the fit: exact drive solves (no lattice) at the reported EI
    # give the reported model column, and moving EI by +-1 % of itself raises the RSS
    from beltid.io import load_config
    from beltid.models.drive import DriveFrequencySolver

    EI = one["parameters"]["EI"]["value"] * 5
    F = np.array([row["tension_N"] for row in r])
    m = np.array([row["mode"] for row in r])
    f = np.array([row["measured"] for row in r])
    s = DriveFrequencySolver(load_config(), elements=16, lattice=0)
    try:
        fm = s(F, m, EI)
        assert fm == pytest.approx(np.array([row["model"] for row in r]), rel=1e-6)
        rss = float(np.sum((f - fm) ** 2))
        for k in (0.99, 1.01):
            assert float(np.sum((f - s(F, m, k * EI)) ** 2)) > rss
    finally:
        s.close()


@pytest.mark.slow
def test_fit_ei_drive_time_route_undefined_first_evaluation_exits_3(tmp_path):
    """The 16-element drive's free response does not show every mode of the 198 N rows: the
    time route's first evaluation is NaN. That is non-convergence (exit 3, nothing stored), not
    an internal error (it was UnboundLocalError, exit 1)."""
    p = _short_table(tmp_path, [198.0])
    store = tmp_path / "s.h5"
    r = subprocess.run([str(BELTID), "fit-ei", str(p), "--model", "drive", "--method", "time",
                        "--elements", "16", "--store", str(store)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 3, r.stderr
    assert "free response did not show every" in r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not store.exists()
