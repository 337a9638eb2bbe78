"""The store cannot be bypassed (issue 25): a symlinked store gets the run, a store name with glob
characters leaves other stores' temporary copies alone, a store with a run `show` cannot read
refuses appends, a foreign lock file and a bad BELTID_STORE_LOCK_TIMEOUT_S are named before the
fit, a store whose /runs is not a group is exit 2 for every reader."""

import os
import stat

import h5py
import pytest

from beltid.errors import StoreError
from beltid.store import check_store, list_runs, read_run, write_run
from tests.store.test_safety import FREQS, _store, digest, run
from tests.store.test_store import _result


def test_a_symlinked_store_is_followed(tmp_path):
    real_dir = tmp_path / "real"
    real_dir.mkdir()
    real = _store(real_dir, n=1)
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    r = run("fit-ei", FREQS, "--model", "string", "--store", link)
    assert r.exit_code == 0, r.output
    assert link.is_symlink() and os.readlink(link) == str(real)   # still the link
    assert len(list_runs(real)) == 2                                # the real store got the run
    write_run(link, _result())
    assert link.is_symlink() and len(list_runs(real)) == 3


def test_glob_characters_in_the_name_match_temp_files_exactly(tmp_path):
    other = tmp_path / ".a1.h5.abcdefgh.tmp"          # another writer's copy (store a1.h5)
    other.write_bytes(b"in progress")
    mine = tmp_path / ".a[1].h5.zyxwvuts.tmp"         # a stale copy of this store
    mine.write_bytes(b"stale")
    unrelated = tmp_path / ".a[1].h5.x.abcdefgh.tmp"   # a copy of a store named 'a[1].h5.x'
    unrelated.write_bytes(b"in progress")
    write_run(tmp_path / "a[1].h5", _result())
    assert other.exists() and unrelated.exists()
    assert not mine.exists()
    assert len(list_runs(tmp_path / "a[1].h5")) == 1


def _drop(path, name):
    with h5py.File(path, "r+") as f:
        rid = sorted(f["runs"])[-1]
        del f["runs"][rid][name]
    return rid


@pytest.mark.parametrize("part", ["residuals/frequency/frequency_Hz", "measured/frequency",
                                  "parameters"])
def test_a_run_show_cannot_read_refuses_appends(tmp_path, part):
    p = _store(tmp_path, n=2)
    _drop(p, part)
    before = digest(p)
    for call in (lambda: check_store(p), lambda: write_run(p, _result()),
                 lambda: read_run(p, "last"), lambda: list_runs(p)):
        with pytest.raises(StoreError, match="is damaged"):
            call()
    r = run("fit-ei", FREQS, "--model", "string", "--store", p)
    assert r.exit_code == 2 and "is damaged" in r.stderr and r.stdout == ""
    assert digest(p) == before


def test_runs_as_a_dataset_is_exit_2_everywhere(tmp_path):
    p = tmp_path / "s.h5"
    with h5py.File(p, "w") as f:
        f.attrs["schema"] = "beltid-store"
        f.attrs["schema_version"] = 1
        f.create_dataset("runs", data=[1, 2, 3])
    before = digest(p)
    for args in (["history", p], ["show", p, "last"], ["compare", p],
                 ["fit-ei", FREQS, "--model", "string", "--store", p]):
        r = run(*args)
        assert r.exit_code == 2, (args, r.output, r.exception)
        assert "/runs is a dataset" in r.stderr and "Traceback" not in r.output
    assert digest(p) == before


def test_a_foreign_lock_file_is_named_before_the_fit(tmp_path):
    p = _store(tmp_path, n=1)
    lock = tmp_path / "s.h5.lock"
    lock.write_text("")
    os.chmod(lock, 0o444)             # mode bits count for root too (store/hdf5.py _write_bit)
    try:
        r = run("fit-ei", FREQS, "--model", "string", "--store", p)
    finally:
        os.chmod(lock, stat.S_IRUSR | stat.S_IWUSR)
    assert r.exit_code == 2
    assert str(lock) in r.stderr and "lock file" in r.stderr
    assert r.stdout == ""              # before the fit: nothing printed
    assert len(list_runs(p)) == 1


@pytest.mark.parametrize("value", ["-1", "nan", "abc", "1e400", "inf"])
def test_bad_lock_timeout_is_exit_2_before_the_fit(tmp_path, value):
    p = _store(tmp_path, n=1)
    before = digest(p)
    r = run("fit-ei", FREQS, "--model", "string", "--store", p,
            env={"BELTID_STORE_LOCK_TIMEOUT_S": value})
    assert r.exit_code == 2, r.output
    assert f"BELTID_STORE_LOCK_TIMEOUT_S='{value}'" in r.stderr and "[0, 1e+06]" in r.stderr
    assert r.stdout == "" and digest(p) == before


def test_good_lock_timeouts_are_taken(tmp_path, monkeypatch):
    from beltid.store.hdf5 import LOCK_TIMEOUT_S, lock_timeout_s

    for v, want in (("0", 0.0), ("2.5", 2.5), ("", LOCK_TIMEOUT_S)):
        monkeypatch.setenv("BELTID_STORE_LOCK_TIMEOUT_S", v)
        assert lock_timeout_s() == want
