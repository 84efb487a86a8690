"""The D.2 files of the registered sensors (guide D.2): which are present, read, write.

File names come from each sensor's definition (:mod:`navlab.sensors.registry`); the reading,
validation and atomic writing are the core's (:mod:`navlab.core.datafiles`).
"""

from __future__ import annotations

from pathlib import Path

from navlab.core import datafiles
from navlab.core.datafiles import SensorData
from navlab.core.workdir import Workdir
from navlab.sensors import registry

__all__ = ["present_sensors", "open_workdir", "present_in", "read_sensor", "write_sensor", "check_sensor", "sensor_file_names",
           "stale_sensors", "sensor_limits", "SensorData"]


def _files(sensor: str):
    d = registry.get(sensor)
    if not hasattr(d, "files"):
        raise ValueError(f"{d.name} has no data files")
    return d.name, d.files


def sensor_limits(sensor: str) -> dict:
    """measurement file -> physical range (:class:`navlab.core.datafiles.Limit`) of ``sensor``."""
    return dict(registry.get(sensor).limits)


def sensor_file_names(sensor: str) -> list[str]:
    """The time-vector file and the measurement files of ``sensor`` (guide D.2)."""
    _, (tv, meas) = _files(sensor)
    return [tv] + [m for m, _ in meas]


def present_sensors(data_dir) -> list[str]:
    """The sensors (``IMU`` first, then registry order) whose time-vector file is in ``data_dir``."""
    tv = {n: _files(n)[1][0] for n in registry.sensor_names()}
    return datafiles.present(data_dir, tv)


def open_workdir(workdir) -> Workdir:
    """The working directory opened once (:class:`navlab.core.workdir.Workdir`) with the
    sensors whose D.2 files its ``data/`` holds (:func:`present_sensors`, resolved here once)."""
    wd = Workdir.open(workdir)
    return Workdir.open(wd, tuple(present_sensors(wd.data)))


def present_in(workdir) -> list[str]:
    """The sensors present in ``workdir``'s ``data/``: those an opened Workdir resolved, else
    :func:`present_sensors` now."""
    if isinstance(workdir, Workdir) and workdir.present is not None:
        return list(workdir.present)
    return present_sensors(Workdir.of(workdir).data)


def read_sensor(data_dir, sensor: str) -> SensorData | None:
    """One sensor's D.2 files from ``data_dir``, cross-checked (:func:`navlab.core.datafiles.read_group`);
    None when absent.  ``sensor`` is a registered name (any case)."""
    name, (tv, meas) = _files(sensor)
    return datafiles.read_group(data_dir, name, tv, meas, sensor_limits(name))


def write_sensor(data_dir, sensor: str, tv, **arrays) -> list[Path]:
    """Write one sensor's time vector and measurement files into ``data_dir`` as a group: arrays
    keyed by file stem (``write_sensor(d, "IMU", tv, sav_delta_theta_gyro_m=...,
    sav_delta_v_acc_m=...)``), (N, k) or (N,), units as in D.2."""
    name, (tvf, meas) = _files(sensor)
    return datafiles.write_group(data_dir, name, tvf, meas, tv, arrays, sensor_limits(name))


def check_sensor(data_dir, sensor: str, tv, **arrays) -> list[tuple[Path, object]]:
    """:func:`write_sensor`'s checks (shapes, finite values, the physical ranges) without writing:
    the ``[(path in data_dir, array), ...]`` to write (a run that writes its files in pieces)."""
    name, (tvf, meas) = _files(sensor)
    return datafiles.check_group(data_dir, name, tvf, meas, tv, arrays, sensor_limits(name))


def stale_sensors(data_dir, written) -> list[tuple[str, list[str]]]:
    """``[(sensor, [its file names present]), ...]``: the sensors whose D.2 files are in
    ``data_dir`` although the run that just wrote it did not write them (``written``: names).
    The Estimator uses every sensor whose files are present (guide 4.1.2), so a command warns
    about these; they are kept."""
    folder = Path(data_dir)
    out = []
    for sensor in present_sensors(folder):
        if sensor not in written:
            out.append((sensor, [n for n in sensor_file_names(sensor) if (folder / n).exists()]))
    return out
