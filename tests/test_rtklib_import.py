"""Readers (RTKLIB .pos, IMU CSV + .tag) and the import glue on small synthetic files.

Independent references: Python's datetime for GPST calendar seconds, scipy's Rotation for the
mounting, analytic integrals for the increments, a flat-Earth metre-per-degree for the lever arm.
"""

import dataclasses
import gzip
import math
import shutil
import struct
from datetime import datetime, timezone

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.config import PreprocConfig, load_config
from navlab.core.config.base import key_specs, write_config
from navlab.core.errors import DataFileError, NavlabError
from navlab.preproc import importer as IM
from navlab.preproc import outages as OU
from navlab.preproc.imu_csv import G0, read_imu_raw_csv, read_imu_si_csv
from navlab.preproc.rtklib import gpst_calendar_seconds, read_pos

HDR = ("%  GPST            latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) "
       "sdne(m) sdeu(m) sdun(m) age(s) ratio vn(m/s) ve(m/s) vu(m/s) sdvn sdve sdvu sdvne "
       "sdveu sdvun\n")


def _pos_line(date, time, lat, lon, h, q=1, sd=0.01, vn=0.0, ve=0.0, vu=0.0):
    return (f"{date} {time} {lat:.9f} {lon:.9f} {h:.4f} {q} 20 {sd} {sd} {sd} 0 0 0 0 0 "
            f"{vn} {ve} {vu} 0.05 0.05 0.05 0 0 0\n")


def test_gpst_calendar_seconds_matches_datetime():
    sec, frac = gpst_calendar_seconds("2025/07/08", "19:34:18.499")
    ref = datetime(2025, 7, 8, 19, 34, 18, tzinfo=timezone.utc).timestamp()
    assert sec == int(ref) and frac == pytest.approx(0.499, abs=1e-12)
    with pytest.raises(ValueError):
        gpst_calendar_seconds("2025/13/08", "19:34:18")


def test_read_pos_skips_bad_lines_with_file_and_line(tmp_path):
    p = tmp_path / "a.pos"
    lines = ["% program   : RTKLIB\n", HDR,
             _pos_line("2025/07/08", "19:34:18.000", 40.1, -105.1, 1600.0),        # 3
             _pos_line("2025/07/08", "19:34:18.250", 40.1, -105.1, 1600.1, q=2),   # 4
             "2025/07/08 19:34:18.500 40.1 -105.1 16\n",                            # 5 truncated
             _pos_line("2025/07/08", "19:34:18.750", 40.1, -105.1, 1600.0).replace("1600.0000",
                                                                                   "x1600"),  # 6
             _pos_line("2025/07/08", "19:34:18.250", 40.1, -105.1, 1600.1),        # 7 duplicate
             _pos_line("2025/07/08", "19:34:17.000", 40.1, -105.1, 1600.1),        # 8 backwards
             _pos_line("2025/07/08", "19:34:19.000", 40.2, -105.2, 1601.0, vn=1.5, ve=-2.0),
             "\n"]
    p.write_text("".join(lines))
    s = read_pos(p)
    assert len(s) == 3
    assert [(i.kind, i.line) for i in s.issues] == [("columns", 5), ("garbage", 6),
                                                    ("duplicate", 7), ("backwards", 8)]
    assert "a.pos:5" in str(s.issues[0])
    assert s.Q.tolist() == [1, 2, 1]
    assert s.t_after(int(s.sec[0])).tolist() == pytest.approx([0.0, 0.25, 1.0])
    assert s.lat_deg[-1] == 40.2 and s.height[-1] == 1601.0
    assert s.v_NEU[-1].tolist() == [1.5, -2.0, 0.0]
    assert s.sd[0, :3].tolist() == [0.01, 0.01, 0.01]


