"""``beltid circle-fit``: damping table from FRF tables / UFF, and the frf | circle-fit pipe."""

import io
import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.io import read_damping, read_frequencies
from tests.conftest import write_csv
from tests.signal.test_circle_fit import SPAN_396, hyst
from tests.signal.test_h1 import simulate, two_dof

HEADER = "tension_N,sensor,mode,frequency_Hz,damping_ratio,damping_ratio_std,loss_factor"


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """frf table: 2 tensions x 2 sensors of the span-like 3-mode receptance (modes scaled with
    tension), exact, in long format."""
    f = np.arange(20.0, 320.0, 0.05)
    cols = {k: [] for k in ("frequency_Hz", "re", "im", "tension_N")}
    sensors = []
    truth = {}
    for T in (198.0, 396.0):
        scale = np.sqrt(T / 396.0)
        modes = [(fr * scale, eta, A) for fr, eta, A in SPAN_396]
        for s, g in (("quarter", 1.0), ("sixth", 0.7)):
            H = hyst(f, [(fr, eta, g * A) for fr, eta, A in modes])
            cols["frequency_Hz"].append(f)
            cols["re"].append(H.real)
            cols["im"].append(H.imag)
            cols["tension_N"].append(np.full(f.size, T))
            sensors += [s] * f.size
            for m, (fr, eta, _) in enumerate(modes, start=1):
                truth[(T, s, m)] = (fr, eta / 2)
    p = tmp_path_factory.mktemp("frf") / "campaign.csv"
    data = {k: np.concatenate(v) for k, v in cols.items()}
    with open(p, "w") as fh:
        fh.write("# span FRFs\nfrequency_Hz,re,im,tension_N,sensor\n")
        for i in range(len(sensors)):
            fh.write(f"{float(data['frequency_Hz'][i])!r},{float(data['re'][i])!r},"
                     f"{float(data['im'][i])!r},"
                     f"{data['tension_N'][i]:g},{sensors[i]}\n")
    return p, truth


def test_csv_one_row_per_tension_sensor_mode(campaign):
    path, truth = campaign
    r = run("circle-fit", path, "--format", "csv")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0] == HEADER and len(lines) == 1 + 12
    df = pd.read_csv(io.StringIO(r.stdout))
    assert not df.duplicated(["tension_N", "sensor", "mode"]).any()
    for row in df.itertuples():
        fr, xi = truth[(row.tension_N, row.sensor, row.mode)]
        assert abs(row.damping_ratio / xi - 1) < 0.02  # neighbour-mode distortion (see tests)
        assert abs(row.frequency_Hz / fr - 1) < 1e-3
        assert row.loss_factor == pytest.approx(2 * row.damping_ratio)
    # the CSV is a damping table and a frequencies table for the next steps
    p = path.parent / "damping.csv"
    p.write_text(r.stdout)
    assert len(read_damping(p)) == 12 and len(read_frequencies(p)) == 12


def test_bands_modes_json_table_plot_store(campaign, tmp_path):
    path, truth = campaign
    r = run("circle-fit", path, "--modes", 2, "--format", "json")
    d = json.loads(r.stdout)
    assert d["command"] == "circle-fit" and len(d["circle_fits"]) == 8
    assert {c["mode"] for c in d["circle_fits"]} == {1, 2}
    r = run("circle-fit", path, "--band", "40:50", "--band", "85:95", "--format", "csv")
    # 40:50 holds mode 1 only at 198 N (44.2 Hz), 85:95 mode 2 at 198 N: at 396 N no peak inside
    assert r.exit_code == 2 and "no usable peak" in r.stderr and "396 N" in r.stderr
    full = pd.read_csv(path, comment="#")
    one = tmp_path / "396.csv"
    full[full.tension_N == 396].to_csv(one, index=False)
    r = run("circle-fit", one, "--band", "61:64", "--band", "121:130", "--band", "185:191",
            "--format", "csv")
    assert r.exit_code == 0, r.output
    df = pd.read_csv(io.StringIO(r.stdout))
    assert len(df) == 6 and list(df["mode"]) == [1, 2, 3, 1, 2, 3]
    for row in df.itertuples():
        fr, xi = truth[(396.0, row.sensor, row.mode)]
        assert abs(row.damping_ratio / xi - 1) < 0.02
    store = tmp_path / "res.h5"
    r = run("circle-fit", path, "--modes", 1, "--store", store, "--plot", tmp_path / "cf.png",
            "--damping", "viscous")
    assert r.exit_code == 0, r.output
    assert "damping_ratio" in r.stdout and "quarter" in r.stdout and "viscous" in r.stdout
    assert (tmp_path / "cf.png").stat().st_size > 10_000
    with h5py.File(store, "r") as h:
        (run_id,) = list(h["runs"])
        g = h["runs"][run_id]
        assert g.attrs["command"] == "circle-fit" and len(g["series"]) == 4
        assert json.loads(g.attrs["input_files"])[0]["path"].endswith("campaign.csv")
    h = run("history", store)
    assert "circle-fit" in h.stdout


