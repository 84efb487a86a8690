"""Text tables (guide D.2, footnote 1): the atomic writers and the checked readers every data
file of a working directory goes through.

Every file is plain text, one row per time step, numbers separated by white space (Matlab's
``save -ascii`` layout, transposed to one row per epoch as in guide D.2, footnote 1).  ``%`` and
``#`` start a comment that runs to the end of the line; blank lines are ignored; line numbers in
error messages count every physical line from 1.

Writing uses ``%.17g`` (17 significant digits), so a write/read round trip is bit-exact for every
finite double, subnormals and negative zero included.  The text <-> float conversion lives in
:mod:`navlab.core.textcodec` (compiled, exact; reading 1 h of 100 Hz IMU data takes about 0.3 s of CPU).

Writes are atomic: a temporary file in the same folder, fsync, ``os.replace``.  ``write_many``
replaces none of its files unless all temporaries were written.

Single-column files read as 1-D arrays ``(N,)``, multi-column files as ``(N, k)``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from navlab.core import textcache
from navlab.core.errors import DataFileError, num
from navlab.core.limits import check_time_range
from navlab.core.staging import checkpoint, fsync_dir, write_temp
from navlab.core.textcodec import check_complete, format_matrix_buffer, parse_matrix
from navlab.core.textcodec_py import line_of_row as _line_of_row
from navlab.core.workdir import find_file_ci

_write_temp = write_temp          # the one temporary-file writer (navlab.core.staging)


def _target(path) -> Path:
    """``path``, or the existing file in its folder spelt with another case (NavLab on Windows)."""
    path = Path(path)
    return find_file_ci(path.parent, path.name) or path


#: Threads that format and write the files of one ``write_many`` group in parallel (the numba
#: formatter and the file writes release the GIL); groups smaller than _PARALLEL_BYTES stay serial.
WRITE_THREADS = 2
_PARALLEL_BYTES = 1 << 20


def _prepare_and_write(path, content) -> tuple[Path, Path]:
    """Format ``content`` (array, bytes-like or str) and write it to a temporary next to its
    target; returns (temporary, target)."""
    if isinstance(content, str):
        content = content.encode("utf-8")
    elif not isinstance(content, (bytes, bytearray, memoryview)) and not callable(content):
        content = format_matrix_buffer(content)
    target = _target(path)
    return _write_temp(target, content), target


def _content_size(content) -> int:
    if isinstance(content, (str, bytes, bytearray, memoryview)):
        return len(content)
    if callable(content):
        return 0
    return 20 * int(np.size(content))


def write_many(items) -> list[Path]:
    """Write several files atomically as a group: {path: array or bytes/str} (or pairs).

    All contents go to temporary files next to their targets first; only when every one of them was
    written and fsynced are they renamed over the targets, so a failure replaces none of the files.
    Arrays are written as ``format_matrix`` text.  Large groups are formatted and written by
    WRITE_THREADS threads.  An existing file spelt with another case is replaced under its own
    name.

    Parameters
    ----------
    items : dict or iterable of (path, content) pairs
        ``path`` (str or os.PathLike) -> ``content``: an array ((N,) or (N, k), any unit, written
        ``%.17g``), bytes-like, str (written as UTF-8), or a function ``write(fh)`` that
        streams the content into the binary file it is given.

    Returns
    -------
    list of Path
        The files written, in the order given.
    """
    pairs = list(items.items()) if isinstance(items, dict) else list(items)
    temps: list[tuple[Path, Path]] = []
    parallel = len(pairs) > 1 and WRITE_THREADS > 1 and \
        sum(_content_size(c) for _, c in pairs) >= _PARALLEL_BYTES
    futures = []
    try:
        if parallel:
            from concurrent.futures import ThreadPoolExecutor
            with ThreadPoolExecutor(min(WRITE_THREADS, len(pairs))) as ex:
                futures = [ex.submit(_prepare_and_write, path, c) for path, c in pairs]
                for f in futures:
                    temps.append(f.result())
        else:
            for path, content in pairs:
                temps.append(_prepare_and_write(path, content))
    except BaseException:
        for f in futures:                    # the executor has finished every task by now
            if f.done() and not f.cancelled() and f.exception() is None and f.result() not in temps:
                temps.append(f.result())
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, target in temps:
        checkpoint(f"replace {target.name}")
        os.replace(tmp, target)
    for folder in {t.parent for _, t in temps}:
        fsync_dir(folder)
    return [t for _, t in temps]


def write_text_atomic(path, text: str | bytes) -> Path:
    """Write ``text`` to ``path`` atomically (temporary file, fsync, os.replace).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    text : str or bytes
        Its content (str as UTF-8).

    Returns
    -------
    Path
        The file written (an existing file's spelling when it differs only in case).
    """
    return write_many([(path, text)])[0]


def write_matrix(path, array) -> Path:
    """Write ``array`` to ``path`` as '%.17g' text, one row per line, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    array : (N,) or (N, k) array_like
        The table (float64), any unit; a 1-D array is one column.

    Returns
    -------
    Path
        The file written (an existing file's spelling when it differs only in case).
    """
    return write_many([(path, format_matrix_buffer(array))])[0]


def read_matrix(path, ncols: int | None = None, *, finite: bool = True,
                complete: bool = True) -> np.ndarray:
    """Read a text table: (N,) when it has one column, else (N, k) float64.

    ``ncols`` is the required number of columns (None: all rows as many as the first).  Errors
    (DataFileError naming file and line): missing file, empty file, wrong column count, a token that
    is not a number, NaN/inf (unless ``finite=False``), and (``complete``, the default) a last data
    line without a line break after it: the file may be cut off inside its last number.  Files a
    person types (ZUPT, quality intervals, desired times) are read with ``complete=False``.

    Parameters
    ----------
    path : str or os.PathLike
        The text file.
    ncols : int, optional
        Required number of columns.
    finite : bool
        Refuse NaN and infinite values.
    complete : bool
        Refuse a last data line without a line break.

    Returns
    -------
    (N,) or (N, k) ndarray
        The numbers, float64 (1-D for a one-column file), units as in the file.

    Raises
    ------
    navlab.core.errors.DataFileError
        As above, naming the file and the line.

    Examples
    --------
    A write/read round trip is bit-exact:

    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = write_matrix(Path(folder) / "table.txt", np.array([[0.1, 1 / 3], [2.0, -0.0]]))
    ...     text, m = path.read_text(), read_matrix(path)
    >>> print(text, end="")
    0.10000000000000001 0.33333333333333331
    2 -0
    >>> bool(m[0, 1] == 1 / 3), bool(np.signbit(m[1, 1]))
    (True, True)
    """
    path = Path(path)
    m = textcache.lookup(path, ncols, finite, complete)
    if m is None:
        m = _read_text_matrix(path, ncols, finite, complete)
    return m[:, 0] if m.shape[1] == 1 else m


def _read_text_matrix(path: Path, ncols, finite, complete) -> np.ndarray:
    """Parse the text file ``path`` (read_matrix's checks) and write its cache entry."""
    try:
        read_ns = time.time_ns()
        st = os.stat(path)
        data = path.read_bytes()
    except FileNotFoundError:
        raise DataFileError("file not found", file=path) from None
    except OSError as exc:
        raise DataFileError(f"cannot read the file: {exc.strerror}", file=path) from None
    m = parse_matrix(data, path, ncols, finite, complete=complete)
    if st.st_size >= textcache.MIN_BYTES:
        textcache.remember(path, st, read_ns, data, m, complete or _is_complete(data))
    return m


def _is_complete(data: bytes) -> bool:
    try:
        check_complete(data)
    except DataFileError:
        return False
    return True


def check_increasing(t: np.ndarray, path) -> None:
    """DataFileError at the first time not after the one before it.

    Parameters
    ----------
    t : (N,) ndarray
        Times read from ``path`` [s].
    path : str or os.PathLike
        The file (for the message's file and line).

    Raises
    ------
    navlab.core.errors.DataFileError
        ``t[k] <= t[k - 1]`` for some k.
    """
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise DataFileError(f"time vector not strictly increasing: t = {num(t[k])} follows "
                            f"t = {num(t[k - 1])}", file=path,
                            line=_line_of_row(Path(path).read_bytes(), k))


def read_tv(path, *, complete: bool = True) -> np.ndarray:
    """A time vector (one column, s after start_time), checked strictly increasing and within
    ``|t| <= TIME_LIMIT_S``.

    Parameters
    ----------
    path : str or os.PathLike
        The time-vector file (e.g. ``data/IMU_tv.txt``).
    complete : bool
        As in :func:`read_matrix`.

    Returns
    -------
    tv : (N,) ndarray
        Times [s after start_time].

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error (:func:`read_matrix`), a time not after the one before it, or beyond
        ``TIME_LIMIT_S``, naming the line.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     read_tv(write_matrix(Path(folder) / "posm_tv.txt", np.array([1.0, 3.0, 2.0])))
    Traceback (most recent call last):
    ...
    navlab.core.errors.DataFileError: .../posm_tv.txt:3: time vector not strictly increasing: ...
    """
    t = read_matrix(path, 1, complete=complete)
    check_increasing(t, path)
    check_time_range(t, path)
    return t