def test_read_pos_week_tow_and_refusals(tmp_path):
    p = tmp_path / "w.pos"
    p.write_text(HDR.replace("GPST           ", "GPST  week tow ").replace(
        "%  GPST  week tow ", "%  GPST ") + "2374 243258.499 40.1 -105.1 1600 1 20 0.01 0.01 "
        "0.01 0 0 0 0 0 0 0 0 0 0 0 0 0 0\n")
    s = read_pos(p)
    ref = datetime(2025, 7, 8, 19, 34, 18, tzinfo=timezone.utc).timestamp()
    assert int(s.sec[0]) == int(ref) and s.frac[0] == pytest.approx(0.499, abs=1e-9)
    p.write_text("%  GPST x-ecef(m) y-ecef(m) z-ecef(m) Q ns\n")
    with pytest.raises(DataFileError, match="latitude"):
        read_pos(p)
    p.write_text(HDR.replace("GPST", "UTC ") + _pos_line("2025/07/08", "1:0:0", 1, 2, 3))
    with pytest.raises(DataFileError, match="GPST") as e:
        read_pos(p)
    assert e.value.line == 1
    p.write_text(_pos_line("2025/07/08", "1:0:0", 1, 2, 3))
    with pytest.raises(DataFileError, match="header"):
        read_pos(p)


def _write_tag(path, t0, ticks):
    sec = t0 - math.floor(t0)
    b = b"TIMETAG RTKLIB demo5".ljust(60, b"\0") + struct.pack("<IId", 1234, int(t0), sec)
    b += b"".join(struct.pack("<II", int(t), 7 * i) for i, t in enumerate(ticks))
    path.write_bytes(b)


def test_imu_readers(tmp_path):
    si = tmp_path / "imu.csv"
    si.write_text("t_gpst_unix_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,gyro_y_radps,"
                  "gyro_z_radps,imu_tick_ms\n"
                  "1752003261.85,1,2,3,0.1,0.2,0.3,5\n"
                  "1752003261.86,1,2,3,0.1,0.2\n"            # 3: truncated
                  "1752003261.87,1,2,nan,0.1,0.2,0.3,7\n"    # 4: NaN
                  "1752003261.85,1,2,3,0.1,0.2,0.3,8\n"      # 5: backwards/duplicate time
                  "1752003261.88,4,5,6,0.4,0.5,0.6,9\n")
    r = read_imu_si_csv(si)
    assert len(r) == 2 and [i.line for i in r.issues] == [3, 4, 5]
    assert r.f_S[1].tolist() == [4, 5, 6] and r.omg_S[1].tolist() == [0.4, 0.5, 0.6]
    assert r.t_after(1752003261).tolist() == pytest.approx([0.85, 0.88], abs=1e-6)
    raw = tmp_path / "raw.csv"
    raw.write_text("0.1,0.0\n"                                  # truncated first line
                   "0.0,0.0,1.0,0.0,0.0,90.0,1000\n"
                   "0.0,0.0,1.0,0.0,0.0,90.0,1010\n"
                   "0.0,0.0,1.0,0.0,0.0,90.0,2000\n"
                   "0.0,0.0,1.0,0.0")                           # truncated last line
    _write_tag(tmp_path / "raw.csv.tag", 1752003261.5, [3, 500, 1001])
    r = read_imu_raw_csv(raw)
    assert len(r) == 3 and [i.line for i in r.issues] == [1, 5]
    # ticks stretched: 1000 ms of IMU ticks span the 1.001 s of the last tag tick
    assert r.t_after(1752003261).tolist() == pytest.approx([0.5, 0.51001, 1.501], abs=1e-9)
    assert r.f_S[0, 2] == G0 and r.omg_S[0, 2] == pytest.approx(math.pi / 2)
    with pytest.raises(DataFileError, match="time-tag"):
        read_imu_raw_csv(raw, tmp_path / "imu.csv")


def _cfg(**kw):
    v = {k: s.template_value for k, s in key_specs(PreprocConfig).items()}
    v.update(kw)
    return PreprocConfig(**v)


