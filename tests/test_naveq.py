"""Strapdown navigation equations (navlab.estimator.naveq) against analytic results.

Oracles we did not write: scipy's Rotation, the nvector package, published benchmark values
(PSINS coning/sculling, navigation-reference.md section 4), closed-form trajectories (rest,
constant speed along the equator and along a meridian over the North Pole, with IMU increments
derived analytically here) and the Schuler period/amplitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import curve_fit
from scipy.spatial.transform import Rotation

from navlab.core.earth import OMEGA_IE, WGS84_A, normal_gravity, radii_of_curvature
from navlab.estimator import naveq as nq

D = math.pi / 180.0
Z3 = np.zeros(3)


def horizontal_error(n_a, n_b, z=0.0):
    """Great-circle distance [m] between n-vectors (rows), on a sphere of radius a - z."""
    n_a = np.atleast_2d(n_a)
    n_b = np.atleast_2d(n_b)
    c = np.linalg.norm(np.cross(n_a, n_b), axis=-1)
    return (WGS84_A - z) * np.arctan2(c, np.sum(n_a * n_b, axis=-1))


def n_E_of(lat, lon):
    """n-vector in NavLab E axes (reference section 2), written out independently."""
    return np.array([np.sin(lat), np.cos(lat) * np.sin(lon), -np.cos(lat) * np.cos(lon)])


# ---------------------------------------------------------------------------------------------
# Building blocks
# ---------------------------------------------------------------------------------------------
def test_in_place_rotations_match_scipy():
    rng = np.random.default_rng(3)
    for scale in (0.0, 1e-12, 1e-7, 1e-3, 0.05, 0.0999, 0.1001, 0.7, 3.0):
        for _ in range(20):
            phi = rng.normal(size=3)
            phi *= scale / max(np.linalg.norm(phi), 1e-300)
            R0 = Rotation.random(random_state=rng).as_matrix()
            E = Rotation.from_rotvec(phi).as_matrix()
            R = R0.copy()
            nq._rotate_right(R, *phi)
            assert np.max(np.abs(R - R0 @ E)) < 3e-16 * (1 + 10 * scale) + 1e-16
            R = R0.copy()
            nq._rotate_left(R, *phi)
            assert np.max(np.abs(R - E @ R0)) < 3e-16 * (1 + 10 * scale) + 1e-16


def test_rotation_term_coefficients_series_and_closed_form():
    # Closed forms are well conditioned at a ~ 0.1 (relative error ~1e-13); the series branch
    # must agree across the switch, and at tiny a must give the limits 1/2 and 1/6.
    for a in (0.0999, 0.09999999, 0.1000001, 0.2, 1.0, 3.0):
        c1, c2 = nq._rot_coeffs(a * a)
        assert c1 == pytest.approx((1 - math.cos(a)) / a**2, rel=2e-13)
        assert c2 == pytest.approx((1 - math.sin(a) / a) / a**2, rel=2e-12)
    assert nq._rot_coeffs(0.0) == (0.5, 1.0 / 6.0)
    c1, c2 = nq._rot_coeffs(1e-6)
    assert c1 == pytest.approx(0.5 - 1e-6 / 24, rel=1e-15)
    assert c2 == pytest.approx(1 / 6 - 1e-6 / 120, rel=1e-15)


def test_init_nav_state_reference_values_and_nvector_package():
    nv = pytest.importorskip("nvector")
    s = nq.init_nav_state(1 * D, 2 * D, 3 * D, 0.0, 0.0, 0.0, 0.0, [0, 0, 0])
    R_ref = [[0.9984774386394599, -0.05232798522331314, -0.01745240643728351],
             [0.05169582911480919, 0.9980530734188116, -0.03489418134011366],
             [0.019244370088830134, 0.03393883618707352, 0.9992386149554826]]
    assert np.allclose(s.R_EL, R_ref, atol=1e-15)
    n_pkg = nv.lat_lon2n_E(1 * D, 2 * D, R_Ee=nv.E_rotation("E")).ravel()
    assert np.allclose(-s.R_EL[:, 2], n_pkg, atol=1e-15)
    # attitude: yaw relative north = yaw relative L + wa, R_NB = zyx2R(10, 20, 30 deg)
    s = nq.init_nav_state(0.3, 0.2, 0.0, 7.0, 30 * D, 20 * D, 10 * D, [1.0, 2.0, 3.0])
    R_NB_ref = [[0.925416578398, 0.018028311236, 0.37852230637],
                [0.163175911167, 0.882564119259, -0.44096961053],
                [-0.342020143326, 0.469846310393, 0.813797681349]]
    assert np.allclose(s.R_LB, R_NB_ref, atol=1e-11)
    assert np.allclose(s.v_EB_L, s.R_LB @ [1.0, 2.0, 3.0])
    assert s.z.shape == (1,) and s.z[0] == 7.0
    s2 = nq.init_nav_state(0.3, 0.2, 0.5, 7.0, 30 * D, 20 * D, 10 * D, [1.0, 2.0, 3.0])
    Rz = Rotation.from_euler("z", 0.5).as_matrix()
    assert np.allclose(Rz @ s2.R_LB, s.R_LB, atol=1e-15)          # R_NB = Rz(wa) R_LB
    assert np.allclose(s2.R_EL, s.R_EL @ Rz, atol=1e-15)           # R_EL = R_EN Rz(wa)


def test_nav_outputs_round_trip_vectorised():
    rng = np.random.default_rng(7)
    n = 200
    lat = rng.uniform(-89.9, 89.9, n) * D
    lon = rng.uniform(-179.9, 179.9, n) * D
    wa = rng.uniform(-179.9, 179.9, n) * D
    roll = rng.uniform(-179, 179, n) * D
    pitch = rng.uniform(-89, 89, n) * D
    yaw = rng.uniform(-179.9, 179.9, n) * D
    z = rng.uniform(-100, 3000, n)
    v_B = rng.normal(size=(n, 3))
    states = [nq.init_nav_state(*args, v)
              for *args, v in zip(lat, lon, wa, z, roll, pitch, yaw, v_B)]
    out = nq.nav_outputs(np.array([s.R_EL for s in states]), np.array([s.z[0] for s in states]),
                         np.array([s.R_LB for s in states]), np.array([s.v_EB_L for s in states]))
    for key, ref in (("lat", lat), ("long", lon), ("wander_azimuth", wa), ("roll", roll),
                     ("pitch", pitch), ("yaw", yaw), ("z", z)):
        assert out[key].shape == (n,)
        assert np.max(np.abs(out[key] - ref)) < 1e-12, key
    assert np.allclose(out["v_EB_B"], v_B, atol=1e-14)
    assert np.allclose(out["n_E"], np.array([n_E_of(a, b) for a, b in zip(lat, lon)]),
                       atol=1e-15)
    one = nq.nav_outputs(states[0].R_EL, states[0].z, states[0].R_LB, states[0].v_EB_L)
    assert one["n_E"].shape == (1, 3) and one["yaw"].shape == (1,)


# ---------------------------------------------------------------------------------------------
# Coning and sculling benchmarks (reference section 4, PSINS conesimu / scullsimu)
# ---------------------------------------------------------------------------------------------
CONE_ALPHA, CONE_W, CONE_H = 1 * D, 2 * math.pi * 2.0, 0.01


def cone_increments(t0):
    """Exact gyro increments over [t0, t0 + h] of the pure coning motion (reference section 4)."""
    a, W, h = CONE_ALPHA, CONE_W, CONE_H
    t0 = np.asarray(t0, dtype=float)
    return np.stack([np.full_like(t0, -2 * W * h * math.sin(a / 2) ** 2),
                     -2 * math.sin(a) * math.sin(W * h / 2) * np.sin(W * (t0 + h / 2)),
                     2 * math.sin(a) * math.sin(W * h / 2) * np.cos(W * (t0 + h / 2))], axis=-1)


def cone_R(t):
    """True attitude R_IB(t) of the coning motion (Hamilton quaternion of the reference)."""
    a, W = CONE_ALPHA, CONE_W
    q = [0.0, math.sin(a / 2) * math.cos(W * t), math.sin(a / 2) * math.sin(W * t), math.cos(a / 2)]
    return Rotation.from_quat(q).as_matrix()


def test_pure_coning_drift_matches_analytic_residual():
    T = 100.0
    N = int(round(T / CONE_H))
    t0 = np.arange(N) * CONE_H
    dth = cone_increments(t0)
    R, _ = nq.strapdown_inertial(cone_R(0.0), Z3, dth, np.zeros((N, 3)),
                                 dtheta_l=cone_increments(-CONE_H))
    err = Rotation.from_matrix(cone_R(T).T @ R).as_rotvec() / T          # body-frame drift
    analytic = CONE_ALPHA**2 * CONE_W * (CONE_W * CONE_H) ** 4 / 60      # 1.59e-8 rad/s
    assert analytic == pytest.approx(1.59e-8, rel=0.01)
    assert abs(err[0]) == pytest.approx(analytic, rel=0.2)
    assert abs(err[0]) < 5.03e-6 / 100
    assert np.hypot(err[1], err[2]) < 0.1 * analytic


def test_coning_benchmark_setup_without_compensation():
    """The benchmark increments themselves: integrating exp(dtheta) without the coning term
    (scipy) gives the published 5.03e-6 rad/s (1.04 deg/h), so the setup is the published one."""
    T = 20.0
    N = int(round(T / CONE_H))
    steps = Rotation.from_rotvec(cone_increments(np.arange(N) * CONE_H))
    R = Rotation.from_matrix(cone_R(0.0))
    for k in range(N):
        R = R * steps[k]
    drift = Rotation.from_matrix(cone_R(T).T @ R.as_matrix()).as_rotvec() / T
    assert abs(drift[0]) == pytest.approx(5.03e-6, rel=0.01)


SC_AE, SC_AP, SC_W, SC_H = 10 * D, 1.0, 2 * math.pi * 1.0, 0.01


def scull_nu(t):
    """Body specific-force integrals of the pure sculling motion (reference section 4)."""
    t = np.asarray(t, dtype=float)
    return np.stack([0 * t, -SC_AP * SC_W * np.sin(SC_W * t),
                     SC_AE * SC_AP * SC_W * (SC_W * t - np.sin(2 * SC_W * t) / 2) / 2], axis=-1)


def scull_setup(T):
    N = int(round(T / SC_H))
    tk = np.arange(-1, N + 1) * SC_H                    # one extra sample before t = 0
    dth = np.zeros((N + 1, 3))
    dth[:, 0] = np.diff(SC_AE * np.cos(SC_W * tk))
    dv = np.diff(scull_nu(tk), axis=0)
    return dth, dv


def Rx(p):
    return Rotation.from_euler("x", p).as_matrix()


def test_sculling_true_velocity_is_bounded_with_zero_mean():
    def f_I(t, i):
        f_B = np.array([0.0, -SC_AP * SC_W**2 * math.cos(SC_W * t),
                        SC_AE * SC_AP * SC_W**2 * math.sin(SC_W * t) ** 2])
        return (Rx(SC_AE * math.cos(SC_W * t)) @ f_B)[i]
    P = 2 * math.pi / SC_W
    for i in (1, 2):
        assert abs(quad(f_I, 0, P, args=(i,), epsabs=1e-12, limit=200)[0]) < 1e-11


def test_pure_sculling_residual_savage_exact_form():
    T = 100.0                                            # whole periods: true v(T) = v(0) = 0
    dth, dv = scull_setup(T)
    _, v = nq.strapdown_inertial(Rx(SC_AE), Z3, dth[1:], dv[1:], dtheta_l=dth[0], dv_l=dv[0])
    drift = np.linalg.norm(v) / T
    assert drift < 1e-5
    assert 2.9e-6 / 2 < drift < 2.9e-6 * 2


def test_sculling_benchmark_setup_uncompensated_and_single_speed():
    """The same increments with the published cruder algorithms give the published 2.2e-3 and
    3.7e-5 m/s^2 (rotation about the fixed x axis: attitude at each sample is exact)."""
    T = 100.0
    dth, dv = scull_setup(T)
    th = SC_AE * np.cos(SC_W * np.arange(dth.shape[0] - 1) * SC_H)
    R = Rotation.from_euler("x", th[:, None]).as_matrix()
    d, u, dl, ul = dth[1:], dv[1:], dth[:-1], dv[:-1]
    none = np.linalg.norm(np.einsum("kij,kj->i", R, u)) / T
    single = u + np.cross(d, u) / 2 + (np.cross(dl, u) + np.cross(ul, d)) / 12
    single = np.linalg.norm(np.einsum("kij,kj->i", R, single)) / T
    assert none == pytest.approx(2.2e-3, rel=0.03)
    assert single == pytest.approx(3.7e-5, rel=0.05)


# ---------------------------------------------------------------------------------------------
# Analytic trajectories
# ---------------------------------------------------------------------------------------------
def stationary_imu(lat, z, R_NB, h, N):
    """Error-free IMU at rest: constant body rate and specific force (exact increments)."""
    g = float(normal_gravity(math.sin(lat) ** 2, z))
    w_B = R_NB.T @ (OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)]))
    f_B = R_NB.T @ np.array([0.0, 0.0, -g])
    tv = np.arange(1, N + 1) * h
    return tv, np.tile(w_B * h, (N, 1)), np.tile(f_B * h, (N, 1))


@pytest.mark.parametrize("lat_deg, lon_deg, wa_deg, rpy_deg", [
    (60.0, 10.0, 0.0, (2.0, -3.0, 40.0)),
    (90.0, 0.0, 30.0, (0.0, 0.0, 120.0)),        # North Pole
    (-45.0, 180.0, -170.0, (170.0, 10.0, -179.0)),  # date line, upside down
    (20.0, -60.0, 0.0, (10.0, 90.0, 0.0)),       # pitch 90 deg
])
def test_stationary_one_hour(lat_deg, lon_deg, wa_deg, rpy_deg):
    lat, lon, wa = lat_deg * D, lon_deg * D, wa_deg * D
    roll, pitch, yaw = (a * D for a in rpy_deg)
    z = 30.0
    s = nq.init_nav_state(lat, lon, wa, z, roll, pitch, yaw, Z3)
    s0 = s.copy()
    R_NB = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
    h, N = 0.01, 360000
    tv, dth, dv = stationary_imu(lat, z, R_NB, h, N)
    rec = nq.propagate_record(s, dth, dv, tv, 0, N, Z3, Z3, every=1000)
    assert rec["t"][-1] == pytest.approx(3600.0)
    e_h = horizontal_error(-s0.R_EL[:, 2], -rec["R_EL"][:, :, 2], z)
    assert np.max(e_h) < 1e-3
    assert np.max(np.abs(rec["v_EB_L"])) < 1e-6
    assert np.max(np.abs(rec["z"] - z)) < 1e-3
    dR = np.einsum("ji,njk->nik", s0.R_LB, rec["R_LB"])
    assert np.max(np.abs(Rotation.from_matrix(dR).as_rotvec())) < 1e-9
    assert np.allclose(s.R_EL @ s.R_EL.T, np.eye(3), atol=1e-15)
    assert np.allclose(s.R_LB @ s.R_LB.T, np.eye(3), atol=1e-15)


@pytest.mark.parametrize("v", [10.0, 250.0])
def test_constant_speed_east_along_equator_across_date_line(v):
    """At lat 0 heading east at constant speed and depth, body axes = (E, S, D): the body rate
    is ``-(omega + v/(a+h))`` about y and the specific force ``-gamma + (2 omega + v/(a+h)) v``
    along z, both constant; longitude grows as v t/(a+h).  The run crosses the date line."""
    z = -100.0                                        # 100 m above the ellipsoid
    rho = v / (WGS84_A - z)
    g = float(normal_gravity(0.0, z))
    h, N = 0.01, 360000
    lon0 = math.pi - 0.5 * N * h * rho
    s = nq.init_nav_state(0.0, lon0, 0.0, z, 0.0, 0.0, 90 * D, [v, 0.0, 0.0])
    tv = np.arange(1, N + 1) * h
    dth = np.tile([0.0, -(OMEGA_IE + rho) * h, 0.0], (N, 1))
    dv = np.tile([0.0, 0.0, (-g + (2 * OMEGA_IE + rho) * v) * h], (N, 1))
    rec = nq.propagate_record(s, dth, dv, tv, 0, N, Z3, Z3, every=500)
    n_true = np.array([n_E_of(0.0, lon0 + rho * t) for t in rec["t"]])
    assert np.max(horizontal_error(n_true, -rec["R_EL"][:, :, 2], z)) < 1e-3
    assert np.max(np.abs(rec["z"] - z)) < 1e-2
    out = nq.nav_outputs(rec["R_EL"], rec["z"], rec["R_LB"], rec["v_EB_L"])
    assert np.all(np.isfinite(out["long"]))
    assert out["long"][0] > 0 > out["long"][-1]                     # crossed the date line
    assert np.max(np.abs(out["v_EB_B"] - [v, 0, 0])) < 1e-6
    assert np.max(np.abs(out["yaw"] - 90 * D)) < 1e-9
    assert np.max(np.abs(out["wander_azimuth"])) < 1e-12          # no wander on the equator


def test_constant_acceleration_east_along_equator_trapezoid():
    """Accelerating east along the equator (a = 0.5 m/s^2 from rest, 20 min): the increments
    follow in closed form (rate -(omega + v/R) about y, specific force a along x and
    -gamma + 2 omega v + v^2/R along z, R = a_WGS + h); the longitude is lon0 + (a t^2/2)/R.
    A forward-Euler position update (velocity at the start of each interval) is off by
    a dt T / 2 = 3 m, start-of-interval Coriolis by 4 cm; ours must be within 1 mm."""
    z, acc, h, N = 0.0, 0.5, 0.01, 120000
    R = WGS84_A - z
    g = float(normal_gravity(0.0, z))
    tk = np.arange(N + 1) * h
    v0, v1 = acc * tk[:-1], acc * tk[1:]
    dth = np.zeros((N, 3))
    dth[:, 1] = -(OMEGA_IE * h + (v0 * h + 0.5 * acc * h * h) / R)
    dv = np.zeros((N, 3))
    dv[:, 0] = acc * h
    dv[:, 2] = -g * h + 2 * OMEGA_IE * (v0 * h + 0.5 * acc * h * h) + (v1**3 - v0**3) / (3 * acc * R)
    lon0 = 178 * D
    s = nq.init_nav_state(0.0, lon0, 0.0, z, 0.0, 0.0, 90 * D, Z3)
    rec = nq.propagate_record(s, dth, dv, tk[1:], 0, N, Z3, Z3, every=1000)
    n_true = np.array([n_E_of(0.0, lon0 + 0.5 * acc * t * t / R) for t in rec["t"]])
    assert np.max(horizontal_error(n_true, -rec["R_EL"][:, :, 2], z)) < 1e-3
    assert np.max(np.abs(rec["z"] - z)) < 1e-3
    out = nq.nav_outputs(rec["R_EL"], rec["z"], rec["R_LB"], rec["v_EB_L"])
    assert np.max(np.abs(out["v_EB_B"][:, 0] - acc * rec["t"])) < 1e-6
    assert out["long"][-1] < 0 < out["long"][0]                     # crossed the date line


def meridian_truth(mu0, v, z, t):
    """Geodetic 'latitude' mu(t) (continued past 90 deg) of a point moving north along a
    meridian ellipse at constant speed v and depth z: mu' = v/(R_M(mu) + h)."""
    def rhs(_, y):
        return [v / (radii_of_curvature(math.sin(y[0]) ** 2)[0] - z)]
    sol = solve_ivp(rhs, (0.0, t[-1]), [mu0], method="DOP853", t_eval=t, rtol=1e-13,
                    atol=1e-15)
    return sol.y[0]


