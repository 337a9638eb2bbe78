"""A campaign of fits: the campaign file and the loop that runs its jobs on an executor.

A campaign file (TOML; README "Campaigns") is a list of ``[[job]]`` tables::

    [[job]]
    name = "5PK1200 day 1, span"        # optional; default "job-<n>"
    command = "fit-ei"                  # a fitting subcommand
    args = ["freqs_day1.csv", "--model", "span"]   # exactly its command-line arguments

Paths in ``args`` are relative to the campaign file. This module knows nothing of the commands
(the command line checks them) and nothing of the store: :func:`run_campaign` hands every
finished job to a callback of the caller, which alone writes the store.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from beltid.errors import InputError


@dataclass
class Job:
    """One ``[[job]]`` of a campaign (``index`` 1-based, in file order)."""

    index: int
    name: str
    command: str
    args: list
    payload: dict = field(default_factory=dict)  # what the worker needs (set by the caller)


@dataclass
class Outcome:
    """What became of one job. ``status``: 0 stored, 2 bad input, 3 not converged, 1 internal
    error, 130 not run (interrupted), -1 not run yet."""

    job: Job
    status: int = -1
    result: object = None          # the FitResult of a successful job
    plotter: object = None
    error: str = ""
    traceback: str = ""
    started_utc: str | None = None
    elapsed_s: float = float("nan")
    run_id: str | None = None

    @property
    def ok(self) -> bool:
        return self.status == 0


def read_campaign(path) -> tuple[Path, list[Job]]:
    """Parse and check the structure of a campaign file; returns (its folder, the jobs).

    Bad structure (not TOML, no ``[[job]]``, a job without ``command`` or with ``args`` not a
    list of strings, an unknown key, two jobs of the same name) is an InputError naming the file
    and the job.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("campaign file does not exist", path=path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"is not a valid TOML campaign: {exc}", path=path) from exc
    unknown = set(data) - {"job"}
    if unknown:
        raise InputError(f"unknown top-level key(s) {', '.join(sorted(unknown))}; a campaign is a "
                         "list of [[job]] tables", path=path)
    raw = data.get("job")
    if not isinstance(raw, list) or not raw:
        raise InputError("holds no [[job]] tables (each with command = \"fit-...\" and "
                         "args = [...])", path=path)
    jobs, names = [], set()
    for i, tb in enumerate(raw, start=1):
        where = f"[[job]] {i}"
        if not isinstance(tb, dict):
            raise InputError(f"{where} is not a table", path=path)
        name = tb.get("name", f"job-{i}")
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"{where}: name must be a non-empty string", path=path, column="name")
        where = f"{where} ('{name}')"
        extra = set(tb) - {"name", "command", "args"}
        if extra:
            raise InputError(f"{where}: unknown key(s) {', '.join(sorted(extra))} (known: name, "
                             "command, args)", path=path)
        cmd = tb.get("command")
        if not isinstance(cmd, str):
            raise InputError(f"{where}: needs command = \"fit-...\" (a fitting subcommand)",
                             path=path, column="command")
        args = tb.get("args", [])
        if not isinstance(args, list) or not all(isinstance(a, str) for a in args):
            raise InputError(f"{where}: args must be a list of strings (the command-line "
                             "arguments)", path=path, column="args")
        if name in names:
            raise InputError(f"{where}: two jobs are named '{name}'; names must be unique",
                             path=path, column="name")
        names.add(name)
        jobs.append(Job(i, name, cmd, list(args)))
    return p.resolve().parent, jobs


def run_campaign(executor, work, jobs, on_done) -> list[Outcome]:
    """Submit ``work(job.payload)`` for every job and call ``on_done(outcome)`` as each finishes.

    ``work`` returns a dict with the fields of :class:`Outcome` (except ``job``); it should catch
    its own errors. An exception from the executor itself (a lost worker, an unpicklable result)
    makes that job's outcome an internal error; the other jobs go on. KeyboardInterrupt cancels the jobs
    not yet finished, marks them interrupted (status 130) and is re-raised after ``on_done`` has
    had every outcome that did finish; the returned (or interrupted) list is in job order.
    """
    outcomes = {j.index: Outcome(j) for j in jobs}
    futures = {}
    try:
        for j in jobs:
            futures[executor.submit(work, j.payload)] = j
        for fut in executor.as_completed(list(futures)):
            j = futures[fut]
            out = outcomes[j.index]
            t0 = time.perf_counter()
            try:
                fields = fut.result()
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # noqa: BLE001 - the executor failed this one job
                fields = {"status": 1, "error": f"{type(exc).__name__}: {exc}",
                          "elapsed_s": time.perf_counter() - t0}
            for k, v in fields.items():
                setattr(out, k, v)
            on_done(out)
    except KeyboardInterrupt:
        executor.cancel([f for f in futures if not f.done()])
        for out in outcomes.values():
            if out.status == -1:
                out.status, out.error = 130, "interrupted before it finished"
        raise CampaignInterrupted([outcomes[j.index] for j in jobs]) from None
    return [outcomes[j.index] for j in jobs]


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_campaign`; ``outcomes`` holds every job, finished or not."""

    def __init__(self, outcomes):
        super().__init__("interrupted")
        self.outcomes = outcomes


__all__ = ["Job", "Outcome", "read_campaign", "run_campaign", "CampaignInterrupted"]
