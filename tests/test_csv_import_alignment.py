"""Alignment at any speed (import side): the suggested initial yaw of ``--import rtklib`` and
``--import csv`` for a walking-speed data set (1.4 m/s), from the .pos velocity columns or from
position differences; the position-difference velocity against exact kinematics (nvector).

The synthetic walk: 10 s standing, then 2 s accelerating at 0.7 m/s^2 along a constant heading
of 60 deg, then 1.4 m/s; the body level; the IMU measures f_B = [a, 0, -g] and the Earth rate
(the Coriolis and transport terms, < 2e-4 m/s^2, are left out); GNSS at 4 Hz with 1 cm noise.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np
import pytest

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.config import PreprocConfig
from navlab.core.config.base import key_specs, write_config
from navlab.core.earth import OMEGA_IE, normal_gravity, radii_of_curvature
from navlab.preproc import importer as IM
from navlab.core.rotation import zyx2R
from navlab.sensors import files as sensor_files

LAT0, LON0, H0 = 59.9, 10.7, 120.0
HEADING = 60.0
T_START = 1752003261.0


def _walk(t):
    """Along-track distance [m] and speed [m/s] at t [s after the start]."""
    a, t1, t2 = 0.7, 10.0, 12.0
    s = np.where(t < t1, 0.0, np.where(t < t2, 0.5 * a * (t - t1) ** 2,
                                       0.5 * a * (t2 - t1) ** 2 + 1.4 * (t - t2)))
    v = np.where(t < t1, 0.0, np.where(t < t2, a * (t - t1), 1.4))
    return s, v


def _track(t, rng):
    s, v = _walk(t)
    psi = math.radians(HEADING)
    R_M, R_N = radii_of_curvature(math.sin(math.radians(LAT0)) ** 2)
    north = s * math.cos(psi) + 0.01 * rng.standard_normal(t.size)
    east = s * math.sin(psi) + 0.01 * rng.standard_normal(t.size)
    lat = LAT0 + np.degrees(north / (R_M + H0))
    lon = LON0 + np.degrees(east / ((R_N + H0) * math.cos(math.radians(LAT0))))
    return lat, lon, v * math.cos(psi), v * math.sin(psi)


def _imu_rows(t):
    _, v = _walk(t)
    a = np.gradient(v, t)
    g = normal_gravity(math.sin(math.radians(LAT0)) ** 2, -H0)
    R_NB = zyx2R(math.radians(HEADING), 0.0, 0.0)
    lat = math.radians(LAT0)
    w_B = np.asarray(R_NB).T @ (OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)]))
    return [(tk, ak, 0.0, -g, *w_B) for tk, ak in zip(t, a)]


def _pos_file(path, with_velocity: bool, rng):
    t = np.arange(0.5, 40.0, 0.25)
    lat, lon, vn, ve = _track(t, rng)
    hdr = "%  GPST            latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) " \
          "sdne(m) sdeu(m) sdun(m) age(s) ratio"
    hdr += " vn(m/s) ve(m/s) vu(m/s)" if with_velocity else ""
    lines = [hdr]
    for k, tk in enumerate(t):
        d = datetime.fromtimestamp(T_START + tk, tz=timezone.utc)
        vel = f" {vn[k]:.4f} {ve[k]:.4f} 0.0000" if with_velocity else ""
        lines.append(f"{d:%Y/%m/%d %H:%M:%S}.{int(round((tk % 1) * 1000)):03d} {lat[k]:.10f} "
                     f"{lon[k]:.10f} {H0:.4f} 1 20 0.01 0.01 0.02 0 0 0 0 0{vel}")
    path.write_text("\n".join(lines) + "\n")


def _imu_file(path, header="t_gpst_unix_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,"
              "gyro_y_radps,gyro_z_radps"):
    t = 0.3 + np.arange(0, 40.0, 0.01)
    rows = [header] + [f"{T_START + r[0]:.4f}," + ",".join(f"{x:.10g}" for x in r[1:])
                       for r in _imu_rows(t)]
    path.write_text("\n".join(rows) + "\n")


def _cfg(**kw):
    v = {k: s.template_value for k, s in key_specs(PreprocConfig).items()}
    v.update(kw)
    return PreprocConfig(**v)


def test_velocity_from_positions_is_exact_for_a_straight_line():
    # nvector as the oracle: a great-circle-free check, points 1 s apart along constant north
    # and east velocity in the local frame of the first point
    t = np.arange(0.0, 10.0, 1.0)
    n0 = nvector.lat_long2n_E(math.radians(LAT0), math.radians(LON0))
    R_EN = nvector.n_E2R_EN(n0[None])[0]
    p0 = nvector.n_EB_E2p_EB_E(n0[None], -H0)[0]
    v_N = np.array([1.2, -0.7, 0.0])
    p = p0 + (t[:, None] * v_N) @ R_EN.T
    n, z = nvector.p_EB_E2n_EB_E(p)
    lat, lon = nvector.n_E2lat_long(n)
    v = IM.velocity_from_positions(t, lat, lon, -np.asarray(z))
    # along 10 m the local frames of neighbouring points turn by 1.6e-6 rad: 2e-6 m/s
    np.testing.assert_allclose(v[:, :2], v_N[:2] * np.ones((t.size, 1)), atol=1e-5)
    assert np.abs(v[:, 2]).max() < 1e-5


@pytest.mark.parametrize("with_velocity", [True, False])
def test_rtklib_walk_gets_a_suggested_yaw(tmp_path, with_velocity):
    rng = np.random.default_rng(2)
    imu, pos = tmp_path / "imu.csv", tmp_path / "walk.pos"
    _imu_file(imu)
    _pos_file(pos, with_velocity, rng)
    write_config(_cfg(ZUPT_detect_speed_mps=0.2, IMU_gyro_bias_from_static=1,
                      std_w_GPS_fxd_x=0.01, std_w_GPS_fxd_y=0.01), tmp_path / "preproc.ini")
    r = IM.run_import(tmp_path, imu, pos, quiet=True)
    assert r.initial_yaw_deg == pytest.approx(HEADING, abs=1.5)
    assert 11.2 < r.initial_yaw_t < 11.8     # the first epoch above 1 m/s (11.43 s): 11.5 s
    y = D.read_matrix(tmp_path / "data" / IM.YAW_FILE)
    assert y.shape == (1, 3) and math.degrees(y[0, 1]) == pytest.approx(r.initial_yaw_deg)
    assert math.degrees(y[0, 2]) == pytest.approx(1.0, abs=0.5)   # the 1 deg floor
    log = (tmp_path / "preproc_log.txt").read_text()
    assert ("position differences" in log) != with_velocity
    # the old fixed 3 m/s: no suggestion for a walk, and the earlier file is removed
    write_config(_cfg(yaw_init_speed_mps=3.0), tmp_path / "preproc.ini")
    r = IM.run_import(tmp_path, imu, pos, quiet=True)
    assert math.isnan(r.initial_yaw_deg) and not (tmp_path / "data" / IM.YAW_FILE).exists()
    assert "never exceeds yaw_init_speed_mps = 3 m/s" in (tmp_path /
                                                          "preproc_log.txt").read_text()


def test_csv_walk_without_compass(tmp_path):
    """IMU + GNSS CSV, no velocity columns: ZUPT from the position-difference speed, the
    suggested yaw, and the lever arm along the GNSS course."""
    from navlab.preproc.run import run_preproc
    rng = np.random.default_rng(4)
    _imu_file(tmp_path / "imu.csv", "time,ax,ay,az,gx,gy,gz")
    t = np.arange(0.5, 40.0, 0.25)
    lat, lon, _, _ = _track(t, rng)
    rows = ["time,lat,lon,h"] + [f"{T_START + a:.3f},{b:.10f},{c:.10f},{H0:.3f}"
                                 for a, b, c in zip(t, lat, lon)]
    (tmp_path / "gnss.csv").write_text("\n".join(rows) + "\n")
    write_config(_cfg(
        csv_IMU_file="imu.csv", csv_IMU_time_columns="time", csv_IMU_gyro_columns="gx gy gz",
        csv_IMU_acc_columns="ax ay az", csv_posm_file="gnss.csv", csv_posm_time_columns="time",
        csv_posm_columns="lat lon", csv_posm_height_column="h",
        ZUPT_detect_speed_mps=0.2, IMU_gyro_bias_from_static=1, wp_posm_velocity_limit=20,
        use_entire_interval_first_time=1, use_entire_interval_second_time=1,
        decimate_depthm=0, decimate_cmps=0, skip_wildpoint_edit=1,
        p_Bref_BIMU_Bx=0.0, p_Bref_BIMU_By=0.0, p_Bref_BIMU_Bz=0.0,
        p_Bref_Bposm_Bx=0.3, p_Bref_Bposm_By=0.0, p_Bref_Bposm_Bz=0.0,
        p_Bref_Bdepthm_Bx=0.3, p_Bref_Bdepthm_By=0.0, p_Bref_Bdepthm_Bz=0.0),
        tmp_path / "preproc.ini")
    (tmp_path / "data").mkdir()
    r = run_preproc(tmp_path, import_format="csv", batch=True, quiet=True)
    assert r.initial_yaw_deg == pytest.approx(HEADING, abs=1.5)
    z = D.read_intervals(tmp_path / "ZUPT_intervals.txt")
    assert z.shape == (1, 2) and z[0, 1] == pytest.approx(10.0, abs=0.6)   # the start still
    # the antenna is 0.3 m ahead of the IMU: once walking, the IMU fix is 0.3 m behind it
    P = sensor_files.read_sensor(tmp_path / "data", "posm")
    moving = P.tv > 13
    ne = nvector.n_EA_E_and_n_EB_E2p_AB_N(
        nvector.lat_long2n_E(np.radians(lat[1:-1]), np.radians(lon[1:-1]))[moving[1:-1]],
        P.values["sav_n_E_posm_m"][1:-1][moving[1:-1]])
    along = ne[:, 0] * math.cos(math.radians(HEADING)) + ne[:, 1] * math.sin(math.radians(
        HEADING))
    assert np.median(along) == pytest.approx(-0.3, abs=0.01)
    dep = sensor_files.read_sensor(tmp_path / "data", "depthm")
    assert np.allclose(dep.values["sav_z_depthm_m"], -H0, atol=1e-6)