def test_constant_speed_along_meridian_over_north_pole():
    """Body axes = (forward along the meridian, east of the start meridian, down), through the
    pole: omg_IB_B = [omega cos mu, -mu', -omega sin mu],
    f_IB_B = [0, -2 omega sin(mu) v, -gamma + v mu'] (Coriolis and centripetal), integrated over
    each interval with 3-node Gauss-Legendre from the ODE solution mu(t)."""
    mu0, lon0, v, z = 89.0 * D, 20.0 * D, 300.0, 0.0
    h, N = 0.1, 10000
    tv = np.arange(1, N + 1) * h
    xg, wg = np.polynomial.legendre.leggauss(3)
    t_nodes = ((np.arange(N)[:, None] + 0.5 + 0.5 * xg[None, :]) * h).ravel()
    t_all = np.concatenate([t_nodes, tv])
    order = np.argsort(t_all)
    mu_all = np.empty_like(t_all)
    mu_all[order] = meridian_truth(mu0, v, z, t_all[order])
    mu_n = mu_all[:t_nodes.size].reshape(N, 3)
    mu_k = mu_all[t_nodes.size:]
    R_M = radii_of_curvature(np.sin(mu_n) ** 2)[0]
    mu_d = v / (R_M - z)
    g = normal_gravity(np.sin(mu_n) ** 2, z)
    w = np.stack([OMEGA_IE * np.cos(mu_n), -mu_d, -OMEGA_IE * np.sin(mu_n)], axis=-1)
    f = np.stack([0 * mu_n, -2 * OMEGA_IE * np.sin(mu_n) * v, -g + v * mu_d], axis=-1)
    quad_w = 0.5 * h * wg[None, :, None]
    dth, dv = np.sum(quad_w * w, axis=1), np.sum(quad_w * f, axis=1)
    s = nq.init_nav_state(mu0, lon0, 0.0, z, 0.0, 0.0, 0.0, [v, 0.0, 0.0])
    rec = nq.propagate_record(s, dth, dv, tv, 0, N, Z3, Z3, every=10)
    assert np.all(np.isfinite(rec["R_EL"])) and np.all(np.isfinite(rec["R_LB"]))
    mu_r = mu_k[9::10]
    assert mu_r[-1] > 91 * D                                    # went over the pole
    n_true = np.stack([np.sin(mu_r), np.cos(mu_r) * math.sin(lon0),
                       -np.cos(mu_r) * math.cos(lon0)], -1)
    assert np.max(horizontal_error(n_true, -rec["R_EL"][:, :, 2])) < 1e-3
    assert np.max(np.abs(rec["z"] - z)) < 1e-3
    assert np.max(np.abs(np.einsum("nji,nj->ni", rec["R_LB"], rec["v_EB_L"]) - [v, 0, 0])) < 1e-6
    out = nq.nav_outputs(rec["R_EL"], rec["z"], rec["R_LB"], rec["v_EB_L"])
    after = mu_r > 90.5 * D
    assert np.allclose(out["long"][after], lon0 - math.pi, atol=1e-9)   # other side of the pole
    assert np.allclose(np.abs(out["yaw"][after]), math.pi, atol=1e-6)   # heading south


