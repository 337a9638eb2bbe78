"""Store safety under permission, corruption, lock and signal faults (issue 15).

Kill and interrupt tests are deterministic: the store's test hooks ``BELTID_TEST_PAUSE_BEFORE_COMMIT``
and ``BELTID_TEST_PAUSE_AFTER_COMMIT`` (beltid/store/hdf5.py) name a marker file that the writer
creates when it reaches that point and then waits (holding the lock) until the marker is removed;
the test waits for the marker and only then sends SIGKILL or SIGINT, so the signal provably lands
right before or right after the atomic swap. No test relies on a sleep to hit a moment.
"""

import hashlib
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from beltid.cli import interrupts
from beltid.cli.history import mark_reruns
from beltid.cli.main import cli
from beltid.errors import StoreError
from beltid.store import check_store, list_runs, read_run, write_run
from tests.conftest import DATA
from tests.store.test_store import _result

ROOT = Path(__file__).resolve().parents[2]
FREQS = str(DATA / "span_frequencies.csv")
BELTID = str(Path(sys.executable).parent / "beltid")


def digest(p) -> str:
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def run(*args, env=None):
    return CliRunner().invoke(cli, [str(a) for a in args], env=env)


def _store(tmp_path, n=2, name="s.h5"):
    p = tmp_path / name
    for _ in range(n):
        write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv"],
                  input_files=[{"path": "x.csv", "sha256": "ab", "rows": 2}])
    return p


# --- permissions and ownership -----------------------------------------------------------------

def test_write_protected_store_is_exit_2_and_untouched(tmp_path):
    p = _store(tmp_path)
    os.chmod(p, 0o444)
    before = digest(p)
    with pytest.raises(StoreError, match="write-protected .mode 0444"):
        write_run(p, _result())
    r = run("fit-ei", FREQS, "--store", p)
    assert r.exit_code == 2, r.output
    assert "write-protected" in r.stderr and r.stderr.strip().count("\n") == 0
    assert "Traceback" not in r.stderr
    assert digest(p) == before and stat.S_IMODE(os.stat(p).st_mode) == 0o444
    assert len(list_runs(p)) == 2


