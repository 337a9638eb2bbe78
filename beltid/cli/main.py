"""The ``beltid`` command group: one module per subcommand, registered in ``_COMMANDS``."""

from __future__ import annotations

from beltid.cli import interrupts as _interrupts

if _interrupts.running_as_program():  # first: from here on a Ctrl-C exits 130, no traceback
    _interrupts.install()

import importlib  # noqa: E402
import logging
import sys

import click

from beltid._version import __version__

#: Subcommand modules of beltid.cli; each defines a click command named ``command``.
_COMMANDS = [
    "fit_longitudinal",
    "history",
    "show",
    "fit_ei",
    "fit_rayleigh",
    "fit_frf",
    "frequencies",
    "frf", "circle_fit",
    "simulate",
    "batch",
    "effects",
    "diagnose",
    "plan",
    "discover",
    "compare",
]


#: The spellings of ``-v`` that count wherever they stand on the command line.
_VERBOSE = {"-v": 1, "-vv": 2, "-vvv": 3, "--verbose": 1}


class _Group(click.Group):
    """The beltid group: ``-v``/``--verbose`` counts before the subcommand and after it alike
    (``beltid fit-ei F -v``); everything after ``--`` is left as it is."""

    def parse_args(self, ctx, args):
        args = list(args)
        end = args.index("--") if "--" in args else len(args)
        moved = [a for a in args[:end] if a in _VERBOSE]
        if moved:
            args = moved + [a for a in args[:end] if a not in _VERBOSE] + args[end:]
        return super().parse_args(ctx, args)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="beltid")
@click.option("-v", "--verbose", count=True,
              help="More log output on standard error (-vv: debug); also after the subcommand.")
def cli(verbose):
    """Identify belt material parameters (EA, cA, EI, damping) from laboratory measurements.

    Exit status: 0 success, 2 bad input, 3 fit/solver not converged, 1 internal error,
    130 interrupted (Ctrl-C); `beltid batch` also 4: at least one job failed (the others are
    stored).
    """
    # -v: INFO, -vv: DEBUG of beltid's modules (named), on standard error; data stays on stdout
    logging.basicConfig(level=max(logging.DEBUG, logging.WARNING - 10 * verbose), stream=sys.stderr,
                        format="beltid: %(message)s" if not verbose else
                        "beltid: %(levelname)s %(name)s: %(message)s", force=True)


for _name in _COMMANDS:
    _mod = importlib.import_module(f"beltid.cli.{_name}")
    cli.add_command(_mod.command)


def main():
    """The ``beltid`` program (the console entry point): :func:`cli`, then the process ends
    without Python's interpreter teardown.

    Freeing every module of numpy, scipy and pandas one by one at exit took 0.2 s of each
    command (measured: 0.23 s between the last atexit handler and the end of the process for
    ``fit-ei``; 0.013 s with ``os._exit``), time in which the result is already printed and
    stored. So once the command has returned its status, the atexit handlers run (logging,
    multiprocessing, h5py), both streams are flushed and the process exits with that status
    directly. If a thread other than daemons is still running, the normal shutdown (which joins
    it) is kept. In-process callers (tests, notebooks) use :func:`cli`, which exits normally."""
    import atexit
    import os
    import threading

    try:
        cli.main(prog_name="beltid")          # standalone mode: always ends in SystemExit
        code = 0
    except SystemExit as exc:
        code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):           # sys.exit("message")
        sys.stderr.write(f"{code}\n")
        code = 1
    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.main_thread()):
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):          # a closed pipe (| head): nothing more to say
            pass
    os._exit(code)
