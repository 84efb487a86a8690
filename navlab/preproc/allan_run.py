"""``navlab-allan``: noise parameters for estimator.ini and IMU_sim.ini from a static IMU record.

The record is a working directory's D.2 IMU files (``data/IMU_tv.txt``,
``sav_delta_theta_gyro_m.txt``, ``sav_delta_v_acc_m.txt``: increments over each sample interval,
divided by the step into ``omg_IB_B`` [rad/s] and ``f_IB_B`` [m/s^2]; the first sample, whose
interval starts before the file, is dropped) or an IMU CSV file (:func:`read_csv_record`).  It must
have a constant step (every step within 10 % of the median, no gap), at least 1000 samples and
60 s, and be static: the 1-s means of every gyro axis within 1 deg/s and of every accelerometer
axis within 0.5 m/s^2 of their median.  Each axis gets its Allan deviation and noise fit
(navlab.preproc.allan); the figures are navlab.preproc.allan_figures.

ini values (the estimator's and the simulator's IMU keys have the same names and units):
``pd_mn_gyro_<a>`` [rad/sqrt(s)] = ``N`` of the gyro (the white-noise density is the Allan
coefficient at 1 s; deg/sqrt(h) = rad/sqrt(s) * 180/pi * 60), ``pd_mn_acc_<a>`` [m/s^(3/2)] = the
accelerometer's ``N`` (m/s/sqrt(h) = m/s^(3/2) * 60); ``std_Domg_gyro_bias_<a>`` [rad/s],
``std_Df_acc_bias_<a>`` [m/s^2] = the fitted Markov std ``q`` and ``T_Domg_gyro_bias_<a>``,
``T_Df_acc_bias_<a>`` [s] = its time constant ``T``.  The values are the maximum-likelihood
estimate of that white + Markov model (navlab.preproc.allan_ml: Whittle's likelihood, at the
Cramer-Rao bound) when its spectrum test says the model fits the axis and ``T`` is determined;
otherwise the Allan deviation's joint fit (navlab.preproc.allan), and each printed ini line says
which estimate it took (keys appended by ``write`` name them in their comment).  ``write=True`` puts
them into estimator.ini, and into IMU_sim.ini when the directory has one, replacing only the value
texts (navlab.core.ini.update_values: every other byte stays; keys the file lacks are appended)
after a copy to ``<file>.bak``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError, NavlabError, warn
from navlab.core.ini import update_values
from navlab.core.workdir import data_dir, find_file_ci
from navlab.preproc.allan import AllanCurve, NoiseFit, allan_curve, fit_noise
from navlab.preproc.allan_ml import MLFit, fit_ml
from navlab.preproc.allan_report import axis_keys as _axis_keys, format_report
from navlab.preproc.csv_table import DELIMITERS, detect_delimiter, split_columns
from navlab.preproc.imu_csv import _increasing, _parse_rows, _read_text
from navlab.sensors import files as sensor_files, registry

__all__ = ["ImuRecord", "AxisResult", "AllanResult", "AXES", "GYRO_UNITS", "ACC_UNITS",
           "TIME_UNITS", "read_workdir_record", "read_csv_record", "parse_columns", "parse_axes",
           "check_record", "ini_values", "format_report", "set_ini_values", "run_allan"]

#: the six axes: (name, group, column in the record)
AXES = (("gyro_x", "gyro", 0), ("gyro_y", "gyro", 1), ("gyro_z", "gyro", 2),
        ("acc_x", "acc", 0), ("acc_y", "acc", 1), ("acc_z", "acc", 2))
_SHORT = {"gx": "gyro_x", "gy": "gyro_y", "gz": "gyro_z", "ax": "acc_x", "ay": "acc_y",
          "az": "acc_z", "gyro": "gyro_x,gyro_y,gyro_z", "acc": "acc_x,acc_y,acc_z"}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": math.pi / 180.0, "deg/h": math.pi / 180.0 / 3600.0}
ACC_UNITS = {"m/s^2": 1.0, "g": 9.80665, "mg": 9.80665e-3}
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
MIN_SAMPLES = 1000
MIN_DURATION_S = 60.0
STEP_TOL = 0.1                    # each step within 10 % of the median step
STATIC_BLOCK_S = 1.0              # block length of the stillness test
MAX_RATE_DEV = math.radians(1.0)  # rad/s: a 1-s gyro mean this far from the median = moving
MAX_FORCE_DEV = 0.5               # m/s^2: the same for the accelerometers


@dataclass(frozen=True)
class ImuRecord:
    """A static IMU record: ``h`` [s] constant step, ``omg_IB_B`` (K, 3) [rad/s] and ``f_IB_B``
    (K, 3) [m/s^2] rate samples, ``source`` what was read (for messages)."""
    h: float
    omg_IB_B: np.ndarray
    f_IB_B: np.ndarray
    source: str

    @property
    def duration(self) -> float:
        """Record length [s]."""
        return self.h * self.omg_IB_B.shape[0]

    def axis(self, name: str) -> np.ndarray:
        """The samples (K,) of one axis of :data:`AXES` (``gyro_x`` ...)."""
        _, group, col = next(a for a in AXES if a[0] == name)
        return (self.omg_IB_B if group == "gyro" else self.f_IB_B)[:, col]


@dataclass(frozen=True)
class AxisResult:
    """One axis: its name (``gyro_x``), group (``gyro``/``acc``), Allan curve and fit, the
    maximum-likelihood fit ``ml`` (None: not computed)."""
    name: str
    group: str
    curve: AllanCurve
    fit: NoiseFit
    ml: MLFit | None = None

    @property
    def uses_ml(self) -> bool:
        """The ini values are the ML estimate (it fits the record), not the Allan fit's."""
        return self.ml is not None and self.ml.fits

    @property
    def model(self) -> tuple:
        """``(N, q, T)`` the ini values take [unit sqrt(s), unit, s] (:attr:`uses_ml`)."""
        if self.uses_ml:
            return self.ml.N, self.ml.q, self.ml.T
        return self.fit.N_fit, self.fit.q, self.fit.T


