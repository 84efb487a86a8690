"""UTC (UNIX time), GPS time and GPS seconds of week, with a leap-second table.

* UNIX time: seconds since 1970-01-01 00:00:00 UTC, not counting leap seconds (POSIX); navlab's
  ``start_time`` is UNIX time.
* GPS time (GPST): a continuous count of SI seconds since the GPS epoch 1980-01-06 00:00:00 UTC,
  without leap seconds; ``GPST = UTC + (leap seconds since 1980)``; 18 s since 2017-01-01
  (IS-GPS-200, IERS Bulletin C).
* GPS seconds of week: GPS seconds mod 604800 (the week starts Sunday 00:00:00 GPST).
* "GPST as UNIX-style seconds" (RTKLIB, the rtk-drive data set): the GPS calendar time read as if it
  were UTC, i.e. ``unix_utc + leap``; selected with ``time_system='gpst'``.

The table (:data:`LEAP_SECONDS`) lists the UTC dates from which GPS - UTC took each value; it is
complete up to :data:`LEAP_TABLE_VALID_UNTIL` (IERS Bulletin C 70, July 2025: no leap second at the
end of December 2025).  Later times use the last value and :func:`check_leap_table` warns.
"""

from __future__ import annotations

import datetime as _dt

import numpy as np

from navlab.core.errors import ConfigError, warn

#: UNIX time of the GPS epoch 1980-01-06 00:00:00 UTC (GPS - UTC was 0 then).
GPS_EPOCH_UNIX = 315964800.0
SECONDS_PER_WEEK = 604800.0
TIME_SYSTEMS = ("utc", "gpst")

_DATES = ("1981-07-01", "1982-07-01", "1983-07-01", "1985-07-01", "1988-01-01", "1990-01-01",
          "1991-01-01", "1992-07-01", "1993-07-01", "1994-07-01", "1996-01-01", "1997-07-01",
          "1999-01-01", "2006-01-01", "2009-01-01", "2012-07-01", "2015-07-01", "2017-01-01")


def _unix(date: str) -> float:
    return _dt.datetime.fromisoformat(date).replace(tzinfo=_dt.timezone.utc).timestamp()


#: (UNIX time of the UTC date from which it holds, GPS - UTC [s]) after each leap second.
LEAP_SECONDS: tuple[tuple[float, int], ...] = tuple((_unix(d), i + 1) for i, d in enumerate(_DATES))
#: The table is known to be complete until this UTC date (inclusive).
LEAP_TABLE_VALID_UNTIL = "2025-12-31"
_LEAP_T = np.array([t for t, _ in LEAP_SECONDS])
_LEAP_N = np.array([0] + [n for _, n in LEAP_SECONDS], dtype=float)
_LEAP_T_GPST = _LEAP_T + _LEAP_N[1:]       # the same instants on the GPST-calendar scale


def leap_seconds_utc(t_unix):
    """GPS - UTC [s] at UNIX time(s) ``t_unix`` (UTC); 0 before 1981-07-01."""
    return _LEAP_N[np.searchsorted(_LEAP_T, np.asarray(t_unix, dtype=float), side="right")]


def leap_seconds_gpst(t_gpst_cal):
    """GPS - UTC [s] at GPST-calendar time(s) (UNIX-style seconds of the GPS calendar)."""
    return _LEAP_N[np.searchsorted(_LEAP_T_GPST, np.asarray(t_gpst_cal, dtype=float), side="right")]


def check_time_system(time_system: str) -> str:
    """``time_system`` lower-cased, or ConfigError when it is not 'utc' or 'gpst'."""
    ts = str(time_system).lower()
    if ts not in TIME_SYSTEMS:
        raise ConfigError(f"unknown time system {time_system!r}; use utc or gpst",
                          key="--time-system")
    return ts


def check_leap_table(t_unix) -> None:
    """Warn when times lie after the end of the leap-second table (the last offset is assumed)."""
    t = np.asarray(t_unix, dtype=float)
    if t.size and float(np.nanmax(t)) > _unix(LEAP_TABLE_VALID_UNTIL) + 86400.0:
        warn(f"times after {LEAP_TABLE_VALID_UNTIL}, the end of navlab's leap-second table: GPS - UTC "
             f"= {int(_LEAP_N[-1])} s assumed (check IERS Bulletin C)", key="leap seconds")


def check_gps_epoch(t_unix) -> None:
    """Warn when times lie before the GPS epoch 1980-01-06: GPS week and seconds of week of such
    times are not real GPS times (a simulation with ``start_time_unix = 0`` starts in 1970)."""
    t = np.asarray(t_unix, dtype=float)
    if t.size and float(np.nanmin(t)) < GPS_EPOCH_UNIX:
        day = _dt.datetime.fromtimestamp(float(np.nanmin(t)), _dt.timezone.utc).date()
        warn(f"the exported times start {day}, before the GPS epoch 1980-01-06: the GPS times "
             "(seconds of week) written are not real GPS times; data/start_time.txt is the UNIX "
             "time of t = 0 (start_time_unix in simulator.ini for a simulation)",
             key="gps_time")


def to_unix_utc(t_abs, time_system: str = "utc"):
    """UNIX time (UTC) [s] of absolute times ``t_abs`` given in ``time_system`` ('utc' or 'gpst')."""
    t = np.asarray(t_abs, dtype=float)
    if check_time_system(time_system) == "utc":
        return t
    return t - leap_seconds_gpst(t)


def to_gps_seconds(t_abs, time_system: str = "utc"):
    """Continuous GPS seconds since 1980-01-06 of ``t_abs`` in ``time_system``."""
    t = np.asarray(t_abs, dtype=float)
    if check_time_system(time_system) == "utc":
        return t - GPS_EPOCH_UNIX + leap_seconds_utc(t)
    return t - GPS_EPOCH_UNIX


def gps_week_and_seconds(gps_seconds):
    """(GPS week number, seconds of week [0, 604800)) of continuous GPS seconds."""
    g = np.asarray(gps_seconds, dtype=float)
    week = np.floor(g / SECONDS_PER_WEEK)
    return week.astype(np.int64), g - week * SECONDS_PER_WEEK


def sow_to_gps_seconds(sow, week):
    """Continuous GPS seconds from seconds of week and the GPS week number."""
    return np.asarray(week, dtype=float) * SECONDS_PER_WEEK + np.asarray(sow, dtype=float)


def gps_seconds_to_unix_utc(gps_seconds):
    """UNIX time (UTC) of continuous GPS seconds (inverse of ``to_gps_seconds(., 'utc')``)."""
    return to_unix_utc(np.asarray(gps_seconds, dtype=float) + GPS_EPOCH_UNIX, "gpst")


def iso_utc(t_unix) -> np.ndarray:
    """ISO-8601 UTC strings 'YYYY-MM-DDTHH:MM:SS.ffffffZ' (microseconds, rounded) of UNIX times."""
    us = np.round(np.asarray(t_unix, dtype=float) * 1e6).astype("int64").astype("datetime64[us]")
    return np.char.add(np.datetime_as_string(us, unit="us"), "Z")


def parse_iso_utc(strings) -> np.ndarray:
    """UNIX times [s] of ISO-8601 UTC strings as written by :func:`iso_utc` (trailing Z optional)."""
    s = np.char.rstrip(np.asarray(strings, dtype=str), "Z")
    us = s.astype("datetime64[us]").astype("int64")
    return us.astype(float) * 1e-6
