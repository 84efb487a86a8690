"""Readers of IMU rate logs in CSV form (a consumer MEMS IMU logged next to an RTKLIB receiver).

Two layouts, both one sample per line, comma separated:

* **SI CSV with a header line** (``read_imu_si_csv``): the header names the columns; required are a
  time column (``t_gpst_unix_s``: GPST calendar seconds, i.e. UNIX-style seconds of the GPST
  calendar without leap seconds), ``acc_x_mps2 acc_y_mps2 acc_z_mps2`` [m/s^2] and
  ``gyro_x_radps gyro_y_radps gyro_z_radps`` [rad/s]; other columns are ignored.
* **raw CSV + RTKLIB time-tag file** (``read_imu_raw_csv``): 7 fields, no header:
  ``ax ay az`` [g], ``gx gy gz`` [deg/s], IMU millisecond tick.  The ``.tag`` file (binary,
  little-endian): a 60-byte ASCII header, ``u32 tick_f, u32 time, f64 sec`` (the log start in
  GPST calendar seconds = time + sec), then records ``(u32 tick_ms, u32 file_pos)`` with ticks
  counted from the log start.  Sample times: the first sample is at the log start and the IMU
  ticks are stretched linearly so that the last sample lands at the last tag tick
  (the IMU's crystal and the receiver's clock differ by a few hundred ppm).  g = 9.80665 m/s^2.

Values are in the **sensor's own axes** S (here z up: about +1 g when level); the mounting into the
body frame is applied by navlab.preproc.importer.  Robustness (as docs/raw-logs.md): truncated
lines, wrong field counts and non-finite or non-numeric tokens are skipped; time stamps that are
not strictly increasing are dropped; every case is an :class:`navlab.preproc.rtklib.Issue`
naming file:line.  Gzip-compressed files (``imu.csv.gz``, ``imu.csv.tag.gz``) are read as they
are (navlab.preproc.gzipped).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError
from navlab.preproc.gzipped import companion_candidates, companion_file, read_bytes
from navlab.preproc.rtklib import Issue

__all__ = ["ImuRates", "read_imu_si_csv", "read_imu_raw_csv", "read_tag", "G0"]

G0 = 9.80665
_DEG = math.pi / 180.0
_SI_COLS = ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_radps", "gyro_y_radps",
            "gyro_z_radps")
_TIME_COLS = ("t_gpst_unix_s", "t_gpst", "time_gpst")


@dataclass
class ImuRates:
    """IMU rate samples in sensor axes S, time along axis 0 (K samples).

    sec (K,) int64 + frac (K,) [s]: GPST calendar seconds of each sample; f_S (K, 3) [m/s^2]
    specific force; omg_S (K, 3) [rad/s] angular rate; issues: skipped/dropped lines."""
    path: Path
    sec: np.ndarray
    frac: np.ndarray
    f_S: np.ndarray
    omg_S: np.ndarray
    issues: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.sec.size)

    def t_after(self, start: int) -> np.ndarray:
        """Seconds after the whole GPST second ``start`` (K,) [s]."""
        return (self.sec - int(start)).astype(float) + self.frac


def _split_time(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sec = np.floor(t).astype(np.int64)
    return sec, t - sec


def _parse_rows(path: Path, lines, ncols: int, first_line: int, issues: list, *,
                delimiter: str | None = ",", usecols=None, textcols=(), texts=None):
    """Rows of ``ncols`` fields split at ``delimiter`` (None: runs of blanks), skipping bad lines
    (Issue per line).  The fields ``usecols`` (default all) must be finite floats; other fields
    may hold anything; double quotes around fields are removed.  Returns (M, len(usecols)) floats
    and the line numbers (M,); when ``texts`` is a list, the fields ``textcols`` of every kept row
    are appended to it (a tuple of stripped strings per row)."""
    cols = range(ncols) if usecols is None else list(usecols)
    rows, nums, kept_texts = [], [], []
    n0 = len(issues)
    for lineno, raw in enumerate(lines, start=first_line):
        s = raw.strip()
        if not s or s[0] in "%#":
            continue
        toks = s.split(delimiter)
        if len(toks) != ncols:
            issues.append(Issue("columns", path.name, lineno, f"{len(toks)} fields, "
                                f"expected {ncols}"))
            continue
        if '"' in s:
            toks = [t.strip().strip('"') for t in toks]
        try:
            v = [float(toks[i]) for i in cols]
        except ValueError:
            issues.append(Issue("garbage", path.name, lineno, s[:40]))
            continue
        rows.append(v)
        nums.append(lineno)
        if texts is not None:
            kept_texts.append(tuple(toks[i].strip() for i in textcols))
    A = np.array(rows, float).reshape(-1, len(cols))
    nums = np.array(nums, int)
    finite = np.isfinite(A).all(axis=1)          # NaN/inf tokens: checked once, vectorised
    if not finite.all():
        issues.extend(Issue("garbage", path.name, int(n), "NaN/inf") for n in nums[~finite])
        issues[n0:] = sorted(issues[n0:], key=lambda i: i.line)
        A, nums = A[finite], nums[finite]
        kept_texts = [tx for tx, ok in zip(kept_texts, finite) if ok] if texts is not None \
            else kept_texts
    if texts is not None:
        texts.extend(kept_texts)
    return A, nums


def _increasing(path: Path, t, lines, issues: list) -> np.ndarray:
    """Mask of a strictly increasing run (each time later than the last kept); drops listed."""
    keep = np.ones(t.size, bool)
    last = -np.inf
    for i in range(t.size):
        if t[i] <= last:
            keep[i] = False
            issues.append(Issue("duplicate" if t[i] == last else "backwards", path.name,
                                int(lines[i])))
        else:
            last = t[i]
    return keep


def _read_text(path: Path) -> list[str]:
    return read_bytes(path).decode("utf-8", errors="replace").lstrip("\ufeff").splitlines()


def read_imu_si_csv(path) -> ImuRates:
    """Read the SI CSV with a header line (module docstring) -> :class:`ImuRates` (S axes)."""
    path = Path(path)
    lines = _read_text(path)
    hdr_i = next((i for i, s in enumerate(lines) if s.strip()), None)
    if hdr_i is None:
        raise DataFileError("empty file", file=path)
    names = [h.strip().lower() for h in lines[hdr_i].split(",")]
    tcol = next((names.index(c) for c in _TIME_COLS if c in names), None)
    missing = [c for c in _SI_COLS if c not in names]
    if tcol is None or missing:
        raise DataFileError("header must name a time column (t_gpst_unix_s) and "
                            + ", ".join(_SI_COLS) + (f"; missing: {', '.join(missing)}"
                                                     if missing else ""),
                            file=path, line=hdr_i + 1)
    issues: list = []
    A, nums = _parse_rows(path, lines[hdr_i + 1:], len(names), hdr_i + 2, issues)
    if not len(A):
        raise DataFileError("no valid IMU sample", file=path)
    t = A[:, tcol]
    keep = _increasing(path, t, nums, issues)
    A, t = A[keep], t[keep]
    sec, frac = _split_time(t)
    idx = [names.index(c) for c in _SI_COLS]
    return ImuRates(path, sec, frac, A[:, idx[:3]], A[:, idx[3:]], issues)


def read_tag(path) -> tuple[float, np.ndarray]:
    """RTKLIB time-tag file: (log start [GPST calendar s], records (M, 2) uint32 tick_ms,
    file_pos).  DataFileError for a file that is too short or has no RTKLIB header."""
    path = Path(path)
    b = read_bytes(path)
    if len(b) < 76 or not b[:7] == b"TIMETAG":
        raise DataFileError("not an RTKLIB time-tag file (60-byte 'TIMETAG' header)", file=path)
    _tick_f, time_s, sec = struct.unpack("<IId", b[60:76])
    n = (len(b) - 76) // 8
    rec = np.frombuffer(b[76:76 + 8 * n], dtype="<u4").reshape(n, 2)
    return float(time_s) + float(sec), rec


def read_imu_raw_csv(path, tag_path=None) -> ImuRates:
    """Read the raw g / deg/s CSV and its ``.tag`` file (default: ``path + '.tag'``, with or
    without ``.gz``: navlab.preproc.gzipped.companion_file) -> :class:`ImuRates` in S axes, SI
    units, GPST calendar seconds (module docstring)."""
    path = Path(path)
    if tag_path is None:
        tag_path = companion_file(path, ".tag")
        if tag_path is None:
            tried = ", ".join(p.name for p in companion_candidates(path, ".tag"))
            raise DataFileError(f"no RTKLIB time-tag file next to the raw IMU log (tried {tried}; "
                                "or name it with --tag)", file=path)
    tag_path = Path(tag_path)
    t0, rec = read_tag(tag_path)
    if len(rec) == 0:
        raise DataFileError("time-tag file has no records", file=tag_path)
    issues: list = []
    A, nums = _parse_rows(path, _read_text(path), 7, 1, issues)
    if len(A) < 2:
        raise DataFileError("fewer than 2 valid IMU samples", file=path)
    tick = A[:, 6]
    keep = _increasing(path, tick, nums, issues)
    A, tick = A[keep], tick[keep]
    span_tick = (tick[-1] - tick[0]) / 1000.0
    span_tag = float(rec[-1, 0]) / 1000.0
    scale = span_tag / span_tick if span_tick > 0 and span_tag > 0 else 1.0
    dt = (tick - tick[0]) / 1000.0 * scale
    whole0 = math.floor(t0)
    rel = (t0 - whole0) + dt
    sec = whole0 + np.floor(rel).astype(np.int64)
    frac = rel - np.floor(rel)
    return ImuRates(path, sec, frac, A[:, :3] * G0, A[:, 3:6] * _DEG, issues)
