"""The second real data set: a handheld walk (rtklibexplorer/GNSS_IMU data/walk_0827; BSD-3-Clause).

examples/walk/ holds the data (gzip, read as it is) and the rtk-drive example's ini files with
only the mounting, the lever arms, the IMU lag, the initial values and the IMU and NHC noise
models changed (:func:`test_the_two_examples_differ_only_where_allowed` checks that key by
key).  Run as a user would: ``--import rtklib``, navlab-init, the estimator; scored against
the withheld RTK fixes on the peer program's outage windows (its walk configuration: from 25 s
after the first GNSS epoch to 45 s before the last; 2 windows of 15 s, 1 of 30 s, 1 of 60 s).

The bounds are the figures measured on this data set (docs/real-data.md "The walk", given beside
each bound) with margin: x1.5 for errors, as tests/test_rtk_drive.py; the filter's error / its
own std inside sqrt(chi2(2W)/2W) at 99.9 % for W windows (2 axes each).  The peer program's
figures for the same windows (run from its repository's facts, docs/real-data.md): forward
filter 2.26 / 12.1 / 44.7 m, velocity-matched 0.287 / 1.46 / 7.21 m at 15 / 30 / 60 s; navlab's
smoother beats the latter and its real-time filter the former at every length (asserted); with
the car's NHC model instead of the walk's the smoother and the consistency get worse
(:func:`test_what_the_car_nhc_gives`)."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from car_helpers import set_keys

from navlab.core import datafiles as D
from navlab.core.earth import normal_gravity
from navlab.core.ini import read_ini
from navlab.preproc import importer as IM
from navlab.preproc import outages as OU
from navlab.preproc.rtklib import read_pos
from navlab.sensors import files as sensor_files

ROOT = Path(__file__).parents[1] / "examples"
WALK = ROOT / "walk"
DRIVE = ROOT / "rtk-drive"
IMU = WALK / "imu_1730.csv.gz"
POS = WALK / "gnss_1730_sf.pos.gz"
INI = ("preproc.ini", "estimator.ini", "cov_matrix.ini")

#: the peer's outage windows of this data set: their number per length
N_WINDOWS = {15: 2, 30: 1, 60: 1}
#: length -> (smoothed RMS bound, real-time RMS bound, band of real-time error / own std).
#: Measured (benchmarks/bench_walk.py): smoothed 0.198 / 0.559 / 0.940 m, real-time 1.23 / 1.94 /
#: 3.32 m, error / std 0.95 / 0.72 / 0.72; the bands sqrt(chi2(4)/4) and sqrt(chi2(2)/2) at 99.9 %.
BOUNDS = {15: (0.30, 1.84, (0.13, 2.24)), 30: (0.84, 2.9, (0.02, 2.76)),
          60: (1.41, 5.0, (0.02, 2.76))}
#: the peer program's velocity-matched (retroactively corrected) result on the same windows
PEER_SMOOTHED = {15: 0.287, 30: 1.463, 60: 7.205}
#: the peer program's forward (real-time) filter on the same windows
PEER_FORWARD = {15: 2.26, 30: 12.1, 60: 44.7}


def _estimate(wd: Path):
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    run_estimator(wd, quiet=True)
    return load_results(wd)


def _own_std(res, windows) -> float:
    """The filter's horizontal std, RMS over its steps inside the windows [m]."""
    tv = np.asarray(res["KF_tv"])
    m = OU._in_windows(tv, windows)
    return math.sqrt(np.mean(np.asarray(res["sav_std_north_KF_u"])[m] ** 2
                             + np.asarray(res["sav_std_east_KF_u"])[m] ** 2))


def _fix_errors(wd: Path, res, src: str, q: int) -> np.ndarray:
    """Horizontal distance [m] of estimate ``src`` to the posm rows of RTKLIB quality q."""
    posm = sensor_files.read_sensor(wd / "data", "posm")
    Q = D.read_matrix(wd / "data" / IM.Q_FILE)[:, 0]
    e = OU.horizontal_errors_at_fixes(res, src, posm.tv[Q == q],
                             np.asarray(posm.values["sav_n_E_posm_m"])[Q == q])
    return np.hypot(*e.T)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """The example run as a user would: the ini files, the import, navlab-init --write, the
    estimator (no outage)."""
    from navlab.estimator.init import get_sensor_values_for_init
    wd = tmp_path_factory.mktemp("walk") / "wd"
    wd.mkdir()
    for n in INI:
        shutil.copy(WALK / n, wd / n)
    r = IM.run_import(wd, IMU, POS, quiet=True)
    get_sensor_values_for_init(wd, write=True)
    return wd, r, _estimate(wd)


