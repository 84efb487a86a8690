"""ZUPT (guide 5.3) and roll/pitch from the accelerometers (navlab-init) on a stationary vehicle."""

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key


STILL = "omg_LB_B_a = [0, 0, 0]';\nv_EB_B_d_a = [0, 0, 0]';\n"


def test_zupt_and_init_roll_pitch(tmp_path):
    from navlab.core import datafiles
    from navlab.estimator.init import sensor_values_for_init
    from navlab.estimator.run import run_estimator
    from navlab.core.results import load_results
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path / "wd", STILL)
    for k, v in (("sim_stoptime", 60), ("v_EB_B_x", 0), ("roll_deg", 2), ("pitch_deg", -3),
                 ("skip_simulation_plot", 1), ("posm_available", 0), ("DVL_available", 0),
                 ("cmps_available", 0)):
        set_key(wd / "Simulator.ini", k, v)
    run_simulator(wd, quiet=True, plot=False)
    vals, notes, t = sensor_values_for_init(wd)
    # tilt from gravity: accelerometer bias 1.1e-2 m/s^2 ~ 0.06 deg, noise small
    assert vals["roll_deg"] == pytest.approx(2.0, abs=0.3)
    assert vals["pitch_deg"] == pytest.approx(-3.0, abs=0.3)
    set_key(wd / "Estimator.ini", "v_EB_B_x", 0)
    set_key(wd / "Estimator.ini", "roll_deg", 2)
    set_key(wd / "Estimator.ini", "pitch_deg", -3)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    res = {}
    for zupt in (False, True):
        if zupt:
            datafiles.write_intervals(wd / "ZUPT_intervals.txt", [[0.0, 60.0]])
        r = run_estimator(wd, quiet=True, plot=False)
        est = load_results(wd, "est")
        sim = load_results(wd, "sim")
        v = np.asarray(est["sav_v_EB_B_smooth"])
        res[zupt] = (np.abs(v).max(), np.asarray(est["sav_std_v_EB_B_KF_u"])[-1].max(),
                     r.summary)
    # without aiding of the horizontal velocity the error grows; ZUPT keeps it at cm/s
    assert res[True][0] < 0.02 and res[True][1] < 0.02
    assert res[False][1] > 5 * res[True][1]
    assert res[True][2]["n_measurements_used"]["ZUPT"] >= 60
    w = np.asarray(load_results(wd, "est")["sav_innov_std_ZUPT"])
    assert np.sqrt(np.mean(w ** 2)) < 3.0
