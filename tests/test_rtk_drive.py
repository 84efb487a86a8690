"""The real-data case: the rtk-drive data set (car, consumer MEMS IMU, RTK GNSS; BSD-3-Clause).

Runs import -> navlab-init -> estimator and the standard test (GNSS blanked in 30 s windows,
scored against the RTK fixes) with the example working directory examples/rtk-drive/, on

* **the cut in the repository**, always: examples/rtk-drive/cut/ (the first 296.7 s of the drive:
  the static start, the residential streets; gzip-compressed files read as they are; CUT.md);
* **the whole 549 s drive**, in addition, when the environment variable ``NAVLAB_RTK_DRIVE``
  names the folder of the full data set (docs/real-data.md); otherwise that case is not
  collected (nothing is skipped).

Each case has its own bounds: the figures measured on it (given beside each bound, the full
drive's are those of docs/real-data.md) with margin.
"""

from __future__ import annotations

import math
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D
from navlab.core.earth import normal_gravity
from navlab.preproc import importer as IM
from navlab.preproc import outages as OU

EXAMPLE = Path(__file__).parents[1] / "examples" / "rtk-drive"
FULL_ENV = "NAVLAB_RTK_DRIVE"


@dataclass(frozen=True)
class Case:
    """One copy of the data set and what it must give (measured values in the comments)."""
    name: str
    folder: Path
    suffix: str                 # "" (plain files) or ".gz"
    n_imu: int                  # IMU samples
    windows: tuple              # the 30 s GNSS outages [s after start_time]
    smooth_rms: float           # smoothed error in the outages, RMS and max [m]
    smooth_max: float
    kf_rms: float               # real-time (KF) error in the outages, RMS and max [m]
    kf_max: float
    kf_ratio: tuple             # bounds of the KF error RMS / its own std in the outages
    peer: dict                  # the peer's windows: length -> (smoothed RMS, KF RMS, KF ratio)

    def file(self, name: str) -> Path:
        return self.folder / (name + self.suffix)


# The example with GNSS velocity, NHC, ZARU and gates (docs/real-data.md).  The cut: smoothed
# 0.333 / 0.733 m, KF 3.18 / 7.31 m (bounds 1.5x); KF error / std 0.66: four windows are about
# 8 independent draws (2 axes each), and sqrt(chi2(8)/8) lies in [0.30, 1.87] with 99.9 %
# probability.  The peer's windows (outages.peer_windows; 6, 3, 2 of 15, 30, 60 s on the cut):
# smoothed 0.224 / 0.424 / 2.53 m, KF 2.24 / 2.44 / 5.19 m (bounds 1.5x), KF error / std
# 1.49 / 0.36 / 0.46 inside sqrt(chi2(2W)/2W) at 99.9 %: [0.40, 1.70], [0.22, 2.0], [0.13, 2.24].
CUT = Case("cut", EXAMPLE / "cut", ".gz", 29579, tuple((a, a + 30.0) for a in (50, 110, 170, 230)),
           smooth_rms=0.5, smooth_max=1.1, kf_rms=4.8, kf_max=11.0, kf_ratio=(0.30, 1.87),
           peer={15: (0.34, 3.4, (0.40, 1.70)), 30: (0.64, 3.7, (0.22, 2.0)),
                 60: (3.8, 7.8, (0.13, 2.24))})
# The whole drive (docs/real-data.md): smoothed 0.636 / 2.12 m, KF 3.12 / 11.97 m (bounds 1.5x),
# KF error / std 0.50 (five windows, 10 draws: [0.36, 1.77] at 99.9 %).  The peer's windows: the targets of issue 11 (the peer program's figures: smoothed 0.30 / 2.10 /
# 14.1 m, real-time 3.09 / 20.6 / 115.5 m; measured 0.230 / 0.365 / 1.745 and 1.92 / 2.62 /
# 5.18 m) and its consistency band 0.5-2 (measured 1.34 / 0.51 / 0.53).
FULL = Case("full", Path(os.environ.get(FULL_ENV, "")), "", 54860,
            tuple((a, a + 30.0) for a in (50, 130, 230, 330, 430)),
            smooth_rms=0.95, smooth_max=3.2, kf_rms=4.7, kf_max=18.0, kf_ratio=(0.36, 1.77),
            peer={15: (0.30, 3.09, (0.5, 2.0)), 30: (2.10, 20.6, (0.5, 2.0)),
                  60: (14.1, 115.5, (0.5, 2.0))})
#: the peer program's IMU time offset (drive_config.py imu_t_off): its windows are marked on the
#: IMU's own time stamps
PEER_IMU_LAG_S = 0.125
CASES = [CUT] + ([FULL] if os.environ.get(FULL_ENV) else [])


