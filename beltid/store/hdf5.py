"""The HDF5 result store (docs/data.md 'HDF5 result store').

Crash safety by copy-on-write: under an exclusive file lock (``<store>.lock``, filelock) the store
is copied to a temporary file beside it, the new run is written into the copy, the copy is flushed
and fsync'ed, and ``os.replace`` swaps it in atomically. A writer killed at any moment leaves either
the old file or the new one, never a half-written store; a reader never sees a partial run. The
cost is one copy of the store per run, which is small for the campaign-sized stores this is for.
HDF5's own single-writer-multiple-reader mode does not protect against a killed writer, hence this.

Refusals (StoreError, exit 2, nothing touched): a store this user may not write (os.access and the
mode bits, which root's kernel privileges would ignore), a folder that is not writable, another
user's store (the swap would change its owner; root keeps the owner), a damaged store (its
structure is walked before a run is appended). The new copy keeps the old file's mode and group.
SIGINT/SIGTERM are held back across the swap and the caller's ``on_commit`` so that an interrupted
caller knows whether its run is in the store.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
import time
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np
from filelock import FileLock, Timeout

from beltid._version import __version__
from beltid.errors import StoreError
from beltid.result import FitResult, json_default

SCHEMA = "beltid-store"
SCHEMA_VERSION = 1
#: Seconds a writer waits for the store's lock (``BELTID_STORE_LOCK_TIMEOUT_S`` overrides it).
LOCK_TIMEOUT_S = 120.0

#: Test hooks (documented in tests/store/test_safety.py): when set to a file path, the writer creates
#: that file when it reaches the point named, then waits (holding the lock) until the file is
#: removed. A test waits for the file to appear and then kills or interrupts the writer, so the
#: signal provably lands at that point, without timing guesses.
PAUSE_BEFORE_COMMIT_ENV = "BELTID_TEST_PAUSE_BEFORE_COMMIT"
PAUSE_AFTER_COMMIT_ENV = "BELTID_TEST_PAUSE_AFTER_COMMIT"

#: What h5py raises on a damaged file: OSError (bad signatures, truncation), KeyError ("message not
#: aligned"), RuntimeError and ValueError from the low-level decoders.
_H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError)


def utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


#: Valid values of ``BELTID_STORE_LOCK_TIMEOUT_S`` (s): a wait of 0 s (fail at once) up to 11 days.
LOCK_TIMEOUT_RANGE_S = (0.0, 1e6)


def lock_timeout_s() -> float:
    """Seconds to wait for the lock: ``BELTID_STORE_LOCK_TIMEOUT_S`` if set (a finite number in
    :data:`LOCK_TIMEOUT_RANGE_S`; anything else is a StoreError, exit 2, naming the variable),
    else :data:`LOCK_TIMEOUT_S`."""
    env = os.environ.get("BELTID_STORE_LOCK_TIMEOUT_S")
    if env is None or env.strip() == "":
        return LOCK_TIMEOUT_S
    lo, hi = LOCK_TIMEOUT_RANGE_S
    try:
        v = float(env)
    except ValueError:
        v = None
    if v is None or not lo <= v <= hi:    # nan, inf (1e400) and negatives fail here
        raise StoreError(f"BELTID_STORE_LOCK_TIMEOUT_S='{env}' is not a number of seconds in "
                         f"[{lo:g}, {hi:g}] (the time a writer waits for the store's lock; "
                         f"unset: {LOCK_TIMEOUT_S:g} s); nothing was changed")
    return v


def _lock(path: Path) -> FileLock:
    return FileLock(str(path) + ".lock", timeout=lock_timeout_s())


def _cause(exc: BaseException) -> str:
    """One line of an exception's message."""
    text = str(exc).strip().splitlines()
    return (text[0] if text else "") or type(exc).__name__


def _damaged(path, exc) -> StoreError:
    return StoreError(f"store '{path}' is damaged, cannot be read ({_cause(exc)}); nothing was changed")


