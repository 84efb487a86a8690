"""The small files a user or navlab-preproc writes beside the sensor data (guide 5.1-5.3, D.2.6):
sensor quality (intervals and per measurement), ZUPT intervals, the initial covariance
``initial_P_KF_u.txt`` and the desired measurement times ``<sensor>_tv_desired.txt``.

Read and written through :mod:`navlab.core.textfiles` (atomic, ``%.17g``, errors naming file and
line).  Files a person types are read with ``complete=False`` (no final line break needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError, num
from navlab.core.textcodec_py import line_of_row as _line_of_row
from navlab.core.textfiles import check_increasing, read_matrix, read_tv, write_matrix


# ------------------------------------------------------------------------- quality (guide 5.2) ----
@dataclass
class Quality:
    """Sensor quality parameters, one row per interval or per measurement (guide 5.2).

    ``std_w`` (M, n) white-noise stds, ``std_bias`` (M, n) bias stds or None, ``T`` (M, n) bias
    time constants [s] or None; units as in the sensor's ini file.  ``t0``/``t1`` (M,) [s after
    start_time] for an intervals file, None for a per-measurement file.  n is the sensor's
    measurement dimension (2 for posm, 3 for the DVL, ...).
    """
    std_w: np.ndarray
    std_bias: np.ndarray | None = None
    T: np.ndarray | None = None
    t0: np.ndarray | None = None
    t1: np.ndarray | None = None


def _split_quality(m: np.ndarray, path, n_dim: int, first: int) -> Quality:
    k = m.shape[1] - first
    if k not in (n_dim, 2 * n_dim, 3 * n_dim):
        want = ", ".join(str(first + j * n_dim) for j in (1, 2, 3))
        raise DataFileError(f"{m.shape[1]} columns; expected {want} ({'t0 t1 then ' if first else ''}"
                            f"{n_dim} noise stds, optionally {n_dim} bias stds and {n_dim} time "
                            "constants)", file=path, line=_line_of_row(Path(path).read_bytes(), 0))
    q = m[:, first:]
    bad_std = np.argwhere(q[:, :min(k, 2 * n_dim)] < 0)
    bad_T = np.argwhere(q[:, 2 * n_dim:] <= 0)
    for rows, what in ((bad_std, "negative standard deviation"), (bad_T, "bias time constant <= 0")):
        if rows.size:
            raise DataFileError(what, file=path, line=_line_of_row(Path(path).read_bytes(),
                                                                  int(rows[0, 0])))
    parts = [q[:, j * n_dim:(j + 1) * n_dim].copy() for j in range(k // n_dim)] + [None, None]
    return Quality(parts[0], parts[1], parts[2])


def _read_2d(path, ncols=None, *, complete: bool = True) -> np.ndarray:
    m = read_matrix(path, ncols, complete=complete)
    return m.reshape(m.shape[0], -1) if m.ndim == 1 else m


def read_quality_intervals(path, n_dim: int) -> Quality:
    """``<sensor>_sim_quality_intervals.txt`` (guide 5.2.1): rows ``t0 t1`` [s], then n_dim noise
    stds, optionally n_dim bias stds, optionally n_dim bias time constants [s]; t1 > t0.

    Parameters
    ----------
    path : str or os.PathLike
        The file (typed by hand: the last line may lack its line break).
    n_dim : int
        The sensor's measurement dimension.

    Returns
    -------
    Quality
        ``t0``, ``t1`` (M,) [s after start_time] and the parameters (M, n_dim) in the units
        of the sensor's ini file.

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error, an interval that does not end after it starts, a wrong column count, a
        negative std or a time constant <= 0 (naming the line).
    """
    m = _read_2d(path, complete=False)
    if m.shape[1] < 2:
        raise DataFileError("expected t0 t1 and the parameters on each row", file=path,
                            line=_line_of_row(Path(path).read_bytes(), 0))
    _check_intervals(m[:, :2], path)
    q = _split_quality(m, path, n_dim, 2)
    q.t0, q.t1 = m[:, 0].copy(), m[:, 1].copy()
    return q


def read_est_quality(path, n_rows: int, n_dim: int) -> Quality:
    """``<sensor>_est_quality.txt`` / ``_sim_quality.txt`` (guide 5.2.2): one row per measurement
    (``n_rows`` of them) with n_dim, 2 n_dim or 3 n_dim columns (stds, bias stds, time constants).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    n_rows : int
        The sensor's number of measurements (rows of its time vector).
    n_dim : int
        The sensor's measurement dimension.

    Returns
    -------
    Quality
        ``std_w`` (N, n_dim) and, when given, ``std_bias`` (N, n_dim) and ``T`` (N, n_dim) [s];
        units of the sensor's ini file; ``t0``/``t1`` None.

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error, another number of rows than ``n_rows``, a wrong column count, a negative
        std or a time constant <= 0.
    """
    m = _read_2d(path)
    if m.shape[0] != n_rows:
        line = _line_of_row(Path(path).read_bytes(), min(m.shape[0], n_rows))
        raise DataFileError(f"{m.shape[0]} rows but the sensor has {n_rows} measurements",
                            file=path, line=line)
    return _split_quality(m, path, n_dim, 0)


def _quality_columns(std_w, std_bias, T, n=None):
    cols = [np.asarray(std_w, dtype=float)]
    if T is not None and std_bias is None:
        raise ValueError("bias time constants need the bias stds before them (guide 5.2)")
    cols += [np.asarray(a, dtype=float) for a in (std_bias, T) if a is not None]
    n = cols[0].shape[0] if n is None else n
    return [c.reshape(n, -1) for c in cols]


def write_quality(path, std_w, std_bias=None, T=None) -> Path:
    """Write a per-measurement quality file (guide 5.2.2): rows ``std_w [std_bias [T]]``.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``<sensor>_sim_quality.txt``, ``<sensor>_est_quality.txt``).
    std_w : (N, n) or (N,) array_like
        White-noise stds, units as in the sensor's ini file.
    std_bias : (N, n) or (N,) array_like, optional
        Bias stds.
    T : (N, n) or (N,) array_like, optional
        Bias time constants [s]; only together with ``std_bias``.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        ``T`` without ``std_bias``.
    """
    return write_matrix(path, np.hstack(_quality_columns(std_w, std_bias, T)))


def write_quality_intervals(path, t0, t1, std_w, std_bias=None, T=None) -> Path:
    """Write ``<sensor>_sim_quality_intervals.txt`` (guide 5.2.1).

    Rows ``t0 t1 std_w [std_bias [T]]``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    t0, t1 : (M,) array_like
        Start and end of each interval [s after start_time].
    std_w, std_bias, T
        As for :func:`write_quality`, one row per interval.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        ``T`` without ``std_bias``.
    """
    t0 = np.asarray(t0, dtype=float).reshape(-1, 1)
    t1 = np.asarray(t1, dtype=float).reshape(-1, 1)
    return write_matrix(path, np.hstack([t0, t1] + _quality_columns(std_w, std_bias, T, t0.shape[0])))


# ---------------------------------------------------------------------- intervals, covariance ----
def _check_intervals(m: np.ndarray, path) -> None:
    bad = np.flatnonzero(~(m[:, 1] > m[:, 0]))
    if bad.size:
        k = int(bad[0])
        raise DataFileError(f"interval end {num(m[k, 1])} is not after its start {num(m[k, 0])}",
                            file=path, line=_line_of_row(Path(path).read_bytes(), k))


def read_intervals(path) -> np.ndarray:
    """``ZUPT_intervals.txt`` (guide 5.3): rows ``t0 t1`` [s after start_time], t1 > t0.

    Parameters
    ----------
    path : str or os.PathLike
        The file (typed by hand: the last line may lack its line break).

    Returns
    -------
    (M, 2) ndarray
        The intervals [s after start_time].

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error, not two columns, or an interval that does not end after it starts.
    """
    m = _read_2d(path, 2, complete=False)
    _check_intervals(m, path)
    return m


def write_intervals(path, intervals) -> Path:
    """Write (M, 2) ``t0 t1`` rows [s after start_time] (``ZUPT_intervals.txt``).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    intervals : (M, 2) array_like
        Start and end times [s after start_time].

    Returns
    -------
    Path
        The file written.
    """
    m = np.asarray(intervals, dtype=float).reshape(-1, 2)
    return write_matrix(path, m)


def read_covariance(path) -> np.ndarray:
    """``initial_P_KF_u.txt`` (guide D.2.6, E.2.2): the (n, n) initial error-state covariance,
    units of the state vector squared.  Checked square, symmetric (to 1e-12 relative), with a
    non-negative diagonal and no eigenvalue below -1e-9 of the largest.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    P : (n, n) ndarray
        The covariance of the error state (units of the states squared).

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error, or a matrix that is not square, symmetric or positive semi-definite.
    """
    P = _read_2d(path)
    n = P.shape[1]
    data = Path(path).read_bytes()
    if P.shape[0] != n:
        raise DataFileError(f"{P.shape[0]} rows but {n} columns: the covariance must be square",
                            file=path, line=_line_of_row(data, min(P.shape[0], n)))
    scale = np.abs(P).max()
    asym = np.argwhere(np.abs(P - P.T) > 1e-12 * scale)
    if asym.size:
        i, j = (int(v) for v in asym[0])
        raise DataFileError(f"not symmetric: P[{i + 1},{j + 1}] = {num(P[i, j])} but "
                            f"P[{j + 1},{i + 1}] = {num(P[j, i])}", file=path,
                            line=_line_of_row(data, i))
    neg = np.flatnonzero(np.diag(P) < 0)
    if neg.size:
        raise DataFileError(f"negative variance on the diagonal, column {neg[0] + 1}", file=path,
                            line=_line_of_row(data, int(neg[0])))
    eig = np.linalg.eigvalsh(0.5 * (P + P.T))
    if eig.size and eig[0] < -1e-9 * max(eig[-1], 0.0):
        raise DataFileError(f"not positive semi-definite (smallest eigenvalue {eig[0]:.3g}, "
                            f"largest {eig[-1]:.3g})", file=path)
    return P


def write_covariance(path, P) -> Path:
    """Write the (n, n) covariance matrix ``initial_P_KF_u.txt``, one matrix row per line.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    P : (n, n) array_like
        The covariance (units of the states squared).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        ``P`` is not a square matrix.
    """
    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] != P.shape[1]:
        raise ValueError(f"covariance must be square, got shape {P.shape}")
    return write_matrix(path, P)


def read_tv_desired(path) -> np.ndarray:
    """``<sensor>_tv_desired.txt`` (guide 5.1): (N,) desired times [s after start_time], increasing
    (typed by hand or written by navlab-tv: the last line may lack its line break).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    tv : (N,) ndarray
        Desired times [s after start_time].

    Raises
    ------
    navlab.core.errors.DataFileError
        As :func:`read_tv`.
    """
    return read_tv(path, complete=False)


def write_tv_desired(path, tv) -> Path:
    """Write ``<sensor>_tv_desired.txt``: one time [s after start_time] per line.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    tv : array_like
        The times [s after start_time] (flattened).

    Returns
    -------
    Path
        The file written.
    """
    return write_matrix(path, np.asarray(tv, dtype=float).reshape(-1))


# ------------------------------------------------------------- seabed depth (navlab-preproc) ----
def read_seabed_depth(path) -> np.ndarray:
    """A seabed depth file (preproc.ini ``DVL_seabed_depth_file``, docs/marine.md): rows
    ``t depth``, time [s] in the logs' time system (UNIX s; GPST calendar s for a CSV import
    in GPST) strictly increasing, seabed depth [m] positive down (as the depth sensor's z);
    ``%`` or ``#`` comments.

    Parameters
    ----------
    path : str or os.PathLike
        The file (an echo sounder's log or a bathymetry map looked up along a track; typed
        or written by another program: the last line may lack its line break).

    Returns
    -------
    (M, 2) ndarray
        Time [s] and seabed depth [m, positive down], M >= 2.

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error (missing file, a value that is not a finite number, not two columns),
        fewer than two rows, or a time not after the one before it (naming the line).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "seabed.txt"
    ...     _ = path.write_text("% t depth\\n100 80.5\\n101 81\\n")
    ...     read_seabed_depth(path).tolist()
    [[100.0, 80.5], [101.0, 81.0]]
    """
    m = _read_2d(path, 2, complete=False)
    if m.shape[0] < 2:
        raise DataFileError("one row: at least two (time, seabed depth) rows are needed to "
                            "interpolate", file=path, line=_line_of_row(Path(path).read_bytes(), 0))
    check_increasing(m[:, 0], path)
    return m