def _set(path: Path, **values) -> None:
    s = path.read_text()
    for k, v in values.items():
        s, n = re.subn(rf"(?m)^({k}\s*=\s*)(\S+)", lambda m, v=v: m.group(1) + str(v), s)
        assert n == 1, k
    path.write_text(s)


def _prepare(case: Case, wd: Path, **pre) -> IM.ImportResult:
    wd.mkdir(parents=True, exist_ok=True)
    for n in ("preproc.ini", "estimator.ini", "cov_matrix.ini"):
        shutil.copy(EXAMPLE / n, wd / n)
    if pre:
        _set(wd / "preproc.ini", **pre)
    r = IM.run_import(wd, case.file("imu_gpst_si.csv"), case.file("gnss_1934_sf.pos"),
                      quiet=True)
    from navlab.estimator.init import get_sensor_values_for_init
    get_sensor_values_for_init(wd, write=True)
    _set(wd / "estimator.ini", yaw_deg=f"{r.initial_yaw_deg:.4f}")
    return r


def _estimate(wd: Path):
    from navlab.estimator.run import run_estimator
    from navlab.core.results import load_results
    run_estimator(wd, quiet=True)
    return load_results(wd)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: c.name)
def case(request) -> Case:
    c = request.param
    missing = [n for n in ("imu_gpst_si.csv", "imu_1934.csv", "imu_1934.csv.tag",
                           "gnss_1934_sf.pos") if not c.file(n).is_file()]
    assert not missing, f"{c.name}: {', '.join(missing)} not in {c.folder}" + (
        f" (set {FULL_ENV} to the folder of the rtk-drive data set)" if c is FULL else "")
    return c


@pytest.fixture(scope="module")
def full(case, tmp_path_factory):
    wd = tmp_path_factory.mktemp(f"rtk-{case.name}") / "full"
    r = _prepare(case, wd)
    return wd, r, _estimate(wd)


def test_the_cut_is_in_the_repository():
    """The cut, its licence and notes are committed and small: < 2 MB in total."""
    files = sorted(p for p in CUT.folder.iterdir() if p.is_file())
    names = {p.name for p in files}
    assert {"LICENSE", "README.md", "CUT.md", "imu_gpst_si.csv.gz", "imu_1934.csv.gz",
            "imu_1934.csv.tag.gz", "gnss_1934_sf.pos.gz"} <= names
    assert sum(p.stat().st_size for p in files) < 2_000_000
    assert "BSD 3-Clause" in (CUT.folder / "LICENSE").read_text()


def test_readers_agree_and_gpst_week_seconds(case):
    from navlab.preproc.imu_csv import read_imu_raw_csv, read_imu_si_csv
    from navlab.preproc.rtklib import GPS_EPOCH_UNIX
    si = read_imu_si_csv(case.file("imu_gpst_si.csv"))
    raw = read_imu_raw_csv(case.file("imu_1934.csv"))             # finds its .tag(.gz)
    assert len(si) == len(raw) == case.n_imu
    s0 = int(si.sec[0])
    assert np.abs(si.t_after(s0) - raw.t_after(s0)).max() < 1e-4     # SI file: 4 decimals
    assert np.abs(si.f_S - raw.f_S).max() < 1e-6 and np.abs(si.omg_S - raw.omg_S).max() < 1e-6
    # the SI file's own GPS seconds-of-week column: GPST calendar seconds - GPS epoch - weeks
    sow = np.loadtxt(case.file("imu_gpst_si.csv"), delimiter=",", skiprows=1, usecols=1,
                     max_rows=5)
    t = si.sec[:5] + si.frac[:5] - GPS_EPOCH_UNIX
    assert np.allclose(np.mod(t, 604800), sow, atol=1e-4)


def test_import_static_start(full):
    wd, r, _ = full
    d = wd / "data"
    t0, _ = D.read_start_time(d)
    assert t0 == 1752003261.0                                      # GPST, not UTC
    I = sensor_files.read_sensor(d, "IMU")
    z = D.read_intervals(wd / "ZUPT_intervals.txt")
    assert z[0, 0] < 1.0 and 20 < z[0, 1] < 40                       # the static start
    sel = (I.tv > z[0, 0]) & (I.tv < z[0, 1])
    f = (I.values["sav_delta_v_acc_m"][sel] / np.diff(I.tv, prepend=0)[sel, None]).mean(0)
    g = normal_gravity(math.sin(math.radians(40.0966)) ** 2, -1601.5)
    # mounting: gravity along -z of B, level to 2 deg (the street's slope; 1.81 measured), the
    # magnitude after the documented -13.98 mg z accelerometer constant = normal gravity
    assert f[2] < 0 and math.degrees(math.atan2(math.hypot(f[0], f[1]), -f[2])) < 2.0
    assert abs(np.linalg.norm(f) - g) < 0.005
    assert -8 < r.initial_yaw_deg < -2                                 # -4.74 deg