def _check_schema(f: h5py.File, path):
    try:
        schema = f.attrs.get("schema")
        v = int(f.attrs.get("schema_version", 0))
    except _H5_ERRORS as exc:
        raise _damaged(path, exc) from exc
    if isinstance(schema, bytes):
        schema = schema.decode(errors="replace")
    if schema != SCHEMA:
        raise StoreError(f"'{path}' is not a beltid result store (no schema='{SCHEMA}' attribute)")
    if v > SCHEMA_VERSION:
        raise StoreError(f"'{path}' has schema_version {v}, newer than this beltid "
                         f"({SCHEMA_VERSION}); upgrade beltid")


def _check_intact(f: h5py.File, path):
    """Walk the store's structure (every group's link table and every object's header, by
    visiting all names) and open every run's attributes: a store with garbage in its metadata fails
    here, before anything is appended to a copy of it, not halfway through a later read. Cheap
    (no data is read): garbage inside raw numbers cannot be detected (HDF5 keeps no checksum of
    contiguous data), and such a store reads as before."""
    try:
        f.visit(lambda name: None)
        runs = _runs_group(f, path)
        if runs is not None:
            for rid in runs:   # each run's object header and one attribute from the heap
                g = runs[rid]
                _check_run_layout(g, path, rid)
                a = g.attrs
                list(a.keys())
                a.get("command")
    except _H5_ERRORS as exc:
        raise _damaged(path, exc) from exc


#: The groups every stored run has (docs/data.md 'HDF5 result store').
_RUN_GROUPS = ("parameters", "measured", "model", "residuals", "series")


def _runs_group(f: h5py.File, path):
    """The store's ``/runs`` group (None if absent); anything else there is a damaged store."""
    runs = f.get("runs")
    if runs is not None and not isinstance(runs, h5py.Group):
        raise StoreError(f"store '{path}' is damaged: /runs is a {type(runs).__name__.lower()}, "
                         "not a group of runs; nothing was changed")
    return runs


def _check_run_layout(g, path, rid):
    """A run that ``beltid show`` could not read (not a group, a part missing, a residual table
    whose columns are missing or differ in length) is a damaged store: refused for reading and
    for appending alike. Names and shapes only: no data is read."""
    if not isinstance(g, h5py.Group):
        raise StoreError(f"store '{path}' is damaged: run {rid} is not a group")
    for part in _RUN_GROUPS:
        if not isinstance(g.get(part), h5py.Group):
            raise StoreError(f"store '{path}' is damaged: run {rid} has no {part}/ group")
    for name, rt in g["residuals"].items():
        if not isinstance(rt, h5py.Group):
            raise StoreError(f"store '{path}' is damaged: run {rid}'s residuals/{name} is not a "
                             "group")
        quantity = rt.attrs.get("quantity", "")
        try:
            keys = json.loads(rt.attrs.get("keys", "null")) or []
        except (TypeError, ValueError):
            raise StoreError(f"store '{path}' is damaged: run {rid}'s residuals/{name} has "
                             "unreadable key names") from None
        need = ([str(quantity)] if quantity else []) + [str(k) for k in keys]
        lengths = set()
        for part in ("residuals", "measured", "model"):
            grp = g[part].get(name)
            if not isinstance(grp, h5py.Group):
                raise StoreError(f"store '{path}' is damaged: run {rid} has no {part}/{name}")
            for col in need:
                if not isinstance(grp.get(col), h5py.Dataset):
                    raise StoreError(f"store '{path}' is damaged: run {rid} lacks column "
                                     f"{part}/{name}/{col}")
            lengths |= {ds.size for ds in grp.values() if isinstance(ds, h5py.Dataset)}
        if len(lengths) > 1:
            raise StoreError(f"store '{path}' is damaged: the columns of run {rid}'s table "
                             f"'{name}' differ in length")


# --- permissions: the kernel lets root write anything, so the mode bits are checked as well -------

def _write_bit(st) -> bool:
    """Whether the mode bits of ``st`` that apply to this process (owner, group or other) allow
    writing. Checked besides os.access because root passes os.access whatever the mode: a store
    its owner made read-only (chmod 0444) stays untouched for root too."""
    uid = os.geteuid()
    if st.st_uid == uid:
        return bool(st.st_mode & stat.S_IWUSR)
    if st.st_gid == os.getegid() or st.st_gid in os.getgroups():
        return bool(st.st_mode & stat.S_IWGRP)
    return bool(st.st_mode & stat.S_IWOTH)


