"""The D.2 measurement files of a working directory, each parsed only when a figure first needs it.

Parsing a 5 h 100 Hz IMU (1.8 million rows of 7 numbers) takes seconds; listing the figures,
opening the menu or drawing a figure of the aiding sensors should not pay for it.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from pathlib import Path

import numpy as np

from navlab.core.workdir import find_file_ci


class LazySensors(MutableMapping):
    """sensor -> :class:`navlab.core.datafiles.SensorData` of the D.2 files in ``data_dir``, each parsed
    on first access and kept.  The keys (sensors whose time vector exists) are known without
    reading; :meth:`tv` reads only a sensor's time vector [s].  Items can be set (tests)."""

    def __init__(self, data_dir=None, sensors=()):
        self.data_dir = None if data_dir is None else Path(data_dir)
        self._names = list(sensors)
        self._data: dict = {}
        self._tv: dict = {}

    def __getitem__(self, sensor):
        if sensor in self._data:
            return self._data[sensor]
        if sensor not in self._names or self.data_dir is None:
            raise KeyError(sensor)
        from navlab.sensors.files import read_sensor
        m = read_sensor(self.data_dir, sensor)
        if m is None:
            raise KeyError(sensor)
        self._data[sensor] = m
        return m

    def __setitem__(self, sensor, value):
        self._data[sensor] = value
        self._tv.pop(sensor, None)
        if sensor not in self._names:
            self._names.append(sensor)

    def __delitem__(self, sensor):
        self._names.remove(sensor)
        self._data.pop(sensor, None)
        self._tv.pop(sensor, None)

    def __iter__(self):
        return iter(list(self._names))

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, sensor) -> bool:
        return sensor in self._names

    def is_loaded(self, sensor) -> bool:
        """True when the sensor's files have been parsed (or the item was set)."""
        return sensor in self._data

    def tv(self, sensor) -> np.ndarray:
        """The time vector [s] of ``sensor`` (only that file is read when not loaded yet)."""
        if sensor in self._data:
            return np.asarray(self._data[sensor].tv, dtype=float)
        if sensor not in self._tv:
            if sensor not in self._names or self.data_dir is None:
                raise KeyError(sensor)
            from navlab.core.datafiles import read_tv
            from navlab.sensors import registry
            self._tv[sensor] = read_tv(find_file_ci(self.data_dir, registry.get(sensor).files[0]))
        return self._tv[sensor]

    def values(self, sensor, stem):
        """(tv [s], values) of one measurement file of ``sensor`` (``stem``: its file's stem, e.g.
        ``sav_delta_theta_gyro_m``), read with the checks of the full read (its row count and
        physical range, :mod:`navlab.core.datafiles`) but not kept: a figure of one part of a
        24 h IMU holds that part only.  None when the sensor has no such file."""
        if sensor in self._data:
            m = self._data[sensor]
            return (np.asarray(m.tv, dtype=float), m.values[stem]) if stem in m.values else None
        if sensor not in self._names or self.data_dir is None:
            raise KeyError(sensor)
        from navlab.core import datafiles
        from navlab.core.errors import DataFileError
        from navlab.sensors import registry
        from navlab.sensors.files import sensor_limits
        defn = registry.get(sensor)
        _, meas = defn.files
        name, k = next(((n, k) for n, k in meas if Path(n).stem == stem), (None, None))
        path = None if name is None else find_file_ci(self.data_dir, name)
        if path is None:
            return None
        tv = self.tv(sensor)
        m = datafiles.read_matrix(path, k)
        if m.shape[0] != tv.size:
            raise DataFileError(f"{path.name} has {m.shape[0]} rows but the time vector has "
                                f"{tv.size}", file=path)
        datafiles.check_limit(m, tv, path, sensor_limits(sensor).get(name))
        return tv, m
