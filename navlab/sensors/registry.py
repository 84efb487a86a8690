"""The sensor registry: every sensor navlab knows, in order; every part of navlab loops over it.

The order of :data:`_AIDING` is the order of the bias states in the error state, of the D.2 files
and of the figures; the filter numbers the measurements in :func:`measurements` order.  A new
sensor is one definition module (see :mod:`navlab.sensors.base`) and one registration line here
(or a call of :func:`register`, as the test suite's toy sensor does).
"""

from __future__ import annotations

from contextlib import contextmanager

from navlab.sensors.base import AidingSensor, BiasModel, Measurement
from navlab.sensors.cmps import CMPS
from navlab.sensors.depthm import DEPTHM
from navlab.sensors.dvl import DVL
from navlab.sensors.imu import IMU, Imu
from navlab.sensors.lbl import LBL
from navlab.sensors.nhc import NHC
from navlab.sensors.posm import POSM
from navlab.sensors.usbl import USBL
from navlab.sensors.velm import VELM
from navlab.sensors.zaru import ZARU
from navlab.sensors.zupt import ZUPT

__all__ = ["imu", "aiding_sensors", "pseudo_measurements", "measurements", "get", "sensor_names",
           "aiding_names", "bias_models", "bias_model", "menu_measurements", "register",
           "unregister", "registered", "version"]

# ---- registration (one line per sensor) ---------------------------------------------------------
_AIDING: list[AidingSensor] = [POSM, DEPTHM, DVL, CMPS, VELM, LBL, USBL]
_PSEUDO: list[Measurement] = [ZUPT, ZARU, NHC]

_version = [0]


def imu() -> Imu:
    """The IMU definition (files, ini file, the gyro and accelerometer bias blocks)."""
    return IMU


def aiding_sensors() -> tuple[AidingSensor, ...]:
    """The aiding sensors with D.2 files, in registry order."""
    return tuple(_AIDING)


def pseudo_measurements() -> tuple[Measurement, ...]:
    """The pseudo-measurements without files (ZUPT, ...), in registry order."""
    return tuple(_PSEUDO)


def measurements() -> tuple[Measurement, ...]:
    """Everything the filter processes: the aiding sensors, then the pseudo-measurements; the
    position in this tuple is the measurement's code in the compiled filter."""
    return tuple(_AIDING) + tuple(_PSEUDO)


def sensor_names() -> tuple[str, ...]:
    """The names of the sensors with D.2 files: ``IMU`` and the aiding sensors."""
    return (IMU.name,) + tuple(s.name for s in _AIDING)


def aiding_names() -> tuple[str, ...]:
    return tuple(s.name for s in _AIDING)


def get(name: str):
    """The definition called ``name`` (case-insensitive: ``dvl`` is ``DVL``); KeyError naming the
    known ones otherwise."""
    low = str(name).lower()
    for d in (IMU, *_AIDING, *_PSEUDO):
        if d.name.lower() == low:
            return d
    known = ", ".join((IMU.name, *(d.name for d in _AIDING), *(d.name for d in _PSEUDO)))
    raise KeyError(f"unknown sensor {name!r}; one of {known}")


def bias_models() -> tuple[BiasModel, ...]:
    """Every bias block: the IMU's (gyro, acc), each aiding sensor's (state order), then the
    IMU's optional blocks (scale factors, misalignments; in the state after the IMU biases when
    switched on, listed last here so the plot menu's buttons of the others keep their numbers),
    then the blocks of the sensors with ``menu_late`` (LBL, USBL: added after those)."""
    have = [s for s in _AIDING if s.bias is not None]
    return (IMU.bias_models + tuple(s.bias for s in have if not s.menu_late)
            + IMU.optional_models + tuple(s.bias for s in have if s.menu_late))


def menu_measurements() -> tuple[Measurement, ...]:
    """:func:`measurements` in the plot menu's order: those with ``menu_late`` last."""
    ms = measurements()
    return tuple(m for m in ms if not m.menu_late) + tuple(m for m in ms if m.menu_late)


def bias_model(group: str) -> BiasModel:
    """The bias block of ``group`` (``gyro``, ``acc`` or an aiding sensor's name)."""
    for b in bias_models():
        if b.group == group:
            return b
    raise KeyError(f"no bias block {group!r}")


def version() -> int:
    """Changes whenever a sensor is registered or removed (for caches of assembled classes)."""
    return _version[0]


def register(defn: Measurement) -> None:
    """Add a definition at the end of its list (aiding sensors before the pseudo-measurements)."""
    try:
        get(defn.name)
    except KeyError:
        pass
    else:
        raise ValueError(f"a sensor called {defn.name!r} is registered already")
    (_AIDING if isinstance(defn, AidingSensor) else _PSEUDO).append(defn)
    _version[0] += 1


def unregister(name: str) -> None:
    """Remove the definition called ``name``."""
    d = get(name)
    (_AIDING if isinstance(d, AidingSensor) else _PSEUDO).remove(d)
    _version[0] += 1


@contextmanager
def registered(defn: Measurement):
    """``with registered(MySensor()):`` the sensor is known inside the block only."""
    register(defn)
    try:
        yield defn
    finally:
        unregister(defn.name)