def _real(path) -> Path:
    """The file a store path names: a symbolic link is followed (to its final target), so that an
    append replaces the real store, not the link by a file beside it."""
    path = Path(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _lock_file(path: Path) -> Path:
    return Path(str(path) + ".lock")


def check_writable(path) -> None:
    """Raise StoreError (nothing touched) unless a run can be appended to the store at ``path``:
    not a directory; its folder exists or can be made and is writable (the lock file and the
    copy-on-write temporary live beside the store); an existing store is writable by this user
    (access and mode bits) and owned by this user (a copy-on-write append replaces the file,
    which would change a colleague's file into one owned by the writer; root keeps the owner);
    a lock file left beside it that this user cannot open (another user's) is named now, not
    after the fit; so is a bad ``BELTID_STORE_LOCK_TIMEOUT_S``. A symbolic link is followed."""
    lock_timeout_s()
    path = _real(path)
    if path.is_dir():
        raise StoreError(f"store '{path}' is a directory")
    folder = path.parent if str(path.parent) else Path(".")
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    try:
        fst = os.stat(existing)
    except OSError as exc:
        raise StoreError(f"store '{path}': folder '{existing}' cannot be read ({exc.strerror})") from exc
    if not existing.is_dir():
        raise StoreError(f"store '{path}': '{existing}' is not a folder")
    if not (os.access(existing, os.W_OK | os.X_OK) and _write_bit(fst)):
        raise StoreError(f"store '{path}': folder '{existing}' is not writable (mode "
                         f"{stat.S_IMODE(fst.st_mode):04o}); a store needs its lock file and a "
                         "temporary copy beside it")
    if path.exists():
        st = os.stat(path)
        if not (os.access(path, os.W_OK) and _write_bit(st)):
            whose = ("" if st.st_uid == os.geteuid() else
                     f", it belongs to another user (uid {st.st_uid}) and its mode does not let you write it")
            raise StoreError(f"store '{path}' is write-protected (mode {stat.S_IMODE(st.st_mode):04o}"
                             f"{whose}); nothing was changed")
        if st.st_uid != os.geteuid() and os.geteuid() != 0:
            raise StoreError(f"store '{path}' belongs to another user (uid {st.st_uid}); appending "
                             "would replace it by a file of yours: ask its owner, or copy it and "
                             "store into the copy")
    lock = _lock_file(path)
    try:
        lst = os.stat(lock)
    except OSError:
        return
    if not (os.access(lock, os.R_OK | os.W_OK) and _write_bit(lst)):
        whose = ("" if lst.st_uid == os.geteuid() else f", it belongs to uid {lst.st_uid}")
        raise StoreError(f"store '{path}': its lock file '{lock}' cannot be opened by you (mode "
                         f"{stat.S_IMODE(lst.st_mode):04o}{whose}); a writer of another user "
                         "left it: ask its owner to remove it (or remove it yourself if no one "
                         "is writing); nothing was changed")


def check_store(path) -> None:
    """Before a run: the store at ``path`` can be written and, if it exists, is an intact beltid
    store. Raises StoreError naming the cause; touches nothing."""
    check_writable(path)
    path = _real(path)
    if path.exists():
        try:
            f = h5py.File(path, "r")
        except _H5_ERRORS as exc:
            raise StoreError(f"'{path}' is not a readable HDF5 file ({_cause(exc)}); "
                             "nothing was changed") from exc
        with f:
            _check_schema(f, path)
            _check_intact(f, path)


def _default_mode() -> int:
    um = os.umask(0)
    os.umask(um)
    return 0o666 & ~um


def _keep_mode(tmp: str, path: Path, st) -> None:
    """Give the new copy the old store's mode, group (and, for root, owner); a new store gets
    the mode a plain file would (0666 less the umask), not mkstemp's 0600."""
    if st is None:
        os.chmod(tmp, _default_mode())
        return
    try:
        if os.geteuid() == 0:
            os.chown(tmp, st.st_uid, st.st_gid)
        elif os.stat(tmp).st_gid != st.st_gid:
            os.chown(tmp, -1, st.st_gid)
    except OSError as exc:
        raise StoreError(f"store '{path}': cannot keep its group (gid {st.st_gid}) on the new copy "
                         f"({exc.strerror}); nothing was changed") from exc
    os.chmod(tmp, stat.S_IMODE(st.st_mode))


def _pause(env_name: str) -> None:
    """Test hook (see PAUSE_BEFORE_COMMIT_ENV): announce the point and wait to be released."""
    marker = os.environ.get(env_name)
    if not marker:
        return
    Path(marker).write_text(str(os.getpid()))
    while os.path.exists(marker):
        time.sleep(0.01)


@contextmanager
def _signals_deferred():
    """SIGINT/SIGTERM held back (replayed on exit to the handlers that were in place), so that "the
    run was committed" and "the caller knows it" happen together. Python-level handlers, not a
    thread signal mask: a process-directed signal goes to any thread that does not block it
    (BLAS threads), and Python runs its handlers in the main thread anyway."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    sigs = (signal.SIGINT, signal.SIGTERM)
    pending = []
    old = {s: signal.getsignal(s) for s in sigs}
    for s in sigs:
        signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        for s in pending:
            h = old[s]
            if callable(h):
                h(s, None)
            elif h == signal.SIG_DFL or h is None:
                signal.raise_signal(s)


def _new_run_id(existing) -> str:
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    # never before the newest stored stamp: a clock that stepped back (NTP, another machine
    # writing the store) would otherwise sort the new run before older ones ('last', history)
    stamp = max([stamp] + [r.split("-", 1)[0] for r in existing])
    return f"{stamp}-{len(existing) + 1:04d}"


def _write_columns(group: h5py.Group, columns: dict, units: dict | None = None):
    for name, values in columns.items():
        arr = np.asarray(values)
        if arr.dtype.kind in "OUS":
            arr = np.asarray([str(x) for x in arr], dtype=h5py.string_dtype())
        ds = group.create_dataset(name, data=arr)
        u = (units or {}).get(name) or _unit_from_name(name)
        if u:
            ds.attrs["unit"] = u


def _unit_from_name(name: str) -> str:
    suffixes = {"_Hz": "Hz", "_N": "N", "_m": "m", "_s": "s", "_kg": "kg", "_m_s": "m/s",
                "_m_s2": "m/s^2"}
    for suf in sorted(suffixes, key=len, reverse=True):
        if name.endswith(suf):
            return suffixes[suf]
    if name in ("mode", "damping_ratio", "loss_factor", "coherence"):
        return "1"
    return ""


#: The random part of a name made by :func:`tempfile.mkstemp` (8 of these characters).
_TMP_RANDOM = "[a-z0-9_]{8}"


def _stale_copies(path: Path) -> list:
    """The temporary copies a killed writer of *this* store left: names exactly
    ``.<store name>.<8 mkstemp characters>.tmp`` -- matched literally, never as a glob, so that
    a store named ``a[1].h5`` does not take ``.a1.h5.*.tmp`` (another store's writer's copy)."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.{_TMP_RANDOM}\.tmp")
    try:
        names = os.listdir(path.parent if str(path.parent) else ".")
    except OSError:
        return []
    return [path.parent / n for n in names if pattern.fullmatch(n)]


