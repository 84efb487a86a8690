"""Step 1 of preproc (guide C.1 step 8): merge each sensor's sequential files.

HUGIN writes ``<Sensor>Data<NNNN>.txt`` files of limited length (docs/raw-logs.md).  For each
sensor the files ``load_all_files = 1`` (all found) or ``file_start_no..file_stop_no`` are read
from ``data/`` (``use_default_sequentialfile_location = 1``) or from
``alternative_sequentialfile_location``, joined in file-number order, cleaned (bad lines skipped,
time stamps made strictly increasing, gaps reported: navlab.preproc.rawlogs) and later written as
``data/raw_<sensor>.txt``.  When no sequential file of a sensor exists but ``data/raw_<sensor>.txt``
does (an earlier preproc run), that file is used.

Positions: ``use_posm_from_surface_ship = 1`` reads the ship's ``data/raw_posm.txt`` (the renamed
``pos.txt``; always from data/), else the vehicle's ``DGPSHiPAPData`` files.  The vehicle's own
GPS (``GPSData``) is added in both cases (source 2).  All positions become one table in the
``raw_posm.txt`` layout ``t lat lon source qlty1 qlty2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError
from navlab.preproc.rawlogs import (RAW_FORMATS, Issue, RawTable, concat_tables, empty_table,
                                    find_gaps, find_sequential_files, order_rows, read_raw_file)
from navlab.core.workdir import data_dir, find_file_ci

__all__ = ["MergedLog", "sequential_folder", "load_log", "load_positions", "load_all_logs",
           "no_imu_error"]

SENSOR_KEYS = ("IMU", "depthm", "DVL", "cmps")


@dataclass
class MergedLog:
    """One sensor's rows after merging: ``table``, the files read, the issues (skipped/repaired
    lines, gaps), and ``origin`` = 'sequential', 'merged' (an earlier raw_<sensor>.txt) or
    'none'."""
    key: str
    table: RawTable
    files: list = field(default_factory=list)
    issues: list = field(default_factory=list)
    origin: str = "none"
    parts: dict = field(default_factory=dict)     # posm: the merged GPS / DGPSHiPAP logs

    def __len__(self) -> int:
        return len(self.table)


def sequential_folder(workdir, cfg) -> Path:
    """Folder of the sequential files: data/ or ``alternative_sequentialfile_location``."""
    if cfg.use_default_sequentialfile_location == 1:
        return data_dir(workdir)
    alt = Path(str(cfg.alternative_sequentialfile_location).replace("\\", "/"))
    if not alt.is_absolute():
        alt = Path(workdir) / alt
    if not alt.is_dir():
        raise cfg.error("alternative_sequentialfile_location",
                        f"folder {alt} does not exist (or set "
                        "use_default_sequentialfile_location = 1)")
    return alt


def _read_files(key: str, paths: list) -> tuple[RawTable, list]:
    fmt = RAW_FORMATS[key]
    tables, issues = [], []
    for p in paths:
        tb, iss = read_raw_file(p, fmt)
        tables.append(tb)
        issues += iss
    return concat_tables(fmt, tables), issues


def _clean(key: str, table: RawTable, issues: list, *, sort: bool = False):
    if sort and len(table):
        order = np.lexsort((table.frac, table.sec))
        table = table.take(order)
    table, iss = order_rows(table, repair_time=(key == "IMU"))
    return table, issues + iss + find_gaps(table)


def load_log(workdir, key: str, cfg) -> MergedLog:
    """Merge the sequential files of one sensor (``IMU``, ``depthm``, ``DVL``, ``cmps``,
    ``DGPSHiPAP``, ``GPS``); module docstring for the file selection and the fallback."""
    fmt = RAW_FORMATS[key]
    folder = sequential_folder(workdir, cfg)
    sel = (None, None) if cfg.load_all_files == 1 else (cfg.file_start_no, cfg.file_stop_no)
    found = find_sequential_files(folder, fmt.prefix, *sel)
    if found:
        table, issues = _read_files(key, [p for _, p in found])
        table, issues = _clean(key, table, issues)
        return MergedLog(key, table, [p for _, p in found], issues, "sequential")
    merged = find_file_ci(data_dir(workdir), fmt.merged)
    if merged is not None:
        table, issues = _read_files(key, [merged])
        table, issues = _clean(key, table, issues)
        return MergedLog(key, table, [merged], issues, "merged")
    return MergedLog(key, empty_table(fmt))


def _as_posm_rows(log: MergedLog, source: int) -> RawTable:
    """DGPSHiPAP or GPS rows in the raw_posm.txt layout (t lat lon source qlty1 qlty2)."""
    fmt = RAW_FORMATS["ship"]
    tb = log.table
    n = len(tb)
    v = tb.values
    q2 = v[:, 3] if source == 1 else np.zeros(n)
    vals = np.column_stack([v[:, 0], v[:, 1], np.full(n, float(source)), v[:, 2], q2])
    text = [f"{s.split(None, 1)[0]} {r[0]:.10f} {r[1]:.10f} {source:d} {r[3]:.4f} {r[4]:.4f}"
            for s, r in zip(tb.text, vals)]
    return RawTable(fmt, tb.sec, tb.frac, vals.reshape(n, 5), tb.src, tb.line, text, tb.files)


def load_positions(workdir, cfg) -> tuple[MergedLog, MergedLog | None]:
    """All position measurements as one MergedLog in the raw_posm.txt layout, and the ship's
    original raw_posm.txt (None unless it exists and the vehicle's files are used instead)."""
    ddir = data_dir(workdir)
    ship_path = find_file_ci(ddir, RAW_FORMATS["ship"].merged)
    gps = load_log(workdir, "GPS", cfg)
    sub = {"GPS": gps}
    parts, files, issues = [], [], list(gps.issues)
    ship_backup = None
    if cfg.use_posm_from_surface_ship == 1:
        if ship_path is not None:
            tb, iss = _read_files("ship", [ship_path])
            parts.append(tb)
            files.append(ship_path)
            issues += iss
        origin = "ship"
    else:
        hugin = load_log(workdir, "DGPSHiPAP", cfg)
        sub["DGPSHiPAP"] = hugin
        if len(hugin):
            parts.append(_as_posm_rows(hugin, 1))
            files += hugin.files
            issues += hugin.issues
        if ship_path is not None:
            tb, iss = _read_files("ship", [ship_path])
            ship_backup = MergedLog("ship", tb, [ship_path], iss, "ship")
        origin = "vehicle"
    if len(gps) and not (parts and np.any(parts[0].values[:, 2] == 2)):
        parts.append(_as_posm_rows(gps, 2))
        files += gps.files
    fmt = RAW_FORMATS["ship"]
    table = concat_tables(fmt, parts) if parts else empty_table(fmt)
    if len(table):
        bad = ~np.isin(table.values[:, 2], (1, 2, 3))
        for i in np.flatnonzero(bad):
            f, ln = table.where(i)
            issues.append(Issue(f, ln, "garbage", f"unknown position source "
                                f"{table.values[i, 2]:g} (1, 2 or 3); row dropped"))
        table = table.take(~bad)
    table, issues = _clean("posm", table, issues, sort=True)
    return (MergedLog("posm", table, files, issues, origin if len(table) else "none", sub),
            ship_backup)


def load_all_logs(workdir, cfg) -> tuple[dict, MergedLog | None]:
    """``({key: MergedLog} for IMU, depthm, DVL, cmps, posm; ship backup or None)``.

    Raises ConfigError when no IMU data is found (the Estimator needs it, guide D.2)."""
    logs = {k: load_log(workdir, k, cfg) for k in SENSOR_KEYS}
    logs["posm"], backup = load_positions(workdir, cfg)
    if len(logs["IMU"]) < 2:
        raise no_imu_error(workdir, cfg, logs["IMU"])
    return logs, backup


def no_imu_error(workdir, cfg, log: MergedLog) -> ConfigError:
    """The error for fewer than two good IMU rows: names the folder searched (as the error's
    file), the file pattern, the file-number selection and what was found."""
    folder = sequential_folder(workdir, cfg)
    pattern = f"{RAW_FORMATS['IMU'].prefix}NNNN.txt"
    sel = ("" if cfg.load_all_files == 1 else
           f" numbered {cfg.file_start_no:g}..{cfg.file_stop_no:g} (file_start_no, file_stop_no)")
    merged = data_dir(workdir) / RAW_FORMATS["IMU"].merged
    if log.files:
        found = (f"the {len(log.files)} file(s) read "
                 f"({', '.join(Path(p).name for p in log.files)}) hold {len(log)} good row(s)")
    else:
        found = (f"no file {pattern}{sel} (NNNN = file number, name in any case) in this folder "
                 f"and no {merged}")
    return ConfigError(f"no IMU data: {found}; the Estimator needs at least two good IMU rows",
                       file=folder)
