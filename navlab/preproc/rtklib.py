"""Reader of RTKLIB solution files (``.pos``, rnx2rtkp / rtknavi / u-blox RTK output).

Format (RTKLIB manual, "solution file"): ``%`` header lines, the last of which names the columns;
then one epoch per line, blank-separated:

* time, either ``yyyy/mm/dd hh:mm:ss.sss`` (two tokens) or ``week tow`` (two numbers), in the
  time system named in the column header (``GPST`` here; ``UTC`` / ``JST`` are refused because the
  rest of the run counts GPST);
* ``latitude(deg) longitude(deg) height(m)`` (WGS-84, ellipsoidal height) -- the ECEF (``x-ecef``)
  and ENU layouts are refused with a clear message;
* ``Q`` (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP), ``ns``, the position stds
  ``sdn sde sdu sdne sdeu sdun`` [m] (the off-diagonal ones are RTKLIB's signed square roots of the
  covariances), ``age(s) ratio`` and optionally velocity ``vn ve vu`` [m/s, north-east-UP] with
  ``sdvn ... sdvun``.

Times are returned as GPST "calendar seconds": the UNIX-style count of seconds of the GPST calendar
date and time (``calendar.timegm``), with no leap seconds, as whole seconds ``sec`` plus a fraction
``frac`` so that times after a start second keep full double precision (``t_after``).

Robustness: a truncated line, a line with the wrong number of tokens or one with a token that is
not a finite number is skipped and recorded as an :class:`Issue` naming file and line; epochs not
strictly later than the previous kept epoch are dropped (``backwards``/``duplicate``).  A file with
no usable epoch raises :class:`navlab.core.errors.DataFileError`.  A gzip-compressed file
(``.pos.gz``) is read as it is (navlab.preproc.gzipped).
"""

from __future__ import annotations

import calendar
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError
from navlab.preproc.gzipped import read_bytes

__all__ = ["Issue", "RtkSolution", "read_pos", "gpst_calendar_seconds", "GPS_EPOCH_UNIX",
           "Q_NAMES"]

#: UNIX-style calendar seconds of the GPS epoch 1980-01-06 00:00:00.
GPS_EPOCH_UNIX = 315964800
Q_NAMES = {1: "fix", 2: "float", 3: "SBAS", 4: "DGPS", 5: "single", 6: "PPP"}

_STD_NAMES = ("sdn", "sde", "sdu", "sdne", "sdeu", "sdun")
_VEL_NAMES = ("vn", "ve", "vu")
_VEL_STD_NAMES = ("sdvn", "sdve", "sdvu")
_DATE_RE = re.compile(r"^(\d{4})/(\d{1,2})/(\d{1,2})$")
_TIME_RE = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2}(?:\.\d*)?)$")


@dataclass(frozen=True)
class Issue:
    """One skipped or dropped line: kind (columns, garbage, backwards, duplicate), file, line."""
    kind: str
    file: str
    line: int
    text: str = ""

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.kind}" + (f" ({self.text})" if self.text else "")


@dataclass
class RtkSolution:
    """Epochs of an RTKLIB solution, time along axis 0 (K epochs).

    sec (K,) int64 and frac (K,) float [s]: GPST calendar seconds (module docstring);
    lat_deg, lon_deg (K,) [deg], height (K,) [m, ellipsoidal, up]; Q (K,) int; ns (K,) int;
    sd (K, 6) [m]: sdn sde sdu sdne sdeu sdun (NaN where the file has no such column);
    v_NEU (K, 3) [m/s] north, east, up velocity and sd_v (K, 3) [m/s] its stds sdvn sdve sdvu
    (NaN when absent); issues: skipped lines.
    """
    path: Path
    sec: np.ndarray
    frac: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    height: np.ndarray
    Q: np.ndarray
    ns: np.ndarray
    sd: np.ndarray
    v_NEU: np.ndarray
    sd_v: np.ndarray
    time_system: str = "GPST"
    issues: list = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.sec.size)

    def t_after(self, start: int) -> np.ndarray:
        """Seconds after the whole GPST calendar second ``start`` (K,) [s]."""
        return (self.sec - int(start)).astype(float) + self.frac

    def t(self) -> np.ndarray:
        """GPST calendar seconds as float (K,) [s] (resolution ~0.2 us at today's dates)."""
        return self.sec.astype(float) + self.frac

    def select(self, mask) -> "RtkSolution":
        """A copy with the epochs where ``mask`` (K,) bool is true."""
        m = np.asarray(mask, bool)
        return RtkSolution(self.path, self.sec[m], self.frac[m], self.lat_deg[m],
                           self.lon_deg[m], self.height[m], self.Q[m], self.ns[m], self.sd[m],
                           self.v_NEU[m], self.sd_v[m], self.time_system, list(self.issues))


