"""HDF5 result store: round trip, crash safety (a writer killed by SIGKILL) and two concurrent
writers (file lock)."""

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from beltid.errors import StoreError
from beltid.result import FitResult, Parameter, Table
from beltid.store import SCHEMA_VERSION, list_runs, read_run, write_run


def _result(rms_scale=1.0, big=0):
    t = Table("frequency", {"tension_N": np.array([198.0, 297.0]), "mode": np.array([1, 2])},
              [45.3, 109.3], [45.3 - 0.1 * rms_scale, 109.3 + 0.2 * rms_scale], "Hz", "frequency_Hz")
    r = FitResult("fit-ei", "span", ["end-restraint"],
                  {"EI": Parameter.make("EI", 9.6e-3, 2e-4, ribs=5)}, {"frequency": t})
    if big:
        r.series["decay"] = {"time_s": np.arange(big) * 1e-3, "H": np.ones(big) * (1 + 2j),
                             "_units": {"time_s": "s"}}
    return r


def test_round_trip(tmp_path):
    p = tmp_path / "s.h5"
    rid = write_run(p, _result(big=10), argv=["beltid", "fit-ei", "x.csv"], config_text="[belt]\n",
                    input_files=[{"path": "x.csv", "sha256": "ab", "rows": 2}])
    with h5py.File(p, "r") as f:
        assert f.attrs["schema"] == "beltid-store" and f.attrs["schema_version"] == SCHEMA_VERSION
        g = f["runs"][rid]
        assert g["parameters/EI"].attrs["unit"] == "N m^2/rib"
        assert g["parameters/EI"].attrs["whole_belt"] == pytest.approx(4.8e-2)
        assert g["measured/frequency/tension_N"].attrs["unit"] == "N"
        assert g["residuals/frequency"].attrs["unit"] == "Hz"
        assert g["residuals/frequency"].attrs["rms"] == pytest.approx(np.sqrt(0.05 / 2 * 1.0))
        assert json.loads(g.attrs["input_files"])[0]["sha256"] == "ab"
        for a in ("command", "argv", "beltid_version", "started_utc", "finished_utc", "model",
                  "effects", "config"):
            assert a in g.attrs
    run = read_run(p, rid)
    assert run["parameters"]["EI"]["value"] == pytest.approx(9.6e-3)
    assert run["attrs"]["effects"] == ["end-restraint"]
    np.testing.assert_allclose(run["residuals"]["frequency"]["frequency_Hz"], [0.1, -0.2])
    np.testing.assert_allclose(run["series"]["decay"]["H_im"], 2.0)
    rid2 = write_run(p, _result(0.5))
    runs = list_runs(p)
    assert [r["run_id"] for r in runs] == sorted([rid, rid2])
    assert runs[1]["rms_residual"] < runs[0]["rms_residual"]
    assert read_run(p, "last")["run_id"] == rid2


def test_not_a_store(tmp_path):
    p = tmp_path / "other.h5"
    with h5py.File(p, "w") as f:
        f["x"] = 1
    with pytest.raises(StoreError, match="not a beltid result store"):
        write_run(p, _result())
    with pytest.raises(StoreError, match="does not exist"):
        list_runs(tmp_path / "none.h5")


WRITER = r"""
import sys, numpy as np
sys.path.insert(0, {root!r})
from tests.store.test_store import _result
from beltid.store import write_run
for i in range({n}):
    write_run({path!r}, _result(big={big}))
    print(i, flush=True)
"""


def _spawn(path, n, big):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    code = WRITER.format(root=root, n=n, path=str(path), big=big)
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)


def test_crash_safety_sigkill(tmp_path):
    """Kill a writer with SIGKILL while it writes large runs: every earlier run stays readable."""
    p = tmp_path / "crash.h5"
    write_run(p, _result())
    proc = _spawn(p, 200, 400_000)
    done = 0
    deadline = time.time() + 60
    while done < 2 and time.time() < deadline:  # let it commit a couple of runs, then kill mid-run
        if proc.stdout.readline():
            done += 1
    time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    runs = list_runs(p)
    assert len(runs) >= 1 + done
    for r in runs:  # every run complete
        full = read_run(p, r["run_id"])
        assert "EI" in full["parameters"] and "frequency" in full["residuals"]
    # the next writer cleans the killed writer's temporary copy and appends normally
    write_run(p, _result())
    assert len(list_runs(p)) == len(runs) + 1
    assert not list(tmp_path.glob(".crash.h5.*.tmp"))


def test_two_processes_append_concurrently(tmp_path):
    p = tmp_path / "conc.h5"
    a, b = _spawn(p, 8, 2000), _spawn(p, 8, 2000)
    assert a.wait(timeout=120) == 0 and b.wait(timeout=120) == 0
    runs = list_runs(p)
    assert len(runs) == 16
    assert len({r["run_id"] for r in runs}) == 16