def write_run(path, result: FitResult, *, argv=(), started_utc=None, config_text="",
              input_files=(), measured_extra=None, on_commit=None) -> str:
    """Append ``result`` as a new run to the store at ``path`` (created if absent); return run_id.

    Atomic and locked (see module docstring). ``measured_extra`` maps table name -> columns of
    input data to keep under ``measured/`` besides the result's own tables. ``on_commit(path,
    run_id)`` is called right after the new store is in place, with SIGINT/SIGTERM held back
    across the swap and the call, so a caller interrupted at any moment knows whether the run
    was stored. Every failure is a StoreError (nothing changed): write-protected store or folder,
    another user's store, damaged store, lock held longer than the timeout, disk full.
    """
    path = _real(path)
    check_writable(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StoreError(f"store '{path}': cannot make its folder ({exc.strerror})") from exc
    timeout = lock_timeout_s()
    try:
        with _lock(path):
            # temporary copies left by a writer that was killed: garbage, never a store
            for stale in _stale_copies(path):
                stale.unlink(missing_ok=True)
            st = os.stat(path) if path.exists() else None
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            os.close(fd)
            try:
                if st is not None:
                    shutil.copyfile(path, tmp)
                    mode = "r+"
                else:
                    mode = "w"
                try:
                    f = h5py.File(tmp, mode)
                except _H5_ERRORS as exc:
                    raise StoreError(f"'{path}' is not a readable HDF5 file ({_cause(exc)}); "
                                     "nothing was changed") from exc
                with f:
                    if mode == "w":
                        f.attrs["schema"] = SCHEMA
                        f.attrs["schema_version"] = SCHEMA_VERSION
                        f.attrs["created_utc"] = utc_now()
                    else:
                        _check_schema(f, path)
                        _check_intact(f, path)
                    try:
                        runs = f.require_group("runs")
                        run_id = _new_run_id(list(runs.keys()))
                        _fill_run(runs.create_group(run_id), result, argv, started_utc, config_text,
                                  input_files, measured_extra or {})
                        f.flush()
                    except StoreError:
                        raise
                    except _H5_ERRORS as exc:
                        raise StoreError(f"store '{path}': cannot append the run ({_cause(exc)}); "
                                         "nothing was changed") from exc
                _keep_mode(tmp, path, st)
                with open(tmp, "rb+") as fh:
                    os.fsync(fh.fileno())
                _pause(PAUSE_BEFORE_COMMIT_ENV)
                with _signals_deferred():
                    os.replace(tmp, path)
                    tmp = None
                    if on_commit is not None:
                        on_commit(str(path), run_id)
                _pause(PAUSE_AFTER_COMMIT_ENV)
            finally:
                if tmp is not None and os.path.exists(tmp):
                    os.unlink(tmp)
    except Timeout as exc:
        raise StoreError(f"store '{path}' is locked by another process for more than "
                         f"{timeout:g} s ({path}.lock); nothing was changed") from exc
    except StoreError:
        raise
    except OSError as exc:  # lock file, temporary copy, disk full: before the swap, so unchanged
        what = (f" (lock file {_lock_file(path)})"
                if getattr(exc, "filename", None) == str(_lock_file(path)) else "")
        raise StoreError(f"store '{path}' cannot be written ({exc.strerror or _cause(exc)}"
                         f"{what}); nothing was changed") from exc
    return run_id


def save_side_store(path, result: FitResult, **kwargs) -> Path | None:
    """Keep a run that could not go into the store at ``path``: write it as a one-run store beside
    it (``<store>.unstored-<time>-<pid>.h5``), else in the current folder, else in the temporary
    folder. Returns the file written, or None if none could be."""
    path = Path(path)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    name = f"{path.stem}.unstored-{stamp}-{os.getpid()}.h5"
    for folder in (path.parent, Path.cwd(), Path(tempfile.gettempdir())):
        side = folder / name
        try:
            write_run(side, result, **kwargs)
        except (StoreError, OSError):
            continue
        return side
    return None


def _fill_run(g: h5py.Group, r: FitResult, argv, started, config_text, input_files, extra):
    g.attrs["command"] = r.command
    g.attrs["argv"] = json.dumps(list(argv))
    g.attrs["beltid_version"] = __version__
    g.attrs["started_utc"] = started or utc_now()
    g.attrs["finished_utc"] = utc_now()
    g.attrs["model"] = r.model
    g.attrs["effects"] = json.dumps(list(r.effects))
    g.attrs["config"] = config_text or r.config_text or ""
    g.attrs["input_files"] = json.dumps(list(input_files or r.input_files))
    g.attrs["success"] = bool(r.success)
    g.attrs["message"] = r.message or ""
    g.attrs["warnings"] = json.dumps(list(r.warnings))
    g.attrs["rms_residual"] = r.rms_residual
    main = r.main_table
    g.attrs["rms_unit"] = main.unit if main is not None else ""
    g.attrs["result_json"] = json.dumps(r.to_dict(), default=json_default)
    g.attrs["tables"] = json.dumps(list(r.tables))      # table order (the first is the main one)
    pg = g.create_group("parameters")
    for name, p in r.parameters.items():
        ds = pg.create_dataset(name, data=float(p.value))
        ds.attrs["unit"] = p.unit
        ds.attrs["std"] = float(p.std)
        ds.attrs["per_rib"] = bool(p.per_rib)
        if p.per_rib:
            ds.attrs["whole_belt"] = float(p.whole_belt)
            ds.attrs["whole_belt_std"] = float(p.whole_belt_std)
    mg, modg, rg = g.create_group("measured"), g.create_group("model"), g.create_group("residuals")
    for name, t in r.tables.items():
        unit_map = {t.quantity: t.unit}
        _write_columns(mg.create_group(name), {**t.keys, t.quantity: t.measured}, unit_map)
        _write_columns(modg.create_group(name), {**t.keys, t.quantity: t.model}, unit_map)
        rt = rg.create_group(name)
        _write_columns(rt, {**t.keys, t.quantity: t.residual}, unit_map)
        rt.attrs["rms"] = t.rms
        rt.attrs["unit"] = t.unit
        # HDF5 lists datasets alphabetically: keep which column is the quantity and the key order
        rt.attrs["quantity"] = t.quantity
        rt.attrs["keys"] = json.dumps(list(t.keys))
    for name, cols in extra.items():
        if name not in mg:
            _write_columns(mg.create_group(name), cols)
    sg = g.create_group("series")
    for name, cols in r.series.items():
        units = cols.get("_units", {})
        sub = sg.create_group(name)
        for k, v in cols.items():
            if k.startswith("_"):
                continue
            arr = np.asarray(v)
            if np.iscomplexobj(arr):
                _write_columns(sub, {k + "_re": arr.real, k + "_im": arr.imag},
                               {k + "_re": units.get(k, ""), k + "_im": units.get(k, "")})
            else:
                _write_columns(sub, {k: arr}, units)


def _open_read(path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise StoreError(f"store '{path}' does not exist")
    if path.is_dir():
        raise StoreError(f"store '{path}' is a directory")
    try:
        f = h5py.File(path, "r")
    except _H5_ERRORS as exc:
        raise StoreError(f"'{path}' is not a readable HDF5 file ({_cause(exc)})") from exc
    try:
        _check_schema(f, path)
    except BaseException:
        f.close()
        raise
    return f


def _reading(fn):
    """Run a reader of the store; what h5py raises on a damaged store becomes one StoreError."""
    @functools.wraps(fn)
    def wrapper(path, *args, **kwargs):
        try:
            return fn(path, *args, **kwargs)
        except StoreError:
            raise
        except _H5_ERRORS as exc:
            raise _damaged(path, exc) from exc
    return wrapper


def _sha_list(files_json) -> list:
    try:
        return [str(x.get("sha256", "")) if isinstance(x, dict) else str(x)
                for x in json.loads(files_json or "[]")]
    except (ValueError, TypeError, AttributeError):
        return []


@_reading
def list_runs(path) -> list[dict]:
    """Summaries of every run, oldest first: run_id, command, model, effects, rms, parameters,
    argv, the sha256 of every input file and of the config (to recognise a rerun)."""
    with _open_read(path) as f:
        runs = _runs_group(f, path)
        if runs is None:
            return []
        out = []
        for rid in sorted(runs.keys()):
            g = runs[rid]
            _check_run_layout(g, path, rid)
            params = {k: {"value": float(ds[()]), "std": float(ds.attrs.get("std", np.nan)),
                          "unit": str(ds.attrs.get("unit", ""))}
                      for k, ds in g["parameters"].items()}
            out.append({
                "run_id": rid,
                "command": str(g.attrs.get("command", "")),
                "model": str(g.attrs.get("model", "")),
                "effects": json.loads(g.attrs.get("effects", "[]")),
                "rms_residual": float(g.attrs.get("rms_residual", np.nan)),
                "rms_unit": str(g.attrs.get("rms_unit", "")),
                "success": bool(g.attrs.get("success", True)),
                "started_utc": str(g.attrs.get("started_utc", "")),
                "argv": json.loads(g.attrs.get("argv", "[]")),
                "input_sha256": _sha_list(g.attrs.get("input_files", "[]")),
                "config_sha256": hashlib.sha256(str(g.attrs.get("config", "")).encode()).hexdigest(),
                "parameters": params,
            })
        return out


@_reading
def read_run(path, run_id: str) -> dict:
    """Everything stored for one run: attrs, parameters, tables (measured/model/residuals), series.

    ``run_id`` may be a full id, a unique prefix, or ``-1``/``last`` for the latest run.
    """
    with _open_read(path) as f:
        runs = _runs_group(f, path)
        ids = sorted(runs.keys()) if runs is not None else []
        if not ids:
            raise StoreError(f"store '{path}' holds no runs")
        if run_id in ("last", "-1"):
            rid = ids[-1]
        else:
            matches = [r for r in ids if r == run_id] or [r for r in ids if r.startswith(run_id)]
            if len(matches) != 1:
                raise StoreError(f"run '{run_id}' {'is ambiguous' if matches else 'not found'} "
                                 f"in '{path}' (runs: {', '.join(ids[-5:])}{' ...' if len(ids) > 5 else ''})")
            rid = matches[0]
        g = runs[rid]
        _check_run_layout(g, path, rid)
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
        for k in ("argv", "effects", "input_files", "warnings", "result_json", "tables"):
            if k in attrs:
                attrs[k] = json.loads(attrs[k])

        def cols(grp):
            return {k: (ds.asstr()[()] if ds.dtype.kind == "O" else ds[()]) for k, ds in grp.items()
                    if isinstance(ds, h5py.Dataset)}

        out = {
            "run_id": rid,
            "attrs": attrs,
            "parameters": {k: {"value": float(ds[()]), **{a: (v.item() if isinstance(v, np.generic) else v)
                                                        for a, v in ds.attrs.items()}}
                           for k, ds in g["parameters"].items()},
            "measured": {k: cols(v) for k, v in g["measured"].items()},
            "model": {k: cols(v) for k, v in g["model"].items()},
            "residuals": {k: {**cols(v), "_rms": float(v.attrs.get("rms", np.nan)),
                              "_unit": str(v.attrs.get("unit", "")),
                              "_quantity": str(v.attrs.get("quantity", "")),
                              "_keys": json.loads(v.attrs.get("keys", "null"))}
                          for k, v in g["residuals"].items()},
            "series": {k: cols(v) for k, v in g["series"].items()},
        }
        _check_run_complete(path, out)
        return out


def _check_run_complete(path, run):
    """A run read back has, for every residual table, its quantity and key columns in measured/,
    model/ and residuals/, all of one length: a store whose names or shapes were damaged is a
    StoreError, not a KeyError in whoever uses the run."""
    rid = run["run_id"]
    for name, res in run["residuals"].items():
        quantity, keys = res.get("_quantity"), res.get("_keys")
        need = ([quantity] if quantity else []) + (list(keys) if isinstance(keys, list) else [])
        lengths = set()
        for part in ("residuals", "measured", "model"):
            grp = run[part].get(name)
            if grp is None:
                raise StoreError(f"store '{path}' is damaged: run {rid} has no {part}/{name}")
            for col in need:
                if col not in grp:
                    raise StoreError(f"store '{path}' is damaged: run {rid} lacks column "
                                     f"{part}/{name}/{col}")
            lengths |= {np.size(v) for k, v in grp.items() if not str(k).startswith("_")}
        if len(lengths) > 1:
            raise StoreError(f"store '{path}' is damaged: the columns of run {rid}'s table "
                             f"'{name}' differ in length")
