"""The IMU time-lag scan (navlab/lagscan.py, ``navlab-preproc --import csv --scan-lag``) on a
simulation whose IMU time stamps were shifted by a known lag.

The simulated vehicle drives at 10 m/s with turns (yaw rate 0.2 rad/s amplitude) and speed
changes (1 m/s^2 amplitude) for 60 s, RTK-like positions (2 cm, 5 Hz) and depth (2 cm, 5 Hz); its
IMU increments are written with the stamps ``t + 0.13 s`` (a logger that lags the true time by
0.13 s), the positions and depths with their true times.  The scan over 0.05..0.25 s in steps of
0.05 s must find the lag to 0.02 s (a tenth of the GNSS interval).  Measured with seeds 5-9:
0.1304-0.1317 s; a 0.01-s grid over 0.11..0.15 s gives 0.127-0.129 s, with the RMS at 0.13 s
0.96-1.01 (the models fit at the true lag).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ini_helpers import set_keys

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.errors import NavlabError
from navlab.lagscan import lag_grid, parabola_vertex, scan_imu_lag
from navlab.sensors import files as sensor_files

LAG = 0.13
START = 1600000000
DRIVE = '''import math
def trajrate(t, h):
    """a car: turns and speed changes"""
    return ((0.0, 0.0, 0.2 * math.sin(2 * math.pi * t / 20.0)),
            (1.0 * math.sin(2 * math.pi * t / 15.0), 0.0, 0.0))
'''


def _simulate(root, seed=5):
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    sim = root / "sim"
    new_workdir("sim", sim)
    (sim / "trajrate.py").write_text(DRIVE)
    init = dict(v_EB_B_x=10, z=0, yaw_deg=30)
    set_keys(sim / "simulator.ini", skip_simulation_plot=1, sim_stoptime=60, h=0.01,
             random_seed=seed, DVL_available=0, cmps_available=0, start_time_unix=START,
             **init)
    set_keys(sim / "IMU_sim.ini", h_IMU=0.01)
    gnss = dict(std_w_posm_dp_x=0.02, std_w_posm_dp_y=0.02, std_Dp_posm_bias_x=0.005,
                std_Dp_posm_bias_y=0.005)
    set_keys(sim / "posm_sim.ini", h_posm=0.2, **gnss)
    set_keys(sim / "depthm_sim.ini", h_depthm=0.2, std_w_depthm=0.02, std_Dz_depthm_bias=0.005)
    set_keys(sim / "estimator.ini", **init, **gnss, std_w_depthm=0.02, std_Dz_depthm_bias=0.005)
    run_simulator(sim, quiet=True, plot=False)
    return sim


def _csv_workdir(root, sim):
    """The simulation as IMU (increments, stamps late by LAG), GNSS and depth CSV logs."""
    import shutil

    from navlab.templates import new_workdir
    wd = root / "csv"
    new_workdir("real", wd)
    for name in ("estimator.ini", "cov_matrix.ini"):
        shutil.copy(sim / name, wd / name)
    d = sim / "data"
    imu = sensor_files.read_sensor(d, "IMU")
    rows = ["t,dtx,dty,dtz,dvx,dvy,dvz"] + [
        f"{START + t + LAG:.6f}," + ",".join(f"{x:.12g}" for x in (*a, *b))
        for t, a, b in zip(imu.tv, imu.values["sav_delta_theta_gyro_m"],
                           imu.values["sav_delta_v_acc_m"])]
    (wd / "imu.csv").write_text("\n".join(rows) + "\n")
    p = sensor_files.read_sensor(d, "posm")
    lat, lon = nvector.n_E2lat_long(p.values["sav_n_E_posm_m"])
    rows = ["t,lat,lon"] + [f"{START + t:.6f},{math.degrees(a):.11f},{math.degrees(b):.11f}"
                            for t, a, b in zip(p.tv, lat, lon)]
    (wd / "gnss.csv").write_text("\n".join(rows) + "\n")
    z = sensor_files.read_sensor(d, "depthm")
    rows = ["t,z"] + [f"{START + t:.6f},{v:.5f}" for t, v in zip(z.tv, z.values["sav_z_depthm_m"])]
    (wd / "depth.csv").write_text("\n".join(rows) + "\n")
    zero = {k: 0 for k in ("p_Bref_BIMU_Bx", "p_Bref_BIMU_By", "p_Bref_BIMU_Bz",
                           "p_Bref_Bposm_Bx", "p_Bref_Bposm_By", "p_Bref_Bposm_Bz",
                           "p_Bref_Bdepthm_Bx", "p_Bref_Bdepthm_By", "p_Bref_Bdepthm_Bz")}
    set_keys(wd / "preproc.ini", use_entire_interval_first_time=1,
             use_entire_interval_second_time=1, decimate_depthm=0, decimate_cmps=0,
             skip_wildpoint_edit=1, wp_posm_velocity_limit=100, **zero,
             csv_IMU_file="imu.csv", csv_IMU_time_columns="t",
             csv_IMU_gyro_columns="dtx dty dtz", csv_IMU_gyro_unit="rad",
             csv_IMU_acc_columns="dvx dvy dvz", csv_IMU_acc_unit="m/s",
             csv_posm_file="gnss.csv", csv_posm_time_columns="t", csv_posm_columns="lat lon",
             csv_depthm_file="depth.csv", csv_depthm_time_columns="t", csv_depthm_column="z")
    return wd


def test_grid_and_vertex():
    assert lag_grid(0.0, 0.3, 0.1).tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3])
    for bad in ((0.3, 0.0, 0.1), (0.0, 0.3, 0.0), (0.0, 1.0, 0.001)):
        with pytest.raises(NavlabError):
            lag_grid(*bad)
    x = np.array([0.1, 0.15, 0.2, 0.25, 0.3])
    assert parabola_vertex(x, 2.0 * (x - 0.183) ** 2 + 0.7) == pytest.approx(0.183)
    assert parabola_vertex(x, -x) == pytest.approx(0.3)       # no minimum inside: the best x


@pytest.mark.slow
def test_scan_recovers_a_known_lag(tmp_path):
    sim = _simulate(tmp_path)
    wd = _csv_workdir(tmp_path, sim)
    before = sorted(p.name for p in (wd / "data").iterdir())
    scan = scan_imu_lag(wd, lag_grid(0.05, 0.25, 0.05), import_format="csv", quiet=True)
    assert scan.interior and scan.best == pytest.approx(LAG, abs=0.02)
    assert scan.rms[np.argmin(np.abs(scan.lags - 0.15))] < 1.3
    assert scan.rms[0] > 2 * scan.rms.min() and scan.rms[-1] > 2 * scan.rms.min()
    table = D.read_matrix(wd / "imu_lag_scan.txt")
    assert table.shape == (5, 3) and np.allclose(table[:, 1], scan.rms)
    assert sorted(p.name for p in (wd / "data").iterdir()) == before      # nothing written
    assert not list(wd.glob(".lag-scan-*"))
    assert "best IMU_time_lag_s" in (wd / "preproc_log.txt").read_text()
