"""The drive fit through the command line (small meshes): the same EI with and without
``--jobs 2``, the analytic Jacobian against differences of the fit's own model, and the
progress output when standard error is not a terminal (issue 12; issue 14 item 10)."""

import io
import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli.main import cli
from beltid.executor import Executor
from tests.conftest import DATA

TABLE = DATA / "span_frequencies.csv"


def _subset(tmp_path, tensions=(198.0, 693.0)):
    """The published table at two tensions (a short fit)."""
    lines = [ln for ln in TABLE.read_text().splitlines() if ln and not ln.startswith("#")]
    head, rows = lines[0], lines[1:]
    col = head.split(",").index("tension_N")
    keep = [r for r in rows if float(r.split(",")[col]) in tensions]
    p = tmp_path / "freqs.csv"
    p.write_text("\n".join([head] + keep) + "\n")
    return p


def _fit(path, *extra):
    r = CliRunner().invoke(cli, ["fit-ei", str(path), "--model", "drive", "--elements", "16",
                                 "--format", "json", *extra])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_drive_fit_same_EI_with_two_jobs(tmp_path):
    p = _subset(tmp_path)
    a = _fit(p)
    b = _fit(p, "--jobs", "2")
    ea, eb = a["parameters"]["EI"]["value"], b["parameters"]["EI"]["value"]
    assert ea == pytest.approx(eb, rel=1e-9, abs=1e-12)
    assert a["parameters"]["EI"]["std"] == pytest.approx(b["parameters"]["EI"]["std"], rel=1e-6)


@pytest.mark.parametrize("effect, value", [("tension-offset", 2.0), ("added-mass", 0.02)])
def test_least_squares_jacobian_is_the_derivative_of_the_model(effect, value):
    """The Jacobian the fit gets -- EI column analytic (per rib), the effect's column from the
    solver's first-order expansion in tension and point masses (analytic d f/d F, d f/d m) --
    against central differences of the same predictor with exact solves."""
    from beltid.identify.span_ei import effect_context, make_predictor, parameter_specs
    from beltid.io import load_config
    from beltid.models.drive import DriveFrequencySolver

    cfg = load_config(None, ["simulator.elements=16"])
    s = DriveFrequencySolver(cfg)
    effects = {effect: {}}
    ctx = effect_context(cfg, "drive")
    specs, fixed = parameter_specs("drive", effects, cfg, ctx)
    names = [sp.name for sp in specs]
    predict = make_predictor("drive", cfg, fixed, s, effects, ctx)
    F, mode = np.repeat([198.0, 495.0], 3), np.tile([1, 2, 3], 2)

    def px(x):
        return predict(dict(zip(names, x)), F, mode)

    x = np.array([3e-3 if nm == "EI" else value for nm in names])
    J = s.least_squares_jacobian(px, names, ctx["ribs"], [1e-3 if nm == "EI" else 5 * value
                                                         for nm in names])(x)
    n_before = s.n_solves
    J = s.least_squares_jacobian(px, names, ctx["ribs"], [1e-3 if nm == "EI" else 5 * value
                                                         for nm in names])(x)
    assert s.n_solves == n_before                   # the Jacobian itself solves nothing
    for j, nm in enumerate(names):
        h = 1e-3 * abs(x[j])
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (px(xp) - px(xm)) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=2e-3, atol=1e-6 * np.abs(fd).max())
    s.close()


def test_executor_progress_is_one_line_without_carriage_returns(monkeypatch):
    """With standard error not a terminal: no tqdm frames, one summary line for all batches of
    all open executors, written when the last one closes."""
    import gc

    gc.collect()          # executors other tests left open (never closed) drop out of the session
    buf = io.StringIO()
    monkeypatch.setattr(sys, "stderr", buf)
    a, b = Executor(1, desc="drive model"), Executor(1, desc="other")
    assert a.map(abs, [-1, -2, -3]) == [1, 2, 3]
    assert b.map(abs, [-4, -5]) == [4, 5]
    a.map(abs, [-6])
    a.close()
    assert buf.getvalue() == ""                     # b still open
    b.close()
    out = buf.getvalue()
    assert "\r" not in out
    assert out.count("\n") == 1 and out.startswith("beltid: drive model: 6 runs in ")


def _mark_worker():
    import os

    os.environ["BELTID_TEST_WARM_UP"] = str(os.getpid())


def _worker_mark(_):
    import os

    return os.environ.get("BELTID_TEST_WARM_UP") == str(os.getpid())


def _failing_warm_up():
    raise RuntimeError("warm-up failed")


def _slow_warm_up():
    import os
    import time
    from pathlib import Path

    Path(os.environ["BELTID_TEST_WARM_DIR"], str(os.getpid())).touch()   # in the warm-up now
    time.sleep(30)


def test_executor_started_but_unused_closes_without_waiting_for_its_warm_up(tmp_path, monkeypatch):
    """A pool started early whose command then fails on its input is closed at once: its workers,
    still warming up, are stopped (terminated: exit status -SIGTERM) rather than waited for (they
    would exit 0 after the 30 s warm-up). No clock: the workers say when they are in the warm-up."""
    import signal
    import time

    monkeypatch.setenv("BELTID_TEST_WARM_DIR", str(tmp_path))
    ex = Executor(2, progress=False, warm_up=_slow_warm_up).start()
    for _ in range(600):                              # wait (up to a minute) for both workers
        if len(list(tmp_path.iterdir())) == 2:
            break
        time.sleep(0.1)
    procs = list(ex._pool._processes.values())
    assert len(procs) == 2 and len(list(tmp_path.iterdir())) == 2
    ex.close()
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == -signal.SIGTERM, p.exitcode


def test_executor_warm_up_runs_in_every_worker_and_its_errors_are_ignored():
    """``Executor(warm_up=...).start()``: each worker runs the warm-up itself (not inherited from
    the parent) before its first job; a warm-up that raises leaves the pool usable."""
    import os

    assert "BELTID_TEST_WARM_UP" not in os.environ
    with Executor(2, progress=False, warm_up=_mark_worker).start() as ex:
        assert ex.map(_worker_mark, range(6)) == [True] * 6
    assert "BELTID_TEST_WARM_UP" not in os.environ
    with Executor(2, progress=False, warm_up=_failing_warm_up).start() as ex:
        assert ex.map(abs, [-1, -2, -3]) == [1, 2, 3]
    with Executor(1, progress=False, warm_up=_failing_warm_up).start() as ex:   # in-process:
        assert ex.map(abs, [-4]) == [4]                                           # no warm-up


@pytest.mark.slow
def test_cli_progress_in_a_log_file(tmp_path):
    """``beltid fit-ei ... --model drive 2> err.txt``: the log holds no carriage return and one
    summary line of the drive solves."""
    p = _subset(tmp_path, (198.0,))
    err = tmp_path / "err.txt"
    with open(err, "w") as fe:
        r = subprocess.run([sys.executable, "-c", "from beltid.cli.main import cli; cli()",
                            "fit-ei", str(p), "--model", "drive", "--elements", "16",
                            "--format", "json"],
                           stdout=subprocess.PIPE, stderr=fe, text=True, timeout=600)
    assert r.returncode == 0, err.read_text()
    log = err.read_text()
    assert "\r" not in log
    summary = [ln for ln in log.splitlines() if ln.startswith("beltid: drive model:")]
    assert len(summary) == 1, log
    assert json.loads(r.stdout)["parameters"]["EI"]["value"] >= 0
