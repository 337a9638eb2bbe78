"""One BLAS thread for the small dense kernels (eigen- and LU-decompositions of a few hundred
unknowns, where a multithreaded BLAS is slower than one thread on this kind of machine; beltid's
parallelism is by processes, ``--jobs``).

Two ways, in order of cost:

* the ``beltid`` program sets ``OPENBLAS_NUM_THREADS=1`` (unless the user set it) before numpy
  first loads OpenBLAS (:func:`single_threaded_process`, from ``beltid/__init__.py``); pool
  workers limit their whole process too (:mod:`beltid.executor`). Then there is nothing to limit.
* otherwise (beltid used as a library) :func:`one_blas_thread` limits BLAS around a kernel through
  threadpoolctl. threadpoolctl finds the loaded BLAS libraries anew each time a
  ``threadpool_limits`` is built (9 ms the first time in a process, 0.7 ms after); a controller
  found once makes each ``limit()`` about 20 us.
"""

from __future__ import annotations

import contextlib
import os
import sys

_CONTROLLER = None
_PROCESS = False


def single_threaded_process() -> bool:
    """Make the whole process use one OpenBLAS thread if numpy has not loaded it yet and the user
    has not chosen a thread count (``OPENBLAS_NUM_THREADS``); whether the process now runs one."""
    global _PROCESS
    if "numpy" not in sys.modules and "OPENBLAS_NUM_THREADS" not in os.environ:
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
        _PROCESS = True
    return _PROCESS


def mark_single_threaded() -> None:
    """Record that this process's BLAS is limited to one thread already (a pool worker)."""
    global _PROCESS
    _PROCESS = True


def one_blas_thread():
    """Context manager limiting BLAS to one thread (nothing to do where the process runs one)."""
    global _CONTROLLER
    if _PROCESS:
        return contextlib.nullcontext()
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")


__all__ = ["one_blas_thread", "single_threaded_process", "mark_single_threaded"]