def test_full_run_agrees_with_rtk_and_is_consistent(full):
    wd, _, res = full
    posm = sensor_files.read_sensor(wd / "data", "posm")
    Q = D.read_matrix(wd / "data" / IM.Q_FILE)[:, 0]
    e = OU.horizontal_errors_at_fixes(res, "smooth", posm.tv[Q == 1],
                             np.asarray(posm.values["sav_n_E_posm_m"])[Q == 1])
    h = np.hypot(*e.T)
    # measured: cut 0.027 / 0.098 m, full drive 0.028 / 0.10 m
    assert math.sqrt(np.mean(h ** 2)) < 0.05 and h.max() < 0.25
    rms = OU.innovation_rms(res)
    # measured: posm 0.74 (cut) / 0.87 (full), depthm 0.82 / 0.78
    assert 0.6 < rms["posm"] < 1.3 and 0.5 < rms["depthm"] < 1.3
    # mounting check: a car moves along its x axis (side-slip ~0: -0.14 / -0.10 deg measured);
    # the other order of the residual misalignment gives -10.7 deg
    v = np.asarray(res["sav_v_EB_B_smooth"])
    mv = np.linalg.norm(v, axis=1) > 3
    assert abs(np.degrees(np.median(np.arctan2(v[mv, 1], v[mv, 0])))) < 1.0


def test_time_lag_sign(case, tmp_path, full):
    """Removing the 0.125 s lag (true = stamp - lag) fits the GNSS better than no removal:
    posm innovations RMS 1.18 vs 0.74 on the cut (x1.59), 1.50 vs 0.87 on the full drive
    (x1.72)."""
    wd = tmp_path / "nolag"
    _prepare(case, wd, IMU_time_lag_s=0)
    assert OU.innovation_rms(_estimate(wd))["posm"] > 1.25 * OU.innovation_rms(full[2])["posm"]


def test_standard_test_30s_outages(case, tmp_path, full):
    wd = tmp_path / "out30"
    removed = OU.make_outage_workdir(full[0], wd, case.windows)
    n = len(case.windows) * 120                                      # 4 Hz fixes, 30 s each
    assert removed["posm"] == n
    res = _estimate(wd)
    s = OU.score_outages(res, full[0], case.windows, "smooth")
    k = OU.score_outages(res, full[0], case.windows, "KF_u")
    assert s.n == n and k.n == n
    assert s.rms < case.smooth_rms and s.max < case.smooth_max
    assert k.rms < case.kf_rms and k.max < case.kf_max
    assert s.rms < 0.3 * k.rms                       # what the smoother is for: 9.6x, 4.9x
    # the filter's own horizontal std inside the windows is of the size of the real error
    tv = np.asarray(res["KF_tv"])
    m = OU._in_windows(tv, case.windows)
    std = math.sqrt(np.mean(np.asarray(res["sav_std_north_KF_u"])[m] ** 2
                            + np.asarray(res["sav_std_east_KF_u"])[m] ** 2))
    lo, hi = case.kf_ratio
    assert lo < k.rms / std < hi


@pytest.mark.slow
@pytest.mark.parametrize("length", [15, 30, 60])
def test_peer_outage_windows(case, tmp_path, full, length):
    """The peer program's standard test (rtklibexplorer/GNSS_IMU: outages of 15, 30, 60 s from
    40 s after the first GNSS epoch, every 3 lengths, none in the last 30 s; scored against the
    withheld RTK fixes): smoothed and real-time RMS below the case's bounds (the issue's targets
    on the whole drive) and the real-time error of the size of the filter's own std."""
    from navlab.preproc.rtklib import read_pos
    wd, r, _ = full
    tg = read_pos(case.file("gnss_1934_sf.pos")).t_after(int(r.start_time))
    windows = OU.peer_windows(tg[0], tg[-1], length, PEER_IMU_LAG_S)
    assert len(windows) == {"cut": {15: 6, 30: 3, 60: 2}, "full": {15: 11, 30: 6, 60: 3}}[
        case.name][length]
    removed = OU.make_outage_workdir(wd, tmp_path / "out", windows)
    assert removed["posm"] > 0 and removed["velm"] > 0
    res = _estimate(tmp_path / "out")
    s = OU.score_outages(res, wd, windows, "smooth")
    k = OU.score_outages(res, wd, windows, "KF_u")
    smooth_bound, kf_bound, (lo, hi) = case.peer[length]
    assert s.rms < smooth_bound, s.rms
    assert k.rms < kf_bound, k.rms
    tv = np.asarray(res["KF_tv"])
    m = OU._in_windows(tv, windows)
    std = math.sqrt(np.mean(np.asarray(res["sav_std_north_KF_u"])[m] ** 2
                            + np.asarray(res["sav_std_east_KF_u"])[m] ** 2))
    assert lo < k.rms / std < hi, k.rms / std
