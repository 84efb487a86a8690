"""The IMU scale-factor and misalignment state blocks (docs/estimator.md sections 1-2).

* the navigation kernel's tensors ``int R_LB[a,b] omg_c dt`` and ``int R_LB[a,b] f_c dt`` (the
  couplings' time averages) against scipy quadrature of a closed-form turning body;
* the correction of the increments (naveq ``comp``) is the exact inverse of the simulator's
  measurement equation ``diag(1 + sf) R_SB x``;
* the blocks are off by default and placed after the IMU biases when switched on;
* on the simulated car (tests/data/trajrate_car.py, GNSS-like posm and depthm, 5000 ppm scale
  factors) the scale-factor estimates end within 3 sigma of the simulated values, and the
  observable ones (gyro z from the turns, accelerometer x from accelerating and braking) are
  determined far below their prior std.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.spatial.transform import Rotation

from land_helpers import SF_STD, land_workdir
from navlab.core.earth import OMEGA_IE
from navlab.estimator import naveq as nq

D = math.pi / 180.0


def test_rate_and_force_tensors_of_a_turning_body():
    """Turning at a constant rate with a constant specific force for 1 s: the kernel's
    ``T_w[a,b,c] = int R_LB[a,b] omg_c dt`` and ``T_f`` equal scipy's quadrature of the closed-form
    attitude to the trapezoid error (~h^2 |omega|^2 / 12 of the integral)."""
    omega = np.array([0.1, 0.5, -0.3])
    f_B = np.array([1.0, 0.2, -9.8])
    s = nq.init_nav_state(60 * D, 0.4, 0.3, 10.0, 3 * D, -5 * D, 40 * D, np.zeros(3))
    R_LB0 = s.R_LB.copy()
    w_IL = s.R_EL.T @ np.array([OMEGA_IE, 0.0, 0.0])
    h, n = 0.01, 100
    tv = h * np.arange(1, n + 1)
    sums = np.zeros(nq.N_SUMS_IMU)
    nq._nav_kernel(s.arrays(), nq.ImuArrays(tv, np.tile(omega * h, (n, 1)), np.tile(f_B * h, (n, 1))),
                   0, n, 0.0, np.zeros(3), np.zeros(3), nq.no_compensation(), nq.no_record(), sums)

    def R_LB(t):
        return (Rotation.from_rotvec(-w_IL * t).as_matrix() @ R_LB0
                @ Rotation.from_rotvec(omega * t).as_matrix())

    R_int = quad_vec(R_LB, 0.0, 1.0, epsabs=1e-13, epsrel=1e-13)[0]
    T_w = np.einsum("ab,c->abc", R_int, omega).ravel()
    T_f = np.einsum("ab,c->abc", R_int, f_B).ravel()
    np.testing.assert_allclose(sums[nq.SUM_R_W:nq.SUM_R_W + 27], T_w, rtol=0, atol=2e-6)
    np.testing.assert_allclose(sums[nq.SUM_R_F:nq.SUM_R_F + 27], T_f, rtol=0, atol=4e-5)
    # the short sums array (no IMU states) is what it was: the first 19 entries are the same
    short = np.zeros(nq.N_SUMS)
    s2 = nq.init_nav_state(60 * D, 0.4, 0.3, 10.0, 3 * D, -5 * D, 40 * D, np.zeros(3))
    nq._nav_kernel(s2.arrays(), nq.ImuArrays(tv, np.tile(omega * h, (n, 1)),
                                             np.tile(f_B * h, (n, 1))),
                   0, n, 0.0, np.zeros(3), np.zeros(3), nq.no_compensation(), nq.no_record(), short)
    np.testing.assert_array_equal(short, sums[:nq.N_SUMS])


def test_compensation_inverts_the_simulator_measurement_equation():
    """``imu_compensation`` (the filter's correction from the estimates) times the simulator's
    ``diag(1 + sf) R_SB`` (navlab.sensors.base.scale_and_misalign) is the identity to round-off,
    for scale factors of 1 % and misalignments of 2 deg."""
    from navlab.estimator.kalman_loop import imu_compensation
    from navlab.sensors.base import misalignment_R_SB, scale_and_misalign
    rng = np.random.default_rng(3)
    sf_g, sf_a = rng.normal(0, 1e-2, 3), rng.normal(0, 1e-2, 3)
    e_g, e_a = rng.normal(0, 2 * D, 3), rng.normal(0, 2 * D, 3)
    b_hat = np.concatenate([np.zeros(15), sf_g, sf_a, e_g, e_a])
    comp = np.zeros((2, 3, 3))
    imu_compensation(b_hat, np.array([15, 18, 21, 24], dtype=np.int64), comp)
    for i, (sf, e) in enumerate(((sf_g, e_g), (sf_a, e_a))):
        M = scale_and_misalign(np.eye(3), sf, misalignment_R_SB(e)).T   # columns: images of e_j
        np.testing.assert_allclose(comp[i] @ M, np.eye(3), rtol=0, atol=1e-15)
    # absent blocks: the identity
    imu_compensation(b_hat, np.full(4, -1, dtype=np.int64), comp)
    np.testing.assert_array_equal(comp, np.broadcast_to(np.eye(3), (2, 3, 3)))


def test_blocks_off_by_default_and_after_the_imu_biases(tmp_path):
    """Without the new keys the state is the guide's; with them the four blocks follow the IMU
    biases (coupled, before the sensor biases), and navlab-cov's P0 has their model variances."""
    from navlab.core.config import load_config
    from navlab.estimator.covariance import make_cov_matrix
    from navlab.estimator.layout import StateLayout
    from navlab.sensors.configs import CovMatrixConfig, EstimatorConfig
    from navlab.templates import new_workdir
    from legacy_fixtures import set_key
    new_workdir("sim", tmp_path)
    cfg = load_config(EstimatorConfig, tmp_path)
    assert cfg.estimate_IMU_scale_factors == 0 and cfg.estimate_IMU_misalignment == 0
    sensors = ("posm", "depthm", "DVL", "cmps")
    assert StateLayout.for_sensors(sensors, cfg).n == 22
    for k in ("estimate_IMU_scale_factors", "estimate_IMU_misalignment"):
        set_key(tmp_path / "estimator.ini", k, 1)
    cfg = load_config(EstimatorConfig, tmp_path)
    lay = StateLayout.for_sensors(sensors, cfg)
    assert lay.n == 34 and lay.n_coupled == 27
    assert [b.name for b in lay.blocks[1:7]] == ["gyro", "acc", "gyro_sf", "acc_sf", "gyro_mis",
                                                 "acc_mis"]
    assert list(lay.imu_offsets()) == [15, 18, 21, 24]
    P0 = make_cov_matrix(cfg, load_config(CovMatrixConfig, tmp_path), lay)
    np.testing.assert_allclose(np.sqrt(np.diag(P0)[15:27]),
                               [1e-4] * 3 + [2e-4] * 3 + [0.05 * D] * 6, rtol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_scale_factors_converge_on_a_simulated_car(tmp_path, seed):
    """Two cycles of the car (420 s) with 5000 ppm scale-factor errors: every scale-factor
    estimate (filter at the end and smoother) within 3 sigma of the simulated value; the gyro z
    std below 0.2 and the accelerometer x std below 0.5 of the prior (observable).
    Measured (seed 1): gyro z std 650 ppm, accelerometer x/y/z 1500 / 1190 / 880 ppm against the
    5000 prior; error / std at most 0.71."""
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    wd = land_workdir(tmp_path / "car", seed=seed)
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    est, sim = load_results(wd), load_results(wd, "sim")
    for name in ("Domg_gyro_sf", "Df_acc_sf"):
        true = np.asarray(sim[name])
        for src in ("KF_u", "smooth"):
            e = true - est[f"sav_{name}_{src}"][-1]
            s = est[f"sav_std_{name}_{src}"][-1]
            assert np.all(np.abs(e) < 3 * s), (name, src, e / s)
    g = est["sav_std_Domg_gyro_sf_KF_u"][-1]
    a = est["sav_std_Df_acc_sf_KF_u"][-1]
    assert g[2] < 0.2 * SF_STD["gyro"] and a[0] < 0.5 * SF_STD["acc"], (g, a)