def test_read_only_folder_is_exit_2_and_nothing_created(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    p = _store(d)
    before = sorted(x.name for x in d.iterdir())
    os.chmod(d, 0o555)
    try:
        with pytest.raises(StoreError, match="folder .* is not writable .mode 0555"):
            write_run(p, _result())
        r = run("fit-ei", FREQS, "--store", p)
        assert r.exit_code == 2 and "not writable" in r.stderr and "Traceback" not in r.stderr
        r = run("fit-ei", FREQS, "--store", d / "new.h5")   # a new store there: same
        assert r.exit_code == 2 and "not writable" in r.stderr
        assert sorted(x.name for x in d.iterdir()) == before
    finally:
        os.chmod(d, 0o755)


def test_another_users_store_is_refused(tmp_path, monkeypatch):
    """A non-root writer that does not own the store may not replace it (copy-on-write would make
    the colleague's file its own), even where the mode bits (0666) would let it write."""
    p = _store(tmp_path)
    os.chmod(p, 0o666)
    os.chmod(tmp_path, 0o777)   # the folder is writable for everyone: only ownership is at stake
    before = digest(p)
    owner = os.stat(p).st_uid
    monkeypatch.setattr(os, "geteuid", lambda: owner + 4242)
    with pytest.raises(StoreError, match="belongs to another user"):
        write_run(p, _result())
    monkeypatch.undo()
    assert digest(p) == before


@pytest.mark.skipif(os.geteuid() != 0, reason="chown to another user needs root")
def test_root_keeps_the_owner_and_respects_the_mode_bits(tmp_path):
    p = _store(tmp_path)
    os.chown(p, 4321, 4322)
    os.chmod(p, 0o664)        # root is 'other' for this file: no write bit for it
    with pytest.raises(StoreError, match="write-protected"):
        write_run(p, _result())
    os.chmod(p, 0o666)
    write_run(p, _result())
    st = os.stat(p)
    assert (st.st_uid, st.st_gid, stat.S_IMODE(st.st_mode)) == (4321, 4322, 0o666)
    assert len(list_runs(p)) == 3


def test_a_write_keeps_mode_and_group(tmp_path):
    p = _store(tmp_path, n=1)
    groups = [g for g in os.getgroups() if g != os.stat(p).st_gid] or [os.stat(p).st_gid]
    gid = 4321 if os.geteuid() == 0 else groups[0]
    os.chown(p, -1, gid)
    os.chmod(p, 0o640)
    write_run(p, _result())
    st = os.stat(p)
    assert stat.S_IMODE(st.st_mode) == 0o640 and st.st_gid == gid
    os.chmod(p, 0o664)
    write_run(p, _result())
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o664
    assert len(list_runs(p)) == 3


def test_a_new_store_gets_the_umask_mode_not_0600(tmp_path):
    old = os.umask(0o022)
    try:
        p = _store(tmp_path, n=1)
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o644


# --- a damaged store ---------------------------------------------------------------------------

def _damage(p, seed=0):
    """Garbage over the middle half of the file (metadata and data alike)."""
    n = p.stat().st_size
    garbage = np.random.default_rng(seed).integers(0, 256, n // 2, dtype=np.uint8).tobytes()
    with open(p, "r+b") as fh:
        fh.seek(n // 4)
        fh.write(garbage)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_damaged_store_is_exit_2_one_line_and_unchanged(tmp_path, seed):
    p = _store(tmp_path, n=4)
    _damage(p, seed)
    before = digest(p)
    with pytest.raises(StoreError, match="damaged|not a readable HDF5"):
        write_run(p, _result())
    with pytest.raises(StoreError):
        check_store(p)
    for args in (("history", p), ("show", p, "last"), ("fit-ei", FREQS, "--store", p)):
        r = run(*args)
        assert r.exit_code == 2, (args, r.output)
        line = r.stderr.strip()
        assert line.startswith("beltid: error:") and "\n" not in line, line
        assert str(p) in line and "Traceback" not in line
    assert digest(p) == before
    assert not list(tmp_path.glob(".s.h5.*.tmp"))


# --- a writer that holds the lock and hangs ----------------------------------------------------

WRITER = r"""
import sys
sys.path.insert(0, {root!r})
from tests.store.test_store import _result
from beltid.store import write_run
print(write_run({path!r}, _result(), argv=["beltid", "test-writer"]), flush=True)
"""


def _paused_writer(path, marker, hook="BELTID_TEST_PAUSE_BEFORE_COMMIT"):
    env = dict(os.environ, **{hook: str(marker)})
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(root=str(ROOT), path=str(path))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for(marker, proc)
    return proc


def _wait_for(marker, proc, timeout=60.0):
    """Until the writer announces it reached the hook (not a timing guess: a handshake)."""
    t_end = time.monotonic() + timeout
    while not Path(marker).exists():
        if proc.poll() is not None:
            raise AssertionError(f"writer exited {proc.returncode}: {proc.stderr.read()}")
        if time.monotonic() > t_end:
            proc.kill()
            raise AssertionError("writer never reached the hook")
        time.sleep(0.01)


def test_lock_held_by_a_hung_writer_keeps_the_result(tmp_path):
    p = _store(tmp_path)
    marker = tmp_path / "pause"
    hung = _paused_writer(p, marker)
    try:
        before = digest(p)
        r = run("fit-ei", FREQS, "--store", p, env={"BELTID_STORE_LOCK_TIMEOUT_S": "0.3"})
        assert r.exit_code == 2, r.output
        assert "EI" in r.stdout and "±" in r.stdout          # the fit's answer is printed
        assert "locked by another process for more than 0.3 s" in r.stderr
        assert "NOT stored" in r.stderr and "Traceback" not in r.stderr
        side = [x for x in tmp_path.glob("s.unstored-*.h5")]
        assert len(side) == 1 and str(side[0]) in r.stderr
        (kept,) = list_runs(side[0])
        assert kept["command"] == "fit-ei" and kept["parameters"]["EI"]["value"] > 0
        assert digest(p) == before
    finally:
        marker.unlink()          # release the hung writer: it commits normally
        assert hung.wait(timeout=60) == 0
    assert len(list_runs(p)) == 3


# --- SIGKILL and SIGINT at the commit ----------------------------------------------------------

def test_sigkill_right_before_the_commit_leaves_the_store_unchanged(tmp_path):
    p = _store(tmp_path)
    before = digest(p)
    proc = _paused_writer(p, tmp_path / "pause")
    assert list(tmp_path.glob(".s.h5.*.tmp"))          # the copy is written, not yet swapped in
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert digest(p) == before and len(list_runs(p)) == 2
    write_run(p, _result())                              # the stale lock does not block
    assert len(list_runs(p)) == 3 and not list(tmp_path.glob(".s.h5.*.tmp"))


def test_sigkill_right_after_the_commit_keeps_the_run(tmp_path):
    p = _store(tmp_path)
    proc = _paused_writer(p, tmp_path / "pause", "BELTID_TEST_PAUSE_AFTER_COMMIT")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    runs = list_runs(p)
    assert len(runs) == 3 and runs[-1]["argv"] == ["beltid", "test-writer"]
    for r in runs:
        assert "EI" in read_run(p, r["run_id"])["parameters"]


def _beltid(args, env_extra, marker):
    env = dict(os.environ, **env_extra)
    proc = subprocess.Popen([BELTID, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=str(marker.parent))
    _wait_for(marker, proc)
    return proc


@pytest.mark.skipif(not Path(BELTID).exists(), reason="the beltid program is not installed")
def test_sigint_before_the_commit_says_not_stored(tmp_path):
    p = _store(tmp_path)
    before = digest(p)
    marker = tmp_path / "pause"
    proc = _beltid(["fit-ei", FREQS, "--store", p], {"BELTID_TEST_PAUSE_BEFORE_COMMIT": str(marker)},
                   marker)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "nothing was stored for this run" in err and "Traceback" not in err
    assert digest(p) == before
    assert not list(tmp_path.glob(".s.h5.*.tmp"))       # its temporary copy is cleaned up


@pytest.mark.skipif(not Path(BELTID).exists(), reason="the beltid program is not installed")
def test_sigint_after_the_commit_says_stored_and_history_marks_the_rerun(tmp_path):
    p = tmp_path / "s.h5"
    marker = tmp_path / "pause"
    args = ["fit-ei", FREQS, "--store", "s.h5"]
    proc = _beltid(args, {"BELTID_TEST_PAUSE_AFTER_COMMIT": str(marker)}, marker)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    (stored,) = list_runs(p)
    assert f"run {stored['run_id']} is in s.h5" in err and "Traceback" not in err
    assert "nothing was stored" not in err
    # the user reruns the same command: history recognises the repetition
    r = subprocess.run([BELTID, *args], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    h = subprocess.run([BELTID, "history", "s.h5"], cwd=tmp_path, capture_output=True, text=True)
    lines = h.stdout.strip().splitlines()
    assert len(lines) == 3 and f"[rerun of {stored['run_id']}]" in lines[2]
    assert "rerun" not in lines[1]


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt during the test, whatever disposition pytest inherited (a
    run started in the background ignores SIGINT); the old one is restored afterwards."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_sigint_inside_the_commit_is_held_back_until_the_run_is_recorded(tmp_path, sigint_raises):
    """A SIGINT raised while the store swaps the new file in is delivered only after on_commit
    has recorded the run: the caller cannot mistake a stored run for a lost one."""
    p = _store(tmp_path)
    seen = []

    def on_commit(path, run_id):
        os.kill(os.getpid(), signal.SIGINT)   # lands inside the deferred section
        seen.append(run_id)                   # still runs: the signal is held back

    with pytest.raises(KeyboardInterrupt):
        write_run(p, _result(), on_commit=on_commit)
    assert len(seen) == 1 and seen[0] in {r["run_id"] for r in list_runs(p)}


# --- the guard: every interrupt is 130 with a true message, never a traceback --------------------

def test_interrupt_handler_outside_a_command_exits_130(capsys):
    old = signal.getsignal(signal.SIGINT)
    interrupts.STATE.reset()
    try:
        with pytest.raises(SystemExit) as e:
            interrupts._handler(signal.SIGINT, None)
        assert e.value.code == 130
        assert "interrupted; nothing was stored" in capsys.readouterr().err
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN   # a second Ctrl-C: no traceback
    finally:
        interrupts.STATE.reset()
        signal.signal(signal.SIGINT, old)


def test_guard_turns_interrupts_into_130(tmp_path):
    import click

    from beltid.cli.options import guarded

    @click.command()
    @click.option("--store", "store_path", default=None)
    @click.option("--swallow", is_flag=True)
    @guarded
    def cmd(store_path, swallow):
        if swallow:   # a library that ate the KeyboardInterrupt: the run must still end with 130
            interrupts.STATE.interrupted = True
            return
        interrupts.committed(store_path, "RUN-1")
        raise KeyboardInterrupt

    old = signal.getsignal(signal.SIGINT)
    try:
        r = CliRunner().invoke(cmd, ["--store", str(tmp_path / "x.h5")])
        assert r.exit_code == 130 and "run RUN-1 is in" in r.stderr and "Traceback" not in r.output
        r = CliRunner().invoke(cmd, ["--swallow"])
        assert r.exit_code == 130 and "nothing was stored" in r.stderr
    finally:
        signal.signal(signal.SIGINT, old)
        interrupts.STATE.reset()


# --- history: reruns and alignment -------------------------------------------------------------

def test_history_marks_reruns_by_argv_and_input_hashes(tmp_path):
    p = tmp_path / "h.h5"
    a = write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv"], input_files=[{"sha256": "aa"}])
    write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv"], input_files=[{"sha256": "bb"}])
    write_run(p, _result(0.5), argv=["beltid", "fit-ei", "x.csv"], input_files=[{"sha256": "aa"}])
    write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv", "--model", "string"],
              input_files=[{"sha256": "aa"}])
    # same command line and inputs, another config: not a rerun; the same config again: one
    cfg_b = '[belt]\nEI_Nm2_per_rib = 5e-3\n'
    c = write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv"], input_files=[{"sha256": "aa"}],
                  config_text=cfg_b)
    write_run(p, _result(), argv=["beltid", "fit-ei", "x.csv"], input_files=[{"sha256": "aa"}],
              config_text=cfg_b)
    want = [None, None, a, None, None, c]
    runs = mark_reruns(list_runs(p))
    assert [r["rerun_of"] for r in runs] == want
    assert runs[4]["config_sha256"] == hashlib.sha256(cfg_b.encode()).hexdigest()
    assert runs[0]["config_sha256"] == hashlib.sha256(b"").hexdigest()
    r = run("history", p, "--format", "json")
    assert [x["rerun_of"] for x in json.loads(r.stdout)] == want


def test_run_ids_keep_the_write_order_when_the_clock_steps_back(tmp_path, monkeypatch):
    """A run written after the clock stepped back an hour still sorts after the earlier runs:
    'last' is the newest run and history lists them in the order they were made."""
    import datetime as dt

    from beltid.store import hdf5

    p = tmp_path / "c.h5"
    first = write_run(p, _result(1.0), argv=["beltid", "a"])
    early = dt.datetime.now(dt.timezone.utc) - dt.timedelta(hours=1)

    class SteppedBack(dt.datetime):
        @classmethod
        def now(cls, tz=None):
            return early

    monkeypatch.setattr(hdf5, "datetime", SteppedBack)
    second = write_run(p, _result(0.5), argv=["beltid", "b"])
    third = write_run(p, _result(0.25), argv=["beltid", "c"])
    ids = [r["run_id"] for r in list_runs(p)]
    assert ids == [first, second, third]
    assert read_run(p, "last")["run_id"] == third
    assert [r["argv"][1] for r in list_runs(p)] == ["a", "b", "c"]


def test_history_columns_stay_aligned_after_trend_marks(tmp_path):
    p = tmp_path / "h.h5"
    for scale in (1.0, 0.5, 2.0, 2.0):   # (down), (up), none
        write_run(p, _result(scale), argv=["beltid", "fit-ei", str(scale)])
    lines = run("history", p).stdout.splitlines()
    starts = {ln.index("EI=") for ln in lines[1:]}
    assert len(starts) == 1 and lines[0].index("parameters") == starts.pop()
    assert "(down)" in lines[2] and "(up)" in lines[3]
