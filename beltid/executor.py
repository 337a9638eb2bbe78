"""The one executor seam for independent model runs (docs/architecture.md: 'Parallel and
distributed runs sit behind one executor seam'). Fits call :func:`map_jobs` or an
:class:`Executor`; they never know where a job runs, and only the calling process writes the store.

``jobs=1`` runs in-process (no pickling, easiest to debug); ``jobs>1`` uses a process pool
(numerical kernels hold the GIL in small-matrix code, so threads would not help), each worker with
single-threaded BLAS so that two workers on two cores do not oversubscribe them.

Progress: *one* bar on standard error for everything the open executors run (a fit that maps
batch after batch, or two solvers, shows one bar whose total grows), and only when standard
error is a terminal. Otherwise (``2> err.txt``, a pipe) nothing is drawn -- tqdm's frames joined
by carriage returns would land in the log -- and one summary line is written when the last open
executor closes: ``beltid: <desc>: <n> runs in <t> s (<jobs> jobs)``.
"""

from __future__ import annotations

import os
import sys
import time
import weakref
from concurrent.futures import ProcessPoolExecutor


#: How often (s) a worker checks that the process that started it is still alive.
PARENT_POLL_S = 0.5


def end_with_parent(parent_pid: int | None = None):
    """Make this (worker) process end when its parent does, even when the parent is SIGKILLed and
    cannot stop its pool: on Linux the kernel sends SIGKILL at once (``PR_SET_PDEATHSIG``);
    everywhere a daemon thread checks every :data:`PARENT_POLL_S` s that the parent is still
    the one that started it (an orphan is re-parented, to init or a subreaper) and ends the
    process if not. ``parent_pid``: the parent's pid as the parent saw it (default: now)."""
    import signal
    import threading

    parent = os.getppid() if parent_pid is None else int(parent_pid)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)     # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):                  # no libc: the thread below does it
            pass
    if os.getppid() != parent:        # the parent died before the kernel could be told
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="beltid-parent-watch", daemon=True).start()


def _init_worker(warm_up=None, parent_pid=None):
    end_with_parent(parent_pid)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        from beltid.threads import mark_single_threaded

        mark_single_threaded()
    except ImportError:  # threadpoolctl is a dependency; keep workers usable without it anyway
        pass
    if warm_up is not None:
        try:
            warm_up()
        except Exception:  # noqa: BLE001 -- a warm-up only fills caches; the jobs report errors
            pass


def _ready():
    return os.getpid()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class _Progress:
    """The process-wide progress of the open executors: one tqdm bar on a terminal, otherwise a
    one-line summary when the last executor closes."""

    def __init__(self):
        self.bar = None
        self.members = weakref.WeakSet()     # the open executors (one never closed drops out
        self.total = 0                       # when it is garbage-collected)
        self.done = 0
        self.t0 = None
        self.desc = None
        self.jobs = 1

    def attach(self, ex, desc, jobs):
        if not self.members:                 # a new session (the last one's executors are gone)
            if self.bar is not None:
                self.bar.close()
            self.__init__()
        self.members.add(ex)
        if self.desc is None:
            self.desc, self.jobs = desc, jobs
        else:
            self.jobs = max(self.jobs, jobs)

    def add(self, n, show):
        if self.t0 is None:
            self.t0 = time.perf_counter()
        self.total += n
        if show and self.bar is None and _is_terminal(sys.stderr):
            from tqdm import tqdm

            # delay: no bar at all for fits shorter than ~2 s
            self.bar = tqdm(total=self.total, desc=self.desc, leave=False, mininterval=0.5,
                            delay=2.0, file=sys.stderr)
            self.bar.update(self.done)
        elif self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def update(self):
        self.done += 1
        if self.bar is not None:
            self.bar.update()

    def detach(self, ex, summary):
        self.members.discard(ex)
        if len(self.members):
            return
        if self.bar is not None:
            self.bar.close()
        elif summary and self.total and self.t0 is not None and not _is_terminal(sys.stderr):
            dt = time.perf_counter() - self.t0
            sys.stderr.write(f"beltid: {self.desc}: {self.done} runs in {dt:.1f} s "
                             f"({self.jobs} job{'s' if self.jobs > 1 else ''})\n")
            sys.stderr.flush()
        self.__init__()


_PROGRESS = _Progress()


class Executor:
    """Map a picklable function over items, in-process or in a reusable process pool.

    ``progress``: None (default) shows progress for batches of more than one item, True always,
    False never (and no summary line). See the module docstring for where it goes.
    ``warm_up``: a picklable callable each worker process runs once when it starts (imports,
    compiled-kernel caches), so that with :meth:`start` called early it overlaps the caller's own
    start-up instead of delaying the first jobs; its errors are ignored (the jobs report theirs)."""

    def __init__(self, jobs: int = 1, progress: bool | None = None, desc: str = "beltid",
                 warm_up=None):
        if jobs < 1:
            from beltid.errors import InputError

            raise InputError(f"--jobs must be at least 1, got {jobs}", column="--jobs")
        self.jobs = int(jobs)
        self.progress = progress
        self.desc = desc
        self._pool = None
        self._attached = False
        self._summary = progress is not False
        self.warm_up = warm_up
        self._used = False               # a job was submitted (not only the start-up)

    def _ensure_pool(self):
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.jobs, initializer=_init_worker,
                                             initargs=(self.warm_up, os.getpid()))
        return self._pool

    def start(self) -> Executor:
        """Start the worker processes now (they run ``warm_up`` while the caller goes on); a
        no-op with one job. Returns the executor."""
        if self.jobs > 1 and self._pool is None:
            self._ensure_pool().submit(_ready)    # a submit launches the pool's processes
        return self

    def _attach(self):
        if not self._attached:
            _PROGRESS.attach(self, self.desc, self.jobs)
            self._attached = True

    def map(self, fn, items, desc=None):
        items = list(items)
        show = self.progress if self.progress is not None else len(items) > 1
        self._attach()
        _PROGRESS.add(len(items), show)
        if self.jobs == 1:
            out = []
            for it in items:
                out.append(fn(it))
                _PROGRESS.update()
            return out
        pool = self._ensure_pool()
        self._used = True
        futures = [pool.submit(fn, it) for it in items]
        out = []
        for fut in futures:
            out.append(fut.result())
            _PROGRESS.update()
        return out

    def close(self):
        if self._pool is not None:
            if not self._used:
                # started but never given a job (the command failed on its input first): the
                # workers hold nothing but their warm-up, so they are stopped rather than waited
                # for (measured: a bad table with --jobs 2 exited after 1.9 s instead of 1.2 s)
                for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
                    proc.terminate()
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._attached:
            self._attached = False
            _PROGRESS.detach(self, self._summary)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def map_jobs(fn, items, jobs=1, desc="beltid"):
    """One-shot :class:`Executor` map."""
    with Executor(jobs, desc=desc) as ex:
        return ex.map(fn, items)
