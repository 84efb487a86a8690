"""Room to write: free disk space and memory before a run, and the plain errors when the machine
says no (a full disk, a quota, a folder that cannot be written).

The parts estimate the bytes a run will write (the simulator from its steps, sensors and rates:
:func:`navlab.simulator.run.estimate_run`) and call :func:`check_room` before they write
anything: a run that cannot fit is refused with one line naming both figures and the key to
change.  An error of the operating system during a write (``ENOSPC``, ``EDQUOT``, ``EFBIG``,
``EACCES``, ``EPERM``, ``EROFS``, and numpy's short write ``N requested and M written``) becomes a
:class:`NoRoomError` or :class:`NotWritableError` through :func:`plain_os_error`: one line naming
the folder and what was attempted (the staged folders of :mod:`navlab.core.staging` are deleted,
so the old results stay as they were).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
from pathlib import Path

from navlab.core.errors import NavlabError

__all__ = ["NoRoomError", "NotWritableError", "free_bytes", "available_memory", "format_bytes",
           "format_seconds", "check_room", "plain_os_error", "plain_os_errors", "ROOM_ERRNOS",
           "ACCESS_ERRNOS", "SPACE_MARGIN"]

#: Errors of a full disk or a quota (the write may succeed elsewhere or after freeing space).
ROOM_ERRNOS = {errno.ENOSPC: "no space left on the device", errno.EFBIG: "file too large",
               getattr(errno, "EDQUOT", 122): "disk quota exceeded"}
#: Errors of a folder or file that may not be written.
ACCESS_ERRNOS = {errno.EACCES: "permission denied", errno.EPERM: "operation not permitted",
                 errno.EROFS: "read-only file system"}
#: Kept free beyond the estimate [fraction of it] (file-system blocks, logs, the estimate's error).
SPACE_MARGIN = 0.1
_SHORT_WRITE = re.compile(r"(\d+) requested and (\d+) written")


class NoRoomError(NavlabError):
    """Not enough disk space (or memory) for what a run would write (or hold)."""


class NotWritableError(NavlabError):
    """A folder or file that may not be written (permissions, immutable, read-only mount)."""


def _existing(folder) -> Path:
    p = Path(os.path.abspath(folder))
    while not p.exists() and p.parent != p:
        p = p.parent
    return p


def free_bytes(folder) -> int:
    """Bytes free for an ordinary user on the file system of ``folder`` (or of its nearest
    existing parent).

    Parameters
    ----------
    folder : str or os.PathLike
        A folder (need not exist yet).

    Returns
    -------
    int
        ``shutil.disk_usage(...).free`` [bytes].
    """
    return int(shutil.disk_usage(_existing(folder)).free)


def available_memory() -> int | None:
    """Memory available to a new process without swapping [bytes] (``MemAvailable`` of
    /proc/meminfo), or None where it is not known.

    Returns
    -------
    int or None
        Bytes.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def format_bytes(n: float) -> str:
    """A byte count for a message: ``'1.3 GB'``, ``'420 kB'`` (SI units).

    Parameters
    ----------
    n : float
        Bytes.

    Returns
    -------
    str
        Two or three significant digits and the unit.

    Examples
    --------
    >>> format_bytes(1.3e9), format_bytes(420e3), format_bytes(12)
    ('1.3 GB', '420 kB', '12 bytes')
    """
    n = float(n)
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(n) >= f:
            v = n / f
            return f"{v:.2g} {unit}" if v < 10 else f"{v:.0f} {unit}"
    return f"{n:.0f} bytes"


def format_seconds(s: float) -> str:
    """A duration for a message: ``'40 s'``, ``'12 min'``, ``'3.5 h'``, ``'4 days'``.

    Parameters
    ----------
    s : float
        Seconds.

    Returns
    -------
    str
        The duration, rounded.

    Examples
    --------
    >>> format_seconds(40.2), format_seconds(720), format_seconds(12600)
    ('40 s', '12 min', '3.5 h')
    """
    s = float(s)
    if s < 120:
        return f"{s:.2g} s" if s < 10 else f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.2g} h"
    return f"{s / 86400:.0f} days"


