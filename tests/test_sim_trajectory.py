"""Trajectory simulator against independent results: published gravity, Earth rate, the equator
circumference, the meridian arc over the North Pole, rigid-body rotation through pitch 90 deg and
an independent scipy integration of the transport ODE and the IMU integrals."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from navlab.core.errors import ConfigError
from navlab.simulator.trajectory import (InitialState, imu_increments, simulate_trajectory,
                                         time_grid)

A = 6378137.0
F = 1 / 298.257223563
E2 = F * (2 - F)
OMEGA = 7.292115e-5
D = math.pi / 180


def run(lat=0.0, lon=0.0, wa=0.0, z=0.0, rpy=(0, 0, 0), v=(0, 0, 0), T=10.0, h=0.1, w=None,
        vd=None):
    init = InitialState(lat * D, lon * D, wa * D, z, rpy[0] * D, rpy[1] * D, rpy[2] * D, v)
    t = time_grid(0.0, T, h)
    n = len(t) - 1
    w = np.zeros((n, 3)) if w is None else np.broadcast_to(w, (n, 3))
    vd = np.zeros((n, 3)) if vd is None else np.broadcast_to(vd, (n, 3))
    return simulate_trajectory(init, t, w, vd)


@pytest.mark.parametrize("lat,z,gamma", [(60.0, 0.0, 9.8191769531), (60.0, -1000.0, 9.8160932060),
                                         (0.0, 0.0, 9.7803253359), (45.0, -1000.0, 9.8031129436)])
def test_stationary_imu_is_earth_rate_and_normal_gravity(lat, z, gamma):
    yaw = 37.0
    tr = run(lat=lat, z=z, rpy=(0, 0, yaw), T=20.0, h=0.1)
    tv, dth, dv = imu_increments(tr, 0.1)
    h = 0.1
    # Earth rate in NED [W cos lat, 0, -W sin lat] rotated into B by the yaw (independent formula)
    w_N = OMEGA * np.array([math.cos(lat * D), 0.0, -math.sin(lat * D)])
    R_NB = Rotation.from_euler("z", yaw, degrees=True).as_matrix()
    w_B = R_NB.T @ w_N
    np.testing.assert_allclose(dth.mean(axis=0) / h, w_B, rtol=0, atol=1e-9 * OMEGA)
    # specific force at rest: -g along down, TR8350.2 table values (to the table's 1e-10 digits)
    f = dv.mean(axis=0) / h
    np.testing.assert_allclose(f[:2], 0.0, atol=1e-9 * gamma)
    assert abs(-f[2] - gamma) < 1e-9 * gamma + 1e-10
    # nothing moves
    assert np.max(np.abs(tr.z - z)) < 1e-9
    assert np.max(np.abs(tr.lat - lat * D)) < 1e-15


def test_equator_east_run_matches_circumference_and_crosses_date_line():
    v, z = 1000.0, 30.0
    circumference = 2 * math.pi * (A - z)       # equator circle at depth z
    T = 1.1 * circumference / v
    tr = run(lat=0.0, lon=170.0, z=z, rpy=(0, 0, 90), v=(v, 0, 0), T=T, h=0.5)
    assert np.max(np.abs(tr.lat)) < 1e-13          # stays on the equator
    assert np.max(np.abs(tr.z - z)) < 1e-6
    lon = np.unwrap(tr.lon)
    dlon = np.diff(lon)
    assert np.all(np.abs(dlon - v * 0.5 / (A - z)) < 1e-12)  # continuous, incl. the date line
    travelled = (lon[-1] - lon[0]) * (A - z)
    assert abs(travelled - v * tr.t[-1]) < 1e-3                # metres after 44 000 km
    assert np.any(np.abs(np.diff(tr.lon)) > math.pi)           # the raw longitude wrapped
    # yaw stays east, attitude follows L
    np.testing.assert_allclose(tr.yaw_north, math.pi / 2, atol=1e-12)


def _meridian_arc(lat0, lat1, hgt):
    RM = lambda p: A * (1 - E2) / (1 - E2 * math.sin(p) ** 2) ** 1.5 + hgt
    return quad(RM, lat0, lat1, epsabs=1e-9, epsrel=1e-13)[0]


def test_run_over_the_north_pole_follows_the_meridian():
    v, z, T, lat0, lon0 = 100.0, 20.0, 600.0, 89.8, 10.0
    tr = run(lat=lat0, lon=lon0, wa=25.0, z=z, rpy=(0, 0, 0), v=(v, 0, 0), T=T, h=0.1)
    n_norm = np.linalg.norm(tr.n_EB_E, axis=1)
    assert np.max(np.abs(n_norm - 1)) < 1e-14
    RtR = np.einsum("kji,kjl->kil", tr.R_EL, tr.R_EL)
    assert np.max(np.abs(RtR - np.eye(3))) < 1e-14
    # distance to the pole along the meridian, then down the other side (independent quadrature)
    s_up = _meridian_arc(lat0 * D, math.pi / 2, -z)
    rest = v * T - s_up
    lat1 = brentq(lambda p: _meridian_arc(p, math.pi / 2, -z) - rest, 80 * D, math.pi / 2,
                  xtol=1e-15)
    assert abs(tr.lat[-1] - lat1) * A < 1e-3
    lon_after = ((lon0 + 180 + 180) % 360 - 180) * D
    assert abs(math.remainder(tr.lon[-1] - lon_after, 2 * math.pi)) < 1e-9
    # latitude continuous: never jumps by more than one step of travel
    assert np.max(np.abs(np.diff(tr.lat))) < 1.01 * v * 0.1 / 6.35e6
    assert np.max(np.abs(tr.z - z)) < 1e-6
    # heading: north before the pole, south after
    assert abs(math.remainder(tr.yaw_north[0], 2 * math.pi)) < 1e-9
    assert abs(abs(math.remainder(tr.yaw_north[-1], 2 * math.pi)) - math.pi) < 1e-9


def test_pitch_through_90_degrees_is_exact_rigid_rotation():
    q = 10.0 * D                                     # rad/s about body y
    tr = run(lat=30.0, rpy=(0, 0, 0), T=18.0, h=0.1, w=(0.0, q, 0.0))
    t = tr.t
    R_ref = Rotation.from_rotvec(np.outer(q * t, [0, 1, 0])).as_matrix()
    assert np.max(np.abs(tr.R_LB - R_ref)) < 1e-13
    assert abs(tr.R_LB[90, 2, 0] + 1.0) < 1e-13       # pitch exactly 90 deg at t = 9 s
    # gyro = body rate + Earth rate in B (Earth rate in L rotated by R_LB(t)), integrated
    _, dth, _ = imu_increments(tr, 0.1)
    assert abs(dth[:, 1].sum() - q * 18.0) < 18 * OMEGA


def _reference_step(R_EL0, z0, R_LB0, v0, w, vd, h):
    """Independent integration (scipy DOP853, rtol 1e-13) of R_EL, z and the IMU integrals."""
    from navlab.core.earth import normal_gravity, omg_EL_L
    def rhs(tau, y):
        R_EL = y[:9].reshape(3, 3)
        zz = y[9]
        R_LB = R_LB0 @ Rotation.from_rotvec(w * tau).as_matrix()
        vB = v0 + vd * tau
        vL = R_LB @ vB
        oEL = omg_EL_L(R_EL, vL, zz)
        oIE_L = R_EL.T @ np.array([OMEGA, 0, 0])
        oIB = R_LB.T @ (oIE_L + oEL) + w
        oEB = R_LB.T @ oEL + w
        g = normal_gravity(R_EL[0, 2] ** 2, zz)
        f = vd + np.cross(oEB + 2 * R_LB.T @ oIE_L, vB) - R_LB.T @ np.array([0, 0, g])
        dR = R_EL @ np.array([[0, -oEL[2], oEL[1]], [oEL[2], 0, -oEL[0]], [-oEL[1], oEL[0], 0]])
        return np.concatenate([dR.ravel(), [vL[2]], oIB, f])
    y0 = np.concatenate([R_EL0.ravel(), [z0], np.zeros(6)])
    sol = solve_ivp(rhs, (0, h), y0, method="DOP853", rtol=1e-13, atol=1e-15)
    y = sol.y[:, -1]
    return y[:9].reshape(3, 3), y[9], y[10:13], y[13:16]


def test_steps_match_an_independent_fine_integration():
    rng = np.random.default_rng(5)
    h = 0.2
    n = 8
    w = rng.normal(0, 0.3, (n, 3))        # strong manoeuvres, rad/s
    vd = rng.normal(0, 2.0, (n, 3))
    init = InitialState(70 * D, -20 * D, 40 * D, 100.0, 0.2, -0.3, 1.0, (250.0, 10.0, -5.0))
    t = time_grid(0.0, n * h, h)
    tr = simulate_trajectory(init, t, w, vd)
    for k in range(n):
        R_EL, zz, dth, dv = _reference_step(tr.R_EL[k], tr.z[k], tr.R_LB[k], tr.v_EB_B[k],
                                            w[k], vd[k], h)
        assert np.max(np.abs(tr.R_EL[k + 1] - R_EL)) < 1e-14      # ~ 0.06 mm on the Earth
        assert abs(tr.z[k + 1] - zz) < 1e-10
        np.testing.assert_allclose(tr.delta_theta[k], dth, rtol=0, atol=1e-13)
        np.testing.assert_allclose(tr.delta_v[k], dv, rtol=0, atol=1e-11)


def test_bad_grid_and_imu_step_are_clear_errors():
    with pytest.raises(ConfigError, match="positive"):
        time_grid(0, 10, 0.0)
    with pytest.raises(ConfigError, match="after"):
        time_grid(10, 10, 0.1)
    tr = run(T=1.0, h=0.1)
    with pytest.raises(ConfigError, match="whole multiple"):
        imu_increments(tr, 0.15)
    tv, dth, _ = imu_increments(tr, 0.2)
    assert tv[0] == pytest.approx(0.2) and len(tv) == 5
    np.testing.assert_array_equal(dth[0], tr.delta_theta[0] + tr.delta_theta[1])
    with pytest.raises(ConfigError, match="shape"):
        simulate_trajectory(InitialState(0, 0, 0, 0, 0, 0, 0, (0, 0, 0)), tr.t,
                            np.zeros((3, 3)), np.zeros((10, 3)))


@pytest.mark.slow
def test_error_free_imu_through_the_navigation_equations_reproduces_the_truth():
    """Cross-check with the estimator's strapdown (an independent implementation): 1 h turning
    at 2 m/s (yaw rate 0.05 rad/s) from error-free 100 Hz increments stays within 1 mm."""
    naveq = pytest.importorskip("navlab.estimator.naveq")
    h, T = 0.01, 3600.0
    tr = run(lat=60, lon=10, z=50, rpy=(0, 0, 90), v=(2.0, 0, 0), T=T, h=h, w=(0, 0, 0.05))
    tv, dth, dv = imu_increments(tr, h)
    st = naveq.init_nav_state(60 * D, 10 * D, 0.0, 50.0, 0.0, 0.0, 90 * D, (2.0, 0, 0))
    rec = naveq.propagate_record(st, dth, dv, tv, 0, len(tv), np.zeros(3), np.zeros(3),
                                 every=1000, t_prev=0.0)
    k = np.rint(rec["t"] / h).astype(int)
    assert np.max(np.abs(rec["R_EL"] - tr.R_EL[k])) * A < 1e-3        # horizontal, metres
    assert np.max(np.abs(rec["z"] - tr.z[k])) < 1e-3
    assert np.max(np.abs(rec["v_EB_L"] - tr.v_EB_L[k])) < 1e-6