def test_mounting_matches_scipy_and_levels_gravity():
    cfg = _cfg(IMU_orientation_roll_deg=180, IMU_orientation_yaw_deg=180, IMU_pitch_deg=-6.79,
               IMU_yaw_deg=5.35, IMU_roll_deg=1.0)
    R = IM.mounting_R_BS(cfg)
    ref = (Rotation.from_euler("ZYX", [5.35, -6.79, 1.0], degrees=True)
           * Rotation.from_euler("ZYX", [180, 0, 180], degrees=True)).as_matrix()
    assert np.allclose(R, ref, atol=1e-12)
    R0 = IM.mounting_R_BS(_cfg(IMU_orientation_roll_deg=180, IMU_orientation_yaw_deg=180))
    assert np.allclose(R0, np.diag([-1.0, 1.0, -1.0]), atol=1e-12)
    # a z-up sensor tilted 6.79 deg about y reads +g along its z and +g sin(6.79) along x:
    # the mounting with pitch -6.79 gives the level body's [0, 0, -g]
    th = math.radians(6.79)
    f_S = 9.8 * np.array([math.sin(th), 0.0, math.cos(th)])
    f_B = IM.mounting_R_BS(_cfg(IMU_orientation_roll_deg=180, IMU_orientation_yaw_deg=180,
                                IMU_pitch_deg=-6.79)) @ f_S
    assert np.allclose(f_B, [0, 0, -9.8], atol=1e-12)


def test_rates_to_increments_exact_for_linear_rates():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.008, 0.011, 50))
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.02, -0.03])
    omg = a + b * t[:, None]
    tv, dth, dv = IM.rates_to_increments(t, omg, 2 * omg)
    t0 = t[:-1][:, None]
    t1 = t[1:][:, None]
    exact = a * (t1 - t0) + 0.5 * b * (t1 ** 2 - t0 ** 2)
    assert np.array_equal(tv, t[1:])
    assert np.allclose(dth, exact, atol=1e-15) and np.allclose(dv, 2 * exact, atol=1e-15)


def test_static_intervals_course_and_quality():
    t = np.arange(0, 20, 0.25)
    speed = np.where((t < 5) | ((t > 10) & (t < 11)), 0.01, 2.0)
    iv = IM.static_intervals(t, speed, 0.05, 3.0, 0.5)
    assert iv.tolist() == [[0.5, 4.25]]
    v = np.array([[-1.0, 0.1, 0], [-1.0, -0.1, 0], [0.1, 0.1, 0]])
    yaw = IM.course_yaw([0, 1, 2], v, [0.5])
    assert abs(abs(yaw[0]) - math.pi) < 1e-12      # unwrapped through 180 deg, not through 0
    cfg = _cfg(GPS_qlty2std_fctr=2.0, std_w_GPS_fxd_x=0.02, std_w_GPS_fxd_y=0.0,
               wht_part_GPS=1.0, std_GPS_bias_fxd_x=0.03, std_GPS_bias_fxd_y=0.03,
               col_part_GPS=0.0, T_Dp_GPS_bias_x=60.0, T_Dp_GPS_bias_y=30.0)
    w, b, T = IM.posm_quality_from_sd(cfg, np.array([0.01, 0.0]), np.array([0.01, 0.0]))
    assert w[0].tolist() == pytest.approx([math.hypot(0.02, 0.02), 0.02])
    assert w[1].tolist() == pytest.approx([0.02, 1e-3])           # 1 mm floor
    assert b.tolist() == [[0.03, 0.03]] * 2 and T.tolist() == [[60, 30]] * 2