def test_the_walk_is_in_the_repository():
    """The data, its licence and README are committed, compressed and small."""
    names = {p.name for p in WALK.iterdir()}
    assert {"LICENSE", "README.md", "imu_1730.csv.gz", "imu_1730.csv.tag.gz",
            "gnss_1730_sf.pos.gz"} | set(INI) <= names
    assert sum(p.stat().st_size for p in WALK.iterdir() if p.suffix == ".gz") < 400_000
    assert "BSD 3-Clause" in (WALK / "LICENSE").read_text()
    assert "8235ee6" in (WALK / "README.md").read_text()


def _values(folder: Path, name: str) -> dict:
    return {k: e.value for k, e in read_ini(folder / name).entries.items()}


#: the keys in which the walk example may differ from the rtk-drive example, and why
ALLOWED = {
    "mounting": re.compile(r"IMU_orientation_(roll|pitch|yaw)_deg|IMU_(roll|pitch|yaw)_deg"
                           r"|(DVL|cmps)_(roll|pitch|yaw)_deg"),
    "lever arms": re.compile(r"p_Bref_B\w+_B[xyz]|p_BIMU_BNHC_B[xyz]|NHC_vertical_dx_m"),
    "time lags": re.compile(r"IMU_time_lag_s|GNSS_vel_lag_s"),
    "initial values": re.compile(r"Latitude_deg|Longitude_deg|Wander_azimuth_deg|z|roll_deg"
                                 r"|pitch_deg|yaw_deg|v_EB_B_[xyz]"),
    # a walker's lateral velocity at its body point: the NHC rate at which its innovations are
    # white and its std by navlab-tune, GNSS withheld in the outage span (estimator.ini's
    # comment, docs/real-data.md "The walk")
    "NHC model from the walk's data": re.compile(r"std_w_NHC_[yz]|NHC_rate_hz"),
    # the GNSS errors that grow with the walking speed, used at 2 Hz (their innovations are white
    # there), by the likelihood with the outage span's GNSS withheld (preproc.ini's comment,
    # docs/real-data.md "The walk", benchmarks/walk_gnss.py)
    "GNSS model from the walk's data": re.compile(
        r"std_w_GPS_fxd_[xy]|wht_part_GPS|GNSS_vel_qlty2std_fctr|std_w_GNSS_vel_per_speed"
        r"|std_w_GNSS_pos_per_speed_s|std_w_GNSS_height_(fxd|per_speed_s)"
        r"|(posm|depthm|velm)_rate_hz"),
    # navlab-tune on the walk's own data with its outage span withheld, the gyro bias model from
    # its two stops (estimator.ini's comment, docs/real-data.md "The walk")
    "noise model from the walk's data": re.compile(
        r"(pd_mn_acc|std_Df_acc_bias|pd_mn_gyro|std_Domg_gyro_bias|T_Domg_gyro_bias)_[xyz]"
        r"|pd_mn_acc_per_speed|std_w_ZUPT|ZUPT_rate_hz|pd_w_ZARU|std_w_depthm"),
}


