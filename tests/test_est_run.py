"""navlab-est end to end on the guide's example working directory (simulated), and its variants:
sensor dropouts, IMU + depth only, wrong models, naveq only, ZUPT, quality files, bad input."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key, truth_at
from navlab.sensors import files as sensor_files



@pytest.fixture(scope="module")
def example(tmp_path_factory):
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path_factory.mktemp("ex") / "wd")
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    run_simulator(wd, quiet=True, plot=False)
    return wd


def _copy(example, tmp_path):
    wd = tmp_path / "wd"
    shutil.copytree(example, wd)
    shutil.rmtree(wd / "data" / "results" / "est", ignore_errors=True)
    return wd


def _run(wd):
    from navlab.estimator.run import run_estimator
    return run_estimator(wd, quiet=True, plot=False)


def _hor_err(wd, src):
    from navlab.core.nvector import n_EA_E_and_n_EB_E2p_AB_N
    from navlab.core.results import load_results
    est, sim = load_results(wd, "est"), load_results(wd, "sim")
    t = np.asarray(est["KF_tv"])
    n_t, z_t, _, _, _ = truth_at(sim, t)
    d = n_EA_E_and_n_EB_E2p_AB_N(n_t, np.asarray(est[f"sav_n_E_{src}"]))
    return d[:, 0], d[:, 1], np.asarray(est[f"sav_std_north_{src}"]), np.asarray(est[f"sav_std_east_{src}"])


def test_guide_example_smoothed_position(example, tmp_path):
    from navlab.core.results import load_results
    wd = _copy(example, tmp_path)
    r = _run(wd)
    assert r.summary["sensors_used"] == ["posm", "depthm", "DVL", "cmps"]
    assert r.summary["n_states"] == 22
    dn, de, sn, se = _hor_err(wd, "smooth")
    rms = np.sqrt(np.mean(dn ** 2 + de ** 2))
    assert rms < 3.0, rms
    assert np.mean((np.abs(dn) <= 3 * sn) & (np.abs(de) <= 3 * se)) >= 0.99
    est = load_results(wd, "est")
    for name in ("KF_tv", "sav_n_E_KF_u", "sav_z_smooth", "sav_roll_smooth", "sav_yaw_KF_u",
                 "sav_v_EB_B_smooth", "sav_wander_azimuth_smooth", "sav_Domg_gyro_bias_smooth",
                 "sav_Df_acc_bias_KF_u", "sav_Dp_posm_bias_smooth", "sav_Dz_depthm_bias_smooth",
                 "sav_Dv_DVL_bias_smooth", "sav_Dyaw_cmps_bias_smooth", "sav_std_north_smooth",
                 "sav_std_yaw_KF_u", "sav_std_v_EB_B_smooth", "sav_std_Dv_DVL_bias_smooth",
                 "naveq_tv", "sav_n_E_naveq_c", "sav_KF_n_meas", "sav_KF_no_meas",
                 "DVL_innov_tv", "sav_innov_DVL", "sav_innov_std_posm"):
        assert name in est, name
    N = est["KF_tv"].shape[0]
    assert est["sav_n_E_smooth"].shape == (N, 3)
    # standardized innovations are ~N(0,1) when the models are right
    for s in ("posm", "depthm", "DVL", "cmps"):
        w = np.asarray(est[f"sav_innov_std_{s}"])
        assert 0.6 < np.sqrt(np.mean(w ** 2)) < 1.4, s
    # the KF steps: at IMU times, every measurement used, several at once sometimes; the
    # guide's cov_matrix.ini has DVL_was_used_for_init = 1, so the DVL measurement at the start
    # gave the initial velocity and is not processed again (navlab.estimator.inputs)
    assert r.summary["n_measurements_used_for_init"]["DVL"] == 1
    assert r.summary["n_measurements_used"]["DVL"] == 241 - 1
    assert r.summary["n_KF_steps_with_several_measurements"] > 0
    log = (wd / "estimator_log.txt").read_text()
    assert "sav_v_EB_B_DVL_m.txt" in log and "plot later with: navlab-plot" in log
    assert "summary" in est.meta and "models" in est.meta


def test_dropouts_and_ignored_measurements(example, tmp_path):
    from navlab.core import datafiles
    wd = _copy(example, tmp_path)
    d = wd / "data"
    for s in ("posm", "depthm", "DVL", "cmps"):
        sd = sensor_files.read_sensor(d, s)
        keep = (sd.tv < 150) | (sd.tv > 165)
        sensor_files.write_sensor(d, s, sd.tv[keep], **{k: v[keep] for k, v in sd.values.items()})
    # one DVL measurement after the IMU data: ignored and counted
    sd = sensor_files.read_sensor(d, "DVL")
    sensor_files.write_sensor(d, "DVL", np.append(sd.tv, 300.0),
                           sav_v_EB_B_DVL_m=np.vstack([sd.values["sav_v_EB_B_DVL_m"], [[2, 0, 0]]]))
    r = _run(wd)
    assert r.summary["n_KF_steps_without_measurements"] >= 14
    assert r.summary["n_measurements_ignored_outside_interval"]["DVL"] == 1
    t = r.filter.schedule.t
    assert np.diff(t).max() <= 1.0 + 0.05 + 1e-9


#: |f^L| on the guide's trajectory (gravity 9.819 m/s^2 at 60 deg N, +-13 deg pitch oscillation,
#: 0.21 m/s^2 forward acceleration): below 10 m/s^2
F_MAX = 10.0


def free_inertial_std(wd, t):
    """Analytic 1-sigma horizontal position error per axis [m] of free inertial navigation with
    the IMU of ``IMU_sim.ini`` at times t [s] (N,), from an error-free start.

    Short-time (t << Schuler period 84 min, t <= T of the biases) error model in L: attitude
    error psi' = -R_LB eps_gyro, velocity error dv' = R_LB eps_acc - psi x f^L, position error
    dp' = dv.  Per horizontal axis the contributions are independent and their variances add:

    * accelerometer bias (Markov std sigma_a): |dp| <= sigma_a t^2 / 2 (a random constant is the
      upper bound of a Markov process over t; the Schuler feedback, 1 - cos(w_s t) <= (w_s t)^2
      / 2, only lowers it);
    * gyro bias (std sigma_g) through the tilt: sigma_g F t^3 / 6;
    * gyro white noise (power density N_g, angle random walk) through the tilt:
      N_g F t^(5/2) / sqrt(20);
    * accelerometer white noise (N_a, velocity random walk): N_a t^(3/2) / sqrt(3).

    The largest std of the three axes is used for each (a rotated isotropic vector keeps its
    per-axis std, and |R_LB e| = 1 bounds the time-varying mapping); F = F_MAX bounds |f^L|.
    Scale factors (1e-4, 2e-4) times the trajectory's rates and forces add < 1 mm here.
    """
    from navlab.core.config import load_config
    from navlab.sensors.configs import IMUSimConfig
    imu = load_config(IMUSimConfig, wd)
    sa, sg = imu.vec("std_Df_acc_bias").max(), imu.vec("std_Domg_gyro_bias").max()
    Ng, Na = imu.vec("pd_mn_gyro").max(), imu.vec("pd_mn_acc").max()
    t = np.asarray(t, float)
    return np.sqrt((sa * t ** 2 / 2) ** 2 + (sg * F_MAX * t ** 3 / 6) ** 2
                   + (Ng * F_MAX * t ** 2.5 / np.sqrt(20)) ** 2 + (Na * t ** 1.5 / np.sqrt(3)) ** 2)


def test_imu_and_depth_only(example, tmp_path):
    """IMU + depth only (posm, DVL and compass files removed).  Bounds from the models:

    * depth: only the depth sensor measures it, so the estimated depth is the measured one up to
      the sensor's error, std sqrt(std_Dz_depthm_bias^2 + std_w_depthm^2) = 0.151 m from
      depthm_sim.ini; every KF and smoothed depth error within 4.5 of that (measured max 0.29 m),
      and the smoothed depth std within [0.8, 1.01] of it (measured 0.147-0.1517 m: the bias is
      not observable, the white noise averages out; 0.3 % above at t = 0, where the first depth
      measurement gave the initial depth and is not processed again);
    * horizontal: nothing aids it, so it is free inertial navigation from the true start
      (estimator.ini's initial values are the simulator's): within 4.5 x
      :func:`free_inertial_std` (340 m at 240 s; measured 233 m) and within 4.5 x the filter's
      own north/east std (measured ratio at most 0.53: the filter's P0 allows a 0.2 deg tilt).
    """
    from navlab.core.config import load_config
    from navlab.core.nvector import n_EA_E_and_n_EB_E2p_AB_N
    from navlab.core.results import load_results
    from navlab.sensors.configs import DepthmSimConfig
    wd = _copy(example, tmp_path)
    for f in ("posm_tv", "sav_n_E_posm_m", "DVL_tv", "sav_v_EB_B_DVL_m", "cmps_tv",
              "sav_yaw_north_cmps_m"):
        (wd / "data" / f"{f}.txt").unlink()
    r = _run(wd)
    assert r.summary["sensors_used"] == ["depthm"] and r.summary["n_states"] == 16
    est, sim = load_results(wd, "est"), load_results(wd, "sim")
    assert "sav_Dz_depthm_bias_smooth" in est and "sav_Dv_DVL_bias_smooth" not in est
    dm = load_config(DepthmSimConfig, wd)
    s_depth = np.hypot(dm.std_Dz_depthm_bias, dm.std_w_depthm)
    t = np.asarray(est["KF_tv"])
    assert t[-1] == pytest.approx(240.0)
    n_t, z_t, _, _, _ = truth_at(sim, t)
    s_h = free_inertial_std(wd, t)
    for src in ("KF_u", "smooth"):
        dz = np.asarray(est[f"sav_z_{src}"]) - z_t
        assert np.abs(dz).max() <= 4.5 * s_depth, (src, np.abs(dz).max())
        d = n_EA_E_and_n_EB_E2p_AB_N(n_t, np.asarray(est[f"sav_n_E_{src}"]))[:, :2]
        std = np.column_stack([est[f"sav_std_north_{src}"], est[f"sav_std_east_{src}"]])
        assert np.all(np.isfinite(d)) and np.all(np.abs(d) <= 4.5 * s_h[:, None] + 0.01), src
        assert np.all(np.abs(d) <= 4.5 * std), src
    sz = np.asarray(est["sav_std_z_smooth"])
    assert 0.8 * s_depth <= sz.min() and sz.max() <= 1.01 * s_depth, (sz.min(), sz.max())
    w = np.asarray(est["sav_innov_std_depthm"])
    assert 0.6 < np.sqrt(np.mean(w ** 2)) < 1.4


def test_wrong_model_is_reported(example, tmp_path):
    wd = _copy(example, tmp_path)
    for a in "xyz":
        set_key(wd / "Estimator.ini", f"std_w_DVL_{a}", 6e-4)   # 10x smaller than simulated
    r = _run(wd)
    assert any("DVL" in w and "worse than modelled" in w for w in r.summary["warnings"])


def _free_inertial_prediction(sim, t):
    """Position error [m] (N, 3: north, east, down) that the simulator's realized IMU errors
    (Markov biases, scale factors, from data/results/sim) cause in free inertial navigation at
    the IMU times t (N,), by the short-time error model of :func:`free_inertial_std` integrated
    over each IMU interval (true increments and attitude of the simulator; Schuler, Coriolis
    and Earth-rate couplings left out: below 5 % of the error over 240 s)."""
    tv = np.asarray(sim["IMU_tv"])
    assert np.allclose(tv, t, atol=1e-9)
    h = np.diff(tv, prepend=0.0)
    i = np.clip(np.searchsorted(np.asarray(sim["t"]), t - 1e-9), 0, None)
    R_LB = np.asarray(sim["R_LB"])[i]
    f_B = np.asarray(sim["sav_delta_v_true"]) / h[:, None]
    w_B = np.asarray(sim["sav_delta_theta_true"]) / h[:, None]
    e_acc = np.asarray(sim["sav_Df_acc_bias"]) + np.asarray(sim["Df_acc_sf"]) * f_B
    e_gyro = np.asarray(sim["sav_Domg_gyro_bias"]) + np.asarray(sim["Domg_gyro_sf"]) * w_B
    rot = lambda v: np.einsum("nij,nj->ni", R_LB, v)                    # noqa: E731
    psi = -np.cumsum(rot(e_gyro) * h[:, None], axis=0)
    dv = np.cumsum((rot(e_acc) - np.cross(psi, rot(f_B))) * h[:, None], axis=0)
    return np.cumsum(dv * h[:, None], axis=0)


def test_naveq_only(example, tmp_path):
    """naveq_only = 1: free inertial navigation, checked against the truth two ways.

    1. Statistically, from IMU_sim.ini alone: the horizontal error within 4.5 x
       :func:`free_inertial_std` at every step (340 m at 240 s; measured 206 / 365 m N / E).
    2. Deterministically, from the realized IMU errors of this run: the error equals
       :func:`_free_inertial_prediction` up to what that leaves out, the white noise (its
       random walks, the last two terms of free_inertial_std: 56 m at 240 s) within 4.5 sigma
       plus 5 % of the predicted error (Schuler, Coriolis), plus 0.5 m.  Measured: 46 / 16 m
       N / E of (-252, 380) m predicted; vertical 135.1 m predicted, 134.6 m found.
    """
    from navlab.core.config import load_config
    from navlab.core.nvector import n_EA_E_and_n_EB_E2p_AB_N
    from navlab.core.results import load_results
    from navlab.sensors.configs import IMUSimConfig
    wd = _copy(example, tmp_path)
    set_key(wd / "Estimator.ini", "naveq_only", 1)
    _run(wd)
    est, sim = load_results(wd, "est"), load_results(wd, "sim")
    assert "KF_tv" not in est
    t = np.asarray(est["naveq_tv"])
    assert np.allclose(np.diff(t), 0.1) and t[0] == 0.0 and t[-1] == pytest.approx(240.0)
    assert est["sav_n_E_naveq_c"].shape == (t.size, 3)
    t = t[1:]                                       # after each IMU interval (0 is the start)
    n_t, z_t, _, _, _ = truth_at(sim, t)
    e = n_EA_E_and_n_EB_E2p_AB_N(n_t, np.asarray(est["sav_n_E_naveq_c"])[1:])[:, :2]
    e_z = np.asarray(est["sav_z_naveq_c"])[1:] - z_t
    s_h = free_inertial_std(wd, t)
    assert np.all(np.abs(e) <= 4.5 * s_h[:, None] + 0.01)
    assert np.abs(e[-1]).max() > 1.0                # the IMU errors do act (not the truth)
    imu = load_config(IMUSimConfig, wd)
    Ng, Na = imu.vec("pd_mn_gyro").max(), imu.vec("pd_mn_acc").max()
    s_noise = np.hypot(Ng * F_MAX * t ** 2.5 / np.sqrt(20), Na * t ** 1.5 / np.sqrt(3))
    p = _free_inertial_prediction(sim, t)
    tol = 4.5 * s_noise[:, None] + 0.05 * np.abs(p[:, :2]) + 0.5
    assert np.all(np.abs(e - p[:, :2]) <= tol), np.max(np.abs(e - p[:, :2]) / tol)
    s_vert = 4.5 * Na * t ** 1.5 / np.sqrt(3) + 0.05 * np.abs(p[:, 2]) + 0.5
    assert np.all(np.abs(e_z - p[:, 2]) <= s_vert)


def test_quality_file_and_perfect_init(example, tmp_path):
    from navlab.core import datafiles
    from navlab.core.results import load_results
    wd = _copy(example, tmp_path)
    n = sensor_files.read_sensor(wd / "data", "DVL").tv.size
    std = np.full((n, 3), 6e-3)
    bias = np.full((n, 3), 3e-3)
    T = np.where(np.arange(n)[:, None] < n // 2, 800.0, 400.0) * np.ones((1, 3))
    datafiles.write_quality(wd / "DVL_est_quality.txt", std, bias, T)
    set_key(wd / "Estimator.ini", "initial_P_KF_from_file", 0)
    r = _run(wd)
    est = load_results(wd, "est")
    assert est.meta["models"]["Dv_DVL_bias"]["T"] == "varying"
    assert set(np.unique(est["sav_model_T_Dv_DVL_bias"])) == {400.0, 800.0}
    assert "perfect" in r.summary["initial_covariance"]


def test_covariance_file_checks(example, tmp_path):
    from navlab.core.errors import NavlabError
    from navlab.core import datafiles
    from navlab.estimator.covariance import make_and_save_cov_matrix
    wd = _copy(example, tmp_path)
    p = make_and_save_cov_matrix(wd)
    P = datafiles.read_covariance(p)
    assert P.shape == (22, 22)
    assert np.linalg.eigvalsh(P).min() > -1e-12 * np.abs(P).max()
    # posm used for init: cov(dp_x, Dp_posm_bias_x) = -P_bias and var(dp_x) >= P_bias
    assert P[0, 15] == pytest.approx(-4.0) and P[0, 0] >= 4.0
    assert P[2, 17] == pytest.approx(-0.15 ** 2)
    set_key(wd / "Estimator.ini", "auto_create_cov_matrix", 0)
    datafiles.write_covariance(p, np.eye(21))
    with pytest.raises(NavlabError, match="initial_P_KF_u.txt.*21x21 but the state vector has 22"):
        _run(wd)
    Q = np.eye(22); Q[0, 1] = Q[1, 0] = 2.0                     # not PSD
    datafiles.write_covariance(p, Q)
    with pytest.raises(NavlabError, match="positive semi-definite"):
        _run(wd)
    assert not (wd / "data" / "results" / "est").exists()       # nothing written half


def test_bad_inputs(example, tmp_path):
    from navlab.core.errors import NavlabError
    wd = _copy(example, tmp_path)
    d = wd / "data"
    lines = (d / "sav_z_depthm_m.txt").read_text().splitlines()
    (d / "sav_z_depthm_m.txt").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(NavlabError, match="rows"):
        _run(wd)
    (d / "sav_z_depthm_m.txt").write_text("\n".join(lines[:5] + ["nan"] + lines[6:]) + "\n")
    with pytest.raises(NavlabError, match="(?i)nan"):
        _run(wd)
    for f in ("IMU_tv", "sav_delta_theta_gyro_m", "sav_delta_v_acc_m"):
        (d / f"{f}.txt").unlink()
    with pytest.raises(NavlabError, match="IMU measurements must be present"):
        _run(wd)
    assert not (d / "results" / "est").exists()


def test_sensor_values_for_init_writes_values_only(example, tmp_path):
    from navlab.estimator.init import get_sensor_values_for_init
    from navlab.core.config import load_config
    from navlab.sensors.configs import EstimatorConfig
    wd = _copy(example, tmp_path)
    before = (wd / "Estimator.ini").read_bytes()            # CRLF, latin-1 comments
    text = get_sensor_values_for_init(wd, t=50.0, write=True)
    assert "Latitude_deg = 60.0000" in text and "yaw_deg = 90." in text
    after = (wd / "Estimator.ini").read_bytes()
    assert (wd / "Estimator.ini.bak").read_bytes() == before
    # only the value texts of the initial-value keys changed: every other line, its comment
    # and its line end (CRLF) are byte for byte the same
    a, b = before.splitlines(keepends=True), after.splitlines(keepends=True)
    assert len(a) == len(b)
    changed = {re.match(rb"\s*(\w+)", y).group(1).decode() for x, y in zip(a, b) if x != y}
    assert changed and changed <= {"Latitude_deg", "Longitude_deg", "z", "roll_deg", "pitch_deg",
                                   "yaw_deg", "v_EB_B_x", "v_EB_B_y", "v_EB_B_z"}, changed
    for x, y in zip(a, b):
        if x != y:
            assert x.split(b"%")[1:] == y.split(b"%")[1:] and y.endswith(b"\r\n"), (x, y)
    cfg = load_config(EstimatorConfig, wd)
    from navlab.core.results import load_results
    sim = load_results(wd, "sim")
    k = int(np.argmin(np.abs(np.asarray(sim["t"]) - 50.0)))
    assert cfg.z == pytest.approx(float(sim["z"][k]), abs=0.6)
    assert np.radians(cfg.yaw_deg) == pytest.approx(float(sim["yaw_north"][k]), abs=0.05)
