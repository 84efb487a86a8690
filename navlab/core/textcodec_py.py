"""The Python paths of :mod:`navlab.core.textcodec`: Python's ``float`` and ``%``, the references the
compiled kernels are exact against, used for small files (below ``textcodec._SMALL_BYTES`` /
``_SMALL_VALUES``) and for the line numbers of error messages.

:func:`slow_parse` is the line-by-line reference that names the offending line; :func:`py_parse`
is the same conversion with the lines' column counts checked in bulk, handing anything doubtful
to :func:`slow_parse`; :func:`format_small` writes ``%.17g`` rows with Python's ``%``.
"""

from __future__ import annotations

import math
from itertools import chain

import numpy as np

from navlab.core.errors import DataFileError

__all__ = ["line_of_row", "strip_comment", "py_parse", "slow_parse", "format_small"]


def line_of_row(data: bytes, row: int) -> int:
    """The line of a data row, for error messages.

    Parameters
    ----------
    data : bytes
        The file's text.
    row : int
        0-based data row (blank and comment-only lines are not rows).

    Returns
    -------
    int
        Its 1-based line number (the last line's when there are fewer rows).
    """
    k = -1
    for lineno, line in enumerate(data.split(b"\n"), 1):
        if strip_comment(line).split():
            k += 1
            if k == row:
                return lineno
    return lineno


def strip_comment(line: bytes) -> bytes:
    """A line without its comment.

    Parameters
    ----------
    line : bytes
        One line of a data file.

    Returns
    -------
    bytes
        The line up to its first ``%`` or ``#`` (the guide's and the shell's comment marks).
    """
    for ch in (b"%", b"#"):
        j = line.find(ch)
        if j >= 0:
            line = line[:j]
    return line


def py_parse(data: bytes, path, ncols, finite) -> np.ndarray:
    """``textcodec.parse_matrix`` in Python, for files below ``textcodec._SMALL_BYTES``.

    Python's ``float`` per token (the conversion of :func:`slow_parse`, so the same values bit
    for bit), the lines' column counts checked in bulk; anything :func:`slow_parse` might
    refuse (an underscore, a token that is not a number, a row of another length, NaN/inf with
    ``finite``, no rows) goes to it, which raises its message or returns its array.

    Parameters
    ----------
    data : bytes
        The file's text (complete lines).
    path : str or os.PathLike
        The file, for messages.
    ncols : int or None
        Columns every row must have (None: the first row's).
    finite : bool
        Refuse NaN and infinite values.

    Returns
    -------
    (rows, ncols) ndarray of float64

    Raises
    ------
    navlab.core.errors.DataFileError
        Through :func:`slow_parse`, naming the file and line.
    """
    lines = data.split(b"\n")
    if b"%" in data or b"#" in data:
        lines = [strip_comment(ln) if (b"%" in ln or b"#" in ln) else ln for ln in lines]
    if b"_" in data and any(b"_" in ln for ln in lines):   # float reads 1_000; a data file
        return slow_parse(data, path, ncols, finite)      # does not (comments may have _)
    rows = [r for r in map(bytes.split, lines) if r]
    nc = len(rows[0]) if rows and ncols is None else ncols
    if not rows or any(len(r) != nc for r in rows):
        return slow_parse(data, path, ncols, finite)
    try:
        m = np.array(list(map(float, chain.from_iterable(rows))), dtype=np.float64)
    except ValueError:
        return slow_parse(data, path, ncols, finite)
    if finite and not np.isfinite(m).all():
        return slow_parse(data, path, ncols, finite)
    return m.reshape(len(rows), nc)


def slow_parse(data: bytes, path, ncols, finite) -> np.ndarray:
    """Line-by-line parse with Python's ``float``: the reference that names the offending line.

    Parameters
    ----------
    data : bytes
        The file's text.
    path : str or os.PathLike
        The file, for messages.
    ncols : int or None
        Columns every row must have (None: the first row's).
    finite : bool
        Refuse NaN and infinite values.

    Returns
    -------
    (rows, ncols) ndarray of float64

    Raises
    ------
    navlab.core.errors.DataFileError
        A token that is not a number (``1_000`` included), a row of another length, a NaN or
        infinite value with ``finite``; naming the file and line.
    """
    rows = []
    for lineno, line in enumerate(data.split(b"\n"), 1):
        tokens = strip_comment(line).split()
        if not tokens:
            continue
        vals = []
        for tok in tokens:
            try:
                if b"_" in tok:                  # Python's float reads 1_000; a data file does not
                    raise ValueError
                vals.append(float(tok))
            except ValueError:
                raise DataFileError(f"not a number: {tok.decode('utf-8', 'replace')!r}",
                                    file=path, line=lineno) from None
        if ncols is None:
            ncols = len(vals)
        if len(vals) != ncols:
            raise DataFileError(f"{len(vals)} columns, expected {ncols}", file=path, line=lineno)
        if finite and not all(map(math.isfinite, vals)):
            raise DataFileError("NaN or infinite value", file=path, line=lineno)
        rows.append(vals)
    return np.array(rows, dtype=float).reshape(len(rows), ncols or 0)


def format_small(a: np.ndarray) -> bytes:
    """The text of a matrix with Python's ``%``.

    Parameters
    ----------
    a : (rows, cols) ndarray of float64

    Returns
    -------
    bytes
        ``%.17g`` values separated by spaces, each row ending in a newline (ASCII).
    """
    fmt = " ".join(["%.17g"] * a.shape[1]) + "\n"
    return ((fmt * a.shape[0]) % tuple(a.ravel().tolist())).encode("ascii")
