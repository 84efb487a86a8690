"""The guide's standard export format (Appendix D.1): position, attitude and velocity text files.

``position_<kind>.txt``: time since 1970-01-01 [s], geodetic latitude [rad], longitude [rad], depth [m,
positive down]; ``attitude_<kind>.txt``: time, roll, pitch, yaw relative north [rad];
``velocity_<kind>.txt``: time, v_EB_B x, y, z [m/s] (Tables D.1-D.3). ``<kind>`` is ``smooth`` or
``realtime``. One row per epoch of the source (the Kalman filter rate); every number with 17
significant digits (``navlab.core.datafiles.format_matrix``), so a read back returns the same doubles.
The time column is ``start_time + t`` as the working directory counts it (UNIX time, or GPST
calendar seconds when data/start_time.txt holds GPST).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core.datafiles import EXPORT_FILES, read_timed, write_many
from navlab.export.solution import Solution
from navlab.core.workdir import find_file_ci

KINDS = ("smooth", "realtime")


def d1_tables(sol: Solution) -> dict[str, np.ndarray]:
    """The three D.1 tables (N, 4) of ``sol``, keyed 'position', 'attitude', 'velocity'."""
    t = sol.t_abs
    return {"position": np.column_stack([t, sol.lat, sol.long, sol.z]),
            "attitude": np.column_stack([t, sol.roll, sol.pitch, sol.yaw]),
            "velocity": np.column_stack([t, sol.v_EB_B])}


def write_d1(workdir: str | Path, sol: Solution, kind: str) -> list[Path]:
    """Write the three D.1 files for ``kind`` ('smooth' or 'realtime') into ``workdir`` (atomically
    as a group).  Returns the paths written."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    wd = Path(workdir)
    return write_many([(wd / f"{name}_{kind}.txt", table) for name, table in d1_tables(sol).items()])


def read_d1(workdir: str | Path, kind: str) -> dict[str, np.ndarray]:
    """Read back whichever D.1 files of ``kind`` exist: name -> (N, 4) table (DataFileError on a bad
    file).  Missing files are left out."""
    out = {}
    for name in ("position", "attitude", "velocity"):
        path = find_file_ci(workdir, f"{name}_{kind}.txt")
        if path is not None:
            out[name] = read_timed(path, len(EXPORT_FILES[f"{name}_{kind}.txt"].columns))
    return out