def check_room(folder, need_bytes: float, *, what: str, key: str | None = None,
               file=None, memory_bytes: float | None = None, advice: str = "") -> None:
    """Refuse a run that would not fit: ``need_bytes`` on the disk of ``folder`` (plus
    SPACE_MARGIN) or ``memory_bytes`` in memory.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the run writes.
    need_bytes : float
        Its estimate of the bytes it writes.
    what : str
        The run, for the message (``'this simulation'``).
    key : str, optional
        The ini key that sets the size (named in the message).
    file : str or os.PathLike, optional
        The ini file of ``key``.
    memory_bytes : float, optional
        Its estimate of the memory it holds at the peak [bytes].
    advice : str
        What to change (appended to the message).

    Raises
    ------
    NoRoomError
        The estimate exceeds the free space (or the available memory).
    """
    free = free_bytes(folder)
    if need_bytes * (1 + SPACE_MARGIN) > free:
        raise NoRoomError(f"{what} writes about {format_bytes(need_bytes)} but "
                          f"{_existing(folder)} has {format_bytes(free)} free: free space, or "
                          f"make the run smaller{advice}", file=file, key=key)
    avail = available_memory() if memory_bytes is not None else None
    if avail is not None and memory_bytes > avail:
        raise NoRoomError(f"{what} needs about {format_bytes(memory_bytes)} of memory but "
                          f"{format_bytes(avail)} are available: make the run smaller{advice}",
                          file=file, key=key)


def plain_os_error(exc: BaseException, folder=None, action: str | None = None
                   ) -> NavlabError | None:
    """The one-line user error for an error of the operating system that is the machine's
    answer, not a bug: a full disk, a quota, a folder that may not be written; None for others.

    Parameters
    ----------
    exc : BaseException
        The error (an ``OSError``; anything else gives None).
    folder : str or os.PathLike, optional
        The folder being written (default: the folder of the error's file).
    action : str, optional
        What was attempted (``'write data/'``; default: write the error's file).

    Returns
    -------
    NoRoomError or NotWritableError or None
        The error to raise instead (``from exc``).
    """
    if isinstance(exc, NavlabError) or not isinstance(exc, OSError):
        return None
    name = exc.filename if isinstance(exc.filename, (str, bytes, os.PathLike)) else None
    where = Path(os.fsdecode(folder)) if folder is not None else \
        (Path(os.fsdecode(name)).parent if name else None)
    shown = where if where is not None else "the working directory"
    if action is None:
        action = f"write {Path(os.fsdecode(name)).name}" if name else "write"
    short = _SHORT_WRITE.search(str(exc)) if exc.errno is None else None
    if exc.errno in ROOM_ERRNOS or short:
        reason = ROOM_ERRNOS.get(exc.errno, "the disk took only part of a write (a full "
                                 "disk, a quota or a file-size limit)")
        if exc.errno == errno.EFBIG:
            return NoRoomError(f"cannot {action}: {reason} ({shown}: a file-size limit, ulimit "
                               "-f, or the file system's largest file); nothing was replaced: "
                               "the old results are as they were")
        free = ""
        with contextlib.suppress(OSError):
            free = f", {format_bytes(free_bytes(where if where is not None else '.'))} free now"
        return NoRoomError(f"cannot {action}: {reason} ({shown}{free}); nothing was replaced: "
                           "the old results are as they were; free space and run again")
    if exc.errno in ACCESS_ERRNOS:
        target = Path(os.fsdecode(name)) if name else shown
        return NotWritableError(f"cannot {action}: {ACCESS_ERRNOS[exc.errno]} on {target} "
                                f"(folder {shown}); nothing was replaced: make the folder "
                                "writable (chmod, chattr -i, a read-write mount) and run again")
    return None


@contextlib.contextmanager
def plain_os_errors(folder=None, action: str | None = None):
    """Turn the machine's refusals inside the block into :func:`plain_os_error`'s user errors.

    Parameters
    ----------
    folder : str or os.PathLike, optional
        The folder being written.
    action : str, optional
        What is attempted (for the message).

    Yields
    ------
    None
    """
    try:
        yield
    except OSError as exc:
        err = plain_os_error(exc, folder, action)
        if err is None:
            raise
        raise err from exc
