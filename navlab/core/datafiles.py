"""The data files of a working directory (guide 3.3.2, 5.1-5.3, Appendix D): their names and
layouts, one sensor's group of D.2 files read and written with its checks, and ``start_time.txt``.

The text tables themselves are read and written by :mod:`navlab.core.textfiles` (atomic writes,
``%.17g``, errors naming file and line), the physical ranges are :mod:`navlab.core.limits`, the
small user-written files (quality, ZUPT intervals, initial covariance, desired times) are
:mod:`navlab.core.auxfiles`; this module re-exports their public names, so
``navlab.core.datafiles`` stays the one place to import a data-file function from.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError, num
from navlab.core.textcodec_py import line_of_row as _line_of_row
from navlab.core.textcodec import format_matrix, parse_matrix  # noqa: F401  (this module's API)
from navlab.core.workdir import find_file_ci
from navlab.core.limits import TIME_LIMIT_S, Limit, check_limit, limit_quantity  # noqa: F401
from navlab.core.textfiles import (  # noqa: F401  (part of this module's API)
    WRITE_THREADS, check_increasing, read_matrix, read_tv, write_many, write_matrix,
    write_text_atomic)
from navlab.core.auxfiles import (  # noqa: F401  (part of this module's API)
    Quality, read_covariance, read_est_quality, read_intervals, read_quality_intervals,
    read_seabed_depth, read_tv_desired, write_covariance, write_intervals, write_quality,
    write_quality_intervals, write_tv_desired)

# --------------------------------------------------------------------------------------- names ----
# The sensors' own file names (guide D.2) are part of each sensor's definition (navlab.sensors);
# the functions here read and write any such group of files given its names.


G0 = 9.80665                       # m/s^2, standard gravity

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
    check_increasing(m[:, 0], path)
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
