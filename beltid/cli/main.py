"""The ``beltid`` command group: one module per subcommand, registered in ``_COMMANDS``."""

from __future__ import annotations

import importlib
import logging

import click

from beltid._version import __version__

#: Subcommand modules of beltid.cli; each defines a click command named ``command``.
_COMMANDS = [
    "fit_longitudinal",
    "history",
    "show",
    "fit_ei",
    "frequencies",
    "frf", "circle_fit",
    "simulate",
]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="beltid")
@click.option("-v", "--verbose", count=True, help="More log output on standard error.")
def cli(verbose):
    """Identify belt material parameters (EA, cA, EI, damping) from laboratory measurements.

    Exit status: 0 success, 2 bad input, 3 fit/solver not converged, 1 internal error.
    """
    logging.basicConfig(level=logging.WARNING - 10 * verbose, format="beltid: %(message)s")


for _name in _COMMANDS:
    _mod = importlib.import_module(f"beltid.cli.{_name}")
    cli.add_command(_mod.command)