@dataclass
class AllanResult:
    """What :func:`run_allan` did: the record, the axes, the ini values, the printable report,
    the figures and ini files written (with their backups)."""
    record: ImuRecord
    axes: list
    values: dict
    report: str
    figures: list = field(default_factory=list)
    written: list = field(default_factory=list)


def _constant_step(t: np.ndarray, source: str) -> float:
    """The median step of the times t [s]; DataFileError naming the first irregular step."""
    if t.size < 2:
        raise DataFileError(f"{t.size} samples: record too short", file=source)
    dt = np.diff(t)
    h = float(np.median(dt))
    bad = np.flatnonzero(np.abs(dt - h) > STEP_TOL * h)
    if h <= 0 or bad.size:
        i = int(bad[0]) if bad.size else 0
        raise DataFileError(f"the step is not constant: {dt[i]:.6g} s at t = {t[i]:.6g} s, the "
                            f"median step is {h:.6g} s (navlab-allan needs evenly spaced samples "
                            f"without gaps; cut the record at the gap)", file=source)
    return h


def read_workdir_record(workdir) -> ImuRecord:
    """The IMU record of a working directory's data/ (module docstring).

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.

    Returns
    -------
    ImuRecord

    Raises
    ------
    DataFileError
        No IMU files in data/, or a step that is not constant.
    """
    imu = registry.imu()
    ddir = data_dir(workdir)
    sd = sensor_files.read_sensor(ddir, imu.name)
    if sd is None:
        raise DataFileError(f"no IMU record: {imu.tv_file} is missing (or pass --imu-csv FILE)",
                            file=ddir)
    stems = [imu.parts[g][1] for g in ("gyro", "acc")]
    h = _constant_step(sd.tv, str(ddir / imu.tv_file))
    d_theta, d_v = (np.asarray(sd.values[s], float)[1:] for s in stems)
    dt = np.diff(sd.tv)[:, None]
    return ImuRecord(h, d_theta / dt, d_v / dt, str(ddir))


def parse_columns(spec: str) -> list:
    """The seven columns ``time, gyro x y z, acc x y z`` of a CSV file: names or 1-based numbers
    (ints) separated by commas (or blanks when there is no comma).

    Parameters
    ----------
    spec : str
        The ``--columns`` text, e.g. ``"t,gx,gy,gz,ax,ay,az"`` or ``"1 5 6 7 2 3 4"``.

    Returns
    -------
    list of str or int
        Seven column names (stripped) or 0-based numbers.

    Raises
    ------
    NavlabError
        Not seven columns, a number below 1, or a column named twice.
    """
    cols = split_columns(spec, 7)
    if len(cols) != 7:
        raise NavlabError(f"--columns needs 7 columns (time, gyro x y z, accelerometer x y z), "
                          f"got {len(cols)}: {spec!r}", key="--columns")
    out = []
    for c in cols:
        if c.isdigit():
            if int(c) < 1:
                raise NavlabError(f"column numbers start at 1, got {c}", key="--columns")
            out.append(int(c) - 1)
        else:
            out.append(c)
    if len({str(c).lower() for c in out}) != 7:
        raise NavlabError(f"a column is named twice in {spec!r}", key="--columns")
    return out


