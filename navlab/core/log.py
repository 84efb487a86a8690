"""Run logs: every line a command prints also goes to its log file in the working directory.

While a :class:`RunLog` is open, every :class:`navlab.core.errors.NavlabWarning` (an unknown ini key
with its did-you-mean, a key given twice, a data-file repair, ...) is printed and logged through
:meth:`RunLog.warning`, once per message; a run that fails writes its one-line error into the log
too.  Outside a log (navlab-export, navlab-cov, ...) the command line prints warnings with the same
:func:`format_warning`.

Each line is appended with one ``write`` on an ``O_APPEND`` descriptor under an exclusive
``flock``, so two runs logging into the same file at once interleave whole lines, never the bytes
of their lines (docs/guarantees.md).
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

WARNING_PREFIX = "WARNING: "


def format_warning(msg: str) -> str:
    """The one way navlab shows a warning line: ``WARNING: <msg>``.

    Parameters
    ----------
    msg : object
        The warning text (``str()`` of it).

    Returns
    -------
    str
        ``'WARNING: ' + str(msg)``.

    Examples
    --------
    >>> format_warning("posm_sim.ini:3: h_posm: unknown key")
    'WARNING: posm_sim.ini:3: h_posm: unknown key'
    """
    return WARNING_PREFIX + str(msg)


class RunLog:
    """Print to stdout (unless ``quiet``) and append to ``path``.

    Use as a context manager; the file is opened in append mode, so a log keeps the history of runs,
    each starting with a time-stamped banner.  Inside the block NavlabWarnings go to
    :meth:`warning`; leaving it with an exception logs ``ERROR: <message>`` (a user error),
    ``INTERRUPTED`` (Ctrl-C) or ``ERROR: internal error ...`` (anything else) without printing it
    (the command line prints the error itself).

    Parameters
    ----------
    path : str or os.PathLike or None
        The log file (appended to; its folder is made); None logs in memory only (``lines``).
    quiet : bool
        Do not print :meth:`info` lines (warnings are printed all the same).
    title : str
        The name in the banner line ``===== <title> <local time> =====``.
    """

    def __init__(self, path: str | os.PathLike | None, quiet: bool = False, title: str = "navlab"):
        self.path = None if path is None else Path(path)
        self.quiet = quiet
        self.title = title
        self._fh = None
        self._catch = None
        self._seen: set[str] = set()
        self.lines: list[str] = []

    def __enter__(self) -> "RunLog":
        if self.path is not None:
            from navlab.core.space import plain_os_errors
            with plain_os_errors(self.path.parent, f"append to the run log {self.path.name}"):
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._fh = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o666)
            self._write(f"===== {self.title} {time.strftime('%Y-%m-%d %H:%M:%S')} =====")
        self._capture_warnings()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._catch is not None:
            self._catch.__exit__(None, None, None)
            self._catch = None
        if exc_type is not None:
            self._write(failure_line(exc))
        if self._fh is not None:
            os.close(self._fh)
            self._fh = None

    def _capture_warnings(self) -> None:
        from navlab.core.errors import NavlabWarning
        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        previous = warnings.showwarning
        warnings.simplefilter("always", NavlabWarning)

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, NavlabWarning):
                self.warning(str(message))
            else:
                previous(message, category, filename, lineno, file, line)
        warnings.showwarning = show

    def _write(self, line: str) -> None:
        self.lines.append(line)
        if self._fh is not None:
            _append_line(self._fh, line)

    def info(self, msg: str) -> None:
        """Normal output: printed to stdout (unless quiet) and logged, line by line.

        Parameters
        ----------
        msg : object
            The text (``str()`` of it; several lines are logged as several lines).
        """
        for line in str(msg).splitlines() or [""]:
            self._write(line)
            if not self.quiet:
                print(line)

    def warning(self, msg: str) -> None:
        """A warning: always printed (to stderr), also when quiet, and logged with 'WARNING:'.

        A message already given in this run is not repeated.

        Parameters
        ----------
        msg : object
            The warning text (``str()`` of it), without the ``WARNING:`` prefix.
        """
        msg = str(msg)
        if msg in self._seen:
            return
        self._seen.add(msg)
        for line in msg.splitlines():
            self._write(format_warning(line))
            print(format_warning(line), file=sys.stderr)

    @property
    def warnings(self) -> list[str]:
        """The warnings of this run (without the prefix), in order.

        Returns
        -------
        list of str
            One entry per warning line logged.
        """
        n = len(WARNING_PREFIX)
        return [ln[n:] for ln in self.lines if ln.startswith(WARNING_PREFIX)]


def _append_line(fd: int, line: str) -> None:
    """Append one line with one ``write`` on the O_APPEND descriptor ``fd`` under an exclusive
    flock: two runs logging into the same file at once never mix the bytes of their lines.  A
    log line the disk cannot take is dropped (the run's own error says why)."""
    data = (line + "\n").encode("utf-8")
    try:
        import fcntl
    except ImportError:                         # Windows: O_APPEND alone
        fcntl = None
    try:
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            view = memoryview(data)
            while view:                         # a regular file takes it whole in one write
                view = view[os.write(fd, view):]
        finally:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_UN)
    except OSError:
        pass


def failure_line(exc: BaseException) -> str:
    """The log line for a run that ended with ``exc`` (one line).

    Parameters
    ----------
    exc : BaseException
        What ended the run.

    Returns
    -------
    str
        ``INTERRUPTED (Ctrl-C)`` for KeyboardInterrupt, ``ERROR: <message>`` for a
        :class:`~navlab.core.errors.NavlabError` or a refusal of the machine (a full disk, a
        folder that may not be written: :func:`navlab.core.space.plain_os_error`), else ``ERROR: internal error <type>: ...``
        asking for a bug report.

    Examples
    --------
    >>> from navlab.core.errors import DataFileError
    >>> failure_line(DataFileError("file not found", file="data/IMU_tv.txt"))
    'ERROR: data/IMU_tv.txt: file not found'
    >>> failure_line(KeyboardInterrupt())
    'INTERRUPTED (Ctrl-C)'
    """
    from navlab.core.errors import NavlabError
    if isinstance(exc, KeyboardInterrupt):
        return "INTERRUPTED (Ctrl-C)"
    if isinstance(exc, NavlabError):
        return "ERROR: " + " ".join(str(exc).split("\n"))
    from navlab.core.space import plain_os_error
    plain = plain_os_error(exc)
    if plain is not None:                       # the machine said no: not a bug
        return "ERROR: " + " ".join(str(plain).split("\n"))
    text = " ".join(str(exc).split("\n"))
    return f"ERROR: internal error {type(exc).__name__}: {text} (a bug in navlab: run the " \
           "command with --debug and report the traceback)"
