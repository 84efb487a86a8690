"""``--import csv`` writes the GNSS velocity velm (``rtk_velocity = 1``): north, east and a
vertical column (up or down), optional std columns, moved to the IMU as ``--import rtklib`` does.

The synthetic walk of tests/test_csv_import_alignment.py (10 s standing, then 1.4 m/s along a
constant heading of 60 deg) with the antenna 0.3 m ahead of the IMU and the gyros reading a
constant 0.5 rad/s about z (the track's course stays constant: only the lever-arm term sees it).
Expected, by hand: ``v_IMU = v_ant - R_NB (omg_B x l)`` with ``omg_B x l = [0, 0.15, 0]`` m/s
in B and R_NB the heading of the course, i.e. 0.15 m/s * [-sin 60, cos 60, 0] in N.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_csv_import_alignment import HEADING, T_START, _cfg, _imu_rows, _track

from navlab.core import datafiles as D
from navlab.core.config.base import write_config
from navlab.core.errors import ConfigError
from navlab.preproc.run import run_preproc
from navlab.sensors import files as sensor_files

W_Z = 0.5            # rad/s: the gyro z reading added to the walk's Earth rate
L_X = 0.3            # m: the antenna ahead of the IMU
V_UP = 0.05          # m/s: a constant vertical velocity in the GNSS log (up)


def _write_logs(tmp_path, vertical: str):
    t_i = 0.3 + np.arange(0, 40.0, 0.01)
    rows = ["time,ax,ay,az,gx,gy,gz"] + [
        f"{T_START + r[0]:.4f}," + ",".join(f"{x:.10g}" for x in (*r[1:6], r[6] + W_Z))
        for r in _imu_rows(t_i)]
    (tmp_path / "imu.csv").write_text("\n".join(rows) + "\n")
    t = np.arange(0.5, 40.0, 0.25)
    lat, lon, vn, ve = _track(t, np.random.default_rng(5))
    sign = 1.0 if vertical == "vu" else -1.0
    rows = [f"time,lat,lon,h,vn,ve,{vertical},sdvn,sdve,sdvv"] + [
        f"{T_START + a:.3f},{b:.10f},{c:.10f},120.0,{d:.4f},{e:.4f},{sign * V_UP:.4f},"
        f"0.03,0.04,0.05" for a, b, c, d, e in zip(t, lat, lon, vn, ve)]
    (tmp_path / "gnss.csv").write_text("\n".join(rows) + "\n")
    return t, vn, ve


def _ini(tmp_path, **kw):
    v = dict(csv_IMU_file="imu.csv", csv_IMU_time_columns="time",
             csv_IMU_gyro_columns="gx gy gz", csv_IMU_acc_columns="ax ay az",
             csv_posm_file="gnss.csv", csv_posm_time_columns="time",
             csv_posm_columns="lat lon", csv_posm_height_column="h",
             csv_posm_velocity_columns="vn ve", ZUPT_detect_speed_mps=0.2,
             IMU_gyro_bias_from_static=0, wp_posm_velocity_limit=20,
             use_entire_interval_first_time=1, use_entire_interval_second_time=1,
             decimate_depthm=0, decimate_cmps=0, skip_wildpoint_edit=1,
             p_Bref_BIMU_Bx=0.0, p_Bref_BIMU_By=0.0, p_Bref_BIMU_Bz=0.0,
             p_Bref_Bposm_Bx=L_X, p_Bref_Bposm_By=0.0, p_Bref_Bposm_Bz=0.0,
             p_Bref_Bdepthm_Bx=L_X, p_Bref_Bdepthm_By=0.0, p_Bref_Bdepthm_Bz=0.0)
    v.update(kw)
    write_config(_cfg(**v), tmp_path / "preproc.ini")
    (tmp_path / "data").mkdir(exist_ok=True)


@pytest.mark.parametrize("vertical, up", [("vu", 1), ("vd", 0)])
def test_csv_gnss_velocity_reaches_velm(tmp_path, vertical, up):
    t, vn, ve = _write_logs(tmp_path, vertical)
    _ini(tmp_path, rtk_velocity=1, csv_posm_vertical_velocity_column=vertical,
         csv_posm_vertical_velocity_up=up, csv_posm_velocity_std_columns="sdvn sdve sdvv",
         GNSS_vel_qlty2std_fctr=2.0, std_w_GNSS_vel_fxd=0.02)
    r = run_preproc(tmp_path, import_format="csv", batch=True, quiet=True)
    assert "still holds" not in (tmp_path / "preproc_log.txt").read_text()
    V = sensor_files.read_sensor(tmp_path / "data", "velm")
    P = sensor_files.read_sensor(tmp_path / "data", "posm")
    assert r.counts["posm"] == r.counts["velm"] == len(V.tv) == len(P.tv) == len(t)
    np.testing.assert_allclose(V.tv, P.tv)           # GNSS_vel_lag_s = 0
    v = V.values["sav_v_EB_N_velm_m"]
    psi = math.radians(HEADING)
    lever = 0.15 * np.array([-math.sin(psi), math.cos(psi)])
    moving = V.tv > 13.0                              # the course defined (> 1 m/s)
    np.testing.assert_allclose(v[moving, :2], np.column_stack([vn, ve])[moving] - lever,
                               atol=2e-4)             # the .4f rounding and the IMU's Earth rate
    # down, whatever the column; the Earth rate x the lever arm: 1e-5 m/s
    np.testing.assert_allclose(v[:, 2], -V_UP, atol=2e-5)
    q = D.read_matrix(tmp_path / "velm_est_quality.txt")
    assert q.shape == (len(t), 3)
    np.testing.assert_allclose(q[0], np.hypot(0.02, 2.0 * np.array([0.03, 0.04, 0.05])))


def test_csv_velocity_without_the_switch_or_the_vertical(tmp_path):
    """rtk_velocity = 0: no velm (the old behaviour); rtk_velocity = 1 without a vertical
    column: a warning and no velm; a vertical column without the horizontal ones: the key
    named."""
    _write_logs(tmp_path, "vu")
    _ini(tmp_path, csv_posm_vertical_velocity_column="vu")
    run_preproc(tmp_path, import_format="csv", batch=True, quiet=True)
    assert not (tmp_path / "data" / "velm_tv.txt").exists()
    _ini(tmp_path, rtk_velocity=1)
    run_preproc(tmp_path, import_format="csv", batch=True, quiet=True)
    assert not (tmp_path / "data" / "velm_tv.txt").exists()
    assert "no vertical velocity column" in (tmp_path / "preproc_log.txt").read_text()
    _ini(tmp_path, rtk_velocity=1, csv_posm_velocity_columns="",
         csv_posm_vertical_velocity_column="vu")
    with pytest.raises(ConfigError, match="csv_posm_vertical_velocity_column"):
        run_preproc(tmp_path, import_format="csv", batch=True, quiet=True)