# ---------------------------------------------------------------------------------------------
# Schuler oscillation
# ---------------------------------------------------------------------------------------------
def _schuler_run(roll_err, b_acc):
    """At rest at lat 0 (no Foucault coupling), error-free IMU, 2 Schuler periods at 10 Hz,
    vertical channel reset to the truth every second.  Returns t [s] and east error [m]."""
    h, N = 0.1, 102000
    tv, dth, dv = stationary_imu(0.0, 0.0, np.eye(3), h, N)
    s = nq.init_nav_state(0.0, 0.0, 0.0, 0.0, roll_err, 0.0, 0.0, Z3)
    t, e = [], []
    for k in range(0, N, 10):
        nq.propagate(s, dth, dv, tv, k, k + 10, Z3, b_acc)
        s.z[0] = 0.0
        s.v_EB_L[2] = 0.0
        n = -s.R_EL[:, 2]
        t.append(tv[k + 9])
        e.append(WGS84_A * math.atan2(n[1], -n[2]))          # east of lon 0 along the equator
    return np.array(t), np.array(e)


@pytest.mark.parametrize("roll_err, b_acc, peak_ref", [
    (1e-3, Z3, 2 * WGS84_A * 1e-3),                               # 1 mrad tilt
    (0.0, np.array([0.0, -9.80665e-3, 0.0]), None),               # 1 mg accelerometer bias
])
def test_schuler_oscillation(roll_err, b_acc, peak_ref):
    t, e = _schuler_run(roll_err, b_acc)
    g = float(normal_gravity(0.0, 0.0))
    T_ref = 2 * math.pi * math.sqrt(WGS84_A / g)
    if peak_ref is None:
        peak_ref = 2 * WGS84_A * 9.80665e-3 / g
    assert T_ref / 60 == pytest.approx(84.4, rel=0.01)
    assert peak_ref == pytest.approx(12.7e3, rel=0.01)

    def model(tt, A, w, c):
        return c - A * np.cos(w * tt)
    (A, w, c), _ = curve_fit(model, t, e, p0=[np.ptp(e) / 2, 2 * math.pi / 5000.0, 0.0])
    assert 2 * math.pi / w == pytest.approx(T_ref, rel=0.01)
    assert np.max(np.abs(e)) == pytest.approx(peak_ref, rel=0.03)
    assert np.max(np.abs(e - model(t, A, w, c))) < 0.02 * peak_ref


