"""The real-data case: /work/shared/datasets/rtk-drive (car, consumer MEMS IMU, RTK GNSS).

Runs import -> navlab-init -> estimator on the whole 549 s drive and the standard test (GNSS
blanked in five 30 s windows), with the example working directory examples/rtk-drive/.  The
bounds are the figures of docs/real-data.md with margin.  Skipped when the dataset is absent.
"""

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D
from navlab.core.earth import normal_gravity
from navlab.preproc import importer as IM

DATASET = Path(__file__).parents[1] / ".." / "shared" / "datasets" / "rtk-drive"
EXAMPLE = Path(__file__).parents[1] / "examples" / "rtk-drive"
WINDOWS_30 = [(a, a + 30.0) for a in (50, 130, 230, 330, 430)]

pytestmark = pytest.mark.skipif(not (DATASET / "gnss_1934_sf.pos").exists(),
                                reason="dataset rtk-drive not found (../shared/datasets)")


def _set(path: Path, **values) -> None:
    s = path.read_text()
    for k, v in values.items():
        s, n = re.subn(rf"(?m)^({k}\s*=\s*)(\S+)", lambda m, v=v: m.group(1) + str(v), s)
        assert n == 1, k
    path.write_text(s)


def _prepare(wd: Path, **pre) -> IM.ImportResult:
    wd.mkdir(parents=True, exist_ok=True)
    for n in ("preproc.ini", "estimator.ini", "cov_matrix.ini"):
        shutil.copy(EXAMPLE / n, wd / n)
    if pre:
        _set(wd / "preproc.ini", **pre)
    r = IM.run_import(wd, DATASET / "imu_gpst_si.csv", DATASET / "gnss_1934_sf.pos",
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


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    wd = tmp_path_factory.mktemp("rtk") / "full"
    r = _prepare(wd)
    return wd, r, _estimate(wd)


def test_readers_agree_and_gpst_week_seconds():
    from navlab.preproc.imu_csv import read_imu_raw_csv, read_imu_si_csv
    from navlab.preproc.rtklib import GPS_EPOCH_UNIX
    si = read_imu_si_csv(DATASET / "imu_gpst_si.csv")
    raw = read_imu_raw_csv(DATASET / "imu_1934.csv")
    assert len(si) == len(raw) == 54860
    s0 = int(si.sec[0])
    assert np.abs(si.t_after(s0) - raw.t_after(s0)).max() < 1e-4     # SI file: 4 decimals
    assert np.abs(si.f_S - raw.f_S).max() < 1e-6 and np.abs(si.omg_S - raw.omg_S).max() < 1e-6
    # the SI file's own GPS seconds-of-week column: GPST calendar seconds - GPS epoch - weeks
    sow = np.loadtxt(DATASET / "imu_gpst_si.csv", delimiter=",", skiprows=1, usecols=1,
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
    # mounting: gravity along -z of B, level to 2 deg (the street's slope), magnitude after
    # the documented -13.98 mg z accelerometer constant = normal gravity
    assert f[2] < 0 and math.degrees(math.atan2(math.hypot(f[0], f[1]), -f[2])) < 2.0
    assert abs(np.linalg.norm(f) - g) < 0.005
    assert -8 < r.initial_yaw_deg < -2


def test_full_run_agrees_with_rtk_and_is_consistent(full):
    wd, _, res = full
    posm = sensor_files.read_sensor(wd / "data", "posm")
    Q = D.read_matrix(wd / "data" / IM.Q_FILE)[:, 0]
    e = IM.horizontal_errors(res, "smooth", posm.tv[Q == 1],
                             np.asarray(posm.values["sav_n_E_posm_m"])[Q == 1])
    h = np.hypot(*e.T)
    assert math.sqrt(np.mean(h ** 2)) < 0.05 and h.max() < 0.25      # measured 0.028 / 0.10 m
    rms = IM.innovation_rms(res)
    assert 0.6 < rms["posm"] < 1.3 and 0.5 < rms["depthm"] < 1.3     # 0.87, 0.78
    # mounting check: a car moves along its x axis (side-slip ~0); the other order of the
    # residual misalignment gives -10.7 deg
    v = np.asarray(res["sav_v_EB_B_smooth"])
    mv = np.linalg.norm(v, axis=1) > 3
    assert abs(np.degrees(np.median(np.arctan2(v[mv, 1], v[mv, 0])))) < 1.0


def test_time_lag_sign(tmp_path, full):
    """Removing the 0.125 s lag (true = stamp - lag) fits the GNSS better than no removal."""
    wd = tmp_path / "nolag"
    _prepare(wd, IMU_time_lag_s=0)
    assert IM.innovation_rms(_estimate(wd))["posm"] > IM.innovation_rms(full[2])["posm"] + 0.3  # 1.50 vs 0.87


def test_standard_test_30s_outages(tmp_path, full):
    wd = tmp_path / "out30"
    removed = IM.make_outage_workdir(full[0], wd, WINDOWS_30)
    assert removed["posm"] == 5 * 120
    res = _estimate(wd)
    s = IM.score_outages(res, full[0], WINDOWS_30, "smooth")
    k = IM.score_outages(res, full[0], WINDOWS_30, "KF_u")
    assert s.n == 5 * 120
    assert s.rms < 1.6 and s.max < 4.5          # measured 1.05 / 3.01 m
    assert k.rms < 45 and k.max < 130           # measured 28.9 / 86.7 m
    # the filter's own horizontal std inside the windows is of the size of the real error
    tv = np.asarray(res["KF_tv"])
    m = IM._in_windows(tv, WINDOWS_30)
    std = math.sqrt(np.mean(np.asarray(res["sav_std_north_KF_u"])[m] ** 2
                            + np.asarray(res["sav_std_east_KF_u"])[m] ** 2))
    assert 0.5 < k.rms / std < 2.0              # measured 1.17
