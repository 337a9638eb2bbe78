"""beltid batch, issue 25: a garbage scheduler file and a scheduler that never answers are exit 2
within the (configurable) timeout; a job the command alone rejects is not stored as ok; the
workers of a SIGKILLed `batch --jobs 2` end with it; a Ctrl-C during a store write leaves a
summary that says what the store holds."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from beltid.store import list_runs
from tests.cli.test_batch import FREQS, run, write_campaign

BELTID = str(Path(sys.executable).parent / "beltid")


def test_garbage_scheduler_file_is_exit_2_at_once(tmp_path):
    camp = write_campaign(tmp_path, [("a", "fit-ei", [str(FREQS), "--model", "span"])])
    for body in ("garbage", "{}", '{"address": 5}', "[1, 2]"):
        f = tmp_path / "sched.json"
        f.write_text(body)
        r = run("batch", camp, "--scheduler-file", f, "--store", tmp_path / "s.h5")
        assert r.exit_code == 2, (body, r.output, r.exception)
        assert f"file '{f}'" in r.stderr and "not a Dask scheduler file" in r.stderr
    assert not (tmp_path / "s.h5").exists()


def test_a_scheduler_that_never_answers_times_out(tmp_path):
    """A local socket accepts every connection and says nothing: the deadline must hold."""
    pytest.importorskip("distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []

    def accept():
        while True:
            try:
                held.append(srv.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    camp = write_campaign(tmp_path, [("a", "fit-ei", [str(FREQS), "--model", "span"])])
    t0 = time.monotonic()
    try:
        p = subprocess.run([BELTID, "batch", str(camp), "--scheduler",
                            f"tcp://127.0.0.1:{srv.getsockname()[1]}", "--scheduler-timeout", "1",
                            "--store", str(tmp_path / "s.h5")],
                           capture_output=True, text=True, timeout=120)
    finally:
        srv.close()
    elapsed = time.monotonic() - t0
    assert p.returncode == 2, p.stderr
    assert "no answer within 1 s" in p.stderr and "Traceback" not in p.stderr
    assert elapsed < 60          # a hang would run into the 120 s of subprocess.run
    assert not (tmp_path / "s.h5").exists()
    r = run("batch", camp, "--scheduler", "tcp://x:1", "--scheduler-timeout", "0",
            "--store", tmp_path / "s.h5")
    assert r.exit_code == 2 and "--scheduler-timeout" in r.stderr


def test_a_job_the_command_rejects_is_not_stored(tmp_path):
    (tmp_path / "one.csv").write_text("tension_N,mode,frequency_Hz\n198,1,45.3\n")
    camp = write_campaign(tmp_path, [("one row", "fit-ei", ["one.csv", "--model", "span"]),
                                     ("all", "fit-ei", [str(FREQS), "--model", "span"])])
    alone = run("fit-ei", tmp_path / "one.csv", "--model", "span")
    assert alone.exit_code == 2
    store = tmp_path / "s.h5"
    r = run("batch", camp, "--store", store)
    assert r.exit_code == 4, r.output
    assert "1 data point(s) for 1 fitted parameter(s)" in r.stdout
    assert "1 of 2 jobs stored" in r.stdout
    runs = list_runs(store)
    assert len(runs) == 1 and runs[0]["parameters"]["EI"]["std"] > 0


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out


def _alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_with_a_sigkilled_parent(tmp_path):
    jobs = [(f"j{i}", "fit-ei", [str(FREQS), "--model", "span"]) for i in range(40)]
    camp = write_campaign(tmp_path, jobs)
    store = tmp_path / "s.h5"
    p = subprocess.Popen([BELTID, "batch", str(camp), "--jobs", "2", "--store", str(store)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids = []
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not (store.exists() and len(kids) >= 2):
            kids = [k for k in _children(p.pid) if _alive(k)]
            time.sleep(0.1)
        assert len(kids) >= 2, "the pool's workers did not start"
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.1)
        assert not any(_alive(k) for k in kids), "workers outlived their SIGKILLed parent"
    finally:
        if p.poll() is None:
            p.kill()
        for k in kids:                      # never leave an orphan behind, even on failure
            if _alive(k):
                os.kill(k, signal.SIGKILL)


def test_sigint_during_a_store_write_is_told_truthfully(tmp_path):
    camp = write_campaign(tmp_path, [("a", "fit-ei", [str(FREQS), "--model", "span"]),
                                     ("b", "fit-ei", [str(FREQS), "--model", "string"])])
    store = tmp_path / "s.h5"
    marker = tmp_path / "pause"
    env = {**os.environ, "BELTID_TEST_PAUSE_BEFORE_COMMIT": str(marker)}
    p = subprocess.Popen([BELTID, "batch", str(camp), "--store", str(store)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert marker.exists(), "the store write of job a was not reached"
        p.send_signal(signal.SIGINT)           # while job a's run is being written
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert not store.exists() or list_runs(store) == []
    assert "0 of 2 jobs stored" in out
    assert "interrupted while its run was being stored; not stored" in out
    assert "the store holds the 0 run(s)" in err
