"""navlab-init's inertial-frame alignment on the simulator's moored vessel (its truth).

navlab.simulator.moored's documented moored vessel (roll +-5 deg / 8 s, pitch +-2 deg / 6 s,
yaw +-1 deg / 20 s, heave +-0.5 m / 7 s, random phases from the seed), 300 s at 100 Hz, the IMU
errors those of estimator.ini's model (no scale factors): navigation grade (0.003 deg/h random
constant, 0.001 deg/sqrt(h); 25 ug, 10 ug/sqrt(Hz)) at 60 deg latitude and tactical grade
(1 deg/h and 1 mg first-order Markov biases with 600 s time constants, 0.1 deg/sqrt(h),
100 ug/sqrt(Hz)) at the equator, 30 seeds each through navlab-sim and navlab-init: the heading
navlab-init writes against the simulator's true heading at the start, error / claimed std RMS
in 0.7-1.3 and each below 3.5; navigation grade: claimed std below 0.05 deg and RMS error
below 0.06 deg, roll and pitch within 0.01 deg.
The output names the method; ``--align-method body`` refuses (the IMU is not at rest), and so
does the default when a GNSS velocity shows 2 m/s at t.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from ini_helpers import set_keys

DEG_H = math.pi / 180 / 3600
ARW = math.pi / 180 / 60
UG = 9.80665e-6


def _grade(gb, gw, ab, aw, T):
    sim = {}
    est = {}
    for a in "xyz":
        markov = math.isfinite(T)
        sim.update({f"pd_mn_gyro_{a}": gw, f"std_Domg_gyro_bias_{a}": gb if markov else 0,
                    f"T_Domg_gyro_bias_{a}": T if markov else 600,
                    f"std_Domg_gyro_const_{a}": 0 if markov else gb, f"std_Domg_gyro_sf_{a}": 0,
                    f"pd_mn_acc_{a}": aw, f"std_Df_acc_bias_{a}": ab if markov else 0,
                    f"T_Df_acc_bias_{a}": T if markov else 600,
                    f"std_Df_acc_const_{a}": 0 if markov else ab, f"std_Df_acc_sf_{a}": 0})
        est.update({f"pd_mn_gyro_{a}": gw, f"std_Domg_gyro_bias_{a}": gb,
                    f"T_Domg_gyro_bias_{a}": T if markov else "inf", f"pd_mn_acc_{a}": aw,
                    f"std_Df_acc_bias_{a}": ab, f"T_Df_acc_bias_{a}": T if markov else "inf"})
    return sim, est


NAV = _grade(0.003 * DEG_H, 0.001 * ARW, 25 * UG, 10 * UG, math.inf)
TAC = _grade(1.0 * DEG_H, 0.1 * ARW, 1000 * UG, 100 * UG, 600.0)


def _workdir(path, lat_deg, grade):
    from navlab.simulator.moored import moored_workdir
    from navlab.templates import new_workdir
    new_workdir("sim", path)
    moored_workdir(path, lat_deg=lat_deg, duration_s=300.0, h=0.01, imu=grade[0])
    set_keys(path / "estimator.ini", Latitude_deg=lat_deg, Longitude_deg=10, z=0, roll_deg=0,
             pitch_deg=0, yaw_deg=0, v_EB_B_x=0, **grade[1])
    return path


def _seed_run(wd, seed, yaw_deg):
    from navlab.core.results import load_results
    from navlab.estimator.init import sensor_values_for_init
    from navlab.simulator.run import run_simulator
    set_keys(wd / "simulator.ini", random_seed=seed, yaw_deg=yaw_deg)
    run_simulator(wd, quiet=True, plot=False)
    sim = load_results(wd, "sim")
    vals, notes, t = sensor_values_for_init(wd)
    assert t == 0.0
    truth = {k: float(np.asarray(sim[k])[0]) for k in ("roll", "pitch", "yaw_north")}
    return vals, notes, truth


@pytest.mark.slow
@pytest.mark.parametrize("lat_deg,grade", [(60.0, "nav"), (0.0, "tactical")])
def test_simulated_moored_vessel_through_navlab_init(tmp_path, lat_deg, grade):
    wd = _workdir(tmp_path / "moored", lat_deg, NAV if grade == "nav" else TAC)
    z, err, att, stds = [], [], [], []
    for seed in range(1, 31):
        yaw = (37.0 + 47.0 * seed) % 360.0 - 180.0
        vals, notes, truth = _seed_run(wd, seed, yaw)
        assert "inertial-frame coarse alignment (velocity loci) over" in notes["yaw_deg"], notes
        e = math.remainder(math.radians(vals["yaw_deg"]) - truth["yaw_north"], 2 * math.pi)
        std = float(notes["yaw_deg"].split("expected std ")[1].split()[0])
        z.append(math.degrees(e) / std)
        stds.append(std)
        err.append(math.degrees(e))
        att.append(max(abs(math.radians(vals["roll_deg"]) - truth["roll"]),
                       abs(math.radians(vals["pitch_deg"]) - truth["pitch"])))
    z = np.array(z)
    print(grade, lat_deg, "RMS", math.sqrt(np.mean(z ** 2)), "max", np.abs(z).max(),
          "mean |err|", np.mean(np.abs(err)), "roll/pitch", np.degrees(max(att)))
    assert 0.7 < math.sqrt(np.mean(z ** 2)) < 1.3
    assert np.abs(z).max() < 3.5
    if grade == "nav":
        # within 0.1 deg: claimed std 0.039 deg, RMS error below 0.06 deg (the worst of 30
        # seeds is then near 3 sigma: 0.12 deg); roll and pitch at t0 to 0.01 deg
        assert np.max(stds) < 0.05 and math.sqrt(np.mean(np.square(err))) < 0.06
        assert np.degrees(max(att)) < 0.01


def test_navlab_init_names_the_method_and_body_frame_refuses(tmp_path, capsys):
    from navlab.cli import main_init
    wd = _workdir(tmp_path / "moored", 60.0, NAV)
    _seed_run(wd, 3, 20.0)
    assert main_init(["-C", str(wd)]) == 0
    out = capsys.readouterr().out
    assert "inertial-frame coarse alignment (velocity loci): heading" in out
    assert "yaw_deg = " in out and "roll_deg = " in out
    assert main_init(["-C", str(wd), "--align-method", "body"]) == 0
    out = capsys.readouterr().out
    assert "yaw_deg = " not in out and "not at rest" in out
    assert main_init(["-C", str(wd), "--align-window", "30"]) == 0
    out = capsys.readouterr().out
    assert "too short (30 s < 60 s)" in out and "yaw_deg = " not in out
    assert main_init(["-C", str(wd), "--align-window", "-1"]) == 2
    # a GNSS velocity of 2 m/s at t: a straight motion the specific force cannot show, refused
    from navlab.sensors.files import write_sensor
    tv = np.arange(0.0, 301.0)
    write_sensor(wd / "data", "velm", tv, sav_v_EB_N_velm_m=np.tile([2.0, 0.0, 0.0], (301, 1)))
    assert main_init(["-C", str(wd)]) == 0
    out = capsys.readouterr().out
    assert "the aiding sensors show the vehicle moving at t (2" in out and "> 1 m/s)" in out
    assert "inertial-frame coarse alignment" not in out and "yaw_deg = " not in out
