"""Physical ranges of the D.2 measurement files and of their times.

Each sensor's definition (navlab.sensors) gives the :class:`Limit` of its files;
:func:`navlab.core.datafiles.read_group` and ``write_group`` check them with :func:`check_limit`
(one flat bound over the whole array first, the per-row quantity only when that bound fails).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError, num
from navlab.core.textcodec_py import line_of_row as _line_of_row


@dataclass(frozen=True)
class Limit:
    """The physical range of one D.2 measurement file (each sensor's definition gives its own,
    navlab.sensors), checked by :func:`read_group` and :func:`write_group`.

    ``quantity`` what is checked (per row): ``rate`` the largest axis of the increment divided by
    the nominal sample interval (median of the time steps), ``norm`` the 3-vector's length,
    ``unit`` how far the length is from 1, ``value`` the value itself; it must lie in
    ``[low, high]`` (``unit`` of the check).  ``why`` says where the limit comes from.
    """
    quantity: str
    what: str
    low: float
    high: float
    unit: str
    why: str


#: Times in D.2 time vectors: |t| <= TIME_LIMIT_S (s after start_time; 317 years, so even UNIX
#: times pass, and 1e300 does not).
TIME_LIMIT_S = 1e10


def limit_quantity(m: np.ndarray, tv: np.ndarray, limit: Limit) -> np.ndarray:
    """The quantity ``limit`` checks, per row of a measurement array (:class:`Limit`).

    Parameters
    ----------
    m : (N,) or (N, k) ndarray
        Measurements, D.2 units.
    tv : (N,) ndarray
        Their times [s].
    limit : Limit
        The range; its ``quantity`` says what is computed.

    Returns
    -------
    (N,) ndarray
        ``rate``: the largest ``|axis|`` divided by the median time step (0 for a single row);
        ``norm``: the row's length; ``unit``: ``|length - 1|``; ``value``: the first column.
        In ``limit.unit``.
    """
    m2 = m.reshape(m.shape[0], -1)
    if limit.quantity == "rate":
        dt = np.diff(tv)
        h = float(np.median(dt)) if dt.size else np.inf
        with np.errstate(over="ignore", invalid="ignore"):
            return np.abs(m2).max(axis=1) / h
    if limit.quantity in ("norm", "unit"):
        big = np.abs(m2).max(axis=1)               # scaled: 1e300 gives 1e300, not inf
        scale = np.where(big > 0, big, 1.0)
        norm = big * np.sqrt(np.sum((m2 / scale[:, None]) ** 2, axis=1))
        return norm if limit.quantity == "norm" else np.abs(norm - 1.0)
    return m2[:, 0]


def _surely_inside(m: np.ndarray, tv: np.ndarray, limit: Limit) -> bool:
    """A cheap whole-array bound (one flat reduction): True when no row can be outside ``limit``
    (the per-row quantities are computed only otherwise)."""
    lo, hi = float(np.min(m)), float(np.max(m))
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return False
    big = max(abs(lo), abs(hi))
    if limit.quantity == "rate":
        dt = np.diff(tv)
        return dt.size == 0 or big / float(np.median(dt)) <= limit.high
    if limit.quantity == "norm":
        return big * np.sqrt(m.reshape(m.shape[0], -1).shape[1]) <= limit.high
    if limit.quantity == "value":
        return limit.low <= lo and hi <= limit.high
    return False                                  # unit: |length - 1| needs every row


def check_limit(m: np.ndarray, tv: np.ndarray, path: Path, limit: Limit | None, *,
                reading: bool = True) -> None:
    """DataFileError at the first row of ``m`` outside the physical range ``limit``.

    Parameters
    ----------
    m : (N,) or (N, k) ndarray
        Measurements, D.2 units.
    tv : (N,) ndarray
        Their times [s].
    path : Path
        The file they were read from, or are about to be written to.
    limit : Limit or None
        The range; None: no check.
    reading : bool
        ``m`` was read from ``path`` (the message names the line) rather than about to be
        written (the message names the row and its time).

    Raises
    ------
    navlab.core.errors.DataFileError
        A row's quantity (:func:`limit_quantity`) lies outside ``[limit.low, limit.high]``.
    """
    if limit is None or _surely_inside(m, tv, limit):
        return
    q = limit_quantity(m, tv, limit)
    bad = np.flatnonzero(~((q >= limit.low) & (q <= limit.high)))
    if bad.size:
        k = int(bad[0])
        where = "" if reading else f"row {k + 1} (t = {num(tv[k])} s) not written: "
        unit = "" if limit.unit == "-" else " " + limit.unit
        raise DataFileError(f"{where}{limit.what} {q[k]:.6g}{unit} is outside the physical "
                            f"range [{limit.low:.6g}, {limit.high:.6g}]{unit} ({limit.why}); "
                            "a corrupt value or a wrong unit? (docs/data-files.md, Physical ranges)",
                            file=path,
                            line=_line_of_row(Path(path).read_bytes(), k) if reading else None)


def check_time_range(t: np.ndarray, path) -> None:
    """DataFileError at the first time beyond TIME_LIMIT_S (a corrupt value).

    Parameters
    ----------
    t : (N,) ndarray
        Times read from ``path`` [s after start_time].
    path : str or os.PathLike
        The file (for the message's file and line).

    Raises
    ------
    navlab.core.errors.DataFileError
        ``|t| > TIME_LIMIT_S`` somewhere.
    """
    bad = np.flatnonzero(np.abs(t) > TIME_LIMIT_S)
    if bad.size:
        k = int(bad[0])
        raise DataFileError(f"time {num(t[k])} s is beyond {TIME_LIMIT_S:g} s (times are seconds "
                            "after start_time): a corrupt value?", file=path,
                            line=_line_of_row(Path(path).read_bytes(), k))
