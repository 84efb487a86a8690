"""The data files of a working directory (guide 3.3.2, 5.1-5.3, Appendix D): read, validate, write.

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError, num
from navlab.core.staging import checkpoint, fsync_dir, write_temp  # noqa: F401 (fsync_dir: API)
from navlab.core import textcache
from navlab.core.textcodec import _line_of_row, check_complete, format_matrix_buffer, parse_matrix
from navlab.core.textcodec import format_matrix  # noqa: F401  (part of this module's API)
from navlab.core.workdir import find_file_ci

# --------------------------------------------------------------------------------------- names ----
# The sensors' own file names (guide D.2) are part of each sensor's definition (navlab.sensors);
# the functions here read and write any such group of files given its names.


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


G0 = 9.80665                       # m/s^2, standard gravity
#: Times in D.2 time vectors: |t| <= TIME_LIMIT_S (s after start_time; 317 years, so even UNIX
#: times pass, and 1e300 does not).
TIME_LIMIT_S = 1e10

START_TIME_FILE = "start_time.txt"      # data/: UNIX time of t = 0
ZUPT_FILE = "ZUPT_intervals.txt"        # working directory, guide 5.3
COVARIANCE_FILE = "initial_P_KF_u.txt"  # working directory, guide D.2.6
INITIAL_YAW_FILE = "initial_yaw.txt"    # data/: ``t yaw std`` [s, rad, rad], preproc's suggested
                                        # initial yaw (GNSS course) for navlab-init


def sim_quality_intervals_name(sensor: str) -> str:
    """``<sensor>_sim_quality_intervals.txt`` (working directory, guide 5.2.1).

    Parameters
    ----------
    sensor : str
        The sensor's name (``posm``, ``depthm``, ``DVL``, ``cmps``, ...).

    Returns
    -------
    str
        The file name.

    Examples
    --------
    >>> sim_quality_intervals_name("DVL")
    'DVL_sim_quality_intervals.txt'
    """
    return f"{sensor}_sim_quality_intervals.txt"


def sim_quality_name(sensor: str) -> str:
    """``<sensor>_sim_quality.txt`` (written by the simulator, guide 5.2.2.1).

    Parameters
    ----------
    sensor : str
        The sensor's name (``posm``, ``depthm``, ``DVL``, ``cmps``, ...).

    Returns
    -------
    str
        The file name.
    """
    return f"{sensor}_sim_quality.txt"


def est_quality_name(sensor: str) -> str:
    """``<sensor>_est_quality.txt`` (read by the estimator, guide 5.2.2).

    Parameters
    ----------
    sensor : str
        The sensor's name (``posm``, ``depthm``, ``DVL``, ``cmps``, ...).

    Returns
    -------
    str
        The file name.
    """
    return f"{sensor}_est_quality.txt"


def tv_desired_name(sensor: str) -> str:
    """``<sensor>_tv_desired.txt`` (working directory, guide 5.1).

    Parameters
    ----------
    sensor : str
        The sensor's name (``posm``, ``depthm``, ``DVL``, ``cmps``, ...).

    Returns
    -------
    str
        The file name.
    """
    return f"{sensor}_tv_desired.txt"


@dataclass(frozen=True)
class FileSpec:
    """A fixed-layout table file: its columns with units, folder (``data`` or working dir), writer."""
    name: str
    columns: tuple[str, ...]
    units: tuple[str, ...]
    folder: str
    writer: str
    description: str


def _spec(name, cols, units, folder, writer, description):
    return name, FileSpec(name, tuple(cols), tuple(units), folder, writer, description)


_T = ("t", "s after start_time")
_TU = ("t", "s since 1970-01-01 (UNIX)")
#: Truth written by the simulator into data/ (one row per simulator step).
TRUTH_FILES: dict[str, FileSpec] = dict([
    _spec("true_position.txt", (_T[0], "lat", "long", "depth"), (_T[1], "rad", "rad", "m"),
          "data", "simulator", "true geodetic latitude, longitude, depth (positive down)"),
    _spec("true_attitude.txt", (_T[0], "roll", "pitch", "yaw"), (_T[1], "rad", "rad", "rad"),
          "data", "simulator", "true roll, pitch, yaw relative north (R_LB)"),
    _spec("true_velocity.txt", (_T[0], "v_EB_B_x", "v_EB_B_y", "v_EB_B_z"), (_T[1],) + ("m/s",) * 3,
          "data", "simulator", "true velocity relative Earth, decomposed in B"),
])
#: The guide's D.1 export files (working directory), Tables D.1-D.3, smooth and realtime.
EXPORT_FILES: dict[str, FileSpec] = dict(
    _spec(f"{kind}_{src}.txt", (_TU[0],) + cols, (_TU[1],) + units, "workdir", "export", desc)
    for src in ("smooth", "realtime")
    for kind, cols, units, desc in (
        ("position", ("lat", "long", "depth"), ("rad", "rad", "m"),
         "p_EB^E: geodetic latitude, longitude, depth (positive down)"),
        ("attitude", ("roll", "pitch", "yaw"), ("rad", "rad", "rad"), "R_LB: roll, pitch, yaw north"),
        ("velocity", ("v_EB_B_x", "v_EB_B_y", "v_EB_B_z"), ("m/s",) * 3, "v_EB^B")))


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
    elif not isinstance(content, (bytes, bytearray, memoryview)):
        content = format_matrix_buffer(content)
    target = _target(path)
    return _write_temp(target, content), target


def _content_size(content) -> int:
    if isinstance(content, (str, bytes, bytearray, memoryview)):
        return len(content)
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
        ``%.17g``), bytes-like or str (written as UTF-8).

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


def _check_increasing(t: np.ndarray, path) -> None:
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
    _check_increasing(t, path)
    _check_time_range(t, path)
    return t


def read_timed(path, ncols: int | None = None) -> np.ndarray:
    """A table whose first column is time (truth files, D.1 exports), checked strictly increasing.

    Parameters
    ----------
    path : str or os.PathLike
        The file (e.g. ``data/true_position.txt``, ``position_smooth.txt``).
    ncols : int, optional
        Required number of columns; by default the TRUTH_FILES / EXPORT_FILES entry for the
        file's name (case-insensitive), else any.

    Returns
    -------
    (N, k) ndarray
        The table, always 2-D; column 0 the time [s] (s after start_time for the truth, UNIX
        time for the exports), the others in the units of the file's specification.

    Raises
    ------
    navlab.core.errors.DataFileError
        A read error (:func:`read_matrix`) or a time not after the one before it.
    """
    path = Path(path)
    if ncols is None:
        specs = {n.lower(): f for n, f in {**TRUTH_FILES, **EXPORT_FILES}.items()}
        spec = specs.get(path.name.lower())
        ncols = None if spec is None else len(spec.columns)
    m = read_matrix(path, ncols)
    if m.ndim == 1:
        m = m.reshape(-1, 1)
    _check_increasing(m[:, 0], path)
    return m


# ------------------------------------------------------------------------------- sensors ----
@dataclass
class SensorData:
    """One sensor's D.2 files: ``tv`` (N,) s after start_time; ``values[stem]`` (N, k) or (N,)
    keyed by the measurement file's stem (``sav_n_E_posm_m``); ``files[stem]`` the paths read."""
    sensor: str
    tv: np.ndarray
    values: dict[str, np.ndarray]
    files: dict[str, Path]

    def __len__(self) -> int:
        return self.tv.size


