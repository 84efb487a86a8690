"""``navlab-export``: write the estimated trajectory in the formats users feed into other tools.

Formats (several at once): ``txt`` the guide's D.1 files (default), ``sbet`` Applanix SBET + smrmsg,
``csv`` one table with a header, ``geojson`` and ``kml`` tracks (decimated with ``every`` s),
``mat`` the estimator's results store, the D.2 measurements and the simulator's truth as
``matlab.mat`` (NavLab's column-per-time layout).  The estimate is the smoother's unless ``realtime``
is given (then the Kalman filter's, or the navigation equations' when ``naveq_only = 1``), and file
names say ``smooth`` or ``realtime`` accordingly.  docs/export.md defines every field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from navlab.core.errors import ConfigError
from navlab.core.lineage import EXPORT_LINEAGE_FILE, check_lineage, write_lineage_file
from navlab.export.csv import write_csv
from navlab.export.geojson import write_geojson
from navlab.export.gpstime import check_time_system
from navlab.export.kml import write_kml
from navlab.export.mat import write_mat
from navlab.export.sbet import write_sbet
from navlab.export.solution import Solution, load_solution
from navlab.export.txt import write_d1


@dataclass
class ExportJob:
    """What a writer needs: the working directory, the solution loader (called once, on first use),
    ``kind`` ('smooth' or 'realtime'), ``every`` [s] and ``interval`` (t0, t1) [s after start_time]."""
    workdir: Path
    load: Callable[[], Solution]
    kind: str
    every: float | None
    interval: tuple[float, float] | None

    @property
    def sol(self) -> Solution:
        if not hasattr(self, "_sol"):
            self._sol = self.load()
        return self._sol


#: format name -> writer(job) -> written paths
WRITERS: dict[str, Callable[[ExportJob], list[Path]]] = {
    "txt": lambda j: write_d1(j.workdir, j.sol, j.kind),
    "sbet": lambda j: write_sbet(j.workdir, j.sol, j.kind),
    "csv": lambda j: write_csv(j.workdir, j.sol, j.kind),
    "geojson": lambda j: write_geojson(j.workdir, j.sol, j.kind, j.every),
    "kml": lambda j: write_kml(j.workdir, j.sol, j.kind, j.every),
    "mat": lambda j: write_mat(j.workdir, j.interval),
}


def run_export(workdir: str | Path, formats: Iterable[str] = ("txt",), realtime: bool = False,
               interval: tuple[float, float] | None = None, every: float | None = None, *,
               time_system: str = "utc", progress: bool = False,
               stale: bool = False) -> list[Path]:
    """Export the results of ``workdir`` in each of ``formats``; returns the files written.

    ``interval`` = (t0, t1) s after start_time exports a part; ``every`` (s) decimates the track
    formats (geojson, kml); ``time_system`` is what data/start_time.txt counts: 'utc' (UNIX time,
    default) or 'gpst' (GPST as UNIX-style seconds, e.g. RTKLIB data).  ``progress``: a bar
    with the time remaining (per format) on a terminal.  Errors (ConfigError) before
    anything is written: unknown format, bad ``every``/``interval``, no results; results
    computed from other data than ``data/`` holds now (StaleResultsError of
    :func:`navlab.core.lineage.check_lineage`; a warning with ``stale``).  The files written
    are listed with their lineage in ``navlab_lineage.json`` beside them
    (``export_lineage.json``).
    """
    formats = [str(f).lower() for f in formats]
    formats = list(dict.fromkeys(formats))
    unknown = [f for f in formats if f not in WRITERS]
    if unknown or not formats:
        raise ConfigError(f"unknown export format {', '.join(unknown) or '(none given)'}; "
                          f"available: {', '.join(WRITERS)}", key="--format")
    if every is not None and not every > 0:
        raise ConfigError(f"--every must be positive, got {every}", key="--every")
    if interval is not None:
        interval = (float(interval[0]), float(interval[1]))
        if not interval[1] > interval[0]:
            raise ConfigError(f"interval end {interval[1]} is not after its start {interval[0]}",
                              key="--interval")
    time_system = check_time_system(time_system)
    workdir = Path(workdir)
    check_lineage(workdir, "est", stale=stale)
    job = ExportJob(workdir, lambda: load_solution(workdir, realtime=realtime, interval=interval,
                                                   time_system=time_system),
                    "realtime" if realtime else "smooth", every, interval)
    if any(f != "mat" for f in formats):
        job.sol                                  # load (and validate) before writing anything
    from navlab.plot.progress import progress_bar
    bar = progress_bar(len(formats), "navlab-export", progress, unit="format", delay=1.0)
    written: list[Path] = []
    try:
        for fmt in formats:
            if bar is not None:
                bar.set_postfix_str(fmt)
            written += WRITERS[fmt](job)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    write_lineage_file(workdir, workdir, "est",
                       {"command": "navlab-export", "stale": bool(stale), "realtime": realtime,
                        "files": [str(Path(p).relative_to(workdir)) if Path(p).is_relative_to(
                            workdir) else str(p) for p in written]}, name=EXPORT_LINEAGE_FILE)
    return written
