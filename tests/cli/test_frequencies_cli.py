"""``beltid frequencies``: span natural frequencies from free-response CSVs, the frequencies table on
standard output, and the frequencies | fit-ei pipe."""

import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.signal import damped_sinusoids
from beltid.io import read_csv, read_frequencies
from tests.conftest import write_csv

HEADER = "tension_N,sensor,mode,frequency_Hz,uncertainty_Hz"
F198 = np.array([45.3, 90.5, 135.7])       # published span frequencies at 198 N
Z198 = np.array([0.007, 0.017, 0.015])
A = np.array([2e-3, 1e-3, 6e-4])
PH = np.array([0.1, 1.0, -2.0])


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)


def response(path, F=F198, *, T=0.5, fs=5000.0, noise=1e-5, seed=0, mid_node=True):
    """A span free response: quarter span sees modes 1-3, mid-span (a node of mode 2) modes 1 and 3."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * fs)) / fs
    q = damped_sinusoids(t, F, Z198, 0.7 * A, PH) + noise * rng.standard_normal(t.size)
    keep = [0, 2] if mid_node else [0, 1, 2]
    m = damped_sinusoids(t, F[keep], Z198[keep], A[keep], PH[keep]) + noise * rng.standard_normal(t.size)
    return write_csv(path, {"time_s": t, "disp_quarter_m": q, "disp_mid_m": m})


@pytest.fixture
def resp(tmp_path):
    return response(tmp_path / "span_198N.csv")


def test_csv_is_a_frequencies_table(resp):
    r = run("frequencies", resp, "--tension-N", 198, "--format", "csv")
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[0] == HEADER
    tb = read_frequencies("-", table=read_csv("-", data=r.stdout.encode(), source="-"))
    assert len(tb) == 5 and set(tb.tension_N) == {198.0}
    got = {(s, m): (f, u) for s, m, f, u in zip(tb.sensor, tb.mode, tb.frequency_Hz, tb.uncertainty_Hz)}
    assert set(got) == {("quarter", 1), ("quarter", 2), ("quarter", 3), ("mid", 1), ("mid", 3)}
    for (s, m), (f, u) in got.items():
        assert abs(f - F198[m - 1]) < 5 * u and 0 < u < 0.05


def test_table_and_json(resp):
    r = run("frequencies", resp, "--tension-N", 198)
    assert r.exit_code == 0, r.output
    assert "5 natural frequencies from 1 record" in r.stdout and "quarter" in r.stdout
    r = run("frequencies", resp, "--tension-N", 198, "--format", "json", "--modes", 2)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["command"] == "frequencies" and d["success"] is True
    rows = d["frequencies"]
    assert {(x["sensor"], x["mode"]) for x in rows} == {("quarter", 1), ("quarter", 2), ("mid", 1)}
    assert all({"frequency_Hz", "uncertainty_Hz", "damping_ratio", "snr"} <= set(x) for x in rows)
    # the mid sensor misses mode 2 (its node): a warning on stderr, not in the data
    assert "mid" in r.stderr and "mode(s) 2" in r.stderr


def test_stdin_and_pipe_into_fit_ei(resp):
    text = resp.read_text()
    r = run("frequencies", "-", "--tension-N", 198, "--format", "csv", input=text)
    assert r.exit_code == 0, r.output
    assert r.stdout.splitlines()[0] == HEADER and len(r.stdout.splitlines()) == 6
    r2 = run("fit-ei", "-", "--model", "string", "--format", "json", input=r.stdout)
    assert r2.exit_code == 0, r2.output
    assert json.loads(r2.stdout)["n_points"] == 5


def test_manifest_two_tensions_sensor_choice_plot_and_store(tmp_path):
    response(tmp_path / "r198.csv", seed=1)
    F297 = np.array([54.5, 109.3, 163.8])
    response(tmp_path / "r297.csv", F297, seed=2)
    man = tmp_path / "span.toml"
    man.write_text('[[specimen]]\nfile = "r198.csv"\ntension_N = 198\n'
                   '[[specimen]]\nfile = "r297.csv"\ntension_N = 297\n')
    png, store = tmp_path / "spectra.png", tmp_path / "runs.h5"
    r = run("frequencies", "--manifest", man, "--sensor", "quarter", "--format", "csv",
            "--plot", png, "--store", store)
    assert r.exit_code == 0, r.output
    tb = read_frequencies("-", table=read_csv("-", data=r.stdout.encode(), source="-"))
    assert sorted(zip(tb.tension_N, tb.mode)) == [(198, 1), (198, 2), (198, 3), (297, 1), (297, 2), (297, 3)]
    assert set(tb.sensor) == {"quarter"}
    f297 = tb.frequency_Hz[tb.tension_N == 297]
    assert np.allclose(f297, F297, atol=0.05)
    assert png.read_bytes()[:4] == b"\x89PNG"
    with h5py.File(store, "r") as h:
        (run_id,) = list(h["runs"])
        g = h["runs"][run_id]
        assert g.attrs["command"] == "frequencies"
        assert "frequency" in g["measured"] and len(g["series"]) == 2


def test_harmonic_numbering_of_a_mid_span_sensor_alone(resp):
    r = run("frequencies", resp, "--tension-N", 198, "--sensor", "mid", "--format", "csv",
            "--numbering", "harmonic")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()[1:]
    assert [ln.split(",")[2] for ln in lines] == ["1", "3"]
    # harmonic is the default without a config (issue 23); rank shifts mode 3 onto "2", and says so
    r = run("frequencies", resp, "--tension-N", 198, "--sensor", "mid", "--format", "csv")
    assert [ln.split(",")[2] for ln in r.stdout.splitlines()[1:]] == ["1", "3"]
    r = run("frequencies", resp, "--tension-N", 198, "--sensor", "mid", "--format", "csv",
            "--numbering", "rank")
    assert [ln.split(",")[2] for ln in r.stdout.splitlines()[1:]] == ["1", "2"]
    assert "numbered by rank" in r.stderr


def test_bad_input_exit_2_naming_the_file(tmp_path, resp):
    # NaN in a response column: file, column and line
    t = np.arange(200) / 2000.0
    y = np.sin(2 * np.pi * 45 * t)
    bad = tmp_path / "bad.csv"
    write_csv(bad, {"time_s": t, "disp_mid_m": y})
    lines = bad.read_text().splitlines()
    lines[10] = lines[10].split(",")[0] + ",nan"
    bad.write_text("\n".join(lines) + "\n")
    r = run("frequencies", bad, "--tension-N", 198)
    assert r.exit_code == 2 and "bad.csv" in r.stderr and "disp_mid_m" in r.stderr and r.stdout == ""
    # a constant sensor: file and sensor
    flat = write_csv(tmp_path / "flat.csv", {"time_s": t, "disp_mid_m": np.full(t.size, 1e-3)})
    r = run("frequencies", flat, "--tension-N", 198)
    assert r.exit_code == 2 and "flat.csv" in r.stderr and "sensor 'mid'" in r.stderr
    # too short
    short = write_csv(tmp_path / "short.csv", {"time_s": t[:20], "disp_mid_m": y[:20]})
    r = run("frequencies", short, "--tension-N", 198)
    assert r.exit_code == 2 and "short.csv" in r.stderr and "too short" in r.stderr
    # no response column
    nodisp = write_csv(tmp_path / "nodisp.csv", {"time_s": t, "force_N": y})
    r = run("frequencies", nodisp, "--tension-N", 198)
    assert r.exit_code == 2 and "nodisp.csv" in r.stderr and "disp_<sensor>_m" in r.stderr
    # stdin that is not a response
    r = run("frequencies", "-", "--tension-N", 198, input="time_s,disp_mid_m\n0,1\n")
    assert r.exit_code == 2 and "'-'" in r.stderr
    for args, needle in [
        ((resp,), "needs the span force"),
        ((resp, "--tension-N", 198, "--tension-N", 297), "--tension-N given 2 times"),
        ((resp, "--tension-N", -5), "-5.0 is outside its range [0.001, 1e6] N"),
        ((resp, "--tension-N", 198, "--sensor", "sixth"), "disp_sixth_m"),
        ((resp, "--tension-N", 198, "--fmin", 100, "--fmax", 50), "--fmax"),
        ((resp, "--tension-N", 198, "--fmax", 1e5), "Nyquist"),
        ((resp, "--tension-N", 198, "--plot", tmp_path / "x.gif"), "figure must end"),
        ((tmp_path / "missing.csv", "--tension-N", 198), "missing.csv"),
        ((), "no input"),
    ]:
        r = run("frequencies", *args)
        assert r.exit_code == 2, (args, r.output)
        assert needle in r.stderr, (args, r.stderr)


def test_nothing_above_the_noise_floor_exit_3(tmp_path):
    t = np.arange(2000) / 2000.0
    noise = write_csv(tmp_path / "noise.csv",
                      {"time_s": t, "disp_mid_m": 1e-5 * np.random.default_rng(5).standard_normal(t.size)})
    store = tmp_path / "runs.h5"
    r = run("frequencies", noise, "--tension-N", 198, "--format", "csv", "--store", store)
    assert r.exit_code == 3, r.output
    assert "no natural frequency" in r.stderr and not store.exists()


def test_t_start_option(tmp_path):
    fs, t0 = 5000.0, 0.1
    t = np.arange(3000) / fs
    y = np.where(t >= t0, damped_sinusoids(t, F198, Z198, A, PH, t_ref=t0), 0.0)
    y = y + 1e-5 * np.random.default_rng(21).standard_normal(t.size)
    p = write_csv(tmp_path / "pretrigger.csv", {"time_s": t, "disp_quarter_m": y})
    r = run("frequencies", p, "--tension-N", 198, "--t-start", t0, "--format", "csv")
    assert r.exit_code == 0, r.output
    f = [float(ln.split(",")[3]) for ln in r.stdout.splitlines()[1:]]
    assert np.allclose(f, F198, atol=0.02)
