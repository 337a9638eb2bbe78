"""``beltid frf``: FRF tables from force/response time series (H1/H2) and from UFF files."""

import io
import json

import numpy as np
import pandas as pd
import scipy.signal
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.io.types import FRF
from beltid.io.uff import read_uff, write_uff
from tests.conftest import write_csv
from tests.signal.test_h1 import simulate, two_dof

FS = 512.0


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)


@pytest.fixture(scope="module")
def ts_csv(tmp_path_factory):
    """time_s,force_N,disp_drive_m,disp_tip_m of the 2-DOF system (31.2, 88.8 Hz), 120 s."""
    s = two_dof()
    force, xs, _ = simulate(s, FS, 120.0, output_noise=0.02, seed=7)
    t = np.arange(force.size) / FS
    p = tmp_path_factory.mktemp("ts") / "shaker_396N.csv"
    return write_csv(p, {"time_s": t, "force_N": force, "disp_drive_m": xs[0],
                         "disp_tip_m": xs[1]}, comment="# shaker test, 396 N")


def frame(text):
    return pd.read_csv(io.StringIO(text))


def test_csv_table_two_sensors(ts_csv):
    r = run("frf", ts_csv, "--tension-N", 396, "--segment-s", 10, "--format", "csv")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[0] == "frequency_Hz,re,im,tension_N,sensor,coherence,force_band,window"
    df = frame(r.stdout)
    assert set(df.sensor) == {"drive", "tip"} and set(df.tension_N) == {396}
    per = df.groupby("sensor").size()
    assert per["drive"] == per["tip"] == 2560  # 0.1 Hz lines from 0.1 to 256 Hz
    d = df[df.sensor == "drive"]
    k = int(np.argmax(np.hypot(d.re, d.im)))
    assert abs(d.frequency_Hz.iloc[k] - 31.24) < 0.1
    assert d.coherence.between(0, 1).all()
    assert "segments of 10 s" in r.stderr and "line spacing 0.1 Hz" in r.stderr


def test_one_sensor_output_file_json_table_plot(ts_csv, tmp_path):
    out = tmp_path / "frf.csv"
    r = run("frf", ts_csv, "--sensor", "tip", "--segment-s", 10, "--estimator", "h2",
            "-o", out, "--plot", tmp_path / "frf.png")
    assert r.exit_code == 0, r.output
    assert r.stdout == ""  # csv went to the file
    # one sensor: its name is kept (circle-fit reports it instead of '-')
    assert out.read_text().splitlines()[0] == "frequency_Hz,re,im,sensor,coherence,force_band,window"
    assert set(frame(out.read_text()).sensor) == {"tip"}
    assert (tmp_path / "frf.png").stat().st_size > 10_000
    r = run("frf", ts_csv, "--sensor", "tip", "--segment-s", 10, "--sensor-from-columns")
    assert r.stdout.splitlines()[0] == "frequency_Hz,re,im,sensor,coherence,force_band,window"
    cf = run("circle-fit", "-", "--band", "29:33.5", "--format", "csv", input=out.read_text())
    assert cf.exit_code == 0, cf.output
    assert set(frame(cf.stdout).sensor) == {"tip"}
    j = json.loads(run("frf", ts_csv, "--segment-s", 20, "--format", "json").stdout)
    assert j["settings"]["df_Hz"] == pytest.approx(0.05) and len(j["frfs"]) == 2
    assert j["frfs"][0]["unit"] == "m/N" and len(j["frfs"][0]["re"]) == 5120
    t = run("frf", ts_csv, "--segment-s", 20, "--format", "table").stdout
    assert "H1" in t and "drive" in t and "tip" in t


def test_velocity_channel_is_converted_to_receptance(tmp_path):
    s = two_dof()
    force, xs, tfs = simulate(s, FS, 60.0, seed=8)
    t = np.arange(force.size) / FS
    vel = np.gradient(xs[0], 1 / FS)
    p = write_csv(tmp_path / "vel.csv", {"time_s": t, "force_N": force, "vel_drive_m_s": vel})
    r = run("frf", p, "--segment-s", 10)
    assert r.exit_code == 0, r.output
    df = frame(r.stdout)
    k = int(np.argmax(np.hypot(df.re, df.im)))
    assert abs(df.frequency_Hz[k] - 31.24) < 0.1
    # against the exact receptance of the simulated system: np.gradient's central difference
    # has the response i sin(w dt)/dt instead of i w, so the converted FRF is the exact one times
    # sin(w dt)/(w dt); away from the peaks (no leakage bias) the median ratio is 1 to the
    # random error (~1 %)
    f = df.frequency_Hz.to_numpy()
    H = df.re.to_numpy() + 1j * df.im.to_numpy()
    _, h = scipy.signal.freqz(*tfs[0], worN=f, fs=FS)
    wdt = 2 * np.pi * f / FS
    ratio = np.abs(H) / (np.abs(h) * np.sin(wdt) / wdt)
    band = ((f > 5) & (f < 25)) | ((f > 40) & (f < 80))
    assert np.median(ratio[band]) == pytest.approx(1.0, abs=0.02)
    # at the peak: within the leakage bias (5 lines per half-power band: -5 %) and the noise
    assert 0.90 < ratio[k] < 1.05


