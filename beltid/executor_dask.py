"""Executors with futures for campaign-sized work: local processes or a Dask distributed cluster.

The same interface as :class:`beltid.executor.Executor` (``map``, ``close``, context manager),
plus ``submit(fn, *args) -> future`` and ``as_completed(futures)`` for callers that handle each
result as soon as it is ready (``beltid batch`` stores every finished run at once). The function
run never knows which executor runs it; only the calling process writes the store.

- :class:`LocalExecutor`: ``jobs=1`` runs in-process, lazily (a job runs when
  ``as_completed`` reaches it, so each result can be stored before the next job starts);
  ``jobs>1`` a pool of local processes with single-threaded BLAS (as ``beltid.executor``).
- :class:`DaskExecutor`: a ``distributed.Client`` on a running scheduler (``address`` such as
  ``tcp://host:8786``, or the ``scheduler_file`` that ``dask scheduler --scheduler-file`` writes).
  Needs ``pip install 'beltid[distributed]'``. Workers must have beltid installed and, for paths,
  see the same file system as the calling process.

:func:`make_executor` picks one from the command-line options.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import as_completed as _cf_as_completed

from beltid.errors import InputError


def _single_thread_blas(parent_pid=None):
    from beltid.executor import end_with_parent

    end_with_parent(parent_pid)   # a SIGKILLed `beltid batch` takes its workers with it
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


class _LazyFuture(Future):
    """A future of the in-process executor: the call runs on the first ``result()``."""

    def __init__(self, fn, args, kwargs):
        super().__init__()
        self._call = (fn, args, kwargs)

    def run(self):
        if self._call is None or not self.set_running_or_notify_cancel():
            return
        fn, args, kwargs = self._call
        self._call = None
        try:
            value = fn(*args, **kwargs)
        except BaseException as exc:  # KeyboardInterrupt must reach the caller too
            self.set_exception(exc)
            if not isinstance(exc, Exception):
                raise
        else:
            self.set_result(value)

    def result(self, timeout=None):
        self.run()
        return super().result(timeout)


class LocalExecutor:
    """In-process (``jobs=1``) or a pool of ``jobs`` local processes."""

    kind = "local"

    def __init__(self, jobs: int = 1):
        if int(jobs) < 1:
            raise InputError(f"--jobs must be at least 1, got {jobs}", column="--jobs")
        self.jobs = int(jobs)
        self._pool = None

    @property
    def workers(self) -> int:
        return self.jobs

    def submit(self, fn, *args, **kwargs) -> Future:
        if self.jobs == 1:
            return _LazyFuture(fn, args, kwargs)
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.jobs, initializer=_single_thread_blas,
                                             initargs=(os.getpid(),))
        return self._pool.submit(fn, *args, **kwargs)

    def as_completed(self, futures):
        futures = list(futures)
        if self.jobs == 1:
            for fut in futures:  # in submission order, each run when reached
                if isinstance(fut, _LazyFuture):
                    fut.run()
                yield fut
            return
        yield from _cf_as_completed(futures)

    def cancel(self, futures):
        for fut in futures:
            fut.cancel()

    def map(self, fn, items, desc=None):
        futures = [self.submit(fn, it) for it in items]
        return [f.result() for f in futures]

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


#: Seconds to wait for a Dask scheduler to answer (``beltid batch --scheduler-timeout``).
SCHEDULER_TIMEOUT_S = 30.0


def read_scheduler_file(path) -> str:
    """The scheduler address of a Dask scheduler file (JSON with an ``address`` such as
    ``tcp://host:8786``, as ``dask scheduler --scheduler-file`` writes it); anything else is an
    InputError naming the file, at once."""
    import json

    try:
        with open(path, encoding="utf-8") as fh:
            info = json.load(fh)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"is not a Dask scheduler file (JSON with an 'address', as written by "
                         f"`dask scheduler --scheduler-file`): {exc}", path=path,
                         column="--scheduler-file") from None
    address = info.get("address") if isinstance(info, dict) else None
    if not isinstance(address, str) or "://" not in address:
        raise InputError(f"is not a Dask scheduler file: no 'address' such as tcp://host:8786 "
                         f"(got {address!r})", path=path, column="--scheduler-file")
    return address


def _connect(distributed, address, timeout_s, where, option):
    """A ``distributed.Client`` on ``address`` within ``timeout_s`` seconds -- a deadline of our
    own: a port that accepts the connection and never answers keeps Dask's handshake waiting
    past its own timeout (measured: > 300 s with timeout=30), so the client is made in a daemon
    thread and given up on when the deadline passes. Errors are InputErrors naming ``where``."""
    import threading

    got = {}

    def make():
        try:
            got["client"] = distributed.Client(address, timeout=timeout_s, set_as_default=False)
        except BaseException as exc:  # noqa: BLE001 - reported below
            got["error"] = exc

    t = threading.Thread(target=make, name="beltid-dask-connect", daemon=True)
    t.start()
    t.join(timeout_s + 1.0)
    if t.is_alive():
        raise InputError(f"cannot connect to the Dask scheduler ({where}): no answer within "
                         f"{timeout_s:g} s (--scheduler-timeout)", column=option)
    exc = got.get("error")
    if exc is not None:
        raise InputError(f"cannot connect to the Dask scheduler ({where}): "
                         f"{type(exc).__name__}: {exc}", column=option) from None
    return got["client"]


class DaskExecutor:
    """Jobs on a Dask distributed cluster, through a ``distributed.Client``.

    Give ``address`` or ``scheduler_file`` (or an existing ``client``, which is then not closed).
    """

    kind = "dask"

    def __init__(self, address=None, scheduler_file=None, client=None,
                 timeout_s: float = SCHEDULER_TIMEOUT_S):
        try:
            import distributed
        except ImportError as exc:
            raise InputError("--scheduler/--scheduler-file need Dask distributed: "
                             "pip install 'beltid[distributed]'", column="--scheduler") from exc
        self._distributed = distributed
        self._own = client is None
        if client is None:
            if (address is None) == (scheduler_file is None):
                raise InputError("give exactly one of --scheduler and --scheduler-file",
                                 column="--scheduler")
            if scheduler_file is not None:
                address = read_scheduler_file(scheduler_file)
            client = _connect(distributed, address, timeout_s,
                              f"--scheduler-file {scheduler_file}" if scheduler_file is not None
                              else f"--scheduler {address}",
                              "--scheduler-file" if scheduler_file is not None else "--scheduler")
        self.client = client

    @property
    def workers(self) -> int:
        """Threads over all workers the scheduler knows now (at least 1)."""
        try:
            info = self.client.nthreads()
            return max(1, sum(info.values()))
        except Exception:  # noqa: BLE001 - a count for display only
            return 1

    def submit(self, fn, *args, **kwargs):
        # pure=False: two identical jobs are two runs, not one cached result
        return self.client.submit(fn, *args, pure=False, **kwargs)

    def as_completed(self, futures):
        yield from self._distributed.as_completed(list(futures), loop=self.client.loop)

    def cancel(self, futures):
        futures = [f for f in futures if not f.done()]
        if futures:
            self.client.cancel(futures)

    def map(self, fn, items, desc=None):
        futures = [self.submit(fn, it) for it in items]
        return self.client.gather(futures)

    def close(self):
        if self._own and self.client is not None:
            self.client.close()
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def make_executor(jobs: int = 1, scheduler: str | None = None, scheduler_file=None,
                  timeout_s: float = SCHEDULER_TIMEOUT_S):
    """The executor the options ask for: a Dask cluster if ``scheduler``/``scheduler_file`` is
    given (then ``jobs`` is ignored: the cluster has its own workers; ``timeout_s``: how long
    to wait for its scheduler), else local processes."""
    if scheduler is not None or scheduler_file is not None:
        if scheduler is not None and scheduler_file is not None:
            raise InputError("give --scheduler or --scheduler-file, not both", column="--scheduler")
        if scheduler_file is not None and not os.path.isfile(scheduler_file):
            raise InputError("scheduler file does not exist", path=scheduler_file,
                             column="--scheduler-file")
        return DaskExecutor(address=scheduler, scheduler_file=scheduler_file, timeout_s=timeout_s)
    return LocalExecutor(jobs)


__all__ = ["LocalExecutor", "DaskExecutor", "make_executor"]
