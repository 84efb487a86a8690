"""``navlab-preproc --import ... --scan-lag FROM TO STEP``: the IMU time lag that fits the GNSS.

The IMU's time stamps of a real log may lag the true time (a logger's buffer, the IMU's digital
low-pass filter; docs/real-data.md found 0.2-0.25 s by hand for rtk-drive where its README says
0.125 s).  This orchestration (command layer: it runs the import of navlab.preproc and the
estimator of navlab.estimator, which never import each other) imports the logs and estimates once
per lag of the grid, each in a scratch copy of the working directory (preproc.ini with
``IMU_time_lag_s`` set, estimator.ini, cov_matrix.ini; the user's files and data/ are not
touched), and scores each run by the RMS of the standardized posm innovations of the Kalman
filter (1 when the filter's models fit; a wrong lag adds ``a dt`` to the position errors in every
acceleration).  The best lag is the grid point with the smallest RMS refined by the vertex of the
least-squares parabola through it and two grid points each side (sub-step; the lags with an RMS
within 2 % of the minimum are given too: the minimum of a real run is flat), reported with the
table in
``preproc_log.txt`` and written as ``imu_lag_scan.txt`` (``lag [s], posm innovation RMS, posm
updates`` per row).  It is not applied: put it into preproc.ini's ``IMU_time_lag_s``.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["LagScan", "scan_imu_lag", "lag_grid", "parabola_vertex", "SCAN_FILE", "MAX_LAGS"]

SCAN_FILE = "imu_lag_scan.txt"
MAX_LAGS = 101
FIT_HALF = 2               # grid points each side of the minimum in the parabola fit
FLAT_FRACTION = 0.02       # lags with an RMS within 2 % of the minimum are reported
_COPY = ("estimator.ini", "cov_matrix.ini", "initial_P_KF_u.txt")


@dataclass
class LagScan:
    """lags (K,) [s], rms (K,) of the standardized posm innovations, n (K,) posm updates; best
    [s] (the vertex of the parabola fitted to the minimum and two grid points each side, or the
    best grid point at the ends of the grid), best_grid [s], interior (the minimum is not at an
    end of the grid), flat (lo, hi) [s]: the grid lags with an RMS within 2 % of the minimum."""
    lags: np.ndarray
    rms: np.ndarray
    n: np.ndarray
    best: float
    best_grid: float
    interior: bool
    flat: tuple = (math.nan, math.nan)

    def table(self) -> list[str]:
        """The scan as text lines."""
        rows = [f"  IMU_time_lag_s {lag:8.4f}: posm innovation RMS {r:.4f} ({n} updates)"
                for lag, r, n in zip(self.lags, self.rms, self.n)]
        verdict = (f"best IMU_time_lag_s = {self.best:.4f} s (grid {self.best_grid:.4f} s; "
                   f"least-squares parabola over the minimum and two neighbours each side; "
                   f"RMS within 2 % of the minimum for {self.flat[0]:.4f}..{self.flat[1]:.4f} s)"
                   if self.interior else
                   f"smallest RMS at the end of the grid ({self.best_grid:.4f} s): widen the "
                   "scanned range")
        return rows + [verdict]


def lag_grid(start: float, stop: float, step: float) -> np.ndarray:
    """The lags start, start + step, ..., <= stop [s]; NavlabError for step <= 0, stop < start
    or more than :data:`MAX_LAGS` values."""
    from navlab.core.errors import NavlabError
    if not step > 0 or not stop >= start or not all(map(math.isfinite, (start, stop, step))):
        raise NavlabError(f"--scan-lag {start:g} {stop:g} {step:g}: needs FROM <= TO and "
                          "STEP > 0")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_LAGS:
        raise NavlabError(f"--scan-lag: {n} lags, at most {MAX_LAGS}: take a larger step")
    return start + step * np.arange(n)


def parabola_vertex(x, y) -> float:
    """Abscissa of the vertex of the least-squares parabola through the points x, y (K >= 3,);
    the x of the smallest y when the parabola opens downwards (or is a line), and never outside
    [min x, max x]."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    a, b, _ = np.polyfit(x - x.mean(), y, 2)
    if not a > 0:
        return float(x[np.argmin(y)])
    return float(min(max(-b / (2 * a) + x.mean(), x.min()), x.max()))


