"""navlab-est end to end on the guide's example working directory (simulated), and its variants:
sensor dropouts, IMU + depth only, wrong models, naveq only, ZUPT, quality files, bad input."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key, truth_at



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
    from navlab.nvector import n_EA_E_and_n_EB_E2p_AB_N
    from navlab.results import load_results
    est, sim = load_results(wd, "est"), load_results(wd, "sim")
    t = np.asarray(est["KF_tv"])
    n_t, z_t, _, _, _ = truth_at(sim, t)
    d = n_EA_E_and_n_EB_E2p_AB_N(n_t, np.asarray(est[f"sav_n_E_{src}"]))
    return d[:, 0], d[:, 1], np.asarray(est[f"sav_std_north_{src}"]), np.asarray(est[f"sav_std_east_{src}"])


def test_guide_example_smoothed_position(example, tmp_path):
    from navlab.results import load_results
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
    from navlab import datafiles
    wd = _copy(example, tmp_path)
    d = wd / "data"
    for s in ("posm", "depthm", "DVL", "cmps"):
        sd = datafiles.read_sensor(d, s)
        keep = (sd.tv < 150) | (sd.tv > 165)
        datafiles.write_sensor(d, s, sd.tv[keep], **{k: v[keep] for k, v in sd.values.items()})
    # one DVL measurement after the IMU data: ignored and counted
    sd = datafiles.read_sensor(d, "DVL")
    datafiles.write_sensor(d, "DVL", np.append(sd.tv, 300.0),
                           sav_v_EB_B_DVL_m=np.vstack([sd.values["sav_v_EB_B_DVL_m"], [[2, 0, 0]]]))
    r = _run(wd)
    assert r.summary["n_KF_steps_without_measurements"] >= 14
    assert r.summary["n_measurements_ignored_outside_interval"]["DVL"] == 1
    t = r.filter.schedule.t
    assert np.diff(t).max() <= 1.0 + 0.05 + 1e-9


def test_imu_and_depth_only(example, tmp_path):
    wd = _copy(example, tmp_path)
    for f in ("posm_tv", "sav_n_E_posm_m", "DVL_tv", "sav_v_EB_B_DVL_m", "cmps_tv",
              "sav_yaw_north_cmps_m"):
        (wd / "data" / f"{f}.txt").unlink()
    r = _run(wd)
    assert r.summary["sensors_used"] == ["depthm"] and r.summary["n_states"] == 16
    from navlab.results import load_results
    est = load_results(wd, "est")
    assert "sav_Dz_depthm_bias_smooth" in est and "sav_Dv_DVL_bias_smooth" not in est
    assert np.all(np.isfinite(est["sav_std_north_smooth"]))


def test_wrong_model_is_reported(example, tmp_path):
    wd = _copy(example, tmp_path)
    for a in "xyz":
        set_key(wd / "Estimator.ini", f"std_w_DVL_{a}", 6e-4)   # 10x smaller than simulated
    r = _run(wd)
    assert any("DVL" in w and "worse than modelled" in w for w in r.summary["warnings"])


def test_naveq_only(example, tmp_path):
    from navlab.results import load_results
    wd = _copy(example, tmp_path)
    set_key(wd / "Estimator.ini", "naveq_only", 1)
    r = _run(wd)
    est = load_results(wd, "est")
    assert "KF_tv" not in est
    t = np.asarray(est["naveq_tv"])
    assert np.allclose(np.diff(t), 0.1) and t[0] == 0.0
    assert est["sav_n_E_naveq_c"].shape == (t.size, 3)


def test_quality_file_and_perfect_init(example, tmp_path):
    from navlab import datafiles
    from navlab.results import load_results
    wd = _copy(example, tmp_path)
    n = datafiles.read_sensor(wd / "data", "DVL").tv.size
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
    from navlab.errors import NavlabError
    from navlab import datafiles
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
    from navlab.errors import NavlabError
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
    from navlab.config import EstimatorConfig, load_config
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
    from navlab.results import load_results
    sim = load_results(wd, "sim")
    k = int(np.argmin(np.abs(np.asarray(sim["t"]) - 50.0)))
    assert cfg.z == pytest.approx(float(sim["z"][k]), abs=0.6)
    assert np.radians(cfg.yaw_deg) == pytest.approx(float(sim["yaw_north"][k]), abs=0.05)
