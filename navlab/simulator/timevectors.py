"""Sensor time vectors (guide 5.1): constant rate, or ``<sensor>_tv_desired.txt`` in the workdir.

The simulator always steps from ``sim_starttime`` to ``sim_stoptime`` with step h; a sensor is
simulated at the simulator epochs nearest its desired times (guide 5.1.1).  Desired times outside
the run are ignored; two desired times that fall on the same epoch give one measurement.
``make_and_save_sensor_tv`` is the guide's ``make_and_save_sensor_tv.m`` (5.1.2).  Times in
seconds after ``start_time`` (the same clock as the D.2 files).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError, DataFileError

__all__ = ["constant_rate_times", "desired_tv_path", "read_desired_tv", "nearest_steps",
           "nearest_grid_steps", "sensor_steps",
           "make_sensor_tv", "make_and_save_sensor_tv", "parse_tv_intervals"]



def constant_rate_times(t_start: float, t_stop: float, h_sensor: float) -> np.ndarray:
    """Desired times ``t_start + j h_sensor`` (j = 0, 1, ...) up to ``t_stop`` [s]."""
    n = int(np.floor((t_stop - t_start) / h_sensor + 1e-9))
    return t_start + h_sensor * np.arange(n + 1, dtype=float)


def nearest_steps(t_grid: np.ndarray, desired) -> np.ndarray:
    """Indices (sorted, unique) of the simulator epochs nearest to the ``desired`` times [s].

    ``t_grid`` is the uniform grid ``t_0 + k h``; desired times outside ``[t_0 - h/2,
    t_N + h/2]`` are ignored (guide 5.1.1).
    """
    t_grid = np.asarray(t_grid, float)
    return nearest_grid_steps(t_grid[0], t_grid[1] - t_grid[0], len(t_grid), desired)


def nearest_grid_steps(t0: float, h: float, n_epochs: int, desired) -> np.ndarray:
    """:func:`nearest_steps` on the grid ``t0 + k h`` (k = 0..n_epochs-1) without the grid."""
    d = np.asarray(desired, float).ravel()
    d = d[np.isfinite(d)]
    k = np.rint((d - t0) / h)
    k = k[(k >= 0) & (k <= n_epochs - 1)].astype(np.int64)
    return np.unique(k)


def sensor_steps(t0: float, h: float, n_epochs: int, desired, sensor: str, *,
                 h_sensor: float | None = None, file=None, where=(None, None)) -> np.ndarray:
    """:func:`nearest_grid_steps` on the simulator grid ``t0 + k h`` [s] (k = 0..n_epochs-1),
    warning (NavlabWarning) when the measurements do not come at the
    desired times: desired times between simulator epochs are rounded to the nearest one (a
    constant ``h_sensor`` that is not a whole multiple of h gives irregular steps: h = 0.1 s,
    h_DVL = 0.25 s measures at 0, 0.2, 0.5, 0.8, 1.0 s), several on one epoch give one
    measurement, times outside the run are ignored.  ``h_sensor``: the constant step
    (``h_<sensor>`` at ``where`` = (ini file, line)), else the times came from ``file``
    (``<sensor>_tv_desired.txt``).
    """
    from navlab.core.errors import warn
    h = float(h)
    k = nearest_grid_steps(t0, h, n_epochs, desired)
    d = np.asarray(desired, float).ravel()
    d = d[np.isfinite(d)]
    kf = (d - t0) / h
    inside = (np.rint(kf) >= 0) & (np.rint(kf) <= n_epochs - 1)
    off = np.abs(kf[inside] - np.rint(kf[inside])) * h
    rounded = int((off > 1e-9 * max(h, 1.0)).sum())
    merged = int(inside.sum()) - k.size
    if h_sensor is not None:
        key = f"h_{sensor}"
        if rounded:
            steps = np.unique(np.round(np.diff(t0 + h * k), 9)) if k.size > 1 else np.zeros(0)
            listing = " and ".join(f"{v:g}" for v in steps[:4]) + (" ..." if steps.size > 4 else "")
            warn(f"{key} = {h_sensor:g} s is not a whole multiple of the simulator step h = {h:g} s: "
                 f"the {sensor} times are rounded to the nearest simulator step, so its time steps "
                 f"are {listing} s instead of {h_sensor:g} s (irregular); choose {key} as a "
                 "multiple of h", file=where[0], line=where[1], key=key)
        elif merged:
            warn(f"{key} = {h_sensor:g} s is shorter than the simulator step h = {h:g} s: one "
                 f"{sensor} measurement per simulator step ({1 / h:g} Hz, not {1 / h_sensor:g} Hz)",
                 file=where[0], line=where[1], key=key)
        return k
    name = Path(file).name if file is not None else f"{sensor}_tv_desired.txt"
    if rounded:
        warn(f"{rounded} of the {d.size} desired {sensor} times in {name} are not simulator "
             f"epochs (step h = {h:g} s): rounded to the nearest one, by up to {off.max():.3g} s",
             file=file)
    if merged:
        warn(f"{merged} desired {sensor} times fall on a simulator epoch that already has one: "
             f"{k.size} measurements instead of {int(inside.sum())} (h = {h:g} s)", file=file)
    if (~inside).sum():
        warn(f"{int((~inside).sum())} desired {sensor} times are outside the run "
             f"({t0:g} to {t0 + h * (n_epochs - 1):g} s): ignored (guide 5.1.1)", file=file)
    return k


def desired_tv_path(workdir, sensor: str) -> Path:
    """``<workdir>/<sensor>_tv_desired.txt`` (found case-insensitively if present)."""
    from navlab.core.workdir import find_file_ci
    name = f"{sensor}_tv_desired.txt"
    return find_file_ci(workdir, name) or Path(workdir) / name


def read_desired_tv(path) -> np.ndarray:
    """Desired measurement times (one column, seconds after start_time) from ``path``.

    Raises DataFileError (file and line) for a missing file or a line that is not one number.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError("the sensor time-vector file is missing (the ini sets "
                            "<sensor>_tv_from_file = 1); make it with navlab-tv", file=path)
    out = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            s = re.split(r"[%#]", line, maxsplit=1)[0].strip()
            if not s:
                continue
            parts = s.replace(",", " ").split()
            try:
                vals = [float(p) for p in parts]
            except ValueError:
                raise DataFileError(f"not a number: {s!r}", file=path, line=lineno) from None
            if len(vals) != 1:
                raise DataFileError(f"expected one time per line, got {len(vals)} values",
                                    file=path, line=lineno)
            out.append(vals[0])
    return np.asarray(out, float)


