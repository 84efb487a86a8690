"""Readers for the raw sensor logs (docs/raw-logs.md): one text format per sensor.

Every raw log line is ``<UNIX time> <values...>``, the values in the sensor's own axes and units.
Lines starting with ``%`` or ``#`` (the logger's header) and blank lines are ignored.  The reader
never stops on a bad line: it returns the good rows and a list of :class:`Issue` records (file,
line, kind, text) for everything it skipped or repaired:

* ``columns``: a line with another number of values (a truncated last line, a merged line);
* ``truncated``: the last line of a file without a line break after it (cut off inside a number
  by an interrupted copy? ``-1.970700610`` of ``-1.970700610e-05`` has the right number of values):
  skipped;
* ``garbage``: a token that is not a number, or a non-finite value;
* ``duplicate``: the time stamp of an earlier row, adjacent or not (a record re-sent later): the
  first row with that time is kept, the later one dropped, whether its values are the same (a
  repeated line) or not (the issue says which and names the first row's file and line);
* ``backwards``: a time stamp out of order (not part of the longest increasing run of times);
* ``repaired``: an IMU time stamp replaced by the mean of its neighbours;
* ``empty``: a file without data rows;
* ``gap``: an interval between two rows longer than :data:`GAP_FACTOR` times the median interval.

Time is kept as whole seconds (int64) plus a fraction (float64), so that times after
``start_time`` keep full double precision although UNIX times are about 1.7e9 s.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

__all__ = ["RawFormat", "RAW_FORMATS", "Issue", "RawTable", "parse_raw_text", "read_raw_file",
           "find_sequential_files", "concat_tables", "first_of_time", "drop_repeated_times",
           "order_rows", "find_gaps",
           "format_raw_table", "GAP_FACTOR"]

GAP_FACTOR = 5.0   # an interval longer than this many median intervals is reported as a gap


@dataclass(frozen=True)
class RawFormat:
    """The layout of one raw log: file prefix (``<prefix><NNNN>.txt``; ``None`` for a single
    file), merged file name in data/, and the value columns after the time (names, units)."""
    key: str
    prefix: str | None
    merged: str
    columns: tuple[str, ...]
    units: tuple[str, ...]
    description: str

    @property
    def ncols(self) -> int:
        """Number of columns including the time."""
        return 1 + len(self.columns)


#: raw log key -> layout.  Also defined (same numbers) in navlab/simulator/rawlogs.py, the writer;
#: tests/test_rawlogs.py checks that the two agree.
RAW_FORMATS: dict[str, RawFormat] = {f.key: f for f in (
    RawFormat("IMU", "IMUInertialData", "raw_IMU.txt",
              ("dtheta_x", "dtheta_y", "dtheta_z", "dv_x", "dv_y", "dv_z"),
              ("rad",) * 3 + ("m/s",) * 3,
              "IMU increments over the interval ending at the time stamp, IMU axes"),
    RawFormat("DVL", "DVLData", "raw_DVL.txt", ("v_x", "v_y", "v_z", "valid"),
              ("m/s",) * 3 + ("-",),
              "velocity over ground in DVL axes; valid = 1 bottom lock, 0 no lock"),
    RawFormat("depthm", "DepthData", "raw_depthm.txt", ("depth",), ("m",),
              "depth of the pressure sensor, positive down"),
    RawFormat("cmps", "CompassData", "raw_cmps.txt", ("heading", "roll", "pitch"),
              ("deg", "deg", "deg"), "heading (0..360, from north), roll, pitch of the compass axes"),
    RawFormat("DGPSHiPAP", "DGPSHiPAPData", "raw_DGPSHiPAP.txt",
              ("lat", "lon", "DGPS_qlty", "HiPAP_qlty"), ("deg", "deg", "m", "m"),
              "DGPS-HiPAP position of the transponder received on the vehicle"),
    RawFormat("GPS", "GPSData", "raw_GPS.txt", ("lat", "lon", "GPS_qlty"), ("deg", "deg", "m"),
              "own GPS position (vehicle at the surface)"),
    RawFormat("ship", None, "raw_posm.txt", ("lat", "lon", "source", "qlty1", "qlty2"),
              ("deg", "deg", "-", "m", "m"),
              "positions logged on the surface ship (pos.txt): source 1 DGPS-HiPAP "
              "(qlty1 DGPS_qlty, qlty2 HiPAP_qlty), 3 ShipGPS (qlty1 ShipGPS_qlty)"),
)}


@dataclass(frozen=True)
class Issue:
    """One skipped or repaired line of a raw log (for the run log)."""
    file: str
    line: int | None
    kind: str
    text: str

    def __str__(self) -> str:
        loc = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{loc}: {self.kind}: {self.text}"


@dataclass
class RawTable:
    """Rows of one raw log (or several merged): time as ``sec`` (N,) int64 whole UNIX seconds plus
    ``frac`` (N,) [s] in [0, 1); ``values`` (N, k) in the sensor's units; ``src`` (N,) index into
    ``files`` and ``line`` (N,) 1-based line of each row; ``text`` (N,) the original lines."""
    fmt: RawFormat
    sec: np.ndarray
    frac: np.ndarray
    values: np.ndarray
    src: np.ndarray
    line: np.ndarray
    text: list
    files: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.sec.size)

    def t_after(self, start_sec: int) -> np.ndarray:
        """Times [s] after the whole UNIX second ``start_sec`` (exact to double precision)."""
        return (self.sec - int(start_sec)).astype(float) + self.frac

    def t_unix(self) -> np.ndarray:
        """Absolute UNIX times [s] (float64, ~0.2 us resolution)."""
        return self.sec.astype(float) + self.frac

    def take(self, idx) -> "RawTable":
        """The rows ``idx`` (index array or boolean mask), same files."""
        idx = np.asarray(idx)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        return RawTable(self.fmt, self.sec[idx], self.frac[idx], self.values[idx], self.src[idx],
                        self.line[idx], [self.text[i] for i in idx], self.files)

    def where(self, i: int) -> tuple[str, int]:
        """(file, line) of row i."""
        return self.files[int(self.src[i])], int(self.line[i])


def empty_table(fmt: RawFormat, files=None) -> RawTable:
    """A table without rows."""
    return RawTable(fmt, np.zeros(0, np.int64), np.zeros(0), np.zeros((0, len(fmt.columns))),
                    np.zeros(0, np.int64), np.zeros(0, np.int64), [], list(files or []))


_TIME_RE = re.compile(r"^[+]?(\d+)(?:\.(\d*))?$")


def _parse_time(tok: str) -> tuple[int, float]:
    """'1234567890.123456' -> (1234567890, 0.123456), exactly split; other float forms via float."""
    m = _TIME_RE.match(tok)
    if m:
        frac = m.group(2) or ""
        return int(m.group(1)), (float("0." + frac) if frac else 0.0)
    x = float(tok)                      # raises ValueError for garbage
    if not math.isfinite(x):
        raise ValueError("non-finite time")
    s = math.floor(x)
    return int(s), x - s


def parse_raw_text(text: str, fmt: RawFormat, file: str, src: int = 0, *,
                   whole_file: bool = False):
    """Parse one raw log's text.  Returns (RawTable, issues); bad lines are skipped and listed.
    ``whole_file``: ``text`` is a file's whole content, so a last line without a line break
    after it may be cut off (``truncated``, skipped)."""
    ncols = fmt.ncols
    sec, frac, vals, lines, texts = [], [], [], [], []
    issues: list[Issue] = []
    all_lines = text.splitlines()
    cut = len(all_lines) if whole_file and text and not text.endswith(("\n", "\r")) else 0
    for lineno, raw in enumerate(all_lines, 1):
        s = raw.strip()
        if not s or s[0] in "%#":
            continue
        if lineno == cut:
            issues.append(Issue(file, lineno, "truncated",
                                f"no line break after the last line, which may be cut off: {s[:60]!r}"))
            continue
        toks = s.split()
        if len(toks) != ncols:
            issues.append(Issue(file, lineno, "columns",
                                f"{len(toks)} values, expected {ncols}: {s[:60]!r}"))
            continue
        try:
            t_s, t_f = _parse_time(toks[0])
            row = [float(x) for x in toks[1:]]
        except ValueError:
            issues.append(Issue(file, lineno, "garbage", f"not a number: {s[:60]!r}"))
            continue
        if not all(map(math.isfinite, row)):
            issues.append(Issue(file, lineno, "garbage", f"NaN or infinite value: {s[:60]!r}"))
            continue
        sec.append(t_s)
        frac.append(t_f)
        vals.append(row)
        lines.append(lineno)
        texts.append(s)
    n = len(sec)
    table = RawTable(fmt, np.array(sec, np.int64), np.array(frac, float),
                     np.array(vals, float).reshape(n, len(fmt.columns)),
                     np.full(n, src, np.int64), np.array(lines, np.int64), texts, [file])
    if n == 0:
        issues.append(Issue(file, None, "empty", "no data rows"))
    return table, issues


def read_raw_file(path, fmt: RawFormat, src: int = 0):
    """Read one raw log file (undecodable bytes are replaced, then skipped as garbage)."""
    path = Path(path)
    text = path.read_bytes().decode("utf-8", errors="replace")
    return parse_raw_text(text, fmt, str(path), src, whole_file=True)


def find_sequential_files(folder, prefix: str, first: int | None = None,
                          last: int | None = None) -> list[tuple[int, Path]]:
    """``[(number, path)]`` of ``<prefix><NNNN>.txt`` in ``folder`` (any case), sorted by number,
    restricted to ``first <= number <= last`` when given."""
    folder = Path(folder)
    pat = re.compile(r"^" + re.escape(prefix) + r"(\d+)\.txt$", re.IGNORECASE)
    out = []
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return []
    for name in names:
        m = pat.match(name)
        if m and (folder / name).is_file():
            no = int(m.group(1))
            if (first is None or no >= first) and (last is None or no <= last):
                out.append((no, folder / name))
    return sorted(out)


def concat_tables(fmt: RawFormat, tables: list) -> RawTable:
    """One table from several (in order), with ``src`` re-indexed into the joined file list."""
    files, parts = [], []
    for tb in tables:
        off = len(files)
        files += tb.files
        parts.append((tb, off))
    if not parts:
        return empty_table(fmt)
    return RawTable(fmt, np.concatenate([t.sec for t, _ in parts]),
                    np.concatenate([t.frac for t, _ in parts]),
                    np.concatenate([t.values for t, _ in parts]).reshape(-1, len(fmt.columns)),
                    np.concatenate([t.src + off for t, off in parts]),
                    np.concatenate([t.line for t, _ in parts]),
                    [s for t, _ in parts for s in t.text], files)


@numba.njit(cache=True)
def _lis_mask(t):
    """Mask of one longest strictly increasing subsequence of t (patience sorting, O(n log n));
    among equally long ones the earliest elements are preferred."""
    n = t.size
    tails = np.empty(n, np.int64)     # index of the smallest tail of an increasing run of length k+1
    prev = np.full(n, -1, np.int64)
    length = 0
    for i in range(n):
        lo, hi = 0, length
        while lo < hi:
            mid = (lo + hi) // 2
            if t[tails[mid]] < t[i]:
                lo = mid + 1
            else:
                hi = mid
        if lo > 0:
            prev[i] = tails[lo - 1]
        if lo == length:
            tails[lo] = i
            length += 1
        elif t[i] < t[tails[lo]]:
            tails[lo] = i
    keep = np.zeros(n, np.bool_)
    if length == 0:
        return keep
    k = tails[length - 1]
    while k >= 0:
        keep[k] = True
        k = prev[k]
    return keep


def first_of_time(table: RawTable) -> np.ndarray:
    """(N,) int64: for each row the index of the first (earlier) row with exactly the same time
    stamp (whole seconds and fraction), -1 for a row whose time stamp is new."""
    n = len(table)
    out = np.full(n, -1, np.int64)
    if n < 2:
        return out
    order = np.lexsort((np.arange(n), table.frac, table.sec))   # by time, then by row
    s, f = table.sec[order], table.frac[order]
    same = np.concatenate([[False], (s[1:] == s[:-1]) & (f[1:] == f[:-1])])
    start = np.maximum.accumulate(np.where(same, 0, np.arange(n)))
    out[order[same]] = order[start[same]]
    return out


def drop_repeated_times(table: RawTable):
    """Drop every row whose time stamp an earlier row already has (adjacent or not: a record
    re-sent later), keeping the first.  Same values: ``duplicate`` "repeated line"; other values:
    ``duplicate`` naming the first row (its values are kept).  Returns (table, issues)."""
    first = first_of_time(table)
    rep = np.flatnonzero(first >= 0)
    if rep.size == 0:
        return table, []
    issues = []
    for i in rep:
        j = int(first[i])
        f, ln = table.where(i)
        f0, l0 = table.where(j)
        where = f"{Path(f0).name}:{l0}"
        if np.array_equal(table.values[i], table.values[j]):
            text = f"repeated line (same time and values as {where}) dropped"
        else:
            text = (f"time stamp {table.sec[i] + table.frac[i]:.6f} already at {where} with other "
                    "values; the first row is kept, this one dropped")
        issues.append(Issue(f, ln, "duplicate", text))
    return table.take(first < 0), issues


def order_rows(table: RawTable, *, repair_time: bool = False):
    """Make the time stamps strictly increasing with as few changes as possible.

    First every repeat of an earlier time stamp is dropped (:func:`drop_repeated_times`:
    ``duplicate``, the first row kept).  Then the rows kept are one longest strictly increasing
    subsequence of the times; the others are ``backwards`` and dropped, or, with ``repair_time``
    (the IMU, whose increments must not be lost), given the mean time of the kept neighbours when
    that falls strictly between them (``repaired``).  Returns (table, issues).
    """
    table, issues = drop_repeated_times(table)
    n = len(table)
    if n == 0:
        return table, issues
    t = table.t_after(int(table.sec[0]))
    keep = _lis_mask(t)
    if keep.all():
        return table, issues
    kept_idx = np.flatnonzero(keep)
    new_t = t.copy()
    take = keep.copy()
    for i in np.flatnonzero(~keep):
        f, ln = table.where(i)
        j = np.searchsorted(kept_idx, i)          # kept neighbours kept_idx[j-1] < i < kept_idx[j]
        a = kept_idx[j - 1] if j > 0 else -1
        b = kept_idx[j] if j < kept_idx.size else -1
        kind = "backwards"                        # times are unique here (repeats dropped)
        if repair_time and a >= 0 and b >= 0 and (i - a) == 1 and (b - i) == 1:
            tm = 0.5 * (t[a] + t[b])
            if t[a] < tm < t[b]:
                new_t[i] = tm
                take[i] = True
                issues.append(Issue(f, ln, "repaired", f"{kind} time stamp "
                                    f"{table.sec[i] + table.frac[i]:.6f} replaced by the mean "
                                    "of its neighbours"))
                continue
        issues.append(Issue(f, ln, kind, f"time stamp {table.sec[i] + table.frac[i]:.6f} "
                            "out of order; row dropped"))
    out = table.take(take)
    if repair_time:
        tt = new_t[take]
        base = int(table.sec[0])
        sec = np.floor(tt).astype(np.int64)
        out.sec = sec + base
        out.frac = tt - sec
        for k, i in enumerate(np.flatnonzero(take)):
            if new_t[i] != t[i]:
                toks = out.text[k].split(None, 1)
                out.text[k] = f"{base + tt[k]:.6f} " + toks[1]
    return out, issues


def find_gaps(table: RawTable, factor: float = GAP_FACTOR) -> list[Issue]:
    """``gap`` issues for intervals longer than ``factor`` times the median interval."""
    if len(table) < 3:
        return []
    dt = np.diff(table.t_after(int(table.sec[0])))
    med = float(np.median(dt))
    out = []
    for i in np.flatnonzero(dt > factor * med):
        f0, l0 = table.where(i)
        f1, l1 = table.where(i + 1)
        where = f"after {Path(f0).name}:{l0}" + ("" if f1 == f0 else f" before {Path(f1).name}:{l1}")
        out.append(Issue(f1, l1, "gap", f"{dt[i]:.3f} s without data {where} (median interval "
                         f"{med:.3g} s)"))
    return out


def format_raw_table(table: RawTable) -> str:
    """The merged log as text: a header comment naming the columns, then the rows' lines."""
    fmt = table.fmt
    head = "% t[s UNIX] " + " ".join(f"{c}[{u}]" for c, u in zip(fmt.columns, fmt.units))
    return "\n".join([head] + list(table.text)) + "\n"
