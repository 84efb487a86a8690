"""Inertial-frame coarse alignment (navlab/estimator/coarse_align.py) against analytic truth.

Monte Carlo on a moored vessel (tests/sway_imu.py: exact increments of a body rolling +-5 deg /
8 s, pitching +-2 deg / 6 s, yawing +-1 deg / 20 s and heaving +-0.5 m / 7 s at a fixed
position, Earth rate and gravity included), 300 s at 100 Hz, at 60 deg latitude and at the
equator, a navigation-grade IMU (gyro 0.003 deg/h random constant, 0.001 deg/sqrt(h);
accelerometer 25 ug, 10 ug/sqrt(Hz)) and a tactical one (1 deg/h, 0.1 deg/sqrt(h); 1 mg,
100 ug/sqrt(Hz)), 30 seeds each: the heading error / claimed std has an RMS in 0.7-1.3 (for 30
seeds the RMS of N(0, 1) has a std of 0.13) and every |error / std| < 3.5 (P = 4.7e-4 per
seed); navigation grade within 0.1 deg (claimed std below 0.05 deg, RMS error below
0.06 deg).  Today's body-frame averaging on the same data is off by hundreds of its claimed std
(so the check can fail).  Refusals: MEMS gyros, a short
interval, a turning or moving vehicle; the interval is cut where the vehicle moves off.
The frozen-Earth-frame integral against scipy quadrature of ``expm``, the Markov kernel against
``dblquad``; navlab-init on a swaying working directory.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.linalg import expm
from sway_imu import STATIC, Sway, imu_increments

from navlab.core.rotation import skew
from navlab.estimator import coarse_align as CA
from navlab.estimator import gyrocompass as GC

DEG_H = math.pi / 180 / 3600
ARW = math.pi / 180 / 60                 # 1 deg/sqrt(h) in rad/sqrt(s)
UG = 9.80665e-6
NAV = dict(gyro_bias=0.003 * DEG_H, gyro_white=0.001 * ARW, acc_bias=25 * UG, acc_white=10 * UG)
TAC = dict(gyro_bias=1.0 * DEG_H, gyro_white=0.1 * ARW, acc_bias=1000 * UG, acc_white=100 * UG)
MEMS = dict(gyro_bias=300 * DEG_H, gyro_white=0.3 * ARW, acc_bias=10000 * UG, acc_white=70 * UG)


def model(p) -> GC.ImuErrorModel:
    """The estimator's model of the simulated errors (random constants)."""
    o = np.ones(3)
    return GC.ImuErrorModel(p["gyro_white"] * o, p["gyro_bias"] * o, np.inf * o,
                            p["acc_white"] * o, p["acc_bias"] * o, np.inf * o)


def _wrap(a):
    return math.remainder(a, 2 * math.pi)


def monte_carlo(lat_deg, grade, seeds=range(30), sway=Sway(), T=300.0, dt=0.01, lever=None):
    """Per seed: (error, claimed std, body-frame error, body-frame std, roll error, roll std)."""
    lat = math.radians(lat_deg)
    out = []
    for seed in seeds:
        rng = np.random.default_rng(1000 * int(lat_deg) + seed)
        yaw0 = math.radians((37.0 + 47.0 * seed) % 360.0 - 180.0)
        tv, dth, dv, tr = imu_increments(T, dt, lat, yaw0, sway, rng, **grade, z0=-5.0,
                                         lever=lever)
        r = CA.inertial_align(model(grade), tv, dth, dv, 0.0, T, lat, "test", z=-5.0)
        assert r.accepted, r.lines()
        b = GC.gyrocompass(model(grade), tv, dth, dv, 0.0, T, lat, "test", z=-5.0)
        out.append((_wrap(r.yaw - tr["yaw"]), r.std, _wrap(b.yaw - tr["yaw"]), b.std,
                    r.roll - tr["roll"], r.roll_std))
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("lat_deg", [60.0, 0.0])
@pytest.mark.parametrize("grade", ["nav", "tactical"])
def test_moored_vessel_heading_within_its_claimed_std(lat_deg, grade):
    res = monte_carlo(lat_deg, NAV if grade == "nav" else TAC)
    z = res[:, 0] / res[:, 1]
    rms = math.sqrt(np.mean(z ** 2))
    print(f"{grade} {lat_deg}: RMS {rms:.3f} max {np.abs(z).max():.3f} mean |err| "
          f"{np.degrees(np.abs(res[:, 0])).mean():.4f} deg, "
          f"std {np.degrees(res[:, 1]).mean():.4f}")
    assert 0.7 < rms < 1.3
    assert np.abs(z).max() < 3.5
    if grade == "nav":            # within 0.1 deg: std < 0.05 deg, RMS error < 0.06 deg
        assert np.degrees(res[:, 1]).max() < 0.05
        assert math.sqrt(np.mean(np.degrees(res[:, 0]) ** 2)) < 0.06
        assert np.degrees(np.abs(res[:, 4])).max() < 0.01        # roll at t0
    # today's body-frame averaging on the same data: far outside its claimed std
    zb = res[:, 2] / res[:, 3]
    assert math.sqrt(np.mean(zb ** 2)) > 10.0