def test_the_two_examples_differ_only_where_allowed():
    """Every key of the three ini files is the same in both examples except the mounting, lever
    arms, time lags, initial values, the NHC model and the IMU / ZUPT / ZARU / depth noise
    model from the walk's own data; the NHC switch, the GNSS quality models,
    the bias time constants of the accelerometers, the gates and the import settings are
    shared."""
    differ = {}
    for name in INI:
        a, b = _values(DRIVE, name), _values(WALK, name)
        assert set(a) == set(b), (name, set(a) ^ set(b))
        for k in a:
            same = (np.array_equal(np.asarray(a[k]), np.asarray(b[k])) if not isinstance(a[k], str)
                    else a[k].strip() == b[k].strip())
            if not same:
                differ[k] = next((why for why, rx in ALLOWED.items() if rx.fullmatch(k)), None)
    assert not [k for k, why in differ.items() if why is None], differ
    # the shared models really are shared (the test can fail): a few of them by name
    assert not {"use_NHC", "NHC_min_speed_mps", "T_Df_acc_bias_x", "innov_gate_posm_pct",
                "std_Dp_posm_bias_x",
                "rtk_max_Q", "ZUPT_detect_speed_mps", "std_GPS_bias_fxd_x", "T_Dp_GPS_bias_x",
                "Df_acc_constant_mg_z", "std_e_LB_L_z_deg"} & set(differ)
    assert set(differ.values()) == set(ALLOWED)                # each class is used


def test_import_of_the_walk(walk):
    """start_time in GPST, every sample and epoch, the static start level with |f| = normal
    gravity after the shared -13.98 mg z correction (12.7 mg measured here), the ZUPTs of the
    two stops, the GNSS velocity lag measured at walking speed, a suggested initial yaw."""
    wd, r, _ = walk
    d = wd / "data"
    assert D.read_start_time(d)[0] == 1756402240.0                    # 17:30:40 GPST
    assert r.counts == {"IMU": 20454, "posm": 531, "depthm": 531, "velm": 530}
    Q = D.read_matrix(d / IM.Q_FILE)[:, 0]
    assert (Q == 1).sum() == 344 and (Q == 2).sum() == 187           # the float part kept
    z = D.read_intervals(wd / "ZUPT_intervals.txt")
    assert len(z) == 3 and z[1, 1] == pytest.approx(10.749) and z[2, 0] == pytest.approx(115.749)
    I = sensor_files.read_sensor(d, "IMU")
    sel = (I.tv > z[0, 0]) & (I.tv < z[0, 1])
    f = (I.values["sav_delta_v_acc_m"][sel] / np.diff(I.tv, prepend=0)[sel, None]).mean(0)
    g = normal_gravity(math.sin(math.radians(40.0967)) ** 2, -1601.4)
    assert f[2] < 0 and math.degrees(math.atan2(math.hypot(f[0], f[1]), -f[2])) < 2.0  # 1.05
    assert abs(np.linalg.norm(f) - g) < 0.02                          # 0.012 m/s^2 measured
    log = (wd / IM.LOG_NAME).read_text()
    lag = float(re.search(r"fits the position differences best ([\d.]+) s later", log)[1])
    assert 0.11 < lag < 0.15                                           # 0.132 (rtk-drive 0.128)
    assert 128.0 < r.initial_yaw_deg < 138.0                           # 133.07 deg


def test_navlab_init_gives_the_shipped_initial_values(walk):
    """The example's initial values are what navlab-preproc and navlab-init print: the user
    computes nothing."""
    wd, _, _ = walk
    got, shipped = _values(wd, "estimator.ini"), _values(WALK, "estimator.ini")
    for k in ("Latitude_deg", "Longitude_deg", "z", "roll_deg", "pitch_deg", "yaw_deg"):
        assert got[k] == pytest.approx(shipped[k], abs=1e-6), k


