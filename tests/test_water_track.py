"""DVL water track + ocean current (navlab/sensors/dvl_wt.py, seabed.py; docs/marine.md).

* the model's H against finite differences of its own prediction, the true state made with the
  estimator's feedback operator (navigation errors) and the block estimates (bias, current);
* a short simulated survey over a seabed plane sloping down northwards: bottom track exactly at
  the epochs where the altitude is within the DVL's range (the crossing time computed by hand),
  water track at the others; two DVLs in one run (``DVL`` + ``DVLwt`` and a second DVL
  ``DVL2`` + ``DVL2wt``, each with its own keys, files and bias states); the smoothed current within the
  std the smoother claims (NEES over the run in the chi-square(2) 99.9 % bound), its std far
  below its prior; the warning of a run with water track and the current block off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from navlab.core.errorstate import I_DP, I_DV, I_EPS, N_NAV, apply_error_jit
from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL, rad
from navlab.core.results import load_results
from navlab.core.rotation import zyx2R
from navlab.sensors import registry
from navlab.sensors.context import MAX_VALUES, NAV_N, NAV_R_EL, NAV_R_LB, NAV_V_L, NAV_Z
from navlab.sensors.dvl_bt import bottom_track_sensor
from navlab.sensors.dvl_wt import DVLWT, water_track_sensor

N_B = 5                                   # bias (3) + current (2) after the navigation block
OFFS = np.array([N_NAV, N_NAV + 3, -1, -1], dtype=np.int64)


def _ctx(R_EL, z, R_LB, v_L):
    ctx = np.zeros(NAV_N)
    ctx[NAV_R_EL:NAV_R_EL + 9] = np.asarray(R_EL).ravel()
    ctx[NAV_Z] = z
    ctx[NAV_R_LB:NAV_R_LB + 9] = np.asarray(R_LB).ravel()
    ctx[NAV_V_L:NAV_V_L + 3] = v_L
    return ctx


def _run_model(ctx, b, val=None):
    n = N_NAV + N_B
    zv, H, R = np.zeros(3), np.zeros((3, n)), np.zeros((3, 3))
    v = np.zeros(MAX_VALUES) if val is None else np.r_[val, 0.0]
    sw = np.array([0.02, 0.02, 0.02, 0.0])
    rows = type(DVLWT).model(ctx, v, sw, np.zeros(8), OFFS, b, zv, H, R, 0)
    assert rows == 3
    return zv, H, R


def test_water_track_H_matches_finite_differences():
    R_EL = n_E_and_wa2R_EL(lat_long2n_E(rad(60.0), rad(10.0)), rad(35.0))   # wander azimuth
    R_LB = zyx2R(rad(70.0), rad(4.0), rad(-3.0))
    v_L = np.array([1.2, -0.9, 0.1])
    b = np.zeros(N_NAV + N_B)
    b[N_NAV:N_NAV + 3] = [0.01, -0.02, 0.005]
    b[N_NAV + 3:] = [0.25, -0.15]
    ctx = _ctx(R_EL, 50.0, R_LB, v_L)
    zv0, H, R = _run_model(ctx, b)                    # zv0 = -h(x_hat) (val = 0)
    assert np.allclose(np.diag(R), 0.02 ** 2)
    rng = np.random.default_rng(5)
    for scale in (1e-4, 1e-5):
        dx = rng.standard_normal(N_NAV + N_B) * scale
        dx[I_DP:I_DP + 3] *= 1e3                       # metres of position error
        Rt, zt, Lt, vt = R_EL.copy(), np.array([50.0]), R_LB.copy(), v_L.copy()
        apply_error_jit(Rt, zt, Lt, vt, dx)            # true = computed corrected by dx
        bt = b + np.r_[np.zeros(N_NAV), dx[N_NAV:]]
        zt_pred, _, _ = _run_model(_ctx(Rt, zt[0], Lt, vt), bt)
        dh = -(zt_pred - zv0)                          # h(true) - h(x_hat)
        # first order: the residual shrinks as scale^2 (the position columns are left out of
        # H: |c| / R_Earth ~ 5e-8 per metre, below the quadratic term here)
        assert np.allclose(dh, H @ dx, rtol=0, atol=40 * scale ** 2 + 2e-7 * scale * 1e3), \
            (dh, H @ dx)
    # the current's columns exactly: -R_BL R_NL^T [:, 0:2]
    a = rad(35.0)
    R_NL = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    assert np.allclose(H[:, N_NAV + 3:], -(R_LB.T @ R_NL.T)[:, :2], atol=1e-12)
    assert np.allclose(H[:, N_NAV:N_NAV + 3], np.eye(3))
    assert np.allclose(H[:, I_DV:I_DV + 3], R_LB.T)
    # the prediction itself: R_BL (v_L - c_L) + b
    c_L = R_NL.T @ np.r_[b[N_NAV + 3:], 0.0]
    assert np.allclose(-zv0, R_LB.T @ (v_L - c_L) + b[N_NAV:N_NAV + 3], atol=1e-12)
    assert np.all(H[:, I_EPS:I_EPS + 3] != 0)


# ---- a short simulated survey ---------------------------------------------------------------
SPEED, Z, SEABED, SLOPE, RANGE = 2.0, 50.0, 80.0, 0.1, 40.55      # crossing at 52.75 s
LEG, TURN = 150.0, 30.0
TRAJ = f'''import math


def trajrate(t, h):
    n = math.floor(t / {LEG + TURN!r})
    w = 0.0
    if t - n * {LEG + TURN!r} >= {LEG!r}:
        w = math.pi / {TURN!r} * (1.0 if n % 2 == 0 else -1.0)
    return (0.0, 0.0, w), (0.0, 0.0, 0.0)
'''


def _set(path, key, value):
    lines, found = [], False
    for ln in path.read_text().splitlines():
        if ln.split("=")[0].strip() == key:
            ln, found = f"{key} = {value}", True
        lines.append(ln)
    path.write_text("\n".join(lines + ([] if found else [f"{key} = {value}"])) + "\n")


def _survey(wd):
    from navlab.templates import new_workdir
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(TRAJ)
    sim = {"sim_stoptime": 720, "h": 0.1, "posm_available": 0, "DVLwt_available": 1,
           "DVL2_available": 1, "DVL2wt_available": 1, "simulate_current": 1, "std_current": 0.0,
           "std_current_const": 0.2, "z": Z, "yaw_deg": 0, "pitch_deg": 0,
           "v_EB_B_x": SPEED}
    for k, v in sim.items():
        _set(wd / "simulator.ini", k, v)
    for k, v in {"DVL_seabed_depth_m": SEABED, "DVL_seabed_slope_north": SLOPE,
                 "DVL_max_altitude_m": RANGE}.items():
        _set(wd / "DVL_sim.ini", k, v)
    for a in "xyz":                   # the estimator's models are the simulator's
        _set(wd / "IMU_sim.ini", f"std_Domg_gyro_sf_{a}", 0)
        _set(wd / "IMU_sim.ini", f"std_Df_acc_sf_{a}", 0)
        _set(wd / "DVL_sim.ini", f"std_Dv_DVL_sf_{a}", 0)
    for k, v in {"estimate_current": 1, "std_current": 0.2, "T_current_s": "inf", "z": Z,
                 "yaw_deg": 0, "pitch_deg": 0, "v_EB_B_x": SPEED}.items():
        _set(wd / "estimator.ini", k, v)
    _set(wd / "cov_matrix.ini", "posm_was_used_for_init", 0)
    return wd


@pytest.mark.slow
def test_survey_bottom_lock_switch_two_instances_and_current(tmp_path):
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    dvl2 = bottom_track_sensor("DVL2", (141, 142, 143, 144, 145))
    second = water_track_sensor("DVL2wt", (136, 137, 138, 139, 140), bottom="DVL2")
    with registry.registered(dvl2), registry.registered(second):
        wd = _survey(tmp_path / "wd")
        for f in ("DVL2_sim.ini", "DVL2wt_sim.ini"):
            assert (wd / f).is_file()
        est_ini = (wd / "estimator.ini").read_text()
        assert "std_w_DVL2wt_x" in est_ini and "std_w_DVL2_x" in est_ini
        sim = run_simulator(wd, quiet=True, plot=False)
        ss = load_results(wd, store="sim")
        t_bt, t_wt = np.asarray(ss["DVL_tv"]), np.asarray(ss["DVLwt_tv"])
        # the first leg runs north from the start: altitude SEABED - Z + SLOPE * SPEED * t
        # reaches the range at t_x (the flat-earth plane of navlab.sensors.seabed)
        t_x = (RANGE - (SEABED - Z)) / (SLOPE * SPEED)
        first = lambda tv: tv[tv < LEG]
        assert first(t_bt).max() <= t_x + 1e-6 and first(t_bt).max() > t_x - 1.0 - 1e-6
        assert first(t_wt).min() > t_x and first(t_wt).min() < t_x + 1.0 + 1e-6
        # one DVL epoch each: bottom track or water track, never both, none lost
        assert np.intersect1d(t_bt, t_wt).size == 0
        assert np.allclose(np.sort(np.r_[t_bt, t_wt]), np.arange(0.0, 720.0 + 1e-9, 1.0))
        assert np.array_equal(np.asarray(ss["DVL2wt_tv"]), t_wt)
        assert np.array_equal(np.asarray(ss["DVL2_tv"]), t_bt)       # the same seabed, range
        assert 0.3 < t_wt.size / (t_bt.size + t_wt.size) < 0.7
        assert sim.counts["DVLwt"] == t_wt.size
        est = run_estimator(wd, quiet=True, plot=False)
        s = est.summary
        for name in ("DVL", "DVLwt", "DVL2", "DVL2wt"):
            assert s["n_measurements_used"][name] >= 0.95 * sim.counts[name], name
            assert 0.6 < s["innovation_rms_standardized"][name][0] < 1.4, name
        # nav 9, gyro + acc 6, depthm 1, DVL 3, cmps 1, DVLwt 3, DVL2 3, DVL2wt 3, current 2
        assert s["n_states"] == 31
        st = load_results(wd)
        for name in ("Dv_DVLwt_bias", "Dv_DVL2_bias", "Dv_DVL2wt_bias"):
            assert np.asarray(st[f"sav_{name}_smooth"]).shape[1] == 3
        # the current: a random constant, recovered within the std the smoother claims
        c_true = np.asarray(ss["sav_current"])[0]
        c = np.asarray(st["sav_current_smooth"])
        c_std = np.asarray(st["sav_std_current_smooth"])
        nees = np.sum(((c - c_true) / c_std) ** 2, axis=1)
        assert np.mean(nees) < 13.8, np.mean(nees)
        assert np.all(np.abs(c - c_true) <= 4 * c_std)
        assert np.all(c_std[-1] < 0.03), c_std[-1]              # prior 0.2 m/s
        # the same data with the current block off: a warning naming the key
        _set(wd / "estimator.ini", "estimate_current", 0)
        run_estimator(wd, quiet=True, plot=False)
        log = (wd / "estimator_log.txt").read_text()
        assert "DVLwt measurements read the ocean current state" in log
        assert "(estimate_current = 0)" in log
    assert "DVL2wt" not in registry.aiding_names() and "DVL2" not in registry.aiding_names()


def test_csv_import_writes_rows_without_bottom_lock_as_water_track(tmp_path):
    """preproc.ini ``DVL_water_track = 1``: the DVL rows whose status is below
    ``csv_DVL_status_min`` become DVLwt (the DVL's lever arm and misalignment compensated);
    rows bad for another reason are still dropped (tests/data/csv/dvl_rdi.csv: row 3 has
    no lock and the -32768 marker, row 4 two good beams, row 5 a high figure of merit)."""
    from test_csv_import import DEPTH, DVL, GNSS, HRP, INS, _workdir

    from navlab.preproc.run import run_preproc
    from navlab.sensors import files as sensor_files
    wd = _workdir(tmp_path, **INS, **GNSS, **DVL, **DEPTH, **HRP,
                  IMU_orientation_roll_deg=180.0, wp_posm_velocity_limit=50,
                  std_w_GPS_fxd_x=0.0, std_w_GPS_fxd_y=0.0, wht_part_GPS=1.0,
                  col_part_GPS=0.0, DVL_water_track=1)
    r = run_preproc(wd, import_format="csv", batch=True, quiet=True)
    d = wd / "data"
    log = (wd / "preproc_log.txt").read_text()
    assert sensor_files.read_sensor(d, "DVL").tv.tolist() == pytest.approx([0.0, 0.5, 2.5])
    wt = sensor_files.read_sensor(d, "DVLwt")
    assert wt.tv.tolist() == pytest.approx([1.5])
    lever = np.array([-3.355 + 3.620, 0.0, 0.456 - 0.076])
    expect = np.array([1.502, 0.012, -0.003]) - np.cross(np.radians([0.1, 0.2, -0.3]), lever)
    np.testing.assert_allclose(wt.values["sav_v_WB_B_DVLwt_m"][0], expect, atol=1e-4)
    assert "DVL: 1 rows without bottom lock (valid = 0) written as water track" in log
    assert "DVL: 1 row(s) with a component beyond 10 m/s dropped" in log
    assert r.counts["DVLwt"] == 1 and r.counts["DVL"] == 3


def test_csv_altitude_column_above_the_range_is_water_track(tmp_path):
    """``csv_DVL_altitude_column``: a row above ``csv_DVL_max_altitude_m`` has no bottom lock
    (water track with ``DVL_water_track = 1``, dropped without it)."""
    from test_csv_import import DATA, DEPTH, DVL, GNSS, HRP, INS, _workdir

    from navlab.preproc.run import run_preproc
    from navlab.sensors import files as sensor_files
    rows = (DATA / "dvl_rdi.csv").read_text().splitlines()
    alt = ["Alt (m)", "50", "60", "70", "80", "250", "150.5"]
    p = tmp_path / "dvl_alt.csv"
    p.write_text("\n".join(f"{r},{a}" for r, a in zip(rows, alt)) + "\n")
    common = dict(**INS, **GNSS, **dict(DVL, csv_DVL_file=str(p)), **DEPTH, **HRP,
                  IMU_orientation_roll_deg=180.0, wp_posm_velocity_limit=50,
                  std_w_GPS_fxd_x=0.0, std_w_GPS_fxd_y=0.0, wht_part_GPS=1.0,
                  col_part_GPS=0.0, csv_DVL_altitude_column="Alt (m)",
                  csv_DVL_max_altitude_m=100.0)
    for wt in (1, 0):
        wd = _workdir(tmp_path / f"wt{wt}", **common, DVL_water_track=wt)
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
        d = wd / "data"
        assert sensor_files.read_sensor(d, "DVL").tv.tolist() == pytest.approx([0.0, 0.5])
        have = sensor_files.present_sensors(d)
        if wt:
            assert sensor_files.read_sensor(d, "DVLwt").tv.tolist() == pytest.approx([1.5, 2.5])
        else:
            assert "DVLwt" not in have
            assert "DVL: 2 row(s) with altitude above 100 m dropped" in (
                wd / "preproc_log.txt").read_text()