def test_static_base_heading_and_body_frame_agree():
    res = monte_carlo(45.0, NAV, seeds=range(6), sway=STATIC, T=200.0, dt=0.02)
    z = res[:, 0] / res[:, 1]
    assert np.abs(z).max() < 3.5
    # at rest both are right; the body-frame average is the more precise (efficient) one
    assert np.all(res[:, 3] < res[:, 1]) and np.all(np.abs(res[:, 2] / res[:, 3]) < 3.5)


def _one(grade=NAV, sway=Sway(), T=300.0, move=None, seed=5, lat_deg=60.0):
    lat = math.radians(lat_deg)
    tv, dth, dv, tr = imu_increments(T, 0.02, lat, 0.7, sway, np.random.default_rng(seed),
                                     **grade, move=move)
    return tv, dth, dv, tr, lat


def test_refusals_mems_short_turning():
    tv, dth, dv, tr, lat = _one(MEMS, T=120.0)
    r = CA.inertial_align(model(MEMS), tv, dth, dv, 0.0, 120.0, lat)
    assert not r.accepted and "NOT good enough" in r.lines()[-1]
    tv, dth, dv, tr, lat = _one(T=40.0)
    r = CA.inertial_align(model(NAV), tv, dth, dv, 0.0, 40.0, lat)
    assert not r.accepted and "too short (40 s < 60 s)" in r.lines()[-1]
    # a turn of 1 deg/s from t = 20 s: net rotation beyond 30 deg at ~50 s, too short
    tv, dth, dv, tr, lat = _one(T=200.0, move=(20.0, 0.0, 0.0, 0.0, math.radians(1.0)))
    r = CA.inertial_align(model(NAV), tv, dth, dv, 0.0, 200.0, lat)
    assert not r.accepted and "net rotation" in r.reason and "too short" in r.reason


def test_interval_cut_where_the_vehicle_moves_off():
    # moves off at t = 200 s (0.5 m/s^2 for 10 s, then 5 m/s): the alignment keeps 0..~200 s
    tv, dth, dv, tr, lat = _one(T=300.0, move=(200.0, 0.5, 10.0, 0.3, 0.0))
    r = CA.inertial_align(model(NAV), tv, dth, dv, 0.0, 300.0, lat)
    assert r.accepted, r.lines()
    assert 150.0 < r.t1 <= 205.0 and "interval cut where the" in r.notes[0]
    assert abs(_wrap(r.yaw - tr["yaw"])) < 3.5 * r.std


def test_earth_frame_velocity_against_quadrature():
    lat, z = math.radians(37.0), -120.0
    g = CA.normal_gravity_jit(math.sin(lat) ** 2, z)
    W = skew(CA.OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)]))
    for tau in (1.0, 300.0, 3600.0):
        num, _ = integrate.quad_vec(lambda s: -expm(s * W) @ np.array([0, 0, g]), 0.0, tau,
                                    epsabs=1e-12, epsrel=1e-12)
        assert np.allclose(CA.earth_frame_velocity([tau], lat, z)[0], num, rtol=0, atol=1e-9)


def test_markov_kernels_against_dblquad():
    T, Tc = 100.0, 40.0
    tau = np.array([30.0, 100.0])
    for double in (True, False):
        K, w = CA._markov_kernel(tau, Tc, T, double)
        assert w == 0.0
        for i, j in ((0, 1), (1, 1)):
            wt = (lambda u, t: t - u) if double else (lambda u, t: 1.0)
            num, _ = integrate.dblquad(lambda w_, u: wt(u, tau[i]) * wt(w_, tau[j]) * math.exp(
                -abs(u - w_) / Tc), 0, tau[i], 0, tau[j], epsabs=0, epsrel=1e-7)
            assert K[i, j] == pytest.approx(num, rel=2e-3)
    K, w = CA._markov_kernel(tau, 0.1, T, True)
    assert w == pytest.approx(0.2) and not K.any()      # fast: white of intensity 2 Tc


def test_hausman_choice():
    base = dict(t0=0.0, t1=100.0, source="", roll=0.0, pitch=0.0, lat=1.0, accepted=True,
                max_std=1.0)
    b = GC.GyrocompassResult(yaw=0.100, std=0.010, **base)
    i = GC.GyrocompassResult(yaw=0.105, std=0.0125, method=CA.METHOD, **base)
    assert CA.hausman_choice(b, i)[0] is b                          # 0.005 / 0.0075: static
    i.yaw = 0.118
    r, why = CA.hausman_choice(b, i)
    assert r is i and "sways" in why                                # 2.4 x its std
    i.accepted = False
    assert CA.hausman_choice(b, i)[0] is i
