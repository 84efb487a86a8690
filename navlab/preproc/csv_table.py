"""One sensor CSV log read through a column map (``navlab-preproc --import csv``).

A log exported from another system (an INS, a DVL's PC software, a GNSS receiver) is a text table:
optional header lines (the last of them names the columns), then one row per measurement with
its fields separated by a delimiter.  :func:`read_csv_log` takes the file name, delimiter, header
line count and time description from preproc.ini keys ``csv_<sensor>_*`` and the value columns
the caller asks for, and returns the rows as numbers:

* **delimiter** ``auto`` (the most frequent of ``,`` ``;`` tab ``|`` in the header line, or in
  the first data line without a header; blanks when none occurs), ``,`` ``;`` ``tab`` ``|`` or
  ``space`` (runs of blanks).  Double quotes around fields are removed.
* **columns**: names (matched ignoring case and blanks at the ends) or 1-based numbers; a list is
  separated by commas, or by blanks when it has no comma (``'Rot X, Rot Y, Rot Z'`` or ``gx gy
  gz``); a single column is the whole text (``Good Beams``).  A name not in the header is an
  error naming the key and listing the header's names.  A value column written ``-name`` (or
  ``-3``) is read negated: a logger whose axis points the other way, e.g. a left-handed IMU
  frame, which no mounting rotation can turn into the body frame.
* **time**: one column, or two separated by a comma and joined with a blank (``'Date, Time'``).  ``time_format = ''``: a
  number in ``time_unit`` (s, ms, us, ns); else a ``datetime.strptime`` format.  The time system
  (``utc``, ``gpst``, ``gps_sow`` with ``csv_gps_week``, ``relative`` with
  ``csv_relative_time_origin_unix``) is converted to the run's ``out_system`` (``utc``: UNIX
  seconds; ``gpst``: GPST calendar seconds, UNIX-style without leap seconds) with
  ``csv_gps_leap_seconds`` = GPST - UTC.  GPS seconds of week that fall back by more than half a
  week start a new week (rollover).

Bad rows (wrong field count, a needed field that is not a finite number, a time that does not
match its format) are skipped and listed as :class:`navlab.preproc.rtklib.Issue` (file:line), by
the tokenizer of navlab.preproc.imu_csv; ordering (duplicates, rows out of order) is left to the
caller (navlab.preproc.rawlogs.order_rows).
"""

from __future__ import annotations

import calendar
import difflib
import math
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import numpy as np

from navlab.preproc.imu_csv import _parse_rows, _read_text
from navlab.preproc.rtklib import GPS_EPOCH_UNIX, Issue

__all__ = ["CsvLog", "DELIMITERS", "TIME_SYSTEMS", "TIME_UNITS", "split_columns",
           "detect_delimiter", "read_csv_log", "check_time_keys", "out_time_system",
           "csv_path"]

DELIMITERS = {"auto": "auto", ",": ",", "comma": ",", ";": ";", "semicolon": ";", "tab": "\t",
              "\\t": "\t", "|": "|", "space": None, "blank": None, "whitespace": None}
TIME_SYSTEMS = ("utc", "gpst", "gps_sow", "relative")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_WEEK = 604800.0


@dataclass
class CsvLog:
    """Rows of one CSV log: ``sec`` (M,) int64 + ``frac`` (M,) [s] in the run's time system,
    ``values`` {name: (M, k) float} of the requested columns (file units), ``line`` (M,) 1-based
    line numbers, ``text`` (M,) the lines, the file, and the issues (skipped rows)."""
    path: Path
    sec: np.ndarray
    frac: np.ndarray
    values: dict
    line: np.ndarray
    text: list
    issues: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.sec.size)

    def t_after(self, start: int) -> np.ndarray:
        """Seconds after the whole second ``start`` (M,) [s]."""
        return (self.sec - int(start)).astype(float) + self.frac


def split_columns(text: str, count: int | None = None) -> list[str]:
    """A column list of an ini value: comma separated; without a comma blank separated when
    ``count`` >= 2 columns are expected, else one name (which may hold blanks: ``Good Beams``).
    The brackets of a Matlab vector (``[1 2 3]``) are removed."""
    s = str(text).strip()
    if s.startswith("[") and s.endswith("]"):
        s = s[1:-1]
        count = count or 2
    if "," in s:
        parts = s.split(",")
    elif count is not None and count >= 2:
        parts = s.split()
    else:
        parts = [s]
    return [p.strip() for p in parts if p.strip()]


def detect_delimiter(line: str) -> str | None:
    """The most frequent of ``,`` ``;`` tab ``|`` in ``line``; None (blanks) when none occurs."""
    counts = {d: line.count(d) for d in (",", ";", "\t", "|")}
    best = max(counts, key=counts.get)
    return best if counts[best] > 0 else None


def _key(sensor: str, what: str) -> str:
    return f"csv_{sensor}_{what}"


