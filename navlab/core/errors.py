"""User errors and warnings that carry where the problem is (file, line, key).

A :class:`NavlabError` is a mistake in the user's input (an ini value, a data file, an argument):
the command-line entry points print ``str(err)`` as one line and exit with code 2.  Anything else
that escapes is a bug and gets a traceback.
"""

from __future__ import annotations

import os
import warnings


class NavlabError(Exception):
    """A user error.  ``str()`` gives one line: ``file:line: key: message``.

    Parameters
    ----------
    message : what is wrong and, where possible, what to do about it.
    file : path of the offending file (optional).
    line : 1-based line number in ``file`` (optional).
    key : ini key, column or option name (optional).
    """

    def __init__(self, message: str, *, file: str | os.PathLike | None = None,
                 line: int | None = None, key: str | None = None):
        self.message = message
        self.file = None if file is None else os.fspath(file)
        self.line = line
        self.key = key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return format_location(self.file, self.line, self.key) + self.message


class IniError(NavlabError):
    """Bad syntax or value in an ini file."""


class ConfigError(NavlabError):
    """A configuration that is syntactically fine but missing or impossible."""


class DataFileError(NavlabError):
    """A data file in ``data/`` that is missing, malformed or inconsistent."""


class NavlabWarning(UserWarning):
    """A problem worth telling the user about that does not stop the run."""


def format_location(file: str | None, line: int | None, key: str | None) -> str:
    """``'file:line: key: '`` with the parts that are known ('' when none is)."""
    parts = []
    if file is not None:
        parts.append(file if line is None else f"{file}:{line}")
    if key is not None:
        parts.append(key)
    return "".join(p + ": " for p in parts)


def warn(message: str, *, file=None, line=None, key=None, stacklevel: int = 2) -> None:
    """Issue a :class:`NavlabWarning` whose text names file, line and key like an error."""
    loc = format_location(None if file is None else os.fspath(file), line, key)
    warnings.warn(loc + message, NavlabWarning, stacklevel=stacklevel + 1)


def num(x) -> str:
    """A number for a message, as Python writes a float (``9.0``, ``1e+300``, ``nan``), never a
    numpy repr such as ``np.float64(9.0)``."""
    try:
        return repr(float(x))
    except (TypeError, ValueError):
        return str(x)
