"""Every virtual experiment's record goes into the matching fit unchanged and returns the
parameters it was made with (issue 23), through the command line as a user runs it:

* belt-weight decay (``simulate free --model belt-weight --records``) -> ``fit-longitudinal``:
  EA and cA of the ANCF specimen. The simulator's axial law is Green's (force EA eps |r'|,
  eps = (lam^2 - 1)/2), whose tangent stiffness at the static stretch lam under the weight is
  EA (3 lam^2 - 1)/2, and whose Kelvin-Voigt force gives cA lam^2; (10) identifies the tangent
  values at the test's working point, and the specimen's own mass adds rho L/3 to the weight.
  Closed forms, computed here, are the reference.
* shaker test (``data/examples/shaker_396N.csv``, made by ``simulate frf --method time``, see
  data/examples/make.py) -> ``frf`` -> ``circle-fit`` -> ``fit-rayleigh``: alpha, beta of the
  config within 2 sigma; the record was made without the transducer mass, which the Rayleigh
  model assumes: without ``--set rig.transducer_mass_kg=0`` the frequencies say so (warning), and
  beta came out 7 sigma low (9.9e-5 against 1.8e-4) before issue 23.
* the same record -> ``frf`` -> ``fit-frf``: EI, alpha, beta within 2 sigma.
* free response (``data/examples/resp_396N.csv``) -> ``frequencies`` -> ``fit-ei``: EI within
  2 sigma of the record's own error (its integrator's period error, from the closed-form period
  ratio of generalised-alpha, added to the fit's 1-sigma), modes numbered by physics.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest
import scipy.optimize
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.io.config import load_config, material
from tests.conftest import ROOT

EX = ROOT / "data" / "examples"
CFG = load_config()
MAT = material(CFG)
RIBS = CFG["belt"]["ribs"]


def run(*args, input=None):
    return CliRunner().invoke(cli, [str(a) for a in args], input=input, catch_exceptions=False)


def params(stdout):
    df = pd.read_csv(io.StringIO(stdout))
    return {r["name"]: (r["value"], r["std"]) for _, r in df.iterrows()}


@pytest.mark.slow
def test_belt_weight_decay_into_fit_longitudinal(tmp_path):
    rec = tmp_path / "bw.csv"
    r = run("simulate", "free", "--model", "belt-weight", "--records", rec, "--format", "csv")
    assert r.exit_code == 0, r.output
    assert "time_s,displacement_m" in rec.read_text()
    r = run("fit-longitudinal", rec, "--length-m", 0.3, "--mass-kg", 66.4, "--format", "csv")
    assert r.exit_code == 0, r.output
    got = params(r.stdout)
    EA, cA, rho, m, L = MAT["EA"], MAT["cA"], MAT["rho"], 66.4, 0.3
    lam = scipy.optimize.brentq(lambda x: EA * (x * x - 1) / 2 * x - m * 9.81, 1.0, 1.1)
    mass = 1.0 + rho * L / (3 * m)          # (10) neglects the specimen's mass
    EA_t = EA * (3 * lam**2 - 1) / 2 / mass / RIBS
    cA_t = cA * lam**2 / math.sqrt(mass) / RIBS
    # the decay fit of a noise-free record has a ~1e-8 std: the reference's own accuracy (the
    # 96-element specimen, the integrator) is the tolerance, 2e-4
    assert got["EA"][0] == pytest.approx(EA_t, rel=2e-4), (got["EA"], EA_t)
    assert got["cA"][0] == pytest.approx(cA_t, rel=2e-3), (got["cA"], cA_t)
    # and it is 1.3 % above the config's EA: the stiffening that the docs explain
    assert got["EA"][0] / (EA / RIBS) - 1 == pytest.approx(0.0128, abs=0.001)


@pytest.fixture(scope="module")
def frf_csv(tmp_path_factory):
    """The example shaker record's H1 with 9.2 s segments (0.11 Hz lines, 3 averages): the light
    first mode (half-power band 0.46 Hz) gets 4 lines."""
    out = tmp_path_factory.mktemp("frf") / "frf.csv"
    r = run("frf", EX / "shaker_396N.csv", "--tension-N", 396, "--segment-s", 9.2, "-o", out)
    assert r.exit_code == 0, r.output
    assert "force spectrum band" in r.stderr
    return out


def test_shaker_frf_circle_fit_fit_rayleigh_closes(frf_csv):
    cf = run("circle-fit", frf_csv, "--format", "csv")
    assert cf.exit_code == 0, cf.output
    table = pd.read_csv(io.StringIO(cf.stdout))
    assert list(table["mode"]) == [1, 2, 3]                       # 62.5 Hz is fitted, mode 1
    assert "searched only inside the force spectrum's band" in cf.stderr
    r = run("fit-rayleigh", "-", "--model", "span", "--set", "rig.transducer_mass_kg=0",
            "--format", "csv", input=cf.stdout)
    assert r.exit_code == 0, r.output
    got = params(r.stdout)
    for name, truth in (("alpha", 2.8), ("beta", 1.8e-4)):
        v, s = got[name]
        assert abs(v - truth) <= 2 * s, (name, v, s, truth)
    # as the pipe of the issue ran it: the model's transducer contradicts the record, said so
    r = run("fit-rayleigh", "-", "--model", "span", input=cf.stdout)
    assert r.exit_code == 0
    assert "WITHOUT the 20 g transducer" in r.stderr and "rig.transducer_mass_kg=0" in r.stderr


def test_shaker_frf_fit_frf_closes(tmp_path):
    out = tmp_path / "frf.csv"
    assert run("frf", EX / "shaker_396N.csv", "--tension-N", 396, "-o", out).exit_code == 0
    r = run("fit-frf", out, "--model", "span", "--format", "csv")
    assert r.exit_code == 0, r.output
    assert "of coherence below 0.5" in r.stderr          # the lines above the force band
    got = params(r.stdout)
    for name, truth in (("EI", CFG["belt"]["EI_Nm2_per_rib"]), ("alpha", 2.8), ("beta", 1.8e-4)):
        v, s = got[name]
        assert abs(v - truth) <= 2 * s, (name, v, s, truth)


def test_free_response_frequencies_fit_ei_closes():
    from beltid.models.free import integrator_frequency_ratio

    fr = run("frequencies", EX / "resp_396N.csv", "--tension-N", 396, "--modes", 3,
             "--config", ROOT / "configs" / "5pk1200.toml", "--format", "csv")
    assert fr.exit_code == 0, fr.output
    rows = pd.read_csv(io.StringIO(fr.stdout))
    # mid-span sits on mode 2's node: its 190.8 Hz is mode 3, as at the quarter sensor
    assert sorted(rows[rows.sensor == "mid"]["mode"]) == [1, 3]
    assert sorted(rows[rows.sensor == "quarter"]["mode"]) == [1, 2, 3]
    r = run("fit-ei", "-", "--model", "span", "--format", "csv", input=fr.stdout)
    assert r.exit_code == 0, r.output
    v, s = params(r.stdout)["EI"]
    EI = CFG["belt"]["EI_Nm2_per_rib"]
    # the record's own error: generalised-alpha at dt = 1e-5 s (data/examples/make.py) lengthens
    # the period of mode 3 by (1 - ratio); in (11) EI carries the share b k^4 / f^2 of f^2
    f3 = 190.8
    eps = 1.0 - float(integrator_frequency_ratio("generalized-alpha", 2 * np.pi * f3 * 1e-5, 0.8))
    L, rho = CFG["rig"]["center_distance_m"], MAT["rho"]
    share = MAT["EI"] / rho * (np.pi * 9 / (2 * L**2)) ** 2 / f3**2
    s_rig = 2 * eps / share * EI
    assert abs(v - EI) <= 2 * math.hypot(s, s_rig), (v, s, s_rig, EI)