def _scratch_preproc(workdir: Path, dst: Path, lag: float) -> None:
    """preproc.ini of ``workdir`` with IMU_time_lag_s = lag and the csv_*_file paths made
    absolute, written into ``dst``."""
    from navlab.core.config import PreprocConfig
    from navlab.core.config.base import write_config
    from navlab.sensors.configs import load_preproc_config
    cfg = load_preproc_config(workdir)
    change = {"IMU_time_lag_s": float(lag)}
    for k, v in cfg.values().items():
        if k.startswith("csv_") and k.endswith("_file") and str(v).strip():
            p = Path(str(v).replace("\\", "/"))
            change[k] = str(p if p.is_absolute() else (workdir / p).resolve())
    write_config(dataclasses.replace(cfg, **change), dst / PreprocConfig.FILENAME)


def _one_lag(workdir: Path, scratch: Path, lag: float, import_kw: dict) -> tuple[float, int]:
    import shutil

    from navlab.estimator.run import run_estimator
    from navlab.preproc.run import run_preproc
    from navlab.core.results import load_results
    if scratch.exists():
        shutil.rmtree(scratch)
    (scratch / "data").mkdir(parents=True)
    _scratch_preproc(workdir, scratch, lag)
    for name in _COPY:
        if (workdir / name).exists():
            shutil.copy(workdir / name, scratch / name)
    run_preproc(scratch, batch=True, quiet=True, **import_kw)
    run_estimator(scratch, quiet=True, plot=False)
    res = load_results(scratch)
    x = np.asarray(res["sav_innov_std_posm"], float) if "sav_innov_std_posm" in res else \
        np.zeros((0, 2))
    if not x.size:
        from navlab.core.errors import NavlabError
        raise NavlabError("--scan-lag needs position measurements (posm): none were processed")
    return float(np.sqrt(np.mean(x ** 2))), int(x.shape[0])


def scan_imu_lag(workdir, lags, *, import_format: str = "rtklib", imu_file=None,
                 pos_file=None, tag_file=None, quiet: bool = False) -> LagScan:
    """Import and estimate once per lag of ``lags`` (K,) [s] (module docstring) -> LagScan.

    import_format, imu_file, pos_file, tag_file: as for navlab.preproc.run.run_preproc
    (``rtklib`` needs the two files; ``csv`` takes the files of preproc.ini's column map).
    Results are logged to ``preproc_log.txt`` and written to ``imu_lag_scan.txt``."""
    from navlab.core import datafiles as D
    from navlab.core.log import RunLog
    workdir = Path(workdir)
    lags = np.asarray(lags, float).reshape(-1)
    kw = {"import_format": import_format}
    if import_format != "csv":
        if imu_file is None or pos_file is None:
            from navlab.core.errors import NavlabError
            raise NavlabError(f"--import {import_format} --scan-lag needs --imu FILE and "
                              "--pos FILE")
        kw.update(imu_file=Path(imu_file).resolve() if imu_file else None,
                  pos_file=Path(pos_file).resolve() if pos_file else None,
                  tag_file=Path(tag_file).resolve() if tag_file else None)
    rms, n = np.zeros(lags.size), np.zeros(lags.size, int)
    with RunLog(workdir / "preproc_log.txt", quiet=quiet,
                title=f"navlab-preproc --import {import_format} --scan-lag") as log:
        log.info(f"IMU time lag scan: {lags.size} lags {lags[0]:g}..{lags[-1]:g} s; import + "
                 "estimator per lag in a scratch directory")
        with tempfile.TemporaryDirectory(dir=workdir, prefix=".lag-scan-") as tmp:
            for k, lag in enumerate(lags):
                rms[k], n[k] = _one_lag(workdir, Path(tmp) / "wd", float(lag), kw)
                log.info(f"  IMU_time_lag_s {lag:8.4f}: posm innovation RMS {rms[k]:.4f}")
        i = int(np.argmin(rms))
        interior = 0 < i < lags.size - 1
        sl = slice(max(i - FIT_HALF, 0), i + FIT_HALF + 1)
        best = parabola_vertex(lags[sl], rms[sl]) if interior else lags[i]
        flat = lags[rms <= rms[i] * (1 + FLAT_FRACTION)]
        scan = LagScan(lags, rms, n, float(best), float(lags[i]), interior,
                       (float(flat.min()), float(flat.max())))
        log.info(scan.table()[-1] + "; not applied: set IMU_time_lag_s in preproc.ini")
        D.write_matrix(workdir / SCAN_FILE, np.column_stack([lags, rms, n.astype(float)]))
    return scan