# ---------------------------------------------------------------------------------------------
# Interface behaviour
# ---------------------------------------------------------------------------------------------
def _random_imu(N, h, seed=5):
    rng = np.random.default_rng(seed)
    tv = 100.0 + np.cumsum(h * (1 + 0.1 * rng.uniform(-1, 1, N)))
    dth = rng.normal(0, 1e-3, (N, 3)) + [0, 0, 2e-3]
    dv = rng.normal(0, 1e-2, (N, 3)) + [0.0, 0.0, -9.81 * h]
    return tv, dth, dv


def _state():
    return nq.init_nav_state(0.5, -0.3, 0.2, 40.0, 0.1, -0.05, 2.0, [1.5, 0.1, 0.0])


def test_bias_correction_and_block_averages():
    N = 3000
    tv, dth, dv = _random_imu(N, 0.01)
    dt = np.diff(np.r_[nq.first_interval_start(tv), tv])
    bg, ba = np.array([1e-4, -2e-4, 3e-5]), np.array([0.01, -0.02, 0.005])
    s_ref, s = _state(), _state()
    f_ref, w_ref = nq.propagate(s_ref, dth, dv, tv, 0, N, Z3, Z3)
    f_a, w_a = nq.propagate(s, dth + bg * dt[:, None], dv + ba * dt[:, None], tv, 0, N, bg, ba)
    for a, b in zip((s.R_EL, s.z, s.R_LB, s.v_EB_L, s.dtheta_l, s.dv_l),
                    (s_ref.R_EL, s_ref.z, s_ref.R_LB, s_ref.v_EB_L, s_ref.dtheta_l, s_ref.dv_l)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    T = tv[-1] - nq.first_interval_start(tv)
    assert np.allclose(w_ref, dth.sum(0) / T, rtol=1e-13)
    assert np.allclose(f_ref, dv.sum(0) / T, rtol=1e-13)
    assert np.allclose(w_a, w_ref, rtol=1e-9) and np.allclose(f_a, f_ref, rtol=1e-9)
    assert np.allclose(s_ref.dtheta_l, dth[-1]) and np.allclose(s_ref.dv_l, dv[-1])


def test_blocks_record_and_time_convention():
    N = 2000
    tv, dth, dv = _random_imu(N, 0.01)
    s_one = _state()
    nq.propagate(s_one, dth, dv, tv, 0, N, Z3, Z3)
    s_blk = _state()
    rec_all = nq.propagate_record(_state(), dth, dv, tv, 0, N, Z3, Z3, every=1)
    k = 0
    for size in (1, 7, 100, 333, 1000, 559):
        rec = nq.propagate_record(s_blk, dth, dv, tv, k, k + size, Z3, Z3, every=3)
        m = size // 3
        assert rec["t"].shape == (m,) and rec["R_EL"].shape == (m, 3, 3)
        assert np.array_equal(rec["t"], tv[k + 2:k + size:3][:m])
        idx = np.arange(k + 2, k + size, 3)[:m]
        assert np.allclose(rec["v_EB_L"], rec_all["v_EB_L"][idx], rtol=1e-12, atol=1e-12)
        assert np.allclose(rec["R_LB"], rec_all["R_LB"][idx], atol=1e-13)
        k += size
    assert k == N
    for a, b in ((s_one.R_EL, s_blk.R_EL), (s_one.R_LB, s_blk.R_LB)):
        assert np.allclose(a, b, atol=1e-13)
    assert np.allclose(s_one.v_EB_L, s_blk.v_EB_L, rtol=1e-11, atol=1e-11)
    assert s_one.z[0] == pytest.approx(s_blk.z[0], abs=1e-9)
    assert np.allclose(rec_all["R_EL"][-1], s_one.R_EL, atol=1e-13)
    # explicit t_prev for k0 = 0 equals the default first-interval convention
    s_a, s_b = _state(), _state()
    nq.propagate(s_a, dth, dv, tv, 0, 50, Z3, Z3)
    nq.propagate(s_b, dth, dv, tv, 0, 50, Z3, Z3, t_prev=2 * tv[0] - tv[1])
    assert np.array_equal(s_a.v_EB_L, s_b.v_EB_L)
    # a later start time changes the first interval (gravity integrated over it)
    s_c = _state()
    nq.propagate(s_c, dth, dv, tv, 0, 1, Z3, Z3, t_prev=tv[0] - 0.5)
    s_d = _state()
    nq.propagate(s_d, dth, dv, tv, 0, 1, Z3, Z3)
    assert s_c.v_EB_L[2] - s_d.v_EB_L[2] == pytest.approx(9.8 * (0.5 - (tv[1] - tv[0])), rel=0.01)
    # empty block: nothing changes, zero averages
    s_e = _state()
    f_e, w_e = nq.propagate(s_e, dth, dv, tv, 10, 10, Z3, Z3)
    assert np.array_equal(s_e.R_EL, _state().R_EL) and not f_e.any() and not w_e.any()


def test_state_arrays_are_normalised_and_updated_in_place():
    s = _state()
    s.z = 40                                    # user put a plain number / list in the state
    s.v_EB_L = list(s.v_EB_L)
    R_EL = s.R_EL
    tv, dth, dv = _random_imu(10, 0.01)
    nq.propagate(s, dth, dv, tv, 0, 10, Z3, Z3)
    assert s.z.shape == (1,) and isinstance(s.v_EB_L, np.ndarray)
    assert s.R_EL is R_EL                       # suitable arrays are updated in place
    c = s.copy()
    c.R_EL[0, 0] = 5.0
    assert s.R_EL[0, 0] != 5.0
    # read-only (e.g. memory-mapped) and strided inputs are accepted
    s_ro, s_rw = s.copy(), s.copy()
    dth_ro = np.asfortranarray(dth)
    dth_ro.setflags(write=False)
    nq.propagate(s_ro, dth_ro, dv, list(tv), 2, 9, Z3, 0.0)
    nq.propagate(s_rw, dth, dv, tv, 2, 9, Z3, Z3)
    assert np.array_equal(s_ro.R_LB, s_rw.R_LB) and np.array_equal(s_ro.v_EB_L, s_rw.v_EB_L)
    with pytest.raises(ValueError):
        nq.propagate(s, dth[:5], dv, tv, 0, 10, Z3, Z3)
    with pytest.raises(ValueError):
        nq.propagate(s, dth, dv, tv, 5, 11, Z3, Z3)
    with pytest.raises(nq.NavlabError):
        nq.first_interval_start(tv[:1])