def test_full_run_agrees_with_the_fixes(walk):
    """No outage: centimetres against the RTK fixes, and the float part (the last 46 s) does not
    break the run: no GNSS position rejected, the estimate within centimetres of the floats."""
    wd, _, res = walk
    h = _fix_errors(wd, res, "smooth", 1)
    assert math.sqrt(np.mean(h ** 2)) < 0.04 and h.max() < 0.12     # 0.013 / 0.042 m
    k = _fix_errors(wd, res, "KF_u", 1)
    assert math.sqrt(np.mean(k ** 2)) < 0.04 and k.max() < 0.12     # 0.013 / 0.043 m
    fl = _fix_errors(wd, res, "smooth", 2)
    assert math.sqrt(np.mean(fl ** 2)) < 0.05                        # 0.009 m
    assert np.asarray(res["sav_innov_rejected_posm"]).shape[0] == 0
    rms = OU.innovation_rms(res)
    # measured posm 0.99, depthm 0.86, velm 1.08, ZUPT 0.81, ZARU 1.01, NHC 1.04
    assert 0.6 < rms["posm"] < 1.3 and 0.6 < rms["depthm"] < 1.3 and 0.7 < rms["velm"] < 1.3
    assert 0.7 < rms["ZARU"] < 1.3 and 0.6 < rms["ZUPT"] < 1.3
    assert 0.7 < rms["NHC"] < 1.3
    assert np.asarray(res["sav_innov_rejected_NHC"]).shape[0] == 0
    verdicts = {k: c["verdict"] for k, c in res.meta["consistency"]["measurements"].items()}
    # every line consistent and white: the GNSS model from the walk's data (white at 2 Hz, stds
    # growing with the speed), the accelerometer density growing with the speed (so the ZUPT is
    # no longer "too pessimistic": NIS/d 0.19 with one density), the ZUPT at 0.5 Hz (the hand's
    # sway at the stops), ZARU and the NHC
    six = ("posm", "depthm", "velm", "ZUPT", "ZARU", "NHC")
    assert {k: verdicts[k] for k in six} == dict.fromkeys(six, "consistent"), verdicts
    assert all(res.meta["consistency"]["measurements"][k]["white"] for k in six)
    # posm's R is its quality file's: the line names no estimator.ini key (they are not in use)
    posm = res.meta["consistency"]["measurements"]["posm"]
    assert posm["r_varies"] and not posm["suggested"]


def test_the_filter_aligns_from_the_walking_course(walk):
    """The suggested yaw (the walking direction at the first epoch > 1 m/s) is 23.4 deg from the
    device's smoothed heading: a handheld device is not a car.  The filter still converges: its
    yaw is within 3 deg of the smoothed one from 16 s on (1.4 deg at most measured),
    the smoothed yaw std is below 1 deg."""
    _, r, res = walk
    tv = np.asarray(res["KF_tv"])
    ys, yk = np.asarray(res["sav_yaw_smooth"]), np.asarray(res["sav_yaw_KF_u"])
    off = math.degrees(math.remainder(ys[0] - math.radians(r.initial_yaw_deg), 2 * math.pi))
    assert 15.0 < off < 30.0                                           # 23.4 deg
    m = tv > 16.0
    assert np.degrees(np.abs(np.remainder(yk[m] - ys[m] + np.pi, 2 * np.pi) - np.pi)).max() < 3.0
    assert math.degrees(float(np.asarray(res["sav_std_yaw_smooth"]).max())) < 1.0


@pytest.mark.parametrize("length", [15, 30, 60])
def test_peer_outage_windows(walk, tmp_path, length):
    """The peer's walk test: GNSS withheld in its windows, scored against the withheld fixes.
    The smoother below the case's bounds and the peer's velocity-matched figure, the real-time
    filter below the peer's forward filter; the real-time filter's error of the size of its own
    std."""
    wd, r, _ = walk
    tg = read_pos(POS).t_after(int(r.start_time))
    windows = OU.peer_windows(tg[0], tg[-1], length, **OU.PEER_WALK)
    assert len(windows) == N_WINDOWS[length]
    assert windows[0, 0] == pytest.approx(24.749)                      # 25 s after 17:30:39.749
    removed = OU.make_outage_workdir(wd, tmp_path / "out", windows)
    assert removed["posm"] > 0 and removed["velm"] > 0
    res = _estimate(tmp_path / "out")
    s = OU.score_outages(res, wd, windows, "smooth")
    k = OU.score_outages(res, wd, windows, "KF_u")
    assert s.n == {15: 121, 30: 120, 60: 240}[length]                  # all fixes (Q = 1)
    smooth_bound, kf_bound, (lo, hi) = BOUNDS[length]
    assert s.rms < smooth_bound and s.rms < PEER_SMOOTHED[length], s.rms
    assert k.rms < kf_bound and k.rms < PEER_FORWARD[length], k.rms
    assert s.rms < 0.6 * k.rms                                          # 0.16, 0.29, 0.28
    assert lo < k.rms / _own_std(res, windows) < hi, k.rms / _own_std(res, windows)