def gpst_calendar_seconds(date: str, time: str) -> tuple[int, float]:
    """(whole seconds, fraction) of ``yyyy/mm/dd`` ``hh:mm:ss.sss`` as UNIX-style calendar seconds
    (no leap seconds).  Raises ValueError for text that is not a valid date/time."""
    md, mt = _DATE_RE.match(date), _TIME_RE.match(time)
    if md is None or mt is None:
        raise ValueError(f"not a date and time: {date!r} {time!r}")
    y, mo, d = (int(x) for x in md.groups())
    h, mi = int(mt.group(1)), int(mt.group(2))
    s = float(mt.group(3))
    if not (1 <= mo <= 12 and 1 <= d <= 31 and h < 24 and mi < 60 and s < 61):
        raise ValueError(f"date or time out of range: {date} {time}")
    whole = math.floor(s)
    sec = calendar.timegm((y, mo, d, h, mi, 0, 0, 0, 0)) + whole
    return int(sec), s - whole


def _columns(header: str, path, line: int) -> tuple[str, list[str]]:
    """(time system, data column names after the time) from the column header line."""
    toks = header.lstrip("%").split()
    if not toks:
        raise DataFileError("empty column header", file=path, line=line)
    system = toks[0].upper()
    if system not in ("GPST", "UTC", "JST", "GST", "BDT"):
        raise DataFileError(f"column header does not start with a time system: {header.strip()!r}",
                            file=path, line=line)
    names = [re.sub(r"\(.*\)$", "", t).lower() for t in toks[1:]]
    return system, names


def read_pos(path) -> RtkSolution:
    """Read an RTKLIB ``.pos`` solution file with geodetic positions (module docstring).

    Returns :class:`RtkSolution`; time system must be GPST (DataFileError otherwise, naming the
    header line).  Bad lines are skipped and listed in ``.issues`` (file:line)."""
    path = Path(path)
    text = read_bytes(path).decode("utf-8", errors="replace")      # plain or gzip
    system, names, header_line = None, None, 0
    rows, issues = [], []
    ncols = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip().lstrip("\ufeff")
        if not line:
            continue
        if line.startswith("%"):
            if "latitude" in line or "x-ecef" in line or "e-baseline" in line:
                if "x-ecef" in line or "e-baseline" in line:
                    raise DataFileError("only latitude/longitude/height solutions are supported "
                                        "(set RTKLIB's output to 'lat/lon/height')", file=path,
                                        line=lineno)
                system, names = _columns(line, path, lineno)
                header_line = lineno
            continue
        if names is None:
            raise DataFileError("data before the RTKLIB column header ('%  GPST latitude(deg) "
                                "...')", file=path, line=lineno)
        toks = line.split()
        if ncols is None:
            ncols = 2 + len(names)
        if len(toks) != ncols:
            issues.append(Issue("columns", path.name, lineno,
                                f"{len(toks)} values, expected {ncols}"))
            continue
        try:
            if "/" in toks[0]:
                sec, frac = gpst_calendar_seconds(toks[0], toks[1])
            else:
                week, tow = int(toks[0]), float(toks[1])
                whole = math.floor(tow)
                sec, frac = GPS_EPOCH_UNIX + 604800 * week + int(whole), tow - whole
            vals = [float(x) for x in toks[2:]]
            if not all(math.isfinite(v) for v in vals) or not math.isfinite(frac):
                raise ValueError("not finite")
        except ValueError as exc:
            issues.append(Issue("garbage", path.name, lineno, str(exc)[:60]))
            continue
        rows.append((sec, frac, vals, lineno))
    if system is None:
        raise DataFileError("no RTKLIB column header line ('%  GPST latitude(deg) ...')",
                            file=path)
    if system != "GPST":
        raise DataFileError(f"time system {system}: only GPST solutions are supported",
                            file=path, line=header_line)
    if not rows:
        raise DataFileError("no valid solution epoch", file=path)
    keep, last = [], None
    for sec, frac, vals, lineno in rows:
        t = (sec, frac)
        if last is not None and t <= last:
            issues.append(Issue("duplicate" if t == last else "backwards", path.name, lineno))
            continue
        keep.append((sec, frac, vals))
        last = t
    col = {n: i for i, n in enumerate(names)}
    for need in ("latitude", "longitude", "height", "q"):
        if need not in col:
            raise DataFileError(f"column '{need}' missing in the header", file=path,
                                line=header_line)
    V = np.array([k[2] for k in keep], float)

    def get(name):
        return V[:, col[name]] if name in col else np.full(len(V), np.nan)

    return RtkSolution(path=path, sec=np.array([k[0] for k in keep], np.int64),
                       frac=np.array([k[1] for k in keep], float),
                       lat_deg=get("latitude"), lon_deg=get("longitude"), height=get("height"),
                       Q=get("q").astype(int),
                       ns=np.nan_to_num(get("ns")).astype(int),
                       sd=np.column_stack([get(n) for n in _STD_NAMES]),
                       v_NEU=np.column_stack([get(n) for n in _VEL_NAMES]),
                       sd_v=np.column_stack([get(n) for n in _VEL_STD_NAMES]),
                       time_system=system, issues=issues)
