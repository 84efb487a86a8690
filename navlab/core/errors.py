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
    message : str
        What is wrong and, where possible, what to do about it.
    file : str or os.PathLike, optional
        Path of the offending file.
    line : int, optional
        1-based line number in ``file``.
    key : str, optional
        Ini key, column or option name.

    Examples
    --------
    >>> print(NavlabError("must be a time step, > 0, got -1 s", file="simulator.ini", line=12,
    ...                   key="h"))
    simulator.ini:12: h: must be a time step, > 0, got -1 s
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
    """``'file:line: key: '`` with the parts that are known ('' when none is).

    Parameters
    ----------
    file : str or None
        File name or path; the line number is shown only with it.
    line : int or None
        1-based line number in ``file``.
    key : str or None
        Ini key, column or option name.

    Returns
    -------
    str
        The location prefix of a message, each known part followed by ``': '``.

    Examples
    --------
    >>> format_location("estimator.ini", 7, "n_of_k_KF_per_reset")
    'estimator.ini:7: n_of_k_KF_per_reset: '
    >>> format_location(None, None, None)
    ''
    """
    parts = []
    if file is not None:
        parts.append(file if line is None else f"{file}:{line}")
    if key is not None:
        parts.append(key)
    return "".join(p + ": " for p in parts)


def warn(message: str, *, file=None, line=None, key=None, stacklevel: int = 2) -> None:
    """Issue a :class:`NavlabWarning` whose text names file, line and key like an error.

    Parameters
    ----------
    message : str
        What is odd, and what navlab did about it.
    file : str or os.PathLike, optional
        The file concerned.
    line : int, optional
        1-based line number in ``file``.
    key : str, optional
        Ini key, column or option name.
    stacklevel : int
        As for :func:`warnings.warn`, counted from the caller of ``warn``.
    """
    loc = format_location(None if file is None else os.fspath(file), line, key)
    warnings.warn(loc + message, NavlabWarning, stacklevel=stacklevel + 1)


def num(x) -> str:
    """A number for a message, as Python writes a float (``9.0``, ``1e+300``, ``nan``), never a
    numpy repr such as ``np.float64(9.0)``.

    Parameters
    ----------
    x : object
        A number (Python or numpy); anything ``float()`` refuses is shown with ``str()``.

    Returns
    -------
    str
        ``repr(float(x))``, else ``str(x)``.

    Examples
    --------
    >>> import numpy as np
    >>> num(np.float64(9.0)), num(1e300), num("abc")
    ('9.0', '1e+300', 'abc')
    """
    try:
        return repr(float(x))
    except (TypeError, ValueError):
        return str(x)
