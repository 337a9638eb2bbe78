"""``beltid fit-rayleigh``: the published table, the frf | circle-fit | fit-rayleigh pipe, the store,
plots, and bad inputs (exit 2 naming file, column and row)."""

import json

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from tests.conftest import DATA, write_csv
from tests.identify.test_rayleigh import closed_form

PUBLISHED = DATA / "span_damping.csv"
L, RHO, EI = 0.515, 0.096, 0.048


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)


def test_published_table_json_csv_plot_store(tmp_path):
    store, png = tmp_path / "r.h5", tmp_path / "r.png"
    r = run("fit-rayleigh", PUBLISHED, "--model", "span", "--format", "json", "--plot", png,
            "--store", store)
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    a, b = d["parameters"]["alpha"], d["parameters"]["beta"]
    assert a["unit"] == "1/s" and b["unit"] == "s" and a["value"] >= 0 and b["value"] > 0
    assert -1 <= d["correlation_alpha_beta"] <= 1
    assert len(d["residuals"]) == 36 and {"tension_N", "mode", "sensor"} <= set(d["residuals"][0])
    assert "unweighted" in d["fit"]["weights"] and "correlation" in r.stderr
    assert png.stat().st_size > 10_000
    with h5py.File(store) as f:
        (run_id,) = list(f["runs"])
        assert f["runs"][run_id].attrs["command"] == "fit-rayleigh"
    c = run("fit-rayleigh", PUBLISHED, "--format", "csv")
    assert c.exit_code == 0 and "alpha" in c.stdout


def test_from_store_takes_EI_and_records_the_source(tmp_path):
    store = tmp_path / "s.h5"
    r = run("fit-ei", DATA / "span_frequencies.csv", "--model", "span", "--store", store)
    assert r.exit_code == 0, r.stderr
    r = run("fit-rayleigh", PUBLISHED, "--from-store", store, "--format", "json", "--store", store)
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    src = d["material_source"]["EI"]
    assert "store" in src["source"] and "fit-ei" in src["source"]
    assert src["value_per_rib"] != pytest.approx(9.6e-3, rel=1e-6)
    # the stored EI is per rib: the same fit with it given by --set has the same alpha and beta
    # (a whole-belt value taken as per rib would be 5x too stiff: beta 3x smaller)
    ei = json.loads(run("fit-ei", DATA / "span_frequencies.csv", "--model", "span", "--format",
                        "json").stdout)["parameters"]["EI"]["value"]
    assert src["value_per_rib"] == pytest.approx(ei, rel=1e-12)
    assert d["material_whole_belt"]["EI"] == pytest.approx(5 * ei, rel=1e-12)
    direct = json.loads(run("fit-rayleigh", PUBLISHED, "--set", f"belt.EI_Nm2_per_rib={ei!r}",
                            "--format", "json").stdout)
    for name in ("alpha", "beta"):
        assert d["parameters"][name]["value"] == pytest.approx(direct["parameters"][name]["value"],
                                                               rel=1e-9)
    with h5py.File(store) as f:
        last = sorted(f["runs"])[-1]
        prov = json.loads(f["runs"][last].attrs["input_files"])
    assert any(p.get("command") == "fit-ei" and p.get("parameter") == "EI" for p in prov)
    r = run("fit-rayleigh", PUBLISHED, "--from-store", f"{store}:nosuchrun")
    assert r.exit_code == 2 and "nosuchrun" in r.stderr


def shaker_csv(path, tension, alpha, beta, seed=0):
    """Force/response record of the bare pinned span at two lasers by modal superposition
    (sine modes, damping ratios from the closed form), force 10-400 Hz, noise everywhere."""
    fs, T = 2000.0, 40.0
    rng = np.random.default_rng(seed)
    n = int(fs * T)
    f = np.fft.rfftfreq(n, 1 / fs)
    X = rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)
    X[(f < 10) | (f > 400)] = 0
    force = np.fft.irfft(X, n)
    force /= force.std()
    xf = 0.0258
    w = 2 * np.pi * f
    cols = {"time_s": np.arange(n) / fs, "force_N": force + 0.02 * rng.standard_normal(n)}
    for name, from_right in (("quarter", 0.12875), ("sixth", 0.08583)):
        xs = L - from_right
        H = np.zeros(f.size, complex)
        for k in (1, 2, 3, 4, 5):
            kk = k * np.pi / L
            wk = np.sqrt((EI * kk**4 + tension * kk**2) / RHO)
            xi = closed_form(tension, k, alpha, beta)
            H += np.sin(kk * xs) * np.sin(kk * xf) / (RHO * L / 2) / (wk**2 - w**2 + 2j * xi * wk * w)
        y = np.fft.irfft(np.fft.rfft(force) * H, n)
        cols[f"disp_{name}_m"] = y + 0.02 * y.std() * rng.standard_normal(n)
    write_csv(path, cols)
    return path


