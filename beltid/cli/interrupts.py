"""Ctrl-C on the command line: every interrupt exits with status 130 and one line on standard error
that says truthfully whether the run was stored, never with a traceback.

:func:`install` (called first thing by :mod:`beltid.cli.main` when ``beltid`` runs as a program)
replaces Python's SIGINT handler:

- inside a command body (:func:`beltid.cli.options.guarded` sets ``STATE.in_command``) it raises
  KeyboardInterrupt, so that ``finally`` clauses run (temporary files, worker pools) and the
  guard prints the message;
- anywhere else (imports, option parsing, after the command) it prints the message and exits;
- in a worker process forked from the command it exits quietly (the parent reports).

Every interrupt also sets ``STATE.interrupted``, so that one swallowed by a library on its way up
still ends the command with 130 rather than 0. The store records a committed run in
``STATE.stored`` through :func:`committed` with SIGINT held back across the swap (see
``beltid/store/hdf5.py``), so "stored" and "not stored" are never confused.
"""

from __future__ import annotations

from typing import NoReturn

import os
import signal
import sys

from beltid.errors import EXIT_INTERRUPTED  # noqa: E402  (130)


class _State:
    def __init__(self):
        self.reset()

    def reset(self):
        self.in_command = False
        self.interrupted = False
        self.store_paths = []   # stores this command was asked to write
        self.stored = []        # (store, run_id) of every run committed by this command


STATE = _State()
_MAIN_PID = None


def committed(path, run_id):
    """The store's on_commit callback: the run is in the store."""
    STATE.stored.append((str(path), str(run_id)))


def message() -> str:
    """What is true about the runs of this command at the moment of the interrupt."""
    if STATE.stored:
        runs = "; ".join(f"run {rid} is in {path} (beltid show {path} {rid})"
                         for path, rid in STATE.stored)
        return (f"beltid: interrupted after the run was stored: {runs}. Rerunning the command "
                "would store it a second time.")
    if STATE.store_paths:
        return (f"beltid: interrupted; nothing was stored for this run "
                f"({', '.join(STATE.store_paths)} unchanged).")
    return "beltid: interrupted; nothing was stored."


def exit_interrupted() -> "NoReturn":  # noqa: F821
    """Print :func:`message` on standard error and exit 130 (further interrupts held back)."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except (OSError, ValueError):  # not the main thread
        pass
    try:
        sys.stderr.write(message() + "\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    raise SystemExit(EXIT_INTERRUPTED)


def _handler(signum, frame):
    if _MAIN_PID is not None and os.getpid() != _MAIN_PID:
        raise SystemExit(EXIT_INTERRUPTED)  # a forked worker: the parent reports
    STATE.interrupted = True
    if STATE.in_command:
        raise KeyboardInterrupt
    exit_interrupted()


def install():
    """Make SIGINT behave as described in the module docstring (idempotent)."""
    global _MAIN_PID
    _MAIN_PID = os.getpid()
    signal.signal(signal.SIGINT, _handler)


def running_as_program() -> bool:
    """Whether this process is the ``beltid`` program (not a test runner or a notebook importing
    the package), i.e. whether :func:`install` should take over SIGINT."""
    name = os.path.basename(sys.argv[0] if sys.argv else "")
    return name in ("beltid", "beltid.exe", "beltid-script.py") or name == "main.py" and \
        "beltid" in (sys.argv[0] or "")
