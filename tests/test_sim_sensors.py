"""Sensor error models: statistics of every error component, the measurement equations, and the
posm conversion checked with FFI's nvector package."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from navlab.simulator import sensors as S
from navlab.simulator.quality import quality_from_intervals
from navlab.sensors.cmps import CMPS
from navlab.sensors.depthm import DEPTHM
from navlab.sensors.dvl import DVL
from navlab.sensors.posm import POSM

from legacy_fixtures import legacy_workdir, set_key

D = math.pi / 180


def _imu_params(**kw):
    z = np.zeros(3)
    base = dict(pd_mn_gyro=z, std_Domg_gyro_bias=z, T_Domg_gyro_bias=np.full(3, 600.0),
                std_Domg_gyro_sf=z, std_gyro_misalign=z, std_Domg_gyro_const=z, pd_mn_acc=z,
                std_Df_acc_bias=z, T_Df_acc_bias=np.full(3, 600.0), std_Df_acc_sf=z,
                std_acc_misalign=z, std_Df_acc_const=z)
    base.update({k: np.broadcast_to(np.asarray(v, float), (3,)).copy() for k, v in kw.items()})
    return S.IMUParams(**base)


def test_imu_white_noise_and_markov_statistics():
    h, M = 0.01, 400_000
    tv = h * np.arange(1, M + 1)
    p = _imu_params(pd_mn_gyro=[2.91e-5, 1e-4, 3e-6], pd_mn_acc=9.81e-5,
                    std_Domg_gyro_bias=[4.85e-6, 1e-5, 2e-6], T_Domg_gyro_bias=1.0,
                    std_Df_acc_bias=1.1e-2, T_Df_acc_bias=[0.5, 1.0, 2.0])
    zero = np.zeros((M, 3))
    dth_m, dv_m, e = S.simulate_imu(tv, zero, zero, h, p, np.random.default_rng(1))
    np.testing.assert_allclose(np.sqrt(np.mean(e.sav_w_gyro ** 2, 0)), p.pd_mn_gyro * math.sqrt(h),
                               rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(e.sav_w_acc ** 2, 0)), p.pd_mn_acc * math.sqrt(h),
                               rtol=0.05)
    for b, std, T in ((e.sav_Domg_gyro_bias, p.std_Domg_gyro_bias, p.T_Domg_gyro_bias),
                      (e.sav_Df_acc_bias, p.std_Df_acc_bias, p.T_Df_acc_bias)):
        np.testing.assert_allclose(np.sqrt(np.mean(b ** 2, 0)), std, rtol=0.05)
        for j in range(3):
            lag = int(round(T[j] / h))
            x = b[:, j]
            rho = np.mean(x[:-lag] * x[lag:]) / np.mean(x * x)
            assert abs(rho - math.exp(-1)) < 0.1 * math.exp(-1)
    # with zero truth, measurement = bias * h + white exactly
    np.testing.assert_allclose(dth_m, e.sav_Domg_gyro_bias * h + e.sav_w_gyro, rtol=0, atol=1e-20)


@pytest.mark.slow
def test_scale_factor_misalignment_constant_draws_and_equation():
    n_runs = 3000
    sf, mis, c = [], [], []
    x = np.array([[0.3, -0.2, 0.9]])
    p = _imu_params(std_Domg_gyro_sf=[1e-4, 2e-4, 3e-4], std_gyro_misalign=[1e-3, 2e-3, 3e-3],
                    std_Domg_gyro_const=[1e-6, 2e-6, 3e-6])
    for seed in range(n_runs):
        m, _, e = S.simulate_imu(np.array([0.1]), x, x, 0.1, p, np.random.default_rng(seed))
        sf.append(e.Domg_gyro_sf)
        mis.append(e.gyro_misalign)
        c.append(e.Domg_gyro_const)
        if seed < 5:   # the documented equation, built independently with scipy
            from scipy.spatial.transform import Rotation
            R_SB = Rotation.from_rotvec(e.gyro_misalign).as_matrix().T
            ref = (1 + e.Domg_gyro_sf) * (R_SB @ x[0]) + e.Domg_gyro_const * 0.1
            np.testing.assert_allclose(m[0], ref, rtol=1e-14, atol=1e-18)
    for arr, std in ((sf, p.std_Domg_gyro_sf), (mis, p.std_gyro_misalign),
                     (c, p.std_Domg_gyro_const)):
        np.testing.assert_allclose(np.sqrt(np.mean(np.square(arr), 0)), std, rtol=0.05)


def test_markov_with_varying_quality_keeps_stationary_std():
    dt, K = 0.1, 300_000
    tv = dt * np.arange(K)
    std = np.where(tv < tv[-1] / 2, 1.0, 3.0)[:, None] * np.ones((1, 2))
    T = np.where(tv < tv[-1] / 2, 1.0, 0.5)[:, None] * np.ones((1, 2))
    x = S.markov_series(tv, std, T, np.random.default_rng(3).standard_normal((K, 2)))
    first = x[100:K // 2]
    second = x[K // 2 + 100:]
    np.testing.assert_allclose(np.sqrt(np.mean(first ** 2, 0)), 1.0, rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(second ** 2, 0)), 3.0, rtol=0.05)
    lag = 5     # 0.5 s = T in the second half
    rho = np.mean(second[:-lag] * second[lag:], 0) / np.mean(second ** 2, 0)
    np.testing.assert_allclose(rho, math.exp(-1), rtol=0.1)


def test_aiding_errors_statistics():
    K = 200_000
    tv = 0.5 * np.arange(K)
    q = S.ErrorModel.constant(K, [0.02, 0.05, 0.1], [0.15, 0.3, 0.01], [5.0, 10.0, 2.0])
    e = S.simulate_aiding_errors(tv, q, [0.0, 0.0, 0.0], np.random.default_rng(9))
    np.testing.assert_allclose(np.sqrt(np.mean(e.white ** 2, 0)), [0.02, 0.05, 0.1], rtol=0.05)
    np.testing.assert_allclose(np.sqrt(np.mean(e.bias ** 2, 0)), [0.15, 0.3, 0.01], rtol=0.05)
    for j, T in enumerate([5.0, 10.0, 2.0]):
        lag = int(T / 0.5)
        x = e.bias[:, j]
        assert abs(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x) - math.exp(-1)) < 0.037


def test_posm_error_is_displacement_in_L_checked_with_nvector_package():
    nv = pytest.importorskip("nvector")
    from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL
    rng = np.random.default_rng(2)
    K = 50
    lat = rng.uniform(-89, 89.99, K) * D
    lon = rng.uniform(-180, 180, K) * D
    wa = rng.uniform(-np.pi, np.pi, K)
    z = rng.uniform(0, 3000, K)
    n = lat_long2n_E(lat, lon)
    R_EL = n_E_and_wa2R_EL(n, wa)
    dp = rng.normal(0, 5.0, (K, 2))
    truth = SimpleNamespace(n_EB_E=n, z=z, R_EL=R_EL)
    n_m = POSM.measure(truth, np.arange(K), SimpleNamespace(total_additive=dp))
    assert np.max(np.abs(np.linalg.norm(n_m, axis=1) - 1)) < 1e-15
    R_Ee = nv.E_rotation("E")
    for k in range(K):
        # vector from the true to the measured point at the true depth, in E, then into L
        p_AB_E = nv.n_EA_E_and_n_EB_E2p_AB_E(n[k].reshape(3, 1), n_m[k].reshape(3, 1),
                                             z_EA=z[k], z_EB=z[k], R_Ee=R_Ee).ravel()
        p_AB_L = R_EL[k].T @ p_AB_E
        np.testing.assert_allclose(p_AB_L[:2], dp[k], atol=1e-5)   # 10 um on a 5 m error
        sag = np.sum(dp[k] ** 2) / (2 * 6.37e6)     # tangent plane vs ellipsoid at 5 m
        assert abs(p_AB_L[2] - sag) < 2e-7


def test_depth_dvl_compass_equations():
    K = 1000
    rng = np.random.default_rng(4)
    tv = np.arange(K, dtype=float)
    e1 = S.simulate_aiding_errors(tv, S.ErrorModel.constant(K, [0.02], [0.15], [100.0]), [0.5], rng)
    z = rng.uniform(0, 100, K)
    np.testing.assert_allclose(DEPTHM.measure(SimpleNamespace(z=z), np.arange(K), e1) - z,
                               e1.bias[:, 0] + e1.const[0] + e1.white[:, 0], atol=1e-12)
    q3 = S.ErrorModel.constant(K, [0.0] * 3, [0.0] * 3, [800.0] * 3)
    e3 = S.simulate_aiding_errors(tv, q3, [0.0] * 3, rng, std_sf=[1e-2] * 3,
                                  std_misalign=[0.0] * 3)
    v = rng.normal(0, 2, (K, 3))
    np.testing.assert_allclose(DVL.measure(SimpleNamespace(v_EB_B=v), np.arange(K), e3),
                               v * (1 + e3.sf), rtol=1e-15)
    ec = S.simulate_aiding_errors(tv, S.ErrorModel.constant(K, [2 * D], [0.0], [600.0]), [0.0], rng)
    yaw = np.concatenate([np.zeros(K // 2), np.full(K - K // 2, 2 * np.pi - 1e-12)])
    y = CMPS.measure(SimpleNamespace(yaw_north=yaw), np.arange(K), ec)
    assert np.all((y >= 0) & (y < 2 * np.pi))
    np.testing.assert_allclose(np.angle(np.exp(1j * (y - yaw - ec.white[:, 0]))), 0, atol=1e-9)


def test_quality_intervals_semantics():
    tv = np.arange(0.0, 200.0, 10.0)
    rows = [np.array([50, 70, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05, 600, 600, 600], float),
            np.array([100, 130, 0.3, 0.3, 0.3], float)]
    q = quality_from_intervals(tv, rows, 3, [6e-3] * 3, [3e-3] * 3, [800.0] * 3)
    assert q.n_groups == 3
    inside = (tv >= 50) & (tv <= 70)
    np.testing.assert_array_equal(q.std_w[inside], 0.1)
    np.testing.assert_array_equal(q.T[inside], 600.0)
    second = (tv >= 100) & (tv <= 130)
    np.testing.assert_array_equal(q.std_w[second], 0.3)
    np.testing.assert_array_equal(q.std_bias[second], 3e-3)  # not given: from the ini
    outside = ~(inside | second)
    np.testing.assert_array_equal(q.std_w[outside], 6e-3)


def test_depth_dependent_posm_bias_std_follows_depth_times_tan_angle(tmp_path):
    """std_posm_bias_is_depth_dependent = 1: the posm bias std is depth * tan(angle) (guide
    E.1.3).  A dive from 50 m to ~2900 m at 1.4 m/s, posm at 1 Hz with a short bias time
    constant (0.5 s, so successive draws correlate by exp(-2) = 0.14): the bias divided by the
    formula must be N(0, 1) overall (1900 x 2 draws: RMS within 6 %) and in each depth third
    (RMS within 10 %), i.e. the std grows in proportion to the depth."""
    from scipy import stats
    from navlab.simulator.run import run_simulator
    legacy_workdir(tmp_path, names=("Simulator.ini", "posm_sim.ini"))
    (tmp_path / "trajrate.py").write_text(
        "def trajrate(t, h):\n    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)\n")
    sim = tmp_path / "Simulator.ini"
    for key, value in (("sim_stoptime", 2000), ("pitch_deg", -45), ("IMU_available", 0),
                       ("depthm_available", 0), ("DVL_available", 0), ("cmps_available", 0),
                       ("save_sim_data_to_files", 0), ("skip_simulation_plot", 1),
                       ("random_seed", 31)):
        set_key(sim, key, value)
    posm = tmp_path / "posm_sim.ini"
    for key, value in (("h_posm", 1), ("std_posm_bias_is_depth_dependent", 1),
                       ("std_Dp_posm_bias_angle_deg", 0.3), ("T_Dp_posm_bias_x", 0.5),
                       ("T_Dp_posm_bias_y", 0.5)):
        set_key(posm, key, value)
    res = run_simulator(tmp_path, quiet=True, plot=False)
    out = res.sensors["posm"]
    z = res.truth.z[out.steps]
    assert z[0] == pytest.approx(50.0) and z[-1] > 2800
    keep = out.tv >= 100.0                     # past the first bias time constants
    u = out.errors.bias[keep] / (np.abs(z[keep]) * math.tan(0.3 * D))[:, None]
    assert abs(np.sqrt(np.mean(u ** 2)) - 1.0) < 0.06
    for part in np.array_split(u, 3):
        assert abs(np.sqrt(np.mean(part ** 2)) - 1.0) < 0.10
    # Gaussian shape of the normalised bias (Kolmogorov-Smirnov on every 4th draw: ~independent)
    assert stats.kstest(u[::4].ravel(), "norm").pvalue > 1e-3
    # the reported quality carries the same std
    np.testing.assert_allclose(out.quality.std_bias[:, 0], np.abs(z) * math.tan(0.3 * D),
                               rtol=1e-12)