def present(data_dir, tv_files: dict[str, str]) -> list[str]:
    """The names (keys of ``tv_files``: name -> time-vector file name, in that order) whose
    time-vector file exists in ``data_dir``.

    Parameters
    ----------
    data_dir : str or os.PathLike
        The data folder.
    tv_files : dict of str to str
        Sensor name -> its time-vector file name (e.g. ``{"posm": "posm_tv.txt"}``).

    Returns
    -------
    list of str
        The sensors whose time-vector file is present (found case-insensitively).
    """
    return [s for s, tv in tv_files.items() if find_file_ci(data_dir, tv) is not None]


def read_group(data_dir, sensor: str, tv_name: str, meas, limits: dict | None = None
               ) -> SensorData | None:
    """Read and cross-check one sensor's files in ``data_dir`` (guide D.2); None when absent.

    ``tv_name``: its time-vector file; ``meas``: ``((measurement file, columns), ...)``;
    ``limits``: measurement file name -> :class:`Limit` (its physical range).  Raises
    DataFileError when the time vector or a measurement file is present without the other (naming
    both), when the time vector is not strictly increasing, or when a measurement file has another
    number of rows than the time vector (naming the first line that has no partner).

    Parameters
    ----------
    data_dir : str or os.PathLike
        The data folder.
    sensor : str
        The sensor's name (``SensorData.sensor``).
    tv_name : str
        Its time-vector file name (``posm_tv.txt``).
    meas : iterable of (str, int)
        Its measurement files and their column counts (``(("sav_n_E_posm_m.txt", 3),)``).
    limits : dict of str to Limit, optional
        Measurement file name -> its physical range; None: no range checks.

    Returns
    -------
    SensorData or None
        ``tv`` (N,) [s after start_time], ``values[stem]`` (N,) or (N, k) in D.2 units and the
        paths read; None when none of the sensor's files is present.

    Raises
    ------
    navlab.core.errors.DataFileError
        As above, a read error (:func:`read_matrix`) or a value outside its physical range
        (:func:`check_limit`).
    """
    folder = Path(data_dir)
    tv_path = find_file_ci(folder, tv_name)
    paths = {Path(name).stem: (find_file_ci(folder, name), name, k) for name, k in meas}
    if tv_path is None:
        present_files = [p for p, _, _ in paths.values() if p is not None]
        if present_files:
            raise DataFileError(f"measurement file present but its time vector "
                                f"{folder / tv_name} is missing", file=present_files[0])
        return None
    for p, name, _ in paths.values():
        if p is None:
            raise DataFileError(f"time vector present but the measurement file {folder / name} "
                                "is missing", file=tv_path)
    tv = read_tv(tv_path)
    values, files = {}, {Path(tv_name).stem: tv_path}
    for stem, (p, name, k) in paths.items():
        m = read_matrix(p, k)
        if m.shape[0] != tv.size:
            longer, row = (p, tv.size) if m.shape[0] > tv.size else (tv_path, m.shape[0])
            raise DataFileError(f"{p.name} has {m.shape[0]} rows but {tv_path.name} has {tv.size}",
                                file=longer, line=_line_of_row(longer.read_bytes(), row))
        check_limit(m, tv, p, (limits or {}).get(name))
        values[stem] = m
        files[stem] = p
    return SensorData(sensor, tv, values, files)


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


