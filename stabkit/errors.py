"""One exception hierarchy for the whole package.

The CLI turns every :class:`StabkitError` into one line on stderr and exit
code 2; anything else is a bug and is allowed to show a traceback.
"""
from __future__ import annotations


class StabkitError(Exception):
    """Base class of every error stabkit raises on purpose."""


class InputError(StabkitError, ValueError):
    """A value given to a function or on the command line is not acceptable.

    Parameters
    ----------
    field : str
        Name of the offending parameter or field, e.g. ``"J"`` or ``"duration"``
        (the CLI maps it to its flag or spec field).
    message : str
        What was expected, e.g. ``"must be a finite number > 0, got -1"``.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class SpecError(StabkitError, ValueError):
    """A spec file (TOML) is malformed or holds an invalid value.

    The message always names the file, the section and the field.
    """

    def __init__(self, source: str, where: str, message: str):
        self.source = source
        self.where = where
        self.message = message
        loc = f"{source}: [{where}]" if where else f"{source}"
        super().__init__(f"{loc}: {message}")


class SimulationError(StabkitError):
    """A simulation cannot be set up or run (e.g. it would not fit in memory).

    Parameters
    ----------
    message : str
        What went wrong.
    field : str, optional
        The parameter whose value decides it (``"duration"``,
        ``"scheduler"``...), when there is one: the CLI names the flag or
        spec field that set it.
    """

    def __init__(self, message: str = "", field: str | None = None):
        super().__init__(message)
        if field is not None:
            self.field = field


class OutputError(StabkitError):
    """An output (report, CSV) cannot be written where the user asked.

    Parameters
    ----------
    option : str or None
        The command-line option the path came from (``"-o"``, ``"--csv"``).
    path : str
        The path as given.
    message : str
        What is wrong, e.g. ``"cannot write: folder 'out' does not exist"``.
    """

    def __init__(self, option: str | None, path: str, message: str):
        self.option = option
        self.path = path
        self.message = message
        # repr: a path with a newline must not break the one-line error
        where = f"{option} {path!r}" if option and path else option or repr(path)
        super().__init__(f"{where}: {message}")
