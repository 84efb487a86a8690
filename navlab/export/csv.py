"""One CSV file per solution (``navigation_<kind>.csv``) for pandas and spreadsheets.

A header line of column names (:data:`CSV_COLUMNS`), then one line per epoch, comma separated, numbers
with 17 significant digits (read back to the same double):

``time_utc`` ISO-8601 UTC with microseconds and ``Z``; ``t_unix`` s since 1970-01-01 UTC (no leap
seconds); ``lat_deg``, ``long_deg`` geodetic WGS-84 [deg]; ``depth_m`` positive down from the
ellipsoid; ``roll_deg``, ``pitch_deg``; ``heading_deg`` yaw relative north in [0, 360);
``v_EB_B_x/y/z_mps`` velocity relative Earth in the body frame (x forward, y starboard, z down);
``std_north_m``, ``std_east_m``, ``std_down_m``, ``std_roll_deg``, ``std_pitch_deg``,
``std_heading_deg`` from the smoother's (or filter's) covariance -- left out when the results have no
std devs (``naveq_only``).
"""

from __future__ import annotations

import csv as _csv
from pathlib import Path

import numpy as np

from navlab.core.datafiles import format_matrix, write_many
from navlab.core.errors import DataFileError
from navlab.export.gpstime import iso_utc
from navlab.export.solution import Solution

BASE_COLUMNS = ("time_utc", "t_unix", "lat_deg", "long_deg", "depth_m", "roll_deg", "pitch_deg",
                "heading_deg", "v_EB_B_x_mps", "v_EB_B_y_mps", "v_EB_B_z_mps")
STD_COLUMNS = ("std_north_m", "std_east_m", "std_down_m", "std_roll_deg", "std_pitch_deg",
               "std_heading_deg")
CSV_COLUMNS = BASE_COLUMNS + STD_COLUMNS


def csv_table(sol: Solution) -> tuple[tuple[str, ...], np.ndarray]:
    """(column names after ``time_utc``, (N, k) numeric table) of ``sol``."""
    d = np.degrees
    cols = [sol.t_unix, d(sol.lat), d(sol.long), sol.z, d(sol.roll), d(sol.pitch),
            np.mod(d(sol.yaw), 360.0), sol.v_EB_B[:, 0], sol.v_EB_B[:, 1], sol.v_EB_B[:, 2]]
    names = BASE_COLUMNS[1:]
    if "position" in sol.std and "attitude" in sol.std:
        cols += [sol.std["position"][:, i] for i in range(3)]
        cols += [d(sol.std["attitude"][:, i]) for i in range(3)]
        names += STD_COLUMNS
    table = np.column_stack(cols)
    table[:, 6] = np.where(table[:, 6] >= 360.0, 0.0, table[:, 6])   # mod may round up to 360
    return names, table


def csv_text(sol: Solution) -> bytes:
    """The whole CSV file of ``sol`` as bytes (header + rows)."""
    names, table = csv_table(sol)
    body = format_matrix(table).replace(b" ", b",").split(b"\n")[:-1]
    iso = [s.encode("ascii") for s in iso_utc(sol.t_unix).tolist()]
    lines = [b",".join((b"time_utc",) + tuple(n.encode("ascii") for n in names))]
    lines += [a + b"," + b for a, b in zip(iso, body)]
    return b"\n".join(lines) + b"\n"


def write_csv(workdir: str | Path, sol: Solution, kind: str) -> list[Path]:
    """Write ``navigation_<kind>.csv`` into ``workdir`` atomically; returns [path]."""
    return write_many([(Path(workdir) / f"navigation_{kind}.csv", csv_text(sol))])


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Column name -> array of a navlab CSV export (``time_utc`` as strings, the rest float)."""
    path = Path(path)
    with open(path, newline="", encoding="ascii") as fh:
        rows = list(_csv.reader(fh))
    if not rows or rows[0][:1] != ["time_utc"]:
        raise DataFileError("not a navlab CSV export (first header field is not time_utc)",
                            file=path, line=1)
    head, data = rows[0], rows[1:]
    bad = next((i for i, r in enumerate(data) if len(r) != len(head)), None)
    if bad is not None:
        raise DataFileError(f"{len(data[bad])} fields, the header has {len(head)}", file=path,
                            line=bad + 2)
    out = {"time_utc": np.array([r[0] for r in data])}
    num = np.array([r[1:] for r in data], dtype=float).reshape(len(data), len(head) - 1)
    for i, name in enumerate(head[1:]):
        out[name] = num[:, i]
    return out
