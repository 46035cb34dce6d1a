"""acpl's own errors: one base, so that the command line can tell bad input (one line,
exit status 2) from a bug (a traceback).

Each subclass also derives from the built-in error it stands for, so ``except
ValueError`` keeps catching a bad value.
"""

from __future__ import annotations


class AcplError(Exception):
    """Base of every error acpl raises on purpose; its message names what was wrong."""


class InputError(AcplError, ValueError):
    """A bad value given to acpl: an unknown name, a count out of range, a wrong shape."""


class MissingError(AcplError, FileNotFoundError):
    """A file or folder acpl needs is not there."""
