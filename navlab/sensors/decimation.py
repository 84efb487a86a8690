"""Measurement rates: an aiding sensor used at a lower rate than it delivers.

A Kalman filter takes each measurement's error as white.  A receiver that outputs faster than
its errors decorrelate (RTK positions, heights and velocities at 4 Hz, whose errors persist
for a second: docs/real-data.md "The walk") gives innovations that are correlated from epoch
to epoch (the consistency verdict's "not white") and a filter that counts the same error
several times.  The standard remedy is to use the measurements at the rate at which their
errors are independent: every aiding sensor has one estimator.ini key ``<name>_rate_hz``
(default 0: every measurement, the 2003 NavLab's behaviour).  With a rate r > 0 the estimator
keeps, of the sensor's measurements, the first one in each interval ``[j / r, (j + 1) / r)``
of the time after start_time (j an integer), and leaves the others out, quality-file rows
included.  The grid is fixed in time, so sensors with the same epochs (a GNSS position and
its height) keep the same ones, and a working directory with some epochs removed (an outage
test) keeps the same ones outside the removed span.  The data files are not changed.
"""

from __future__ import annotations

import numpy as np

from navlab.core.config.base import KeyFields, Section, key_fields

__all__ = ["rate_key", "rate_keys", "sensor_rate", "decimation_mask"]

_S = Section("Measurement rates (aiding sensors used at a lower rate, navlab extension)")


def rate_key(name: str) -> str:
    """The estimator.ini key of the rate at which aiding sensor ``name`` is used."""
    return f"{name}_rate_hz"


def rate_keys(sensors) -> KeyFields:
    """One ``<name>_rate_hz`` key per aiding sensor (module docstring), default 0 (every
    measurement)."""
    return key_fields(**{rate_key(s.name): _S.key(
        "Hz", f"use the {s.name} measurements at most at this rate (the first in each 1/rate "
        "interval of the time after start_time); 0: every measurement", "nonneg", default=0.0,
        ext=True) for s in sensors})


def sensor_rate(cfg, name: str) -> float:
    """``<name>_rate_hz`` of estimator.ini ``cfg`` [Hz] (0: every measurement; 0 when the
    configuration has no such key)."""
    return float(getattr(cfg, rate_key(name), 0.0))


def decimation_mask(tv, rate: float) -> np.ndarray:
    """Which measurements a sensor used at ``rate`` keeps.

    Parameters
    ----------
    tv : (N,) float
        The sensor's measurement times [s after start_time], increasing.
    rate : float
        The rate [Hz]; 0 (or less) keeps every measurement.

    Returns
    -------
    (N,) bool
        True for the first measurement in each interval ``[j / rate, (j + 1) / rate)``, j an
        integer.

    Examples
    --------
    >>> decimation_mask(np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.25]), 1.0).tolist()
    [True, False, False, False, True, False]
    >>> decimation_mask(np.array([0.9, 1.1, 1.3, 2.05]), 1.0).tolist()
    [True, True, False, True]
    """
    tv = np.asarray(tv, dtype=float)
    if rate <= 0.0 or tv.size == 0:
        return np.ones(tv.size, dtype=bool)
    j = np.floor(tv * rate + 1e-9).astype(np.int64)
    keep = np.ones(tv.size, dtype=bool)
    keep[1:] = j[1:] != j[:-1]
    return keep