def test_pipe_frf_to_circle_fit_with_clirunner(tmp_path):
    s = two_dof()
    fs = 512.0
    force, xs, _ = simulate(s, fs, 200.0, output_noise=0.02, seed=9)
    ts = write_csv(tmp_path / "ts.csv", {"time_s": np.arange(force.size) / fs, "force_N": force,
                                         "disp_drive_m": xs[0]})
    a = run("frf", ts, "--tension-N", 297, "--segment-s", 20, "--format", "csv")
    assert a.exit_code == 0, a.output
    b = run("circle-fit", "-", "--modes", 2, "--damping", "viscous", "--format", "csv",
            input=a.stdout)
    assert b.exit_code == 0, b.output
    df = pd.read_csv(io.StringIO(b.stdout))
    assert list(df["mode"]) == [1, 2] and set(df.tension_N) == {297}
    assert set(df.sensor) == {"drive"}  # one sensor: frf keeps its name
    np.testing.assert_allclose(df.frequency_Hz, s["fn"], rtol=2e-3)
    # leakage bias of mode 1 (10 lines per half-power band): +1.5 %, plus the random error
    np.testing.assert_allclose(df.damping_ratio, s["xi"], rtol=0.04)


def test_real_shell_pipe(tmp_path):
    s = two_dof()
    fs = 512.0
    force, xs, _ = simulate(s, fs, 120.0, output_noise=0.02, seed=10)
    ts = write_csv(tmp_path / "ts.csv", {"time_s": np.arange(force.size) / fs, "force_N": force,
                                         "disp_drive_m": xs[0], "disp_tip_m": xs[1]})
    exe = str(Path(sys.executable).with_name("beltid"))  # this venv's console script
    p1 = subprocess.Popen([exe, "frf", str(ts), "--tension-N", "396", "--segment-s", "10",
                           "--format", "csv"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p2 = subprocess.run([exe, "circle-fit", "-", "--modes", "2", "--format", "csv"],
                        stdin=p1.stdout, capture_output=True, text=True, timeout=120)
    p1.stdout.close()
    assert p1.wait(timeout=120) == 0
    assert p2.returncode == 0, p2.stderr
    lines = p2.stdout.splitlines()
    assert lines[0] == HEADER and len(lines) == 5  # 2 sensors x 2 modes


def test_bad_input_exit_2_names_the_file(tmp_path):
    f = np.linspace(10, 100, 400)
    flat = write_csv(tmp_path / "flat.csv", {"frequency_Hz": f, "re": 1e-5 + 0 * f,
                                             "im": -1e-9 * f})
    r = run("circle-fit", flat)
    assert r.exit_code == 2 and "flat.csv" in r.stderr and "no resonance peak" in r.stderr
    r = run("circle-fit", tmp_path / "missing.csv")
    assert r.exit_code == 2 and "missing.csv" in r.stderr
    nore = write_csv(tmp_path / "nore.csv", {"frequency_Hz": f, "im": f})
    r = run("circle-fit", nore)
    assert r.exit_code == 2 and "nore.csv" in r.stderr and "'re'" in r.stderr
    r = run("circle-fit", flat, "--band", "40-50")
    assert r.exit_code == 2 and "--band" in r.stderr
    r = run("circle-fit", "-", input="frequency_Hz,re,im\n")
    assert r.exit_code == 2 and "'-'" in r.stderr
    notuff = tmp_path / "x.uff"
    notuff.write_text("hello\n")
    r = run("circle-fit", notuff)
    assert r.exit_code == 2 and "x.uff" in r.stderr
