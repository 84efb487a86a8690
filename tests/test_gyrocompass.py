"""Gyrocompassing in navlab-init (navlab/estimator/gyrocompass.py) against the simulator.

A navigation-grade IMU (gyro bias 0.01 deg/h random constant, angular random walk
0.002 deg/sqrt(h); accelerometer bias 50 ug, noise 20 ug/sqrt(Hz); no scale-factor or
misalignment errors) at rest at 60 deg latitude for 5 min, a different heading per seed: the
heading navlab-init finds, against the simulator's, over 30 seeds: every error within 3.5 of its
predicted std (P(|z| > 3.5) = 4.7e-4 per seed) and the RMS of error/std in 0.7-1.3 (for 30 seeds
the RMS of N(0, 1) has a std of 0.13).  A MEMS-grade IMU (the rtk-drive model, 300 deg/h) is
refused with the message.  The Markov-mean factor against numerical integration (scipy).
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from ini_helpers import set_keys
from scipy import integrate

from navlab.estimator import coarse_align as CA
from navlab.estimator import gyrocompass as GC
from navlab.estimator.init import get_sensor_values_for_init, sensor_values_for_init

DEG_H = math.pi / 180 / 3600
NAV = dict(pd_mn_gyro=0.002 * math.pi / 180 / 60,          # 0.002 deg/sqrt(h) in rad/sqrt(s)
           gyro_bias=0.01 * DEG_H, pd_mn_acc=20e-6 * 9.80665, acc_bias=50e-6 * 9.80665)
STATIC = '''def trajrate(t, h):
    """at rest"""
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
'''


def _imu_keys(prefix, q):
    return {f"{prefix}_{a}": q for a in "xyz"}


def _make(tmp_path, *, gyro_bias, pd_mn_gyro, acc_bias, pd_mn_acc, T_gyro="inf",
          stop=300.0) -> "Path":
    from navlab.templates import new_workdir
    wd = tmp_path / "gc"
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(STATIC)
    set_keys(wd / "simulator.ini", skip_simulation_plot=1, sim_stoptime=stop, posm_available=0,
             depthm_available=0, DVL_available=0, cmps_available=0, Latitude_deg=60,
             v_EB_B_x=0, z=10)
    sim = {**_imu_keys("pd_mn_gyro", pd_mn_gyro), **_imu_keys("std_Domg_gyro_bias", 0),
           **_imu_keys("std_Domg_gyro_const", gyro_bias), **_imu_keys("std_Domg_gyro_sf", 0),
           **_imu_keys("pd_mn_acc", pd_mn_acc), **_imu_keys("std_Df_acc_bias", 0),
           **_imu_keys("std_Df_acc_const", acc_bias), **_imu_keys("std_Df_acc_sf", 0)}
    set_keys(wd / "IMU_sim.ini", **sim)
    est = {**_imu_keys("pd_mn_gyro", pd_mn_gyro), **_imu_keys("std_Domg_gyro_bias", gyro_bias),
           **_imu_keys("T_Domg_gyro_bias", T_gyro), **_imu_keys("pd_mn_acc", pd_mn_acc),
           **_imu_keys("std_Df_acc_bias", acc_bias), **_imu_keys("T_Df_acc_bias", "inf")}
    set_keys(wd / "estimator.ini", Latitude_deg=60, z=10, v_EB_B_x=0, **est)
    return wd


def _run(wd, seed, yaw_deg, **kw):
    from navlab.simulator.run import run_simulator
    set_keys(wd / "simulator.ini", random_seed=seed, yaw_deg=yaw_deg)
    set_keys(wd / "estimator.ini", yaw_deg=0)
    run_simulator(wd, quiet=True, plot=False)
    return sensor_values_for_init(wd, **kw)


def test_markov_mean_factor_against_quadrature():
    for T, Tc in ((300.0, 600.0), (300.0, 30.0), (10.0, 1e4), (1.0, 1e-2)):
        # Var(mean) / std^2 = (1/T^2) int int exp(-|u - s| / Tc) ds du, twice the s < u half
        num, _ = integrate.dblquad(lambda s, u: 2.0 * math.exp(-(u - s) / Tc), 0, T, 0,
                                   lambda u: u, epsabs=1e-12, epsrel=1e-10)
        assert GC.markov_mean_factor(T, Tc) == pytest.approx(num / T ** 2, rel=1e-6)
    assert GC.markov_mean_factor(300.0, math.inf) == 1.0


def _inertial(wd, lat_deg=60.0, z=10.0):
    """The inertial-frame alignment over the whole run, from the working directory's files."""
    from navlab.core.workdir import data_dir
    from navlab.sensors import configs, files, registry
    cfg = configs.load_estimator_config(wd)
    imu = files.read_sensor(data_dir(wd), registry.imu().name)
    return CA.inertial_align(cfg, imu.tv, imu.values[registry.imu().gyro_stem],
                             imu.values[registry.imu().acc_stem], 0.0, float(imu.tv[-1]),
                             math.radians(lat_deg), z=z)