def check_time_keys(cfg, sensor: str) -> None:
    """ConfigError (file:line, key) for an unknown delimiter, time system or time unit, or a time
    format with a week or relative system."""
    d = getattr(cfg, _key(sensor, "delimiter")).strip().lower()
    if d not in DELIMITERS:
        raise cfg.error(_key(sensor, "delimiter"), f"unknown delimiter {d!r}; one of "
                        + ", ".join(repr(k) for k in DELIMITERS))
    system = getattr(cfg, _key(sensor, "time_system")).strip().lower()
    if system not in TIME_SYSTEMS:
        raise cfg.error(_key(sensor, "time_system"), f"unknown time system {system!r}; one of "
                        + ", ".join(TIME_SYSTEMS))
    unit = getattr(cfg, _key(sensor, "time_unit")).strip().lower()
    if unit not in TIME_UNITS:
        raise cfg.error(_key(sensor, "time_unit"), f"unknown time unit {unit!r}; one of "
                        + ", ".join(TIME_UNITS))
    if getattr(cfg, _key(sensor, "time_format")).strip() and system in ("gps_sow", "relative"):
        raise cfg.error(_key(sensor, "time_format"), f"a date/time format needs time system utc "
                        f"or gpst, not {system}")
    n = len(split_columns(getattr(cfg, _key(sensor, "time_columns"))))
    if n not in (1, 2):
        raise cfg.error(_key(sensor, "time_columns"), f"{sensor}: give the time column (name "
                        "or number; two for a date and a time)")
    if n == 2 and not getattr(cfg, _key(sensor, "time_format")).strip():
        raise cfg.error(_key(sensor, "time_format"), "two time columns (date and time) need a "
                        "strptime format, e.g. '%Y-%m-%d %H:%M:%S.%f'")


def out_time_system(cfg) -> str:
    """The time system of the run: ``gpst`` when the IMU log counts GPST (gpst, gps_sow), else
    ``utc``."""
    return "gpst" if cfg.csv_IMU_time_system.strip().lower() in ("gpst", "gps_sow") else "utc"


def csv_path(cfg, workdir, sensor: str) -> Path | None:
    """The file of ``csv_<sensor>_file`` (relative to the working directory), None when '';
    ConfigError when it does not exist."""
    name = getattr(cfg, _key(sensor, "file")).strip()
    if not name:
        return None
    p = Path(name.replace("\\", "/"))
    p = p if p.is_absolute() else Path(workdir) / p
    if not p.is_file():
        raise cfg.error(_key(sensor, "file"), f"file not found: {p}")
    return p


def _resolve(cfg, sensor: str, key: str, spec: str, names: list[str] | None, nfields: int,
             path: Path, header_line: int, count: int | None,
             signed: bool = False) -> tuple[list[int], list[float]]:
    """0-based field indices of the columns of ``spec`` (ini key ``key``) and their signs
    (-1.0 for a column written ``-name`` or ``-3`` when ``signed``, else 1.0)."""
    cols = split_columns(spec, count)
    if not cols:
        raise cfg.error(key, f"no column given (needed for {path.name})")
    if count is not None and len(cols) != count:
        raise cfg.error(key, f"{len(cols)} column(s) given, expected {count}")
    out, signs = [], []
    low = [n.lower() for n in names] if names is not None else None
    for c in cols:
        negate = signed and c.startswith("-") and (low is None or c.lower() not in low)
        if negate:
            c = c[1:].strip()
        elif c.startswith("-") and not signed and (low is None or c.lower() not in low):
            raise cfg.error(key, f"{c!r}: a time column cannot be negated")
        signs.append(-1.0 if negate else 1.0)
        if c.isdigit():
            i = int(c) - 1
            if not 0 <= i < nfields:
                raise cfg.error(key, f"column number {c} outside 1..{nfields} ({path.name} has "
                                f"{nfields} fields)")
            out.append(i)
            continue
        if low is None:
            raise cfg.error(key, f"column name {c!r} but {path.name} has no header line "
                            f"({_key(sensor, 'header_lines')} = 0): give numbers")
        if c.lower() not in low:
            close = ([n for n in low if n.startswith(c.lower())]
                     or difflib.get_close_matches(c.lower(), low, n=1, cutoff=0.6))
            hint = f"; did you mean {names[low.index(close[0])]!r}?" if close else ""
            raise cfg.error(key, f"no column {c!r} in the header of {path.name}:{header_line} "
                            f"(columns: {', '.join(names)}){hint}")
        out.append(low.index(c.lower()))
    return out, signs