def test_the_pipe_of_the_issue(tmp_path):
    alpha, beta = 15.0, 1.5e-3
    ts = shaker_csv(tmp_path / "ts.csv", 396.0, alpha, beta)
    r1 = run("frf", ts, "--tension-N", "396", "--segment-s", "5", "--format", "csv")
    assert r1.exit_code == 0, r1.stderr
    r2 = run("circle-fit", "-", "--modes", "3", "--format", "csv", input=r1.stdout)
    assert r2.exit_code == 0, r2.stderr
    assert len(r2.stdout.strip().splitlines()) == 1 + 6
    r3 = run("fit-rayleigh", "-", "--model", "span", "--set", "rig.transducer_mass_kg=0",
             "--format", "json", input=r2.stdout)
    assert r3.exit_code == 0, r3.stderr
    d = json.loads(r3.stdout)
    assert "one tension only" in r3.stderr
    assert "weighted by 1/damping_ratio_std" in d["fit"]["weights"]
    a, b = d["parameters"]["alpha"], d["parameters"]["beta"]
    # one tension: alpha and beta rest on three modes; the circle fit's leakage bias is a few %
    assert a["value"] == pytest.approx(alpha, rel=0.25) and b["value"] == pytest.approx(beta, rel=0.25)


@pytest.mark.parametrize("rows, column, row, what", [
    ("198,quarter,1,0.007\n297,left,1,0.005\n", "sensor", 4, "'left' is not in the config"),
    ("198,quarter,1,0.007\n297,quarter,1,-0.005\n", "damping_ratio", 4, "-0.005"),
    ("198,quarter,1,0.007\n297,quarter,1,nan\n", "damping_ratio", 4, "nan"),
    ("198,quarter,1,0.007\n198,sixth,1,0.006\n", "tension_N", 3, "one tension"),
], ids=["unknown-sensor", "negative", "nan", "one-tension-one-mode"])
def test_bad_tables_exit_2_naming_file_column_row(tmp_path, rows, column, row, what):
    p = tmp_path / "bad.csv"
    p.write_text("# damping\ntension_N,sensor,mode,damping_ratio\n" + rows)
    r = run("fit-rayleigh", p)
    assert r.exit_code == 2, r.stdout
    assert "bad.csv" in r.stderr and f"column '{column}'" in r.stderr and f"row {row}" in r.stderr
    assert what in r.stderr, r.stderr
    assert r.stdout == ""


def test_missing_column_and_bad_options(tmp_path):
    p = tmp_path / "nomode.csv"
    p.write_text("tension_N,sensor,damping_ratio\n198,quarter,0.007\n")
    r = run("fit-rayleigh", p)
    assert r.exit_code == 2 and "nomode.csv" in r.stderr and "column 'mode'" in r.stderr
    r = run("fit-rayleigh", PUBLISHED, "--effect", "clamp-compliance")
    assert r.exit_code == 2 and "clamp-compliance" in r.stderr
    r = run("fit-rayleigh", PUBLISHED, "--plot", tmp_path / "x.gif")
    assert r.exit_code == 2 and "--plot" in r.stderr


def test_frf_route_on_the_published_table_says_how_it_ran_and_stores(tmp_path):
    """--method frf: circle fits of the model's expected H1; the result names the route, keeps
    the modal route beside it, and the per-tension runs say which FRF solver ran."""
    store = tmp_path / "r.h5"
    r = run("fit-rayleigh", PUBLISHED, "--model", "span", "--method", "frf", "--format", "json",
            "--store", store, "--averages", "4")
    assert r.exit_code == 0, r.stderr
    assert "--averages applies to --method frf-time only" in r.stderr      # not silently dropped
    d = json.loads(r.stdout)
    assert d["method"] == "frf" and "frf route" in d["message"]
    routes = d["routes"]
    assert set(routes) >= {"modal", "frf", "frf_minus_modal_damping_ratio_at_frf_optimum"}
    for n in ("alpha", "beta"):
        a, m = routes["frf"][n], routes["modal"][n]
        # the two routes differ by the circle fit's error, well inside the fit's uncertainty
        assert abs(a["value"] - m["value"]) <= a["std"], (n, a, m)
    runs = d["frf_runs"]
    assert {x["tension_N"] for x in runs} == {198.0, 297.0, 396.0, 495.0, 594.0, 693.0}
    assert all(x["frf_solver"]["solver"] in ("modal", "reduced") and x["t_end_s"] is None
               for x in runs)
    with h5py.File(store) as f:
        (run_id,) = list(f["runs"])
        assert f["runs"][run_id].attrs["command"] == "fit-rayleigh"
