"""fit-frf --model drive: the linearised drive's receptance against ``beltid simulate frf --model
drive`` (a system built with alpha, beta in it, linearised and expanded by beltid.ancf.frf: not
the fit's code path); EI, alpha, beta recovered from noisy synthetic drive FRFs made that way;
--jobs 2 gives the numbers of --jobs 1; --diagnose finds a hidden added mass; --start-from takes
its starts from stored fit-ei and fit-rayleigh runs and refuses bad ones (exit 2 naming store and
run); bad inputs exit 2."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.io import load_config
from beltid.io.types import FRF

ELEMENTS = 24                                      # few elements: fast (data and fit alike)
EI_TRUE, ALPHA_TRUE, BETA_TRUE = 1.1e-2, 5.0, 3e-4  # per rib N m^2, 1/s, s (config: 9.6e-3, 2.8, 1.8e-4)
TENSIONS = (198.0, 396.0)
RHO, L = 0.096, 0.515
TRUTH = [f"simulator.elements={ELEMENTS}", f"belt.EI_Nm2_per_rib={EI_TRUE}",
         f"belt.alpha_1_s={ALPHA_TRUE}", f"belt.beta_s={BETA_TRUE}"]
DATA = "data/paper-5pk1200"


def simulated(lines=100, noise=0.0, seed=2, tensions=TENSIONS, elements=ELEMENTS, hidden=()):
    """Drive FRFs of ``beltid simulate frf --model drive`` at the true parameters (first three
    upper-span modes) with ``elements`` belt elements, with complex-log noise of ``noise`` per
    part; ``hidden``: further config settings of the truth the fit is not told (an effect)."""
    from beltid.models.solutions import run_frf

    cfg = load_config(None, TRUTH + [f"simulator.elements={elements}"] + list(hidden))
    rng = np.random.default_rng(seed)
    out = []
    for F in tensions:
        f1 = np.sqrt(F / RHO) / (2 * L)
        r = run_frf(cfg, "drive", tension_N=F, fmin=0.6 * f1, fmax=3.4 * f1, lines=lines)
        for fr in r.extra["frfs"]:
            H = np.array(fr["re"]) + 1j * np.array(fr["im"])
            H = H * np.exp(noise * (rng.standard_normal(lines) + 1j * rng.standard_normal(lines)))
            out.append(FRF(np.array(fr["frequency_Hz"]), H, "receptance", F, fr["sensor"], None,
                           "simulate frf --model drive"))
    return out


def write_table(path, frfs):
    rows = ["frequency_Hz,re,im,tension_N,sensor"]
    for fr in frfs:
        rows += [f"{f:.12g},{h.real:.12g},{h.imag:.12g},{fr.tension_N:g},{fr.sensor}"
                 for f, h in zip(fr.frequency_Hz, fr.H)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def clean_table(tmp_path_factory):
    return write_table(tmp_path_factory.mktemp("drive") / "frf.csv", simulated(lines=60))


def test_receptance_and_derivatives_match_simulate():
    from beltid.models.drive_frf import DriveFRFModel, drive_receptance
    from beltid.models.solutions import run_frf

    cfg = load_config(None, TRUTH)
    F, f = 396.0, np.linspace(40.0, 220.0, 90)
    r = run_frf(cfg, "drive", tension_N=F, fmin=40.0, fmax=220.0, lines=90)
    sensors = dict(cfg["rig"]["sensor_positions_m"])
    m = DriveFRFModel(cfg, force_at_m=cfg["rig"]["excitation_position_m"], sensors=sensors)
    (H, d), = m.receptances([(F, f, list(sensors))], EI_Nm2=5 * EI_TRUE, alpha_1_s=ALPHA_TRUE,
                            beta_s=BETA_TRUE, derivatives=True)
    for j, name in enumerate(sensors):
        ref = r.series[f"frf_{name}"]["H"]
        assert np.max(np.abs(np.log(H[j] / ref))) < 1e-7, name
    # the exact alpha/beta derivatives against central differences of the receptance (steps
    # where truncation and the ~1e-9 round-off of the modal expansion are both below 1e-5)
    prep = next(iter(m.prepared.values()))
    for name, key, h in (("alpha", "alpha_1_s", 1e-2), ("beta", "beta_s", 1e-6)):
        kw = {"alpha_1_s": ALPHA_TRUE, "beta_s": BETA_TRUE}
        hi, lo = dict(kw), dict(kw)
        hi[key] += h
        lo[key] -= h
        fd = (drive_receptance(prep, f, **hi) - drive_receptance(prep, f, **lo)) / (2 * h)
        assert np.max(np.abs(fd - d[name])) < 3e-5 * np.max(np.abs(d[name])), name
    # d H/d EI by two statics: against a central difference with a 10x larger step
    EI = 5 * EI_TRUE
    Hp, Hm = (m.receptances([(F, f, list(sensors))], EI_Nm2=EI * (1 + s), alpha_1_s=ALPHA_TRUE,
                            beta_s=BETA_TRUE)[0] for s in (1e-3, -1e-3))
    fd = (Hp - Hm) / (2e-3 * EI)
    assert np.max(np.abs(fd - d["EI"])) < 2e-3 * np.max(np.abs(d["EI"]))
    m.close()


def test_parameters_recovered_from_noisy_drive_frfs():
    from beltid.identify.frf_fit import fit_frf

    r = fit_frf(simulated(lines=100, noise=0.02), load_config(None, []), {}, model="drive",
                elements=ELEMENTS)
    assert r.success, r.message
    p = r.parameters
    for name, true in (("EI", EI_TRUE), ("alpha", ALPHA_TRUE), ("beta", BETA_TRUE)):
        assert abs(p[name].value - true) < 4 * p[name].std, (name, p[name])
        assert p[name].std < 0.03 * true, (name, p[name])
    # started from the circle-fit estimates, which for the drive are far off (equation (11))
    assert r.extra["start"]["source"] == "circle fit"
    assert abs(r.extra["start"]["EI"] / EI_TRUE - 1) > 0.1
    for g in r.groups:     # misfit = the noise: 0.02 Np -> 0.174 dB rms
        assert 0.13 < g["rms_dB"] < 0.22
    fit = r.extra["fit"]
    assert fit["model"] == "linearised ANCF drive" and fit["elements"] == ELEMENTS
    assert 0 < fit["statics"] <= 2 * len(TENSIONS) * fit["evaluations"]


@pytest.mark.slow   # 13-19 s: a full drive refit per candidate
def test_diagnose_finds_a_hidden_added_mass_on_the_drive():
    """fit-frf --model drive --diagnose on drive FRFs made by the simulator (not the fit's code
    path) with a 30 g point mass at the excitation point that the fitted model is not told of
    (1 % noise, one tension, two sensors): added-mass comes first, clearly better, brings the
    misfit to the noise, and the mass comes back within 3 sigma and 1 %."""
    from beltid import api

    frfs = simulated(lines=80, noise=0.01, tensions=(396.0,),
                     hidden=["effects.added-mass={mass_kg=0.03}"])
    r = api.fit_frf(frfs, model="drive", diagnose=True, elements=ELEMENTS)
    d = r.extra["diagnosis"]
    assert d["verdict"] == "missing-effect" and d["best"] == "added-mass", d["summary"]
    best = d["candidates"][0]
    assert best["effect"] == "added-mass" and best["clearly_better"]
    m = best["parameters"]["added-mass.mass_kg"]
    assert abs(m["value"] - 0.03) < 3 * m["std"] and abs(m["value"] / 0.03 - 1) < 0.01, m
    # the baseline misses by far more than the noise (0.01 Np ~ 0.09 dB), the refit does not
    assert r.rms_residual > 10 * best["rms_residual"] and best["rms_residual"] < 0.12


def _fit(*args):
    return CliRunner().invoke(cli, ["fit-frf", *map(str, args)])


def test_cli_jobs_2_gives_the_numbers_of_jobs_1(clean_table):
    out = []
    for jobs in (1, 2):
        r = _fit(clean_table, "--model", "drive", "--elements", ELEMENTS, "--jobs", jobs,
                 "--format", "json")
        assert r.exit_code == 0, r.output
        out.append(json.loads(r.stdout))
    for name in ("EI", "alpha", "beta"):
        a, b = (d["parameters"][name] for d in out)
        assert a["value"] == pytest.approx(b["value"], rel=1e-10) and a["std"] == pytest.approx(
            b["std"], rel=1e-6)
    assert out[1]["fit"]["jobs"] == 2 and out[0]["fit"]["jobs"] == 1
    # noise-free FRFs of the same model: the truth to round-off
    assert out[0]["parameters"]["EI"]["value"] == pytest.approx(EI_TRUE, rel=1e-6)
    assert out[0]["parameters"]["beta"]["value"] == pytest.approx(BETA_TRUE, rel=1e-5)


def _span_frfs(tmp_path):
    from tests.identify.test_frf_fit import synthetic
    from tests.identify.test_frf_fit import write_table as write_span

    return write_span(tmp_path / "span.csv", synthetic(noise=0.01, lines=80))


def test_start_from_stored_fit_ei_and_fit_rayleigh_runs(tmp_path):
    from beltid.store import list_runs

    store = tmp_path / "s.h5"
    for args in (["fit-ei", f"{DATA}/span_frequencies.csv", "--model", "span"],
                 ["fit-rayleigh", f"{DATA}/span_damping.csv", "--model", "span"]):
        r = CliRunner().invoke(cli, args + ["--store", str(store)])
        assert r.exit_code == 0, r.output
    runs = {x["command"]: x for x in list_runs(store)}
    frf = _span_frfs(tmp_path)
    cfg = "rig.excitation_position_m=0.03"
    r = _fit(frf, "--set", cfg, "--start-from", store, "--format", "json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    st = d["start"]
    assert st["EI"] == runs["fit-ei"]["parameters"]["EI"]["value"]
    assert st["alpha"] == runs["fit-rayleigh"]["parameters"]["alpha"]["value"]
    assert st["beta"] == runs["fit-rayleigh"]["parameters"]["beta"]["value"]
    assert st["source"] == "store"
    assert runs["fit-ei"]["run_id"] in st["sources"]["EI"] and "fit-ei" in st["sources"]["EI"]
    assert runs["fit-rayleigh"]["run_id"] in st["sources"]["beta"]
    assert "start of EI from store" in r.stderr
    # the same minimum as from the circle-fit starts
    r0 = _fit(frf, "--set", cfg, "--format", "json")
    d0 = json.loads(r0.stdout)
    for name in ("EI", "alpha", "beta"):
        assert d["parameters"][name]["value"] == pytest.approx(d0["parameters"][name]["value"],
                                                               rel=1e-5)
    # one run given: only its parameter from the store, the others from the circle fits
    rid = runs["fit-ei"]["run_id"]
    r = _fit(frf, "--set", cfg, "--start-from", f"{store}:{rid}", "--format", "json")
    assert r.exit_code == 0, r.output
    st = json.loads(r.stdout)["start"]
    assert st["sources"]["alpha"] == "circle fit" and rid in st["sources"]["EI"]


def test_start_from_bad_inputs_exit_2(tmp_path):
    from beltid.result import FitResult
    from beltid.store import list_runs, write_run

    frf = _span_frfs(tmp_path)
    cfg = ["--set", "rig.excitation_position_m=0.03"]
    store = tmp_path / "s.h5"
    r = _fit(frf, *cfg, "--start-from", store)                  # no such store
    assert r.exit_code == 2 and "s.h5" in r.stderr and "--start-from" in r.stderr
    r = CliRunner().invoke(cli, ["fit-ei", f"{DATA}/span_frequencies.csv", "--model", "span",
                                 "--store", str(store)])
    assert r.exit_code == 0, r.output
    write_run(store, FitResult(command="fit-ei", model="string", message="no EI"))
    r = CliRunner().invoke(cli, ["fit-frf", str(frf), *cfg, "--store", str(store)])
    assert r.exit_code == 0, r.output
    ei_run, no_ei, frf_run = (x["run_id"] for x in list_runs(store))
    r = _fit(frf, *cfg, "--start-from", f"{store}:{frf_run}")     # a run of another command
    assert r.exit_code == 2 and frf_run in r.stderr and "fit-frf run" in r.stderr
    assert "s.h5" in r.stderr
    r = _fit(frf, *cfg, "--start-from", f"{store}:{no_ei}")       # a fit-ei run without EI
    assert r.exit_code == 2 and no_ei in r.stderr and "has no EI" in r.stderr
    r = _fit(frf, *cfg, "--start-from", f"{store}:nosuchrun")     # no such run
    assert r.exit_code == 2 and "nosuchrun" in r.stderr and "s.h5" in r.stderr
    r = _fit(frf, *cfg, "--start-from", store, "--start-from", f"{store}:{ei_run}")
    assert r.exit_code == 2 and "EI is given twice" in r.stderr
    empty = tmp_path / "e.h5"
    CliRunner().invoke(cli, ["fit-frf", str(frf), *cfg, "--store", str(empty)])
    r = _fit(frf, *cfg, "--start-from", empty)                     # neither command in it
    assert r.exit_code == 2 and "no successful fit-ei or fit-rayleigh run" in r.stderr


def test_drive_bad_inputs_exit_2(clean_table, tmp_path):
    r = _fit(clean_table, "--model", "drive", "--elements", 4)
    assert r.exit_code == 2 and "--elements" in r.stderr
    r = _fit(clean_table, "--model", "drive", "--elements", ELEMENTS, "--jobs", 0)
    assert r.exit_code == 2 and "--jobs" in r.stderr
    text = clean_table.read_text().splitlines()
    bad = tmp_path / "sensor.csv"
    bad.write_text("\n".join(text[:1] + [ln.replace(",sixth", ",middle") for ln in text[1:]])
                   + "\n")
    r = _fit(bad, "--model", "drive", "--elements", ELEMENTS)
    row = next(i for i, ln in enumerate(text, start=1) if ln.endswith(",sixth"))
    assert r.exit_code == 2 and "sensor.csv" in r.stderr
    assert f"column 'sensor', row {row}" in r.stderr and "middle" in r.stderr
    r = _fit(clean_table, "--model", "drive", "--elements", ELEMENTS, "--effect",
             "end-restraint")                                       # span only
    assert r.exit_code == 2 and "end-restraint" in r.stderr
