"""The one executor seam for independent model runs (docs/architecture.md: 'Parallel and distributed
runs sit behind one executor seam'). Fits call :func:`map_jobs`; they never know where a job
runs, and only the calling process writes the store.

``jobs=1`` runs in-process (no pickling, easiest to debug); ``jobs>1`` uses a process pool
(numerical kernels hold the GIL in small-matrix code, so threads would not help), each worker with
single-threaded BLAS so that two workers on two cores do not oversubscribe them. Progress goes to
standard error through tqdm, only when the batch is long enough to deserve a bar.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm


def _init_worker():
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # threadpoolctl is a dependency; keep workers usable without it anyway
        pass


class Executor:
    """Map a picklable function over items, in-process or in a reusable process pool."""

    def __init__(self, jobs: int = 1, progress: bool | None = None, desc: str = "beltid"):
        if jobs < 1:
            from beltid.errors import InputError

            raise InputError(f"--jobs must be at least 1, got {jobs}", column="--jobs")
        self.jobs = int(jobs)
        self.progress = progress
        self.desc = desc
        self._pool = None

    def map(self, fn, items, desc=None):
        items = list(items)
        show = self.progress if self.progress is not None else len(items) > 1
        bar = tqdm(total=len(items), desc=desc or self.desc, disable=not show, leave=False,
                   mininterval=1.0, delay=2.0)  # delay: no bar for batches shorter than ~2 s
        try:
            if self.jobs == 1:
                out = []
                for it in items:
                    out.append(fn(it))
                    bar.update()
                return out
            if self._pool is None:
                self._pool = ProcessPoolExecutor(self.jobs, initializer=_init_worker)
            futures = [self._pool.submit(fn, it) for it in items]
            out = []
            for fut in futures:
                out.append(fut.result())
                bar.update()
            return out
        finally:
            bar.close()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def map_jobs(fn, items, jobs=1, desc="beltid"):
    """One-shot :class:`Executor` map."""
    with Executor(jobs, desc=desc) as ex:
        return ex.map(fn, items)
