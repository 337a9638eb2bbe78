"""The Python API (beltid.api, exposed as ``import beltid``): the operations take paths,
DataFrames or arrays, return the result type, raise the CLI's exceptions, and give the numbers
the command line prints."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import beltid
from beltid.cli.main import cli

DATA = Path(__file__).resolve().parents[2] / "data" / "paper-5pk1200"
FREQS = DATA / "span_frequencies.csv"
MODAL = DATA / "longitudinal_modal.csv"


def test_fit_ei_from_path_and_dataframe_agree_with_equation_11():
    r = beltid.fit_ei(str(FREQS), model="span")
    assert r.success and r.parameters["EI"].unit == "N m^2/rib"
    df = pd.read_csv(FREQS, comment="#")
    r2 = beltid.fit_ei(df, model="span")
    assert r2.parameters["EI"].value == pytest.approx(r.parameters["EI"].value, rel=1e-12)
    # independent reference: least squares of equation (11) in f, by a scalar minimiser
    from scipy.optimize import minimize_scalar

    cfg = beltid.load_config()
    rho, L, ribs = (cfg["belt"]["mass_per_length_kg_m"], cfg["rig"]["center_distance_m"],
                    cfg["belt"]["ribs"])
    F, i, f = df["tension_N"].to_numpy(), df["mode"].to_numpy(), df["frequency_Hz"].to_numpy()

    def sse(EI):
        model = np.sqrt(EI / rho * (np.pi * i**2 / (2 * L**2)) ** 2 + F / rho * (i / (2 * L)) ** 2)
        return float(np.sum((f - model) ** 2))

    EI = minimize_scalar(sse, bounds=(1e-5, 1.0), method="bounded",
                         options={"xatol": 1e-10}).x
    assert r.parameters["EI"].value * ribs == pytest.approx(EI, rel=1e-4)


def test_result_frames_and_dict():
    r = beltid.fit_longitudinal(str(MODAL))
    par = r.to_frame()
    assert {"name", "value", "std", "unit"} <= set(par.columns)
    assert set(par["name"]) >= {"EA", "cA"}
    ea = par.set_index("name").loc["EA"]
    assert ea["unit"] == "N/rib" and ea["value"] == pytest.approx(r.parameters["EA"].value)
    res = r.to_frame("residuals")
    assert len(res) == r.n_points and {"measured", "model", "residual"} <= set(res.columns)
    d = r.to_dict()
    assert d["parameters"]["EA"]["value"] == pytest.approx(ea["value"])
    with pytest.raises(KeyError):
        r.to_frame("no-such-table")


def test_api_equals_cli_numbers():
    """The CLI calls the same functions: its JSON carries the API's numbers."""
    out = CliRunner().invoke(cli, ["fit-longitudinal", str(MODAL), "--format", "json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    r = beltid.fit_longitudinal(str(MODAL))
    for name in ("EA", "cA"):
        assert d["parameters"][name]["value"] == pytest.approx(r.parameters[name].value, rel=1e-12)
        assert d["parameters"][name]["std"] == pytest.approx(r.parameters[name].std, rel=1e-12)


def test_bad_input_raises_the_cli_exception(tmp_path):
    bad = pd.DataFrame({"tension_N": [198.0, 396.0], "mode": [1, 1]})
    with pytest.raises(beltid.InputError, match="frequency_Hz"):
        beltid.fit_ei(bad, model="span")
    assert issubclass(beltid.InputError, ValueError)
    with pytest.raises(beltid.InputError):
        beltid.fit_ei(str(FREQS), model="span", set=["belt.no_such_key=1"])


def test_circle_fit_from_arrays_recovers_a_known_sdof():
    """A single hysteretic mode H = A/(w_r^2 - w^2 + i eta w_r^2): the circle fit on arrays."""
    fr, eta, A = 62.0, 0.006, 1.0
    f = np.linspace(55.0, 69.0, 561)
    w, wr = 2 * np.pi * f, 2 * np.pi * fr
    H = A / (wr**2 - w**2 + 1j * eta * wr**2)
    r = beltid.circle_fit((f, H), bands=[(58.0, 66.0)])
    fit = r.artifacts["fits"][0]
    assert fit.frequency_Hz == pytest.approx(fr, rel=1e-4)
    assert fit.loss_factor == pytest.approx(eta, rel=0.02)


def test_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    """The README's Python example, executed as it stands there (from the repository root)."""
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    blocks = readme.split("```python")[1:]
    assert blocks, "README has no ```python example"
    code = blocks[0].split("```")[0]
    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - the documented example itself
    assert "r" in ns and ns["r"].parameters


def test_worker_start_up_imports_neither_pandas_nor_the_fitting_layer():
    """What a drive worker process needs to set up (the config, the drive options, the model
    module) imports neither pandas nor scipy.optimize: the workers start while the fitting
    process reads its input (beltid.models.drive.start_pool), and every import they do not need
    is CPU they take from it on a 2-core machine. Also: the readers are still reachable as
    ``beltid.io.<name>`` (imported on first use)."""
    code = ("import sys\n"
            "from beltid.io.config import load_config\n"
            "from beltid.models.drive import drive_options, warm_up_worker\n"
            "drive_options(load_config(None))\n"
            "print(sorted(m for m in ('pandas', 'scipy.optimize') if m in sys.modules))\n"
            "import beltid.io\n"
            "print(beltid.io.read_frequencies.__module__, 'pandas' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["[]", "beltid.io.readers True"]