def test_uff_conversion_both_ways(tmp_path):
    f = np.linspace(1, 300, 300)
    w = 2 * np.pi * f
    H = 1 / ((2 * np.pi * 62.5) ** 2 - w**2 + 0.01j * (2 * np.pi * 62.5) ** 2)
    write_uff(tmp_path / "in.uff", [FRF(f, 1j * w * H, kind="mobility", tension_N=198.0,
                                        sensor="quarter")])
    r = run("frf", tmp_path / "in.uff")
    assert r.exit_code == 0, r.output
    df = frame(r.stdout)
    assert list(df.columns) == ["frequency_Hz", "re", "im", "tension_N", "sensor"]
    assert set(df.sensor) == {"quarter"}  # the one sensor's name is kept
    np.testing.assert_allclose(df.re + 1j * df.im, H, rtol=1e-9)  # mobility -> receptance
    r = run("frf", tmp_path / "in.uff", "-o", tmp_path / "out.unv")
    assert r.exit_code == 0, r.output
    back = read_uff(tmp_path / "out.unv")  # the written UFF holds the same receptance
    assert len(back) == 1 and back[0].tension_N == 198.0
    np.testing.assert_allclose(back[0].frequency_Hz, f, rtol=1e-9)
    np.testing.assert_allclose(back[0].H, H, rtol=1e-6)


@pytest.mark.parametrize("args, where", [
    (["missing.csv"], "missing.csv"),
    (["{ts}", "--segment-s", "1000"], "shaker_396N.csv"),
    (["{ts}", "--sensor", "mid"], "shaker_396N.csv"),
    (["{ts}", "--window", "nosuchwindow"], "shaker_396N.csv"),
    (["{ts}", "--plot", "fig.jpg"], "fig.jpg"),
    (["{bad}"], "noforce.csv"),
])
def test_bad_input_exit_2_names_the_file(ts_csv, tmp_path, monkeypatch, args, where):
    monkeypatch.chdir(tmp_path)  # a regressed check would write fig.jpg here, not into the tree
    bad = write_csv(tmp_path / "noforce.csv", {"time_s": np.arange(100) / 100.0,
                                               "disp_a_m": np.zeros(100)})
    args = [a.format(ts=ts_csv, bad=bad) for a in args]
    r = run("frf", *args)
    assert r.exit_code == 2, r.output
    assert where in r.stderr and r.stdout == ""


def test_fmax_and_its_hidden_old_name(ts_csv):
    r = run("frf", ts_csv, "--segment-s", 10, "--fmax", 100)
    assert r.exit_code == 0, r.output
    f = frame(r.stdout).frequency_Hz
    assert f.max() <= 100 and f.max() > 99
    old = run("frf", ts_csv, "--segment-s", 10, "--f-max-Hz", 100)
    assert old.exit_code == 0 and old.stdout == r.stdout
    h = run("frf", "--help").stdout
    assert "--fmax" in h and "--f-max-Hz" not in h and "--sensor-from-columns" not in h
    assert "default is csv" in " ".join(h.split())
    bad = run("frf", ts_csv, "--fmax", 100, "--f-max-Hz", 90)
    assert bad.exit_code == 2 and "--fmax" in bad.stderr and bad.stdout == ""


def test_store_keeps_the_frf_run(ts_csv, tmp_path):
    from beltid.store.hdf5 import list_runs

    store = tmp_path / "runs.h5"
    r = run("frf", ts_csv, "--tension-N", 396, "--segment-s", 10, "--store", store)
    assert r.exit_code == 0, r.output
    assert "stored run" in r.stderr
    runs = list_runs(store)
    assert len(runs) == 1 and runs[0]["command"] == "frf"
    import h5py

    with h5py.File(store, "r") as f:
        g = f["runs"][runs[0]["run_id"]]
        ser = g["series"]
        assert sorted(ser) == ["frf_0_drive", "frf_1_tip"]
        df = frame(r.stdout)
        d = df[df.sensor == "drive"]
        np.testing.assert_array_equal(ser["frf_0_drive"]["frequency_Hz"][()], d.frequency_Hz)
        np.testing.assert_allclose(ser["frf_0_drive"]["H_re"][()], d.re, rtol=1e-15)
        np.testing.assert_allclose(ser["frf_0_drive"]["H_im"][()], d.im, rtol=1e-15)
        doc = json.loads(g.attrs["result_json"])
        assert doc["settings"]["estimator"] == "h1" and doc["frfs"][0]["tension_N"] == 396
    # bad input: nothing stored
    bad = run("frf", ts_csv, "--window", "nosuchwindow", "--store", store)
    assert bad.exit_code == 2 and len(list_runs(store)) == 1
    nofolder = run("frf", ts_csv, "-o", tmp_path / "no" / "frf.csv", "--store", store)
    assert nofolder.exit_code == 2 and "frf.csv" in nofolder.stderr and len(list_runs(store)) == 1