def _synthetic(tmp_path, lag=0.125):
    """10 s static then 10 s north at 5 m/s; IMU level in B, z-up sensor mounted [180, 0, 180]."""
    lat0, lon0, h0 = 40.0, -105.0, 1600.0
    imu = tmp_path / "imu.csv"
    t_imu = 1752003261.0 + 0.3 + np.arange(0, 20, 0.01)
    rows = [("t_gpst_unix_s,gps_sow_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,"
             "gyro_y_radps,gyro_z_radps,imu_tick_ms")]
    rows += [f"{t:.4f},0,0.0,0.0,9.8,0.0,0.0,0.001,{k}" for k, t in enumerate(t_imu)]
    imu.write_text("\n".join(rows) + "\n")
    lines = [HDR]
    R_N = 6378137.0  # only for the synthetic track (metres per radian, approximate)
    for k in range(80):
        t = 1.0 + 0.25 * k
        moving = t > 10
        north = 5.0 * (t - 10) if moving else 0.0
        lat = lat0 + math.degrees(north / R_N)
        sec = datetime.fromtimestamp(1752003261 + t, tz=timezone.utc)
        lines.append(_pos_line(sec.strftime("%Y/%m/%d"), sec.strftime("%H:%M:%S.")
                               + f"{(t % 1):.3f}"[2:], lat, lon0, h0, vn=5.0 if moving else 0.0))
    pos = tmp_path / "sol.pos"
    pos.write_text("".join(lines))
    cfg = _cfg(IMU_orientation_roll_deg=180, IMU_orientation_yaw_deg=180, IMU_time_lag_s=lag,
               p_Bref_BIMU_Bx=0.0, p_Bref_BIMU_By=0.0, p_Bref_BIMU_Bz=-0.65,
               p_Bref_Bposm_Bx=0.0, p_Bref_Bposm_By=-0.05, p_Bref_Bposm_Bz=-0.65,
               ZUPT_detect_speed_mps=0.05, IMU_gyro_bias_from_static=1,
               std_w_GPS_fxd_x=0.02, std_w_GPS_fxd_y=0.02, wht_part_GPS=1.0)
    write_config(cfg, tmp_path / "preproc.ini")
    return imu, pos, (lat0, lon0, h0)


