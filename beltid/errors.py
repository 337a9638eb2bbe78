"""The toolkit's exceptions and the exit statuses the command line maps them to.

Exit statuses (documented in the README):

====  ==========================================================
 0    success
 1    unexpected internal error (a bug: please report it)
 2    bad input: file, column, row or parameter named in the message
 3    a fit or solver did not converge; nothing was stored as a success
130   interrupted (Ctrl-C); the message says whether the run was stored
====  ==========================================================
"""

import contextvars

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NOT_CONVERGED = 3
EXIT_INTERRUPTED = 130


#: True while the command line runs a command: errors then name command-line options
#: (``--tension-N``); from the Python API they name the function's parameters (``tension_N``).
CLI: contextvars.ContextVar = contextvars.ContextVar("beltid_cli", default=False)


class BeltidError(Exception):
    """Base class of every error the toolkit raises on purpose."""

    exit_status = EXIT_INTERNAL


class InputError(BeltidError, ValueError):
    """Bad input: a missing column, NaN, non-increasing time axis, empty file, unknown name, ...

    The message names the file, column, row or parameter (``column="--name"``: a command-line
    option, printed as such; ``param="name"``: an argument of an API function, printed as the
    command-line option while the CLI runs, :data:`CLI`). The CLI turns it into exit status 2.
    """

    exit_status = EXIT_INPUT

    def __init__(self, message, *, path=None, column=None, row=None, param=None, option=None):
        self.path = None if path is None else str(path)
        self.column = column
        self.row = row
        self.param = param
        self.detail = message
        where = []
        if self.path is not None:
            where.append(f"file '{self.path}'")
        if param is not None:
            where.append(f"option '{option or option_name(param)}'" if CLI.get()
                         else f"parameter '{param}'")
        if column is not None:   # a command-line option named as the "column" is called one
            kind = "option" if str(column).startswith("--") else "column"
            where.append(f"{kind} '{column}'")
        if row is not None:
            where.append(f"row {row}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)


class ConvergenceError(BeltidError, RuntimeError):
    """A fit, Newton solve or integrator did not converge. The CLI turns it into exit status 3."""

    exit_status = EXIT_NOT_CONVERGED

    def __init__(self, message, *, result=None):
        self.result = result
        super().__init__(message)


class StoreError(BeltidError, OSError):
    """The HDF5 result store cannot be read or written (not a beltid store, damaged, write-protected,
    another user's, locked too long, ...); the message is one line and nothing was changed."""

    exit_status = EXIT_INPUT


#: API parameter -> command-line option where the two are not spelled alike.
OPTION_NAMES = {"n_modes": "--modes", "set": "--set", "effects": "--effect",
                "config": "--config", "f_max_Hz": "--fmax", "records": "FILES",
                "damping": "DAMPING", "freqs": "FREQS", "frfs": "FRF", "frf": "FRF",
                "files": "FILES"}


def option_name(param: str) -> str:
    """The command-line option of API parameter ``param`` (``tension_N`` -> ``--tension-N``)."""
    return OPTION_NAMES.get(param) or "--" + param.replace("_", "-")