def _header(lines: list) -> tuple[int, list | None]:
    """(index of the first data line, header names or None): the first non-empty, non-comment
    line is a header when one of its fields is not a number."""
    for i, s in enumerate(lines):
        s = s.strip()
        if not s or s[0] in "%#":
            continue
        d = detect_delimiter(s)
        toks = [t.strip().strip('"') for t in s.split(d)]
        try:
            [float(t) for t in toks]
            return i, None
        except ValueError:
            return i + 1, toks
    return len(lines), None


def _resolve(cols: list, names: list | None, nfields: int, path: Path) -> list[int]:
    lower = [n.lower() for n in names] if names else []
    idx = []
    for c in cols:
        if isinstance(c, int):
            if c >= nfields:
                raise DataFileError(f"column {c + 1} asked for, the file has {nfields}",
                                    file=path, key="--columns")
            idx.append(c)
        elif c.lower() in lower:
            idx.append(lower.index(c.lower()))
        else:
            have = ", ".join(names) if names else "no header line"
            raise DataFileError(f"no column {c!r} (header: {have})", file=path, key="--columns")
    return idx


def _fast_rows(lines: list, d, idx: list, first_line: int):
    """All data lines at once with numpy's C reader (``(A, line numbers)``), or ``(None, None)``
    when a line is not clean (quotes, a bad field, a field count that differs): then
    navlab.preproc.imu_csv's line-by-line reader names each skipped line."""
    body = [ln for ln in lines if ln.strip() and ln.strip()[0] not in "%#"]
    if any('"' in ln for ln in body[:10]):
        return None, None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            A = np.loadtxt(body, delimiter=d, usecols=idx, ndmin=2, dtype=float)
    except (ValueError, UserWarning):
        return None, None
    if A.shape[0] != len(body) or not np.isfinite(A).all():
        return None, None
    nums = np.array([i for i, ln in enumerate(lines, start=first_line)
                     if ln.strip() and ln.strip()[0] not in "%#"], int)
    return A, nums


