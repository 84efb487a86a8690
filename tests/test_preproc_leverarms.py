"""Lever arms, misalignment and known constant errors (navlab.preproc.leverarms) against the
nvector package and rigid-body kinematics worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.core.config import PreprocConfig
from navlab.preproc import leverarms as LA
from navlab.core.rotation import zyx2R

DEG = np.pi / 180


def _cfg(**kw):
    """The guide's preproc.ini with some keys changed."""
    from navlab.core.config.base import key_specs
    return PreprocConfig(**{**{k: s.template_value for k, s in key_specs(PreprocConfig).items()},
                            **kw})


def test_lever_arm_is_sensor_minus_imu():
    cfg = PreprocConfig.example()
    np.testing.assert_allclose(LA.lever_arm(cfg, "DVL"), [-3.355 + 3.620, 0, 0.456 - 0.076])
    np.testing.assert_allclose(LA.lever_arm(cfg, "posm"), [-3.4747 + 3.62, -0.215, -0.3967 - 0.076])


def test_posm_and_depth_compensation_against_nvector_package():
    nv = pytest.importorskip("nvector")
    R_Ee = nv.E_rotation("E")
    rng = np.random.default_rng(5)
    K = 50
    lat = rng.uniform(-80, 80, K) * DEG
    lon = rng.uniform(-180, 180, K) * DEG
    z = rng.uniform(0, 3000, K)
    R_NB = zyx2R(rng.uniform(0, 2 * np.pi, K), rng.uniform(-0.5, 0.5, K), rng.uniform(-0.5, 0.5, K))
    l = np.array([2.5, -0.8, -1.3])
    n_imu = nv.lat_lon2n_E(lat, lon, R_Ee)                     # (3, K)
    p_imu = nv.n_EB_E2p_EB_E(n_imu, depth=z, R_Ee=R_Ee)         # (3, K)
    R_EN = nv.n_E2R_EN(n_imu, R_Ee).transpose(2, 0, 1)          # (K, 3, 3)
    p_tr = p_imu.T + np.einsum("kij,kjl,l->ki", R_EN, R_NB, l)
    n_tr, z_tr = nv.p_EB_E2n_EB_E(p_tr.T, R_Ee=R_Ee)
    n_imu, n_tr, z_tr = n_imu.T, n_tr.T, np.ravel(z_tr)
    n_c = LA.compensate_posm(n_tr, R_NB, l, z)
    # horizontal difference in metres (chord on the unit sphere times the Earth radius)
    err = np.linalg.norm(n_c - n_imu, axis=1) * 6.37e6
    assert err.max() < 1e-5, err.max()
    # at zero depth assumed, the shift is off by depth/R of the lever arm (<= 1.3 mm here)
    err0 = np.linalg.norm(LA.compensate_posm(n_tr, R_NB, l) - n_imu, axis=1) * 6.37e6
    assert err0.max() < 3000 / 6.37e6 * np.linalg.norm(l) * 1.01
    # without compensation the error is the horizontal lever arm
    assert (np.linalg.norm(n_tr - n_imu, axis=1) * 6.37e6).min() > 0.1
    z_c = LA.compensate_depthm(z_tr, R_NB, l)
    np.testing.assert_allclose(z_c, z, atol=1e-5)


def test_DVL_misalignment_sign_and_lever_arm():
    """Sensor axes yawed +1 deg (to starboard) from B: moving straight ahead at 2 m/s the DVL
    sees the velocity 1 deg to port.  Turning at r rad/s with the DVL l_x ahead of the IMU, it
    also sees a starboard velocity r l_x."""
    cfg = _cfg(DVL_yaw_deg=1.0)
    R_BS = LA.misalignment_R_BS(cfg, "DVL")
    a = DEG
    v_S = np.array([[2 * np.cos(a), -2 * np.sin(a), 0.0]])
    np.testing.assert_allclose(LA.compensate_DVL(v_S, R_BS, np.zeros((1, 3)), np.zeros(3)),
                               [[2.0, 0.0, 0.0]], atol=1e-14)
    r, lx = 0.1, 0.5
    v_S = np.array([[2.0, r * lx, 0.0]])
    np.testing.assert_allclose(LA.compensate_DVL(v_S, np.eye(3), np.array([[0, 0, r]]),
                                                 np.array([lx, 0, 0])), [[2.0, 0, 0]],
                               atol=1e-14)


def test_compass_misalignment():
    """A level vehicle heading 30 deg with the compass yawed +0.7 and rolled +0.2 deg: the
    compass reads its own axes' angles; compensation gives the vehicle's."""
    cfg = _cfg(cmps_yaw_deg=0.7, cmps_roll_deg=0.2)
    R_BS = LA.misalignment_R_BS(cfg, "cmps")
    R_NS = zyx2R(30 * DEG, 0, 0) @ R_BS
    from navlab.core.rotation import R2zyx
    h, p, r = (np.rad2deg(x) for x in R2zyx(R_NS))
    assert h == pytest.approx(30.7) and r == pytest.approx(0.2)
    R_NB = LA.compass_R_NB(np.array([h]), np.array([r]), np.array([p]), R_BS)
    np.testing.assert_allclose(R_NB[0], zyx2R(30 * DEG, 0, 0), atol=1e-12)
    assert LA.R_NB2yaw_north(zyx2R(-10 * DEG, 0, 0)) == pytest.approx(350 * DEG)


def test_interpolate_R_about_a_fixed_axis_is_linear_in_angle():
    t_ref = np.array([0.0, 1.0, 3.0])
    ang = np.array([0.0, 0.5, -0.1])
    R = zyx2R(0, ang, 0)
    t = np.array([-1.0, 0.25, 1.0, 2.0, 5.0])
    out = LA.interpolate_R(t_ref, R, t)
    expect = np.interp(t, t_ref, ang)
    np.testing.assert_allclose(out, zyx2R(0, expect, 0), atol=1e-14)


def test_imu_constant_errors_units_and_removal():
    cfg = _cfg(Domg_gyro_constant_deg_pr_h_x=1.0, Df_acc_constant_mg_z=2.0)
    Domg, Df = LA.imu_constant_errors(cfg)
    assert Domg[0] == pytest.approx(4.8481368e-6) and Df[2] == pytest.approx(2 * 9.80665e-3)
    tv = np.arange(1, 11) * 0.01
    dth = np.tile([1e-5, 0, 0], (10, 1)) + Domg * 0.01
    dv = np.tile([0, 0, -0.098], (10, 1)) + Df * 0.01
    a, b = LA.compensate_IMU(tv, dth, dv, Domg, Df)
    np.testing.assert_allclose(a, np.tile([1e-5, 0, 0], (10, 1)), atol=1e-18)
    np.testing.assert_allclose(b, np.tile([0, 0, -0.098], (10, 1)), atol=1e-16)


def test_gyro_rate_at_linear_rate():
    """omg(t) = a + b t: the increment over (t-h, t] is the rate at the midpoint times h, so the
    interpolated rate is exact."""
    h = 0.01
    tv = np.arange(1, 201) * h
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.02, -0.03])
    dth = (a * h) + b * ((tv ** 2 - (tv - h) ** 2) / 2)[:, None]
    t = np.array([0.5, 1.234, 1.9])
    np.testing.assert_allclose(LA.gyro_rate_at(tv, dth, t), a + b * t[:, None], atol=1e-12)