def _copy_workdir(wd: Path, dst: Path) -> Path:
    """A copy of the imported working directory without its results."""
    dst.mkdir()
    for p in wd.iterdir():
        if p.is_file():
            shutil.copy(p, dst / p.name)
    shutil.copytree(wd / "data", dst / "data", ignore=shutil.ignore_patterns("results*"))
    return dst


#: the rtk-drive example's NHC model (the car's std at the car's rate), with the walk's NHC point
CAR_NHC = {"std_w_NHC_y": 0.07, "std_w_NHC_z": 0.07, "NHC_rate_hz": 1}
#: measured with it: length -> (real-time RMS, smoothed RMS, real-time error / own std)
NHC_MEASURED = {15: (2.96, 1.24, 3.73), 30: (3.48, 2.32, 3.84), 60: (3.39, 3.29, 2.58)}


@pytest.mark.slow
def test_what_the_car_nhc_gives(walk, tmp_path):
    """Why the walk has its own NHC model: with the car's (std 0.07 m/s at 1 Hz) a walker's
    lateral velocity (0.21-0.26 m/s RMS at the body point) gives NHC innovations of RMS 2.2 and
    gated ones; the smoother gets worse (1.2 / 2.3 / 3.3 m against 0.20 / 0.56 / 0.94 m with the
    walk's model; at 15 / 30 s above the peer's velocity-matched 0.29 / 1.46 m) and the filter
    over-confident (error / own std 2.6-3.8, outside the chi-square band at 15 and 30 s).  The
    bounds: the measured values x1.5 / 1.5."""
    wd = _copy_workdir(walk[0], tmp_path / "nhc")
    set_keys(wd / "estimator.ini", **CAR_NHC)
    r = walk[1]
    res = _estimate(wd)
    rms = OU.innovation_rms(res)
    assert 1.6 < rms["NHC"] < 3.3                                       # 2.21
    assert np.asarray(res["sav_innov_rejected_NHC"]).shape[0] > 10     # 23
    assert math.sqrt(np.mean(_fix_errors(wd, res, "smooth", 1) ** 2)) < 0.04
    tg = read_pos(POS).t_after(int(r.start_time))
    for length, (kf, sm, ratio) in NHC_MEASURED.items():
        windows = OU.peer_windows(tg[0], tg[-1], length, **OU.PEER_WALK)
        out = tmp_path / f"out{length}"
        OU.make_outage_workdir(wd, out, windows)
        res = _estimate(out)
        s = OU.score_outages(res, wd, windows, "smooth")
        k = OU.score_outages(res, wd, windows, "KF_u")
        assert kf / 1.5 < k.rms < kf * 1.5, (length, k.rms)
        assert sm / 1.5 < s.rms < sm * 1.5, (length, s.rms)
        assert k.rms / _own_std(res, windows) > ratio / 1.5 > BOUNDS[length][2][0]
        assert s.rms > BOUNDS[length][0]                                # worse than the walk's
        if length < 60:
            assert s.rms > PEER_SMOOTHED[length]


@pytest.mark.slow
def test_yaw_search_from_any_initial_yaw(walk, tmp_path):
    """With yaw_deg 150 deg off, the ordinary filter fails (decimetres against the fixes, fixes
    rejected); with yaw_search_hypotheses = 8 the run is the same as from the course (0.015 m
    from the fixes, 1 fix rejected, the run from the course none)."""
    wd, _, res0 = walk
    yaw0 = math.degrees(float(np.asarray(res0["sav_yaw_smooth"])[0]))
    out = {}
    for K in (1, 8):
        w = _copy_workdir(wd, tmp_path / f"K{K}")
        s = (w / "estimator.ini").read_text() + f"\nyaw_search_hypotheses = {K}\n"
        (w / "estimator.ini").write_text(s)
        set_keys(w / "estimator.ini", yaw_deg=f"{yaw0 - 150.0:.4f}")
        res = _estimate(w)
        h = _fix_errors(w, res, "smooth", 1)
        out[K] = (math.sqrt(np.mean(h ** 2)), np.asarray(res["sav_innov_rejected_posm"]).shape[0])
    assert out[1][0] > 0.2 and out[1][1] > 50                          # 0.27 m, 159 rejected
    assert out[8][0] < 0.04 and out[8][1] <= 2                         # 0.015 m, 1 rejected
