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

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_NOT_CONVERGED = 3
EXIT_INTERRUPTED = 130


class BeltidError(Exception):
    """Base class of every error the toolkit raises on purpose."""

    exit_status = EXIT_INTERNAL


class InputError(BeltidError, ValueError):
    """Bad input: a missing column, NaN, non-increasing time axis, empty file, unknown name, ...

    The message names the file, column, row or parameter (``column="--name"``: a command-line
    option, printed as such). The CLI turns it into exit status 2.
    """

    exit_status = EXIT_INPUT

    def __init__(self, message, *, path=None, column=None, row=None):
        self.path = None if path is None else str(path)
        self.column = column
        self.row = row
        where = []
        if self.path is not None:
            where.append(f"file '{self.path}'")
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
