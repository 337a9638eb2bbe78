"""``beltid compare`` and ``beltid history`` outputs against the runs they summarise, computed here
from the results written into the store (no PNG sizes): compare pairs the two runs' residuals by
their key columns (not by row), picks by default the last two runs of one command on the same
input files (sha256), and reports the stored parameters; history lists every run with the RMS of
its residual table and the parameters as stored."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.result import FitResult, Parameter, Table
from beltid.store import write_run

F = np.array([198.0, 198.0, 396.0, 396.0, 693.0])
M = np.array([1, 2, 1, 2, 1])
MEAS = np.array([45.3, 90.5, 63.1, 126.4, 83.0])


def _result(order, offsets, EI=9.6e-3):
    """A fit-ei result whose rows are in ``order`` with residual ``offsets`` (per point, in the
    points' natural order)."""
    o = np.asarray(order)
    t = Table("frequency", {"tension_N": F[o], "mode": M[o]}, MEAS[o], (MEAS - offsets)[o], "Hz",
              "frequency_Hz")
    return FitResult("fit-ei", "span", [], {"EI": Parameter.make("EI", EI, 1e-4, ribs=5)},
                     {"frequency": t})


def _json(*args):
    r = CliRunner().invoke(cli, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_compare_pairs_residuals_by_their_keys_not_their_rows(tmp_path):
    p = tmp_path / "s.h5"
    ra = np.array([0.1, -0.2, 0.3, -0.4, 0.5])
    rb = np.array([0.01, 0.02, 0.03, 0.04, 0.05])
    inp = [{"path": "x.csv", "sha256": "aa", "rows": 5}]
    a = write_run(p, _result([0, 1, 2, 3, 4], ra), input_files=inp)
    b = write_run(p, _result([4, 2, 0, 3, 1], rb, EI=9.0e-3), input_files=inp)   # rows shuffled
    d = _json("compare", p, a, b, "--format", "json")
    P = d["points"]
    assert len(P["measured"]) == 5
    for i in range(5):
        k = int(np.flatnonzero((F == P["tension_N"][i]) & (M == P["mode"][i]))[0])
        assert P["measured"][i] == pytest.approx(MEAS[k])
        assert P["residual_a"][i] == pytest.approx(ra[k], abs=1e-12)
        assert P["residual_b"][i] == pytest.approx(rb[k], abs=1e-12)
    assert [r["run_id"] for r in d["runs"]] == [a, b]
    assert d["runs"][0]["rms_residual"] == pytest.approx(np.sqrt(np.mean(ra**2)))
    assert d["runs"][1]["rms_residual"] == pytest.approx(np.sqrt(np.mean(rb**2)))
    assert d["parameters"]["EI"]["a"]["value"] == pytest.approx(9.6e-3)
    assert d["parameters"]["EI"]["b"]["value"] == pytest.approx(9.0e-3)


def test_compare_default_pair_is_the_last_two_runs_on_the_same_inputs(tmp_path):
    p = tmp_path / "s.h5"
    r0 = np.full(5, 0.1)
    a = write_run(p, _result(range(5), r0), input_files=[{"path": "x.csv", "sha256": "aa"}])
    write_run(p, _result(range(5), 2 * r0), input_files=[{"path": "x.csv", "sha256": "bb"}])
    c = write_run(p, _result(range(5), 3 * r0), input_files=[{"path": "x.csv", "sha256": "aa"}])
    d = _json("compare", p, "--format", "json")
    assert [r["run_id"] for r in d["runs"]] == [a, c]
    assert d["points"]["residual_b"] == pytest.approx(list(3 * r0))


def test_history_lists_every_run_with_the_rms_of_its_residuals(tmp_path):
    p = tmp_path / "s.h5"
    offs = [np.array([0.3, -0.1, 0.2, 0.0, 0.4]), np.array([0.1, 0.1, -0.1, 0.05, 0.0])]
    ids = [write_run(p, _result(range(5), o, EI=e), argv=["beltid", "fit-ei", "x.csv", str(e)])
           for o, e in zip(offs, (9.6e-3, 8.1e-3))]
    h = _json("history", p, "--format", "json")
    assert [x["run_id"] for x in h] == ids
    for x, o, e in zip(h, offs, (9.6e-3, 8.1e-3)):
        assert x["rms_residual"] == pytest.approx(float(np.sqrt(np.mean(o**2))), rel=1e-12)
        assert x["command"] == "fit-ei" and x["model"] == "span"
        assert x["parameters"]["EI"]["value"] == pytest.approx(e, rel=1e-12)
    r = CliRunner().invoke(cli, ["history", str(p), "--format", "csv"])
    rows = r.stdout.strip().splitlines()
    assert rows[0] == "run_id,command,model,effects,rms_residual,rms_unit,parameters,rerun_of"
    assert float(rows[2].split(",")[4]) == pytest.approx(float(np.sqrt(np.mean(offs[1] ** 2))), rel=1e-6)