@pytest.mark.slow
def test_navigation_grade_heading_within_its_predicted_std(tmp_path):
    wd = _make(tmp_path, **NAV)
    ratios, stds, ratios_i, stds_i, chosen = [], [], [], [], []
    for seed in range(1, 31):
        yaw_true = (37.0 + 47.0 * seed) % 360.0 - 180.0
        vals, notes, _ = _run(wd, seed, yaw_true, align_method="body")
        assert "gyrocompass (body-frame averaging) over" in notes["yaw_deg"], notes
        err = math.remainder(math.radians(vals["yaw_deg"] - yaw_true), 2 * math.pi)
        std = float(notes["yaw_deg"].split("expected std ")[1].split()[0])
        ratios.append(math.degrees(err) / std)
        stds.append(std)
        r = _inertial(wd)
        ratios_i.append(math.remainder(r.yaw - math.radians(yaw_true), 2 * math.pi) / r.std)
        stds_i.append(math.degrees(r.std))
        # the default (inertial-frame alignment, the Hausman choice on a static interval)
        vals_d, notes_d, _ = sensor_values_for_init(wd)
        assert "Hausman test" in notes_d["_comments"], notes_d
        chosen.append("body-frame" in notes_d["yaw_deg"])
    ratios, ratios_i = np.array(ratios), np.array(ratios_i)
    # the predicted std: 0.01 deg/h over 7.52 deg/h (omega_ie cos 60) = 0.076 deg, noise 0.052
    # deg over 300 s, accelerometer 0.005 deg: 0.093 deg
    assert np.allclose(stds, 0.093, atol=0.002)
    for z in (ratios, ratios_i):
        assert np.abs(z).max() < 3.5
        assert 0.7 < math.sqrt(np.mean(z ** 2)) < 1.3
    # the inertial-frame alignment does not assume rest: a little less precise at rest
    assert 0.093 < np.mean(stds_i) < 0.11
    # at rest the efficient body-frame average is kept (the 2-sigma test rejects ~5 % of seeds)
    assert sum(chosen) >= 26
    print("body: error/std RMS", math.sqrt(np.mean(ratios ** 2)), "max", np.abs(ratios).max(),
          "inertial:", math.sqrt(np.mean(ratios_i ** 2)), np.abs(ratios_i).max(),
          np.mean(stds_i))
    text = get_sensor_values_for_init(wd, align_method="body")
    assert "expected heading std 0.09" in text and "omega_ie cos lat" in text


def test_mems_grade_is_refused_and_the_course_file_used(tmp_path):
    wd = _make(tmp_path, gyro_bias=300 * DEG_H, pd_mn_gyro=6.63e-5, acc_bias=0.01,
               pd_mn_acc=6.86e-4, T_gyro=60, stop=60.0)
    vals, notes, t = _run(wd, 3, 20.0)
    assert "yaw_deg" not in vals
    assert "NOT good enough" in notes["_comments"] and "GNSS course" in notes["_comments"]
    text = get_sensor_values_for_init(wd)
    assert "% yaw_deg: no sensor value" in text and "NOT good enough" in text
    # navlab-preproc's suggestion at the start is taken instead; one at another time is not
    from navlab.core import datafiles as D
    D.write_matrix(wd / "data" / "initial_yaw.txt", np.array([[t, math.radians(21.0), 0.02]]))
    vals, notes, _ = sensor_values_for_init(wd)
    assert vals["yaw_deg"] == pytest.approx(21.0) and "GNSS course" in notes["yaw_deg"]
    D.write_matrix(wd / "data" / "initial_yaw.txt", np.array([[t + 5, 0.3, 0.02]]))
    vals, notes, _ = sensor_values_for_init(wd)
    assert "yaw_deg" not in vals and "not used" in notes["_comments"]


def test_zupt_interval_and_motion_limit_the_averaging(tmp_path):
    wd = _make(tmp_path, **NAV, stop=120.0)
    _run(wd, 1, 10.0)
    from navlab.core import datafiles as D
    D.write_intervals(wd / "ZUPT_intervals.txt", np.array([[0.0, 40.0], [60.0, 100.0]]))
    _, notes, _ = sensor_values_for_init(wd)
    assert "over 0..40 s (40 s, ZUPT_intervals.txt)" in notes["_comments"]
    (wd / "ZUPT_intervals.txt").unlink()
    shutil.copy(wd / "trajrate.py", wd / "trajrate.bak")
    (wd / "trajrate.py").write_text('''def trajrate(t, h):
    return (0.0, 0.0, 0.0), ((0.5, 0.0, 0.0) if t >= 30 else (0.0, 0.0, 0.0))
''')
    _run(wd, 1, 10.0)
    _, notes, _ = sensor_values_for_init(wd)
    assert "over 0..30 s" in notes["_comments"] or "over 0..31 s" in notes["_comments"]


def test_cli_limit(tmp_path, capsys):
    from navlab.cli import main_init
    wd = _make(tmp_path, **NAV, stop=60.0)
    _run(wd, 2, 45.0)
    assert main_init(["-C", str(wd)]) == 0
    assert "yaw_deg = " in capsys.readouterr().out
    assert main_init(["-C", str(wd), "--gyrocompass-max-std", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "NOT good enough" in out and "> 0.05 deg" in out and "yaw_deg = " not in out