def _check_time_range(t: np.ndarray, path) -> None:
    bad = np.flatnonzero(np.abs(t) > TIME_LIMIT_S)
    if bad.size:
        k = int(bad[0])
        raise DataFileError(f"time {num(t[k])} s is beyond {TIME_LIMIT_S:g} s (times are seconds "
                            "after start_time): a corrupt value?", file=path,
                            line=_line_of_row(Path(path).read_bytes(), k))


def check_group(data_dir, sensor: str, tv_name: str, meas, tv, arrays: dict,
                limits: dict | None = None) -> list:
    """Check one sensor's time vector and measurement arrays (:func:`write_group`'s rules) and
    return what to write.

    Parameters
    ----------
    data_dir : str or os.PathLike
        The data folder.
    sensor : str
        The sensor's name (messages).
    tv_name : str
        Its time-vector file name.
    meas : iterable of (str, int)
        Its measurement files and their column counts.
    tv : (N,) array_like
        Times [s after start_time], finite, strictly increasing, ``|t| <= TIME_LIMIT_S``.
    arrays : dict of str to array_like
        File stem -> (N, k) or (N,) measurements; exactly the stems of ``meas``.
    limits : dict of str to Limit, optional
        Measurement file name -> its physical range.

    Returns
    -------
    list of (Path, ndarray)
        The files to write in ``data_dir`` and their contents: the time vector first, then the
        measurement files.

    Raises
    ------
    TypeError
        ``arrays`` does not hold exactly the files of ``meas``.
    ValueError
        No measurements, or an array of the wrong shape.
    navlab.core.errors.DataFileError
        A time that is not finite, beyond the limit or not increasing; a value that is not
        finite or outside its physical range.
    """
    folder = Path(data_dir)
    tv = np.asarray(tv, dtype=float).reshape(-1)
    expected = {Path(name).stem: (name, k) for name, k in meas}
    if set(arrays) != set(expected):
        raise TypeError(f"{sensor} needs exactly the arrays {sorted(expected)}, got {sorted(arrays)}")
    if tv.size == 0:
        raise ValueError(f"{sensor}: no measurements; leave its files out instead of writing them")
    if not np.isfinite(tv).all():
        raise DataFileError("NaN or infinite time", file=folder / tv_name)
    if np.abs(tv).max() > TIME_LIMIT_S:
        raise DataFileError(f"time {num(tv[np.argmax(np.abs(tv))])} s is beyond {TIME_LIMIT_S:g} s "
                            "(times are seconds after start_time)", file=folder / tv_name)
    bad = np.flatnonzero(~(np.diff(tv) > 0))
    if bad.size:
        k = int(bad[0]) + 1
        raise DataFileError(f"time vector not strictly increasing: t = {num(tv[k])} follows "
                            f"t = {num(tv[k - 1])} (row {k + 1})", file=folder / tv_name,
                            line=k + 1)
    items = [(folder / tv_name, tv)]
    for stem, a in arrays.items():
        name, k = expected[stem]
        a = np.asarray(a, dtype=float)
        if a.ndim == 0 or a.shape[0] != tv.size or a.reshape(tv.size, -1).shape[1] != k:
            raise ValueError(f"{name}: shape {a.shape}, expected ({tv.size}, {k})")
        if not np.isfinite(a).all():
            k_bad = int(np.flatnonzero(~np.isfinite(a.reshape(tv.size, -1)).all(axis=1))[0])
            raise DataFileError(f"row {k_bad + 1} (t = {num(tv[k_bad])} s) not written: NaN or "
                                "infinite value", file=folder / name)
        check_limit(a, tv, folder / name, (limits or {}).get(name), reading=False)
        items.append((folder / name, a))
    return items