def make_sensor_tv(intervals) -> np.ndarray:
    """Times [s] for ``intervals`` = [(t0, t1, rate_hz), ...]: ``t0, t0 + 1/rate, ... <= t1`` per
    interval, merged, sorted and made unique.  Raises ConfigError for t1 < t0 or rate <= 0."""
    parts = []
    for i, iv in enumerate(intervals, 1):
        try:
            t0, t1, rate = (float(v) for v in iv)
        except (TypeError, ValueError):
            raise ConfigError(f"interval {i}: expected (t0, t1, rate_hz), got {iv!r}") from None
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 >= t0):
            raise ConfigError(f"interval {i}: stop time {t1!r} is before start time {t0!r}")
        if not (np.isfinite(rate) and rate > 0):
            raise ConfigError(f"interval {i}: the rate must be positive (Hz), got {rate!r}")
        n = int(np.floor((t1 - t0) * rate + 1e-9))
        parts.append(t0 + np.arange(n + 1, dtype=float) / rate)
    if not parts:
        raise ConfigError("no intervals given (t0 t1 rate_hz ...)")
    return np.unique(np.concatenate(parts))


def make_and_save_sensor_tv(workdir, sensor: str, intervals) -> Path:
    """Write ``<workdir>/<sensor>_tv_desired.txt`` for ``intervals`` [(t0 s, t1 s, rate Hz), ...].

    The guide's make_and_save_sensor_tv (5.1.2); one time per line, seconds after start_time.
    Only the aiding sensors (the registry's: posm, depthm, DVL, cmps, ...) take a time-vector file
    (the IMU has a constant rate, guide E.1.2).  Returns the path written.
    """
    from navlab.core.datafiles import write_tv_desired
    from navlab.sensors import registry
    canon = {s.lower(): s for s in registry.aiding_names()}
    if str(sensor).lower() not in canon:
        raise ConfigError(f"unknown sensor {sensor!r}: choose one of "
                          f"{', '.join(registry.aiding_names())} (the IMU has a constant rate)")
    sensor = canon[str(sensor).lower()]
    tv = make_sensor_tv(intervals)
    path = desired_tv_path(workdir, sensor)
    write_tv_desired(path, tv)
    return path


def parse_tv_intervals(text_or_args, source=None) -> list[tuple[float, float, float]]:
    """Intervals [(t0, t1, rate_hz), ...] from a text or a command-line argument list.

    Accepts numbers in groups of three separated by blanks, commas, colons or new lines, e.g.
    ``"0 100 1\\n200 300 0.5"``, ``["0:100:1", "200:300:0.5"]`` or ``["0", "100", "1"]``; text
    after ``%`` or ``#`` on a line is a comment.  A single argument naming an existing file is
    read as such a text.  Raises ConfigError for anything else (naming ``source``, e.g. the file
    the text came from).
    """
    if isinstance(text_or_args, (list, tuple)):
        args = [str(a) for a in text_or_args]
        if len(args) == 1 and os.path.isfile(args[0]):
            text = Path(args[0]).read_text(encoding="utf-8", errors="replace")
        else:
            text = "\n".join(args)
    else:
        text = str(text_or_args)
    tokens = []
    for line in text.splitlines():
        s = re.split(r"[%#]", line, maxsplit=1)[0]
        tokens += [tok for tok in re.split(r"[\s,:;]+", s) if tok]
    try:
        vals = [float(tok) for tok in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise ConfigError(f"not a number in the intervals: {bad!r} (give t0 t1 rate_hz ...)",
                          file=source) from None
    if not vals or len(vals) % 3:
        raise ConfigError(f"the intervals need groups of three numbers (t0 t1 rate_hz), "
                          f"got {len(vals)} numbers", file=source)
    return [tuple(vals[i:i + 3]) for i in range(0, len(vals), 3)]


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
