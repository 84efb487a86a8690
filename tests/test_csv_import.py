"""``navlab-preproc --import csv``: the column map, bad rows, units and time systems on small
hand-written exports (tests/data/csv/), and a simulated AUV run written as an INS/DVL CSV set
(tests/csv_helpers.py) through preproc and the estimator, against the HUGIN raw-log path on the
same logs and against the simulator's truth."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from csv_helpers import make_csv_run
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.config import PreprocConfig
from navlab.core.config.base import key_specs, write_config
from navlab.core.errors import ConfigError, DataFileError
from navlab.preproc.csv_table import read_csv_log, split_columns
from navlab.sensors import files as sensor_files

DATA = Path(__file__).parent / "data" / "csv"
T0 = 1752003258          # 2025-07-08 19:34:18 UTC (datetime), = GPST 1752003276


def _cfg(**kw) -> PreprocConfig:
    v = {k: s.template_value for k, s in key_specs(PreprocConfig).items()}
    v.update(kw)
    return PreprocConfig(**v)


INS = dict(csv_IMU_file=str(DATA / "ins_imu.csv"), csv_IMU_header_lines=2,
           csv_IMU_time_columns="Date, Time", csv_IMU_time_format="%d/%m/%Y %H:%M:%S.%f",
           csv_IMU_gyro_columns="Rot X (deg/s), Rot Y (deg/s), Rot Z (deg/s)",
           csv_IMU_gyro_unit="deg/s", csv_IMU_acc_columns="6 7 8", csv_IMU_acc_unit="m/s^2")
GNSS = dict(csv_posm_file=str(DATA / "gnss_gpst.csv"), csv_posm_header_lines=2,
            csv_posm_time_columns="t_gpst", csv_posm_time_system="gpst",
            csv_posm_columns="lat_deg lon_deg", csv_posm_std_column="hstd_m",
            csv_posm_height_column="h_m", csv_posm_velocity_columns="vn_mps, ve_mps")
DVL = dict(csv_DVL_file=str(DATA / "dvl_rdi.csv"), csv_DVL_time_columns="SOW",
           csv_DVL_time_system="gps_sow", csv_gps_week=2374,
           csv_DVL_columns="BtVel X (mm/s), BtVel Y (mm/s), BtVel Z (mm/s)",
           csv_DVL_unit="mm/s", csv_DVL_status_column="Good Beams", csv_DVL_status_min=3,
           csv_DVL_fom_column="FOM (mm/s)", csv_DVL_fom_max_mps=0.05)
DEPTH = dict(csv_depthm_file=str(DATA / "depth_rel_ms.txt"), csv_depthm_header_lines=0,
             csv_depthm_time_columns=1, csv_depthm_time_system="relative",
             csv_depthm_time_unit="ms", csv_depthm_column=2,
             csv_relative_time_origin_unix=T0 + 0.25)
HRP = dict(csv_cmps_file=str(DATA / "hrp_rad.txt"), csv_cmps_delimiter="space",
           csv_cmps_time_columns="time", csv_cmps_column="heading",
           csv_cmps_roll_column="roll", csv_cmps_pitch_column="pitch", csv_cmps_unit="rad")


def test_split_columns():
    assert split_columns("a, b ,c", 3) == ["a", "b", "c"]
    assert split_columns("gx gy gz", 3) == ["gx", "gy", "gz"]
    assert split_columns("Good Beams", 1) == ["Good Beams"]
    assert split_columns("[4 5 6]", 3) == ["4", "5", "6"]
    assert split_columns("Date, Time") == ["Date", "Time"]


def test_ins_export_text_times_and_bad_rows(tmp_path):
    cfg = _cfg(**INS)
    lg = read_csv_log(cfg, tmp_path, "IMU", {"gyro": ("csv_IMU_gyro_columns", 3, True),
                                             "acc": ("csv_IMU_acc_columns", 3, True)})
    # truncated (6), NaN (7) and an unparsable time (9) skipped with file:line
    assert [(i.kind, i.line) for i in lg.issues] == [("columns", 6), ("garbage", 7),
                                                     ("garbage", 9)]
    assert "ins_imu.csv:9: garbage" in str(lg.issues[2]) and "19:34:1x.060" in str(lg.issues[2])
    assert lg.line.tolist() == [3, 4, 5, 8, 10, 11, 12, 13, 14, 15]
    assert int(lg.sec[0]) == T0
    assert lg.t_after(T0)[:4] == pytest.approx([0.0, 0.01, 0.02, 0.05], abs=1e-9)
    assert lg.values["gyro"][0].tolist() == [0.1, -0.2, 0.3]
    assert lg.values["acc"][0].tolist() == [0.01, 0.02, -9.81]


def test_negated_columns_turn_a_left_handed_frame(tmp_path):
    """``-name`` / ``-number`` read the column negated (a left-handed IMU frame); a header
    name that itself starts with '-' is still that column; a time column cannot be negated."""
    cols = {"gyro": ("csv_IMU_gyro_columns", 3, True), "acc": ("csv_IMU_acc_columns", 3, True)}
    cfg = _cfg(**dict(INS, csv_IMU_gyro_columns="Rot X (deg/s), -Rot Y (deg/s), Rot Z (deg/s)",
                      csv_IMU_acc_columns="6 -7 8"))
    lg = read_csv_log(cfg, tmp_path, "IMU", cols)
    assert lg.values["gyro"][0].tolist() == [0.1, 0.2, 0.3]
    assert lg.values["acc"][0].tolist() == [0.01, -0.02, -9.81]
    p = tmp_path / "minus.csv"
    p.write_text("t,-a,b\n0,1,2\n1,3,4\n")
    one = {"v": ("csv_DVL_columns", 3, True)}
    lg = read_csv_log(_cfg(**INS, csv_DVL_file=str(p), csv_DVL_time_columns="t",
                           csv_DVL_time_system="relative", csv_DVL_columns="-a, -b, b"),
                      tmp_path, "DVL", one)
    assert lg.values["v"].tolist() == [[1.0, -2.0, 2.0], [3.0, -4.0, 4.0]]
    with pytest.raises(ConfigError, match="time column cannot be negated") as e:
        read_csv_log(_cfg(**INS, csv_DVL_file=str(p), csv_DVL_time_columns="-b",
                          csv_DVL_time_system="relative", csv_DVL_columns="b,b,b"),
                     tmp_path, "DVL", one)
    assert e.value.key == "csv_DVL_time_columns"


def test_time_systems_units_and_rows(tmp_path):
    cfg = _cfg(**INS, **GNSS, **DVL, **DEPTH, **HRP)
    g = read_csv_log(cfg, tmp_path, "posm", {"ll": ("csv_posm_columns", 2, True)})
    # GPST times of a UTC run: 18 s earlier; the half row (line 6) is skipped
    assert g.t_after(T0).tolist() == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert [(i.kind, i.line) for i in g.issues] == [("columns", 6)]
    v = read_csv_log(cfg, tmp_path, "DVL", {"v": ("csv_DVL_columns", 3, True)})
    assert v.t_after(T0).tolist() == pytest.approx(np.arange(6) * 0.5)   # week 2374 + SOW
    d = read_csv_log(cfg, tmp_path, "depthm", {"z": ("csv_depthm_column", 1, True)})
    assert d.t_after(T0).tolist() == pytest.approx([0.25, 0.75, 1.25, 2.25])
    assert [(i.kind, i.line) for i in d.issues] == [("garbage", 4)]
    c = read_csv_log(cfg, tmp_path, "cmps", {"h": ("csv_cmps_column", 1, True)})
    assert c.values["h"][:, 0].tolist() == pytest.approx([1.5707963268, 1.5717963268,
                                                          1.5727963268])
    # a GPST IMU makes the run GPST: UTC logs are then 18 s later
    cfg2 = _cfg(**dict(INS, csv_IMU_time_system="gpst"), **DEPTH)
    d2 = read_csv_log(cfg2, tmp_path, "depthm", {"z": ("csv_depthm_column", 1, True)})
    assert d2.t_after(T0).tolist() == pytest.approx([18.25, 18.75, 19.25, 20.25])


def test_gps_week_rollover(tmp_path):
    p = tmp_path / "w.csv"
    p.write_text("sow,v\n604799.0,1\n604799.5,2\n0.0,3\n0.5,4\n")
    cfg = _cfg(**INS, csv_DVL_file=str(p), csv_DVL_time_columns="sow",
               csv_DVL_time_system="gps_sow", csv_gps_week=2000, csv_DVL_columns="v,v,v",
               csv_IMU_time_system="gps_sow")
    lg = read_csv_log(cfg, tmp_path, "DVL", {"v": ("csv_DVL_columns", 3, True)})
    t = lg.sec + lg.frac - (315964800 + 2000 * 604800)
    assert t.tolist() == pytest.approx([604799.0, 604799.5, 604800.0, 604800.5])


def test_column_map_errors_name_the_key(tmp_path):
    write_config(_cfg(**dict(INS, csv_IMU_gyro_columns="Rot X (deg/s), Rot Y, Rot Z")),
                 tmp_path / "preproc.ini")
    from navlab.core.config import load_config
    cfg = load_config(PreprocConfig, tmp_path)
    with pytest.raises(ConfigError, match="did you mean 'Rot Y \\(deg/s\\)'") as e:
        read_csv_log(cfg, tmp_path, "IMU", {"g": ("csv_IMU_gyro_columns", 3, True)})
    assert e.value.key == "csv_IMU_gyro_columns" and e.value.line is not None
    bad = [dict(INS, csv_IMU_time_system="tai"), dict(INS, csv_IMU_delimiter="#"),
           dict(INS, csv_IMU_time_unit="min"), dict(INS, csv_IMU_file="nope.csv"),
           dict(INS, csv_IMU_gyro_columns="1 2"), dict(INS, csv_IMU_gyro_columns="1 2 99"),
           dict(INS, csv_IMU_header_lines=0)]
    keys = ["csv_IMU_time_system", "csv_IMU_delimiter", "csv_IMU_time_unit", "csv_IMU_file",
            "csv_IMU_gyro_columns", "csv_IMU_gyro_columns", "csv_IMU_time_columns"]
    for kw, key in zip(bad, keys):
        with pytest.raises(ConfigError) as e:
            read_csv_log(_cfg(**kw), tmp_path, "IMU", {"g": ("csv_IMU_gyro_columns", 3, True)})
        assert e.value.key == key, kw
    empty = tmp_path / "empty.csv"
    empty.write_text("Date;Time;a\nx;y;z\n")
    with pytest.raises(DataFileError, match="no valid row"):
        read_csv_log(_cfg(**dict(INS, csv_IMU_file=str(empty), csv_IMU_header_lines=1,
                                 csv_IMU_gyro_columns="a,a,a")), tmp_path, "IMU",
                     {"g": ("csv_IMU_gyro_columns", 3, True)})


def _workdir(tmp_path, **kw) -> Path:
    wd = tmp_path / "wd"
    (wd / "data").mkdir(parents=True)
    write_config(_cfg(use_entire_interval_first_time=1, use_entire_interval_second_time=1,
                      decimate_depthm=0, decimate_cmps=0, skip_wildpoint_edit=1, **kw),
                 wd / "preproc.ini")
    return wd


def test_fixture_set_through_preproc(tmp_path):
    """All five fixture logs: rows, units, the DVL drops, the IMU ordering and mounting."""
    from navlab.preproc.run import run_preproc
    wd = _workdir(tmp_path, **INS, **GNSS, **DVL, **DEPTH, **HRP,
                  IMU_orientation_roll_deg=180.0, wp_posm_velocity_limit=50,
                  std_w_GPS_fxd_x=0.0, std_w_GPS_fxd_y=0.0, wht_part_GPS=1.0,
                  col_part_GPS=0.0)
    r = run_preproc(wd, import_format="csv", batch=True, quiet=True)
    d = wd / "data"
    assert D.read_start_time(d) == (float(T0), True)      # the first interval starts at T0
    log = (wd / "preproc_log.txt").read_text()
    # repeated stamp dropped; of the two stamps out of order one is repaired to its
    # neighbours' mean (IMU rows are not dropped for their time alone, docs/raw-logs.md)
    assert "ins_imu.csv:11: duplicate" in log and "ins_imu.csv:10: repaired" in log
    assert "ins_imu.csv:6: columns" in log
    imu = sensor_files.read_sensor(d, "IMU")
    assert len(imu) == 8 and imu.tv[0] == pytest.approx(0.01)
    dt = np.diff(imu.tv)
    w = imu.values["sav_delta_theta_gyro_m"][1:] / dt[:, None]
    f = imu.values["sav_delta_v_acc_m"][1:] / dt[:, None]
    # roll 180 deg: y and z change sign
    np.testing.assert_allclose(w, np.radians([0.1, 0.2, -0.3]) * np.ones((7, 1)), rtol=1e-9)
    np.testing.assert_allclose(f, [[0.01, -0.02, 9.81]] * 7, rtol=1e-9)
    dvl = sensor_files.read_sensor(d, "DVL")
    assert dvl.tv.tolist() == pytest.approx([0.0, 0.5, 2.5])
    assert "DVL: 2 row(s) with status below 3 dropped" in log
    assert "DVL: 1 row(s) with figure of merit above 0.05 m/s dropped" in log
    # at the IMU: v - omg x l, l = the template's DVL minus IMU lever arm, omg the gyro rate
    # (the Earth rate, 7e-5 rad/s, is below the 1e-4 m/s tolerance on this 0.46 m arm)
    lever = np.array([-3.355 + 3.620, 0.0, 0.456 - 0.076])
    expect = np.array([1.5, 0.01, -0.005]) - np.cross(np.radians([0.1, 0.2, -0.3]), lever)
    np.testing.assert_allclose(dvl.values["sav_v_EB_B_DVL_m"][0], expect, atol=1e-4)
    z = sensor_files.read_sensor(d, "depthm")               # the depth log wins over the GNSS height
    # at the IMU: the template's depth sensor is 0.208 m below it (roll/pitch ~1 deg: 3 mm)
    assert z.values["sav_z_depthm_m"].tolist() == pytest.approx(
        np.array([50.0, 50.1, 50.2, 50.4]) - 0.208, abs=0.005)
    cm = sensor_files.read_sensor(d, "cmps")
    assert cm.values["sav_yaw_north_cmps_m"][0] == pytest.approx(math.pi / 2, abs=1e-6)
    q = D.read_est_quality(wd / "posm_est_quality.txt", 4, 2)
    np.testing.assert_allclose(q.std_w, 0.02)    # the std column through the own-GPS keys
    assert r.counts == {"IMU": 8, "cmps": 3, "depthm": 4, "DVL": 3, "posm": 4}
    assert math.isnan(r.initial_yaw_deg)         # a compass: navlab-init gives the yaw


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(0, 14), st.sampled_from(
    ["cut", "garbage", "blank", "dup", "bytes"])), max_size=6))
def test_damaged_exports_never_lose_good_rows(tmp_path, damage):
    """Any damage to the INS export: only DataFileError, the untouched good rows all kept."""
    lines = (DATA / "ins_imu.csv").read_bytes().split(b"\n")
    touched = set()
    for i, kind in damage:
        i = min(i + 2, len(lines) - 1)        # data lines only
        touched.add(i)
        if kind == "cut":
            lines[i] = lines[i][:len(lines[i]) // 2]
        elif kind == "garbage":
            lines[i] = lines[i].replace(b"0.100", b"0,1x0")
        elif kind == "blank":
            lines[i] = b""
        elif kind == "dup":
            lines[i] = lines[i] + b";extra"
        else:
            lines[i] = b"\xff\xfe" + lines[i]
    p = tmp_path / "d.csv"
    p.write_bytes(b"\n".join(lines))
    cfg = _cfg(**dict(INS, csv_IMU_file=str(p)))
    try:
        lg = read_csv_log(cfg, tmp_path, "IMU", {"g": ("csv_IMU_gyro_columns", 3, True)})
    except DataFileError:
        return
    good = {3, 4, 5, 8, 10, 11, 12, 13, 14, 15} - {i + 1 for i in touched}
    assert good <= set(lg.line.tolist())
    assert len(lg) + len(lg.issues) <= 15


# --------------------------------------------------------------- simulated AUV, end to end ----
@pytest.fixture(scope="module")
def auv(tmp_path_factory):
    from navlab.preproc.run import run_preproc
    root = tmp_path_factory.mktemp("csvrun")
    sim, raw, real, wd, info = make_csv_run(root)
    res_csv = run_preproc(wd, import_format="csv", batch=True, quiet=True)
    run_preproc(real, batch=True, quiet=True)
    return sim, real, wd, info, res_csv


def _smoothed_error(wd, sim):
    from navlab.estimator.run import run_estimator
    from navlab.core.results import load_results
    run_estimator(wd, quiet=True, plot=False)
    res = load_results(wd)
    truth = D.read_matrix(sim / "data" / "true_position.txt", 4)
    t = np.asarray(res["KF_tv"])
    n_true = nvector.lat_long2n_E(np.interp(t, truth[:, 0], truth[:, 1]),
                                  np.interp(t, truth[:, 0], truth[:, 2]))
    p = nvector.n_EA_E_and_n_EB_E2p_AB_N(n_true, np.asarray(res["sav_n_E_smooth"]))
    std = np.hypot(res["sav_std_north_smooth"], res["sav_std_east_smooth"])
    return np.hypot(p[:, 0], p[:, 1]), std, res


def test_csv_run_matches_the_raw_log_path(auv):
    """The same sensor logs as CSV exports and as HUGIN raw logs give the same D.2 files
    (the IMU rates are stamped at the middle of the raw increments, so its times differ)."""
    sim, real, wd, info, res = auv
    assert res.counts["IMU"] == info["counts"]["phins_imu.csv"] - 1
    assert D.read_start_time(wd / "data") == D.read_start_time(real / "data")
    tol = {"sav_z_depthm_m": 1e-9, "sav_v_EB_B_DVL_m": 1e-3, "sav_yaw_north_cmps_m": 1e-9,
           "sav_n_E_posm_m": 1e-12}
    for s in ("depthm", "DVL", "cmps", "posm"):
        a, b = sensor_files.read_sensor(real / "data", s), sensor_files.read_sensor(wd / "data", s)
        ia = np.searchsorted(a.tv, b.tv - 1e-6)
        np.testing.assert_allclose(a.tv[ia], b.tv, atol=1e-6)
        for stem, va in a.values.items():
            dd = np.asarray(b.values[stem]) - np.asarray(va)[ia]
            if "yaw" in stem:
                dd = (dd + np.pi) % (2 * np.pi) - np.pi
            assert np.abs(dd).max() < tol[stem], s
    # the DVL rows the export marked bad (2 beams, FOM 80 mm/s) are the ones missing
    a, b = sensor_files.read_sensor(real / "data", "DVL"), sensor_files.read_sensor(wd / "data", "DVL")
    missing = np.setdiff1d(np.round(a.tv, 6), np.round(b.tv, 6))
    assert np.allclose(np.sort(missing), np.sort(info["dropped_DVL_times"] - 1234567890))
    # IMU: the integrated angles agree to the trapezoid's error on the 100 Hz samples
    ia, ib = sensor_files.read_sensor(real / "data", "IMU"), sensor_files.read_sensor(wd / "data", "IMU")
    ca = np.cumsum(ia.values["sav_delta_theta_gyro_m"], axis=0)
    cb = np.cumsum(ib.values["sav_delta_theta_gyro_m"], axis=0)
    cb_at_a = np.column_stack([np.interp(ia.tv, ib.tv, cb[:, j]) for j in range(3)])
    drift = (cb_at_a - ca)[100:-100] - (cb_at_a - ca)[100]
    assert np.abs(drift).max() < 2e-5              # rad over 120 s
    assert not (wd / "posm_est_quality.txt").exists()   # no std column: estimator.ini's model


def test_csv_run_estimates_the_truth(auv):
    sim, real, wd, _, _ = auv
    e, std, res = _smoothed_error(wd, sim)
    e_ref, _, _ = _smoothed_error(real, sim)
    rms, rms_ref = math.sqrt(np.mean(e ** 2)), math.sqrt(np.mean(e_ref ** 2))
    assert rms < 3.0 and abs(rms - rms_ref) < 0.1          # measured 1.61 vs 1.60 m
    assert np.mean(e < 3 * std) > 0.99
    from navlab.preproc.outages import innovation_rms
    for sensor, val in innovation_rms(res).items():
        assert 0.7 < val < 1.3, sensor


def test_no_imu_log_is_one_error(tmp_path, capsys):
    from navlab.cli import main_preproc
    wd = _workdir(tmp_path)
    assert main_preproc(["-C", str(wd), "--import", "csv", "--batch"]) == 2
    err = capsys.readouterr().err
    assert "csv_IMU_file" in err and "preproc.ini" in err
    assert not any((wd / "data").iterdir())