def test_import_end_to_end_synthetic(tmp_path):
    from navlab.preproc.run import run_preproc
    imu, pos, (lat0, lon0, h0) = _synthetic(tmp_path)
    r = run_preproc(tmp_path, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    d = tmp_path / "data"
    t0, found = D.read_start_time(d)
    assert found and t0 == 1752003261.0 and r.start_time == t0
    I = sensor_files.read_sensor(d, "IMU")
    # lag: first sample at 0.3 s - 0.125 s, first interval ends one sample later
    assert I.tv[0] == pytest.approx(0.185, abs=1e-6)
    dt = np.diff(I.tv)
    f = I.values["sav_delta_v_acc_m"][1:] / dt[:, None]
    assert np.allclose(f, [0, 0, -9.8], atol=1e-9)
    # gyro bias from the static start removed down to the Earth rate (|omg_IE| = 7.29e-5 rad/s)
    w = I.values["sav_delta_theta_gyro_m"][1:] / dt[:, None]
    assert np.linalg.norm(w, axis=1).max() == pytest.approx(7.292115e-5, rel=1e-3)
    z = D.read_intervals(tmp_path / "ZUPT_intervals.txt")
    assert z.shape == (1, 2) and z[0, 0] == pytest.approx(1.5) and z[0, 1] == pytest.approx(9.5)
    P = sensor_files.read_sensor(d, "posm")
    Z = sensor_files.read_sensor(d, "depthm")
    assert np.allclose(Z.values["sav_z_depthm_m"], -h0)
    _, lon = nvector.n_E2lat_long(P.values["sav_n_E_posm_m"])
    # heading north, antenna 0.05 m to port: the IMU is 0.05 m east of the antenna
    east = np.radians(np.degrees(lon) - lon0) * 6378137.0 / math.sqrt(
        1 - 0.00669438 * math.sin(math.radians(lat0)) ** 2) * math.cos(math.radians(lat0))
    assert np.allclose(east, 0.05, atol=2e-4)
    q = D.read_est_quality(tmp_path / "posm_est_quality.txt", len(P.tv), 2)
    assert np.allclose(q.std_w, math.hypot(0.02, 0.01))
    assert r.initial_yaw_deg == pytest.approx(0.0, abs=1e-4)   # deg
    assert "GPST" in (tmp_path / "preproc_log.txt").read_text()


def test_import_errors(tmp_path):
    from navlab.preproc.run import run_preproc
    imu, pos, _ = _synthetic(tmp_path)
    with pytest.raises(NavlabError, match="--pos"):
        run_preproc(tmp_path, import_format="rtklib", imu_file=imu, quiet=True)
    with pytest.raises(NavlabError, match="unknown import format"):
        run_preproc(tmp_path, import_format="nmea", imu_file=imu, pos_file=pos, quiet=True)
    assert not (tmp_path / "data").exists() or not any((tmp_path / "data").iterdir())


def test_outage_workdir_and_cut_intervals(tmp_path):
    from navlab.preproc.run import run_preproc
    (tmp_path / "a").mkdir()
    imu, pos, _ = _synthetic(tmp_path / "a")
    run_preproc(tmp_path / "a", import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    removed = OU.make_outage_workdir(tmp_path / "a", tmp_path / "b", [(5.0, 12.0)])
    P = sensor_files.read_sensor(tmp_path / "b" / "data", "posm")
    assert removed["posm"] == 29 and removed["depthm"] == 29 and removed["IMU"] == 0
    assert not ((P.tv >= 5) & (P.tv <= 12)).any()
    assert len(D.read_matrix(tmp_path / "b" / "posm_est_quality.txt")) == len(P.tv)
    assert D.read_intervals(tmp_path / "b" / "ZUPT_intervals.txt").tolist() == [[1.5, 5.0]]
    cut = OU._cut_intervals([[0, 10], [20, 30]], [[5, 6], [25, 40]])
    assert cut.tolist() == [[0, 5], [6, 10], [20, 25]]


# ------------------------------------------------------------------ gzip-compressed logs ----
def _gz(path, data: bytes, **kw):
    out = path.with_name(path.name + ".gz")
    out.write_bytes(gzip.compress(data, **kw))
    return out


def test_gzip_read_bytes_and_damage(tmp_path):
    from navlab.preproc.gzipped import read_bytes, read_first_line
    data = b"".join(b"line %d,1.5,2.5\n" % i for i in range(20000))
    plain = tmp_path / "x.csv"
    plain.write_bytes(data)
    gz = _gz(plain, data)
    assert read_bytes(plain) == data and read_bytes(gz) == data
    assert read_first_line(gz) == read_first_line(plain) == "line 0,1.5,2.5"
    # several members (``cat a.gz b.gz``) and the zero padding some tools leave
    two = tmp_path / "two.gz"
    two.write_bytes(gzip.compress(data[:1000]) + gzip.compress(data[1000:]) + b"\0" * 7)
    assert read_bytes(two) == data
    blob = gz.read_bytes()
    bad = tmp_path / "bad.gz"
    for damaged, what in ((blob[:len(blob) // 2], "truncated"),
                          (blob[:20] + bytes(b ^ 0x55 for b in blob[20:40]) + blob[40:], "damaged"),
                          (blob + b"PK\x03\x04 more", "trailing")):
        bad.write_bytes(damaged)
        with pytest.raises(DataFileError, match=what) as exc:
            read_bytes(bad)
        assert exc.value.file == str(bad) or str(bad) in str(exc.value)
    with pytest.raises(DataFileError, match="more than 1000 bytes"):
        read_bytes(gz, limit=1000)
    # output of exactly one and two decompression chunks, and an empty member
    from navlab.preproc.gzipped import _CHUNK
    for n in (_CHUNK, 2 * _CHUNK, 0):
        big = bytes(range(256)) * (n // 256)
        bad.write_bytes(gzip.compress(big))
        assert read_bytes(bad) == big
    with pytest.raises(DataFileError, match="cannot read"):
        read_bytes(tmp_path / "missing.gz")


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(min_size=1, max_size=300), st.integers(0, 10 ** 6), st.integers(0, 255))
def test_gzip_any_damage_is_an_error_or_the_data(tmp_path, data, where, xor):
    """One byte changed anywhere (or the file cut there): the reader returns the original bytes
    (the change was in a field gzip does not check) or raises DataFileError, nothing else."""
    from navlab.preproc.gzipped import read_bytes
    blob = bytearray(gzip.compress(data))
    i = where % len(blob)
    p = tmp_path / "h.gz"
    for variant in (bytes(blob[:i]), bytes(blob[:i]) + bytes([blob[i] ^ xor]) + bytes(blob[i + 1:])):
        p.write_bytes(variant)
        try:
            out = read_bytes(p)
        except DataFileError:
            continue
        assert out == data or variant[:2] != b"\x1f\x8b"


def test_gzip_logs_import_like_the_plain_ones(tmp_path):
    """The same synthetic drive from plain and from gzip-compressed files: the same data/ files,
    byte for byte; the raw CSV finds its .tag with or without .gz."""
    from navlab.preproc.run import run_preproc
    a, b = tmp_path / "plain", tmp_path / "gz"
    a.mkdir()
    b.mkdir()
    imu, pos, _ = _synthetic(a)
    shutil.copy(a / "preproc.ini", b / "preproc.ini")
    run_preproc(a, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    run_preproc(b, import_format="rtklib", imu_file=_gz(b / "imu.csv", imu.read_bytes()),
                pos_file=_gz(b / "sol.pos", pos.read_bytes(), mtime=0), quiet=True)
    names = sorted(p.name for p in (a / "data").glob("*.txt"))
    assert names and names == sorted(p.name for p in (b / "data").glob("*.txt"))
    for n in names:
        assert (a / "data" / n).read_bytes() == (b / "data" / n).read_bytes(), n
    # raw g / deg/s CSV: raw.csv.gz with raw.csv.tag, then with raw.csv.tag.gz, then with none
    rows = b"0.0,0.0,1.0,0.0,0.0,90.0,1000\n0.0,0.0,1.0,0.0,0.0,90.0,1010\n0.0,0.0,1.0,0,0,90,2000\n"
    raw = tmp_path / "raw.csv"
    raw.write_bytes(rows)
    _write_tag(tmp_path / "raw.csv.tag", 1752003261.5, [3, 500, 1001])
    ref = read_imu_raw_csv(raw)
    raw_gz = _gz(raw, rows)
    raw.unlink()
    r1 = read_imu_raw_csv(raw_gz)
    tag = tmp_path / "raw.csv.tag"
    _gz(tag, tag.read_bytes())
    tag.unlink()
    r2 = read_imu_raw_csv(raw_gz)
    r3 = IM.read_imu(raw_gz)                             # the importer's SI/raw choice
    for r in (r1, r2, r3):
        assert np.array_equal(r.sec, ref.sec) and np.array_equal(r.frac, ref.frac)
        assert np.array_equal(r.f_S, ref.f_S) and np.array_equal(r.omg_S, ref.omg_S)
    (tmp_path / "raw.csv.tag.gz").unlink()
    with pytest.raises(DataFileError, match=r"raw.csv.gz.tag, raw.csv.tag, .*--tag"):
        read_imu_raw_csv(raw_gz)


# ------------------------------------------------------------------- GNSS velocity (velm) ----
def test_velm_import_end_to_end_synthetic(tmp_path):
    """rtk_velocity = 1: the .pos velocity becomes velm (north-east-down, at the IMU, its time
    the epoch minus GNSS_vel_lag_s), velm_est_quality.txt from sdvn..sdvu; the standard test's
    outage working directory blanks it with posm."""
    from navlab.preproc.run import run_preproc
    imu, pos, _ = _synthetic(tmp_path)
    cfg = dataclasses.replace(load_config(PreprocConfig, tmp_path), rtk_velocity=1,
                              GNSS_vel_lag_s=0.1, GNSS_vel_qlty2std_fctr=2.0,
                              std_w_GNSS_vel_fxd=0.03)
    write_config(cfg, tmp_path / "preproc.ini")
    r = run_preproc(tmp_path, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    d = tmp_path / "data"
    P = sensor_files.read_sensor(d, "posm")
    V = sensor_files.read_sensor(d, "velm")
    assert r.counts["velm"] == len(V.tv)
    # 0.1 s earlier: the same epochs, one more at the end inside the IMU's span
    assert V.tv.size == P.tv.size + 1
    np.testing.assert_allclose(V.tv[:-1], P.tv - 0.1, atol=1e-9)
    v = V.values["sav_v_EB_N_velm_m"]
    moving = V.tv > 10.0
    # north at 5 m/s; the lever arm term is the Earth rate's (the gyro bias is removed), < 1e-5
    np.testing.assert_allclose(v[moving] - [5.0, 0.0, 0.0], 0.0, atol=1e-5)
    np.testing.assert_allclose(v[~moving], 0.0, atol=1e-5)
    q = D.read_est_quality(tmp_path / "velm_est_quality.txt", len(V.tv), 3)
    np.testing.assert_allclose(q.std_w, math.hypot(0.03, 2 * 0.05))
    log = (tmp_path / "preproc_log.txt").read_text()
    assert "GNSS_vel_lag_s = 0.1 s used" in log
    removed = OU.make_outage_workdir(tmp_path, tmp_path / "b", [(5.0, 12.0)])
    V2 = sensor_files.read_sensor(tmp_path / "b" / "data", "velm")
    assert removed["velm"] == 28 and not ((V2.tv >= 5) & (V2.tv <= 12)).any()
    assert len(D.read_matrix(tmp_path / "b" / "velm_est_quality.txt")) == len(V2.tv)


def test_velm_lever_arm_and_sign():
    """Turning right at 0.5 rad/s with the antenna 5 cm to port: the antenna moves 2.5 cm/s
    faster forward than the IMU, so the IMU's velocity is the antenna's minus that, along the
    heading (north here; east when heading east); vu (up) becomes -down."""
    from types import SimpleNamespace
    cfg = _cfg(p_Bref_BIMU_Bx=0.0, p_Bref_BIMU_By=0.0, p_Bref_BIMU_Bz=-0.65,
               p_Bref_Bposm_Bx=0.0, p_Bref_Bposm_By=-0.05, p_Bref_Bposm_Bz=-0.65)
    t = np.arange(0.0, 5.0, 0.25)
    for v_ant, along in (([10.0, 0.0, 0.2], [1.0, 0.0]), ([0.0, 10.0, 0.2], [0.0, 1.0])):
        v_NEU = np.tile(v_ant, (t.size, 1))
        sol = SimpleNamespace(sd_v=np.full((t.size, 3), 0.04), lat_deg=np.full(t.size, 40.0),
                              lon_deg=np.full(t.size, -105.0), height=np.full(t.size, 1600.0))
        ti = np.arange(-1.0, 6.0, 0.01)
        omg = np.tile([0.0, 0.0, 0.5], (ti.size, 1))
        tv, v_N, std = IM.velm_at_imu(cfg, sol, t, v_NEU, ti, omg, _Log())
        expect = np.array([v_ant[0] - 0.025 * along[0], v_ant[1] - 0.025 * along[1], -0.2])
        np.testing.assert_allclose(v_N, np.tile(expect, (t.size, 1)), atol=1e-12)
        np.testing.assert_allclose(std, 0.04)


class _Log:
    def info(self, msg):
        pass

    warning = info


def test_velocity_lag_found_from_the_position_differences():
    """Positions of a car weaving at 8 m/s (0.2 Hz, 4 Hz epochs) and a velocity column reported
    0.13 s late: velocity_lag finds 0.13 s to 3 ms; with no delay, 0 s."""
    t = np.arange(0.0, 120.0, 0.25)
    w = 2 * math.pi * 0.2
    north = 8.0 * t
    east = 3.0 * np.sin(w * t)
    lat0, lon0 = math.radians(40.0), math.radians(-105.0)
    R = 6378137.0
    lat = lat0 + north / R
    lon = lon0 + east / (R * math.cos(lat0))
    for lag in (0.13, 0.0):
        v = np.column_stack([np.full(t.size, 8.0), 3.0 * w * np.cos(w * (t - lag)),
                             np.zeros(t.size)])
        found, rms = IM.velocity_lag(t, v, lat, lon, np.full(t.size, 1600.0))
        assert abs(found - lag) < 3e-3, (lag, found)


def test_quality_that_grows_with_the_speed(tmp_path):
    """std_w_GNSS_pos_per_speed_s, std_w_GNSS_vel_per_speed, std_w_GNSS_height_fxd and
    _per_speed_s: the epoch's GNSS speed (0 standing, 5 m/s moving in the synthetic track) times
    the key added in quadrature to posm's and velm's white std, and depthm_est_quality.txt
    written with the height's; all 0 (the default): the same files as before, no depthm file,
    and a stale one is named in a warning."""
    from navlab.preproc.run import run_preproc
    imu, pos, _ = _synthetic(tmp_path)
    base = dataclasses.replace(load_config(PreprocConfig, tmp_path), rtk_velocity=1,
                               GNSS_vel_lag_s=0.0)
    write_config(base, tmp_path / "preproc.ini")
    run_preproc(tmp_path, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    q0p = D.read_matrix(tmp_path / "posm_est_quality.txt")
    q0v = D.read_matrix(tmp_path / "velm_est_quality.txt")
    assert not (tmp_path / "depthm_est_quality.txt").exists()
    write_config(dataclasses.replace(base, std_w_GNSS_pos_per_speed_s=0.01,
                                     std_w_GNSS_vel_per_speed=0.02, std_w_GNSS_height_fxd=0.004,
                                     std_w_GNSS_height_per_speed_s=0.003),
                 tmp_path / "preproc.ini")
    run_preproc(tmp_path, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    d = tmp_path / "data"
    P = sensor_files.read_sensor(d, "posm")
    V = sensor_files.read_sensor(d, "velm")
    moving_p, moving_v = P.tv > 10.05, V.tv > 10.05
    qp = D.read_matrix(tmp_path / "posm_est_quality.txt")
    np.testing.assert_allclose(qp[~moving_p], q0p[~moving_p], rtol=1e-12)
    np.testing.assert_allclose(qp[moving_p, :2], np.hypot(q0p[moving_p, :2], 0.05), rtol=1e-12)
    np.testing.assert_allclose(qp[:, 2:], q0p[:, 2:], rtol=1e-12)          # bias model unchanged
    qv = D.read_matrix(tmp_path / "velm_est_quality.txt")
    np.testing.assert_allclose(qv[~moving_v], q0v[~moving_v], rtol=1e-12)
    np.testing.assert_allclose(qv[moving_v], np.hypot(q0v[moving_v], 0.1), rtol=1e-12)
    qh = D.read_est_quality(tmp_path / "depthm_est_quality.txt", len(P.tv), 1).std_w[:, 0]
    np.testing.assert_allclose(qh[~moving_p], 0.004, rtol=1e-12)
    np.testing.assert_allclose(qh[moving_p], math.hypot(0.004, 0.015), rtol=1e-12)
    write_config(base, tmp_path / "preproc.ini")
    run_preproc(tmp_path, import_format="rtklib", imu_file=imu, pos_file=pos, quiet=True)
    assert np.array_equal(D.read_matrix(tmp_path / "posm_est_quality.txt"), q0p)
    assert "depthm_est_quality.txt exists from earlier" in (tmp_path / "preproc_log.txt").read_text()