def write_group(data_dir, sensor: str, tv_name: str, meas, tv, arrays: dict,
                limits: dict | None = None) -> list[Path]:
    """Write one sensor's time vector and measurement files into ``data_dir`` as a group (all
    or none), after :func:`check_group`'s checks (nothing is written when one fails).

    Parameters
    ----------
    data_dir, sensor, tv_name, meas, tv, arrays, limits
        As for :func:`check_group` (``arrays`` keyed by file stem, e.g.
        ``sav_delta_theta_gyro_m``, units as in D.2).

    Returns
    -------
    list of Path
        The files written: the time vector first, then the measurement files.
    """
    return write_many(check_group(data_dir, sensor, tv_name, meas, tv, arrays, limits))


# ------------------------------------------------------------------------------- start time ----
def read_start_time(data_dir) -> tuple[float, bool]:
    """UNIX time of t = 0 from ``data/start_time.txt``.

    Parameters
    ----------
    data_dir : str or os.PathLike
        The data folder.

    Returns
    -------
    t : float
        The UNIX time of t = 0 [s since 1970-01-01]; 0.0 when the file is absent.
    found : bool
        The file exists.

    Raises
    ------
    navlab.core.errors.DataFileError
        The file does not hold exactly one number (or cannot be read).
    """
    path = find_file_ci(data_dir, START_TIME_FILE)
    if path is None:
        return 0.0, False
    t = read_matrix(path).ravel()
    if t.size != 1:
        raise DataFileError(f"expected one number (UNIX time of t = 0), found {t.size}", file=path,
                            line=_line_of_row(path.read_bytes(), 0))
    return float(t[0]), True


def write_start_time(data_dir, t: float) -> Path:
    """Write ``data/start_time.txt``: the UNIX time of t = 0, full precision.

    Parameters
    ----------
    data_dir : str or os.PathLike
        The data folder.
    t : float
        The UNIX time of t = 0 [s since 1970-01-01].

    Returns
    -------
    Path
        The file written.
    """
    return write_matrix(Path(data_dir) / START_TIME_FILE, np.array([float(t)]))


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
