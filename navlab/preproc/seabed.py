"""Bottom lock from a seabed depth file (preproc.ini ``DVL_seabed_depth_file``, docs/marine.md).

The file (navlab.core.datafiles.read_seabed_depth) gives the seabed depth [m, positive down]
against time [s] in the logs' time system (the times preproc_log.txt reports: UNIX seconds, or
GPST calendar seconds for a CSV import in GPST), e.g. an echo sounder's log or a bathymetry map
looked up along an earlier track.  At each DVL row both the seabed depth and the vehicle's depth
(the depth sensor's rows of the same import, ``z`` positive down, before the lever-arm
compensation) are interpolated linearly; the altitude ``seabed - z`` above the DVL's range
``csv_DVL_max_altitude_m`` means no bottom lock.  The result is a mask over the DVL rows, used
by navlab.preproc.run together with the rows' own flag (per DVL: a further DVL has its own
range ``csv_<name>_max_altitude_m`` over the one seabed) (raw_DVL ``valid``, or a CSV import's
status and altitude columns): a row has bottom lock only if every source says so.  The raw
tables (and the merged ``raw_DVL.txt``) are not changed.

No extrapolation: a DVL row outside the seabed file's span or the depth rows' span keeps its
own flag, and those rows are counted in the log.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.datafiles import read_seabed_depth
from navlab.core.errors import DataFileError

__all__ = ["KEY", "SeabedLock", "seabed_unlock"]

KEY = "DVL_seabed_depth_file"


@dataclass
class SeabedLock:
    """What the seabed depth file says per DVL row: ``high`` (K,) bool, altitude above the
    range; ``outside`` (K,) bool, no altitude (outside the file's or the depth rows' span);
    ``altitude`` (K,) [m] (NaN outside); ``path`` the file."""
    high: np.ndarray
    outside: np.ndarray
    altitude: np.ndarray
    path: Path


def _path(cfg, workdir) -> Path | None:
    name = str(getattr(cfg, KEY)).strip()
    if not name:
        return None
    p = Path(name.replace("\\", "/"))
    p = p if p.is_absolute() else Path(workdir) / p
    if not p.is_file():
        raise cfg.error(KEY, f"file not found: {p}")
    return p


def _read(p: Path) -> np.ndarray:
    try:
        return read_seabed_depth(p)
    except DataFileError as err:                     # name the key as well
        raise DataFileError(err.message, file=err.file, line=err.line, key=KEY) from None


def seabed_unlock(cfg, workdir, logs: dict, log, name: str = "DVL") -> SeabedLock | None:
    """The DVL ``name``'s rows without bottom lock by the seabed depth file (module docstring;
    a further DVL with its own range ``csv_<name>_max_altitude_m``).

    Parameters
    ----------
    cfg : PreprocConfig
        preproc.ini (``DVL_seabed_depth_file``, ``csv_DVL_max_altitude_m``, ``DVL_water_track``).
    workdir : Path
        The working directory (a relative file name is relative to it).
    logs : dict
        {sensor: MergedLog} of the import; ``name`` and ``depthm`` are used.
    log : RunLog
        Gets the counts.
    name : str
        The DVL (``DVL``, or a further DVL: ``DVL2``).

    Returns
    -------
    SeabedLock or None
        Per row of ``logs[name].table``; None without the key or without rows of the DVL.

    Raises
    ------
    navlab.core.errors.ConfigError
        The file does not exist, or the import has no depth rows (naming the key).
    navlab.core.errors.DataFileError
        The file is bad (file, line and key).
    """
    p = _path(cfg, workdir)
    if p is None:
        return None
    sb = _read(p)
    dvl = logs[name].table if name in logs else None
    if dvl is None or not len(dvl):
        log.info(f"{name}: no rows; {KEY} not used")
        return None
    depth = logs["depthm"].table
    if not len(depth):
        raise cfg.error(KEY, "the vehicle's depth is needed for the altitude, but this import "
                        "has no depth sensor rows (DepthData logs, csv_depthm_file or a posm "
                        "height column)")
    base = int(dvl.sec[0])
    t = dvl.t_after(base)
    t_d, z = depth.t_after(base), depth.values[:, 0]
    t_s = sb[:, 0] - base
    inside = (t >= t_s[0]) & (t <= t_s[-1]) & (t >= t_d[0]) & (t <= t_d[-1])
    alt = np.full(len(t), np.nan)
    alt[inside] = np.interp(t[inside], t_s, sb[:, 1]) - np.interp(t[inside], t_d, z)
    rng = getattr(cfg, f"csv_{name}_max_altitude_m")
    high = inside & (alt > rng)
    res = SeabedLock(high, ~inside, alt, p)
    _report(cfg, res, dvl.values[:, 3], log, name)
    return res


def _report(cfg, res: SeabedLock, flag, log, name: str) -> None:
    """Log the rows the file takes the bottom lock from and the rows it cannot judge."""
    n = name
    rng = getattr(cfg, f"csv_{n}_max_altitude_m")
    what = (f"written as water track ({n}wt, {n}_water_track = 1)"
            if getattr(cfg, f"{n}_water_track") == 1 else "dropped")
    lock = flag == 1
    k = int((res.high & lock).sum())
    if k:
        log.info(f"{n}: {k} row(s) with altitude above {rng:g} m "
                 f"(seabed depth file {res.path.name}) {what}")
    n_out = int((res.outside & (flag >= 0)).sum())
    if n_out:
        log.info(f"{n}: {n_out} row(s) outside the span of the seabed depth file "
                 f"{res.path.name} or of the depth rows: no altitude, kept as the DVL's flag says")
    judged = ~res.outside & (flag >= 0)
    if n_out and not judged.any():
        log.warning(f"{n}: no row within the span of {res.path.name} and of the depth rows: "
                    "are its times in the logs' time system (UNIX s; GPST calendar s for a "
                    f"CSV import in GPST)? ({KEY})")
    if judged.any():
        a = res.altitude[judged]
        log.info(f"{n}: altitude from {res.path.name} {np.min(a):.1f}..{np.max(a):.1f} m "
                 f"(range csv_{n}_max_altitude_m = {rng:g} m)")