def read_csv_record(path, columns=None, *, delimiter: str = "auto", time_unit: str = "s",
                    gyro_unit: str = "rad/s", acc_unit: str = "m/s^2") -> ImuRecord:
    """The IMU record of a CSV file, one sample per line.

    Parameters
    ----------
    path : str or os.PathLike
        The file (plain or gzip).
    columns : list of str or int, optional
        :func:`parse_columns`: time, gyro x y z, accelerometer x y z.  Default: navlab's SI
        header ``t_gpst_unix_s, gyro_x_radps ... acc_z_mps2`` (navlab.preproc.imu_csv).
    delimiter : str, optional
        ``auto`` (the most frequent of , ; tab | in the first line) or a name of
        navlab.preproc.csv_table.DELIMITERS.
    time_unit, gyro_unit, acc_unit : str, optional
        Units of the columns: keys of :data:`TIME_UNITS`, :data:`GYRO_UNITS`, :data:`ACC_UNITS`.

    Returns
    -------
    ImuRecord
        Rates in the file's own axes.

    Raises
    ------
    DataFileError
        Missing or empty file, unknown column or unit, no valid line, irregular step.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError("IMU CSV file not found", file=path)
    for unit, table, key in ((time_unit, TIME_UNITS, "--time-unit"),
                             (gyro_unit, GYRO_UNITS, "--gyro-unit"),
                             (acc_unit, ACC_UNITS, "--acc-unit")):
        if unit not in table:
            raise DataFileError(f"unknown unit {unit!r}; one of {', '.join(table)}", key=key)
    if delimiter.lower() not in DELIMITERS:
        raise DataFileError(f"unknown delimiter {delimiter!r}; one of "
                            f"{', '.join(repr(k) for k in DELIMITERS)}", key="--delimiter")
    lines = _read_text(path)
    first, names = _header(lines)
    if columns is None:
        columns = ["t_gpst_unix_s", "gyro_x_radps", "gyro_y_radps", "gyro_z_radps",
                   "acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]
    sample = next((s for s in lines[first:] if s.strip() and s.strip()[0] not in "%#"), None)
    if sample is None:
        raise DataFileError("no data line", file=path)
    d = DELIMITERS[delimiter.lower()]
    d = detect_delimiter(lines[first - 1] if names else sample) if d == "auto" else d
    nfields = len(names) if names else len(sample.strip().split(d))
    idx = _resolve(list(columns), names, nfields, path)
    issues: list = []
    A, nums = _fast_rows(lines[first:], d, idx, first + 1)
    if A is None:                       # a bad line somewhere: line by line, each one named
        A, nums = _parse_rows(path, lines[first:], nfields, first + 1, issues, delimiter=d,
                              usecols=idx)
    if issues:
        warn(f"{len(issues)} lines skipped (first: line {issues[0].line}: {issues[0].kind})",
             file=path)
    if A.shape[0] < 2:
        raise DataFileError("no valid IMU sample", file=path)
    t = A[:, 0] * TIME_UNITS[time_unit]
    keep = _increasing(path, t, nums, [])
    A, t = A[keep], t[keep]
    h = _constant_step(t, str(path))
    return ImuRecord(h, A[:, 1:4] * GYRO_UNITS[gyro_unit], A[:, 4:7] * ACC_UNITS[acc_unit],
                     str(path))


def parse_axes(spec: str | None) -> list[str]:
    """Axis names of :data:`AXES` from ``--axes``, in :data:`AXES` order.

    Parameters
    ----------
    spec : str or None
        Names separated by commas or blanks: ``gyro_x`` .. ``acc_z``, ``gx`` .. ``az``, ``gyro``,
        ``acc`` (any case); None or blank: all six.

    Returns
    -------
    list of str

    Raises
    ------
    NavlabError
        An unknown name (key ``--axes``).
    """
    if spec is None or not str(spec).strip():
        return [a[0] for a in AXES]
    names = set()
    for tok in str(spec).replace(",", " ").split():
        for n in _SHORT.get(tok.lower(), tok.lower()).split(","):
            if n not in {a[0] for a in AXES}:
                raise NavlabError(f"unknown axis {tok!r}; use gyro_x gyro_y gyro_z acc_x acc_y "
                                  "acc_z (or gx .. az, gyro, acc)", key="--axes")
            names.add(n)
    return [a[0] for a in AXES if a[0] in names]


def check_record(rec: ImuRecord) -> None:
    """Check that the record can be analysed (module docstring).

    Parameters
    ----------
    rec : ImuRecord
        The record (``omg_IB_B`` rad/s, ``f_IB_B`` m/s^2, (K, 3) each).

    Raises
    ------
    NavlabError
        Fewer than :data:`MIN_SAMPLES` samples or :data:`MIN_DURATION_S`; a 1-s mean of an axis
        farther than :data:`MAX_RATE_DEV` (gyro) or :data:`MAX_FORCE_DEV` (accelerometer) from
        its median (naming the axis and the time).
    """
    k = rec.omg_IB_B.shape[0]
    if k < MIN_SAMPLES or rec.duration < MIN_DURATION_S:
        raise NavlabError(f"record too short: {k} samples, {rec.duration:.4g} s (navlab-allan "
                          f"needs at least {MIN_SAMPLES} samples and {MIN_DURATION_S:g} s; a "
                          "Markov bias needs a record of hundreds of its time constants)",
                          file=rec.source)
    b = max(1, int(round(STATIC_BLOCK_S / rec.h)))
    nb = k // b
    if nb < 2:
        return
    for name, group, col in AXES:
        x = rec.axis(name)[:nb * b].reshape(nb, b).mean(axis=1)
        dev = np.abs(x - np.median(x))
        lim = MAX_RATE_DEV if group == "gyro" else MAX_FORCE_DEV
        i = int(np.argmax(dev))
        if dev[i] > lim:
            unit, s = ("deg/s", 180.0 / math.pi) if group == "gyro" else ("m/s^2", 1.0)
            raise NavlabError(f"not static: the {name} 1-s mean at t = {i * b * rec.h:.6g} s "
                              f"after the record start is {dev[i] * s:.4g} {unit} from its "
                              f"median (limit {lim * s:.4g} {unit}); navlab-allan needs a record "
                              "at rest", file=rec.source)


def ini_values(axes: list) -> dict:
    """The ini values of the fitted axes (the same keys in estimator.ini and IMU_sim.ini).

    Parameters
    ----------
    axes : list of AxisResult
        The analysed axes.

    Returns
    -------
    dict of str to float
        Per axis :attr:`AxisResult.model`: the white-noise density (``pd_mn_*``, rad/sqrt(s) or
        m/s^(3/2)), Markov std (``std_*_bias``, rad/s or m/s^2) and time constant (``T_*_bias``,
        s) of the ML estimate where it fits, else of the Allan joint fit: one consistent model
        per axis (the slope-line ``N`` is printed for datasheets).
    """
    out = {}
    for a in axes:
        N, q, T = a.model
        kN, kq, kT = _axis_keys(a)
        out[kN], out[kq], out[kT] = N, q / registry.imu().parts[a.group][0].ini_scale, T
    return out



def set_ini_values(path: Path, values: dict, note: str = "navlab-allan") -> Path:
    """Replace the value text of each key in an ini file, keeping every other byte
    (:func:`navlab.core.ini.update_values`: atomic, the encoding kept).

    Parameters
    ----------
    path : pathlib.Path
        The ini file.
    values : dict of str to float
        Key -> new value (ini units), written with 4 significant digits; a key the file lacks
        is appended with a comment naming ``note``.
    note : str, optional
        Who set the appended keys.

    Returns
    -------
    pathlib.Path
        The backup ``<name>.bak`` (the old file, copied before the replacement).
    """
    path = Path(path)
    update_values(path, {k: f"{v:.4g}" for k, v in values.items()}, backup=True,
                  append_note=f"set by {note}")
    return path.with_name(path.name + ".bak")


def run_allan(workdir=".", *, imu_csv=None, csv_options=None, axes=None, save=None,
              write: bool = False, show: bool | None = None) -> AllanResult:
    """``navlab-allan``: Allan deviations, noise fits and ini values of a static IMU record.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory: its data/ IMU files are the record unless ``imu_csv`` is given;
        ``write`` changes its estimator.ini (and IMU_sim.ini when present).
    imu_csv : str or os.PathLike, optional
        An IMU CSV file to analyse instead (:func:`read_csv_record`).
    csv_options : dict, optional
        Keyword arguments of :func:`read_csv_record` (``columns``, ``delimiter``, units).
    axes : str, optional
        ``--axes`` (:func:`parse_axes`); default all six.
    save : str or os.PathLike, optional
        Folder for the figures ``allan_gyro.png``, ``allan_acc.png`` (headless).
    write : bool, optional
        Put the values into the ini files (backups ``<file>.bak``).
    show : bool, optional
        Show the figures in windows (default: when a person sits at a display and nothing is
        saved).

    Returns
    -------
    AllanResult

    Raises
    ------
    NavlabError
        Missing files, a record too short or not static, an unknown axis or column, ``write``
        without estimator.ini.
    """
    names = parse_axes(axes)
    workdir = Path(workdir)
    if imu_csv is not None:
        rec = read_csv_record(imu_csv, **(csv_options or {}))
    else:
        rec = read_workdir_record(workdir)
    check_record(rec)
    est_path = find_file_ci(workdir, "estimator.ini")
    if write and est_path is None:
        raise NavlabError("--write: no estimator.ini in the working directory", file=workdir)
    results = []
    for name in names:
        group = next(a[1] for a in AXES if a[0] == name)
        y = rec.axis(name)
        curve = allan_curve(y, rec.h)
        fit = fit_noise(curve)
        ml = fit_ml(y, rec.h, start=(fit.N_fit, fit.q, fit.T))
        results.append(AxisResult(name, group, curve, fit, ml))
    values = ini_values(results)
    res = AllanResult(rec, results, values, format_report(rec, results, values))
    from navlab.preproc import allan_figures
    res.figures = allan_figures.draw_all(results, save=save, show=show)
    if write:
        allan = [a.name for a in results if not a.uses_ml]
        note = "navlab-allan, ML estimate" + (f" (Allan fit: {', '.join(allan)})" if allan else "")
        for path in (est_path, find_file_ci(workdir, registry.imu().sim_config.FILENAME)):
            if path is not None:
                res.written.append((path, set_ini_values(path, values, note)))
    return res