def _text_seconds(texts, fmt: str, path: Path, lines, issues: list):
    """(sec (M,) int64, frac (M,), ok (M,) bool) of date/time texts in strptime ``fmt``."""
    sec = np.zeros(len(texts), np.int64)
    frac = np.zeros(len(texts))
    ok = np.ones(len(texts), bool)
    for i, tx in enumerate(texts):
        s = " ".join(tx)
        try:
            dt = datetime.strptime(s, fmt)
        except ValueError:
            issues.append(Issue("garbage", path.name, int(lines[i]),
                                f"time {s!r} does not match {fmt!r}"))
            ok[i] = False
            continue
        sec[i] = calendar.timegm(dt.timetuple()[:6] + (0, 0, 0))
        frac[i] = dt.microsecond * 1e-6
    return sec, frac, ok


def _numeric_seconds(x: np.ndarray, system: str, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(sec, frac) of numeric times x (M,) [s] in their own system (UNIX, GPST or week
    seconds + week, relative + origin)."""
    if system == "gps_sow":
        roll = np.concatenate([[0.0], np.cumsum(np.diff(x) < -_WEEK / 2)]) * _WEEK
        x = x + roll
        base = GPS_EPOCH_UNIX + int(_WEEK) * int(cfg.csv_gps_week)
    elif system == "relative":
        origin = float(cfg.csv_relative_time_origin_unix)
        base = math.floor(origin)
        x = x + (origin - base)
    else:
        base = 0
    whole = np.floor(x)
    return whole.astype(np.int64) + base, x - whole


def read_csv_log(cfg, workdir, sensor: str, columns: dict) -> CsvLog | None:
    """Read the CSV log of ``sensor`` (module docstring).  ``columns``: {name: (ini key, number of
    columns or None for any, required)} of the value columns, each key holding a column list (an
    optional key with value '' is left out).  Returns None when ``csv_<sensor>_file`` is ''.  Config
    errors (unknown column, bad key value) raise ConfigError naming the key; a file without any
    good row raises DataFileError."""
    from navlab.core.errors import DataFileError
    path = csv_path(cfg, workdir, sensor)
    if path is None:
        return None
    check_time_keys(cfg, sensor)
    lines = _read_text(path)
    nh = int(getattr(cfg, _key(sensor, "header_lines")))
    if len(lines) <= nh:
        raise DataFileError(f"{len(lines)} line(s), none after the {nh} header line(s) "
                            f"({_key(sensor, 'header_lines')})", file=path)
    dkey = _key(sensor, "delimiter")
    delim = DELIMITERS[getattr(cfg, dkey).strip().lower()]
    sample = lines[nh - 1] if nh else next((s for s in lines if s.strip()), "")
    if delim == "auto":
        delim = detect_delimiter(sample)
    names = None
    if nh:
        names = [h.strip().strip('"').strip() for h in sample.split(delim)]
        nfields = len(names)
    else:
        nfields = len(sample.strip().split(delim))
    tkey = _key(sensor, "time_columns")
    tcols, _ = _resolve(cfg, sensor, tkey, getattr(cfg, tkey), names, nfields, path, nh, None)
    tfmt = getattr(cfg, _key(sensor, "time_format")).strip()
    idx, sign = {}, {}
    for name, (key, count, required) in columns.items():
        spec = getattr(cfg, key)
        if not required and not str(spec).strip():
            continue
        idx[name], sign[name] = _resolve(cfg, sensor, key, spec, names, nfields, path, nh,
                                         count, signed=True)
    usecols = [i for v in idx.values() for i in v]
    if not tfmt:
        usecols = tcols + usecols
    issues: list = []
    texts: list | None = [] if tfmt else None
    A, nums = _parse_rows(path, lines[nh:], nfields, nh + 1, issues, delimiter=delim,
                          usecols=usecols, textcols=tcols, texts=texts)
    system = getattr(cfg, _key(sensor, "time_system")).strip().lower()
    if tfmt:
        sec, frac, ok = _text_seconds(texts, tfmt, path, nums, issues)
        A, nums, sec, frac = A[ok], nums[ok], sec[ok], frac[ok]
        off = 0
    else:
        unit = TIME_UNITS[getattr(cfg, _key(sensor, "time_unit")).strip().lower()]
        sec, frac = _numeric_seconds(A[:, 0] * unit, system, cfg)
        off = 1
    if not len(A):
        raise DataFileError(f"no valid row ({len(issues)} skipped; first: "
                            f"{issues[0] if issues else '-'})", file=path)
    own = {"utc": "utc", "relative": "utc", "gpst": "gpst", "gps_sow": "gpst"}[system]
    shift = 0.0
    if own != out_time_system(cfg):
        shift = cfg.csv_gps_leap_seconds * (1.0 if own == "utc" else -1.0)
    if shift:
        t = frac + (shift - math.floor(shift))
        sec = sec + int(math.floor(shift)) + np.floor(t).astype(np.int64)
        frac = t - np.floor(t)
    values = {}
    for name, cols in idx.items():
        values[name] = A[:, off:off + len(cols)] * np.array(sign[name])
        off += len(cols)
    text = [lines[n - 1].strip() for n in nums]
    return CsvLog(path, sec, frac, values, nums, text, issues)
