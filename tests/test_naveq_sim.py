"""Navigation equations against the trajectory simulator's truth (error-free IMU).

The simulator (navlab.simulator.trajectory) integrates the true motion with its own method
(exact body motion per step, order-6 Gauss-Legendre collocation for position, quadrature of the
IMU increments); the navigation equations must reproduce that truth from the increments alone.

The simulator holds the Trajrate rates constant over each simulator step; a rate step inside an
IMU interval is not the smooth motion the coning/sculling algorithm assumes (it adds an error of
order h_sim^2), so the manoeuvring runs use h_sim = h_IMU / 2 and smooth rate profiles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

traj_mod = pytest.importorskip("navlab.simulator.trajectory",
                               reason="navlab.simulator.trajectory not available yet")

from navlab.core.earth import WGS84_A  # noqa: E402
from navlab.estimator import naveq as nq  # noqa: E402

D = math.pi / 180.0
Z3 = np.zeros(3)


def horizontal_error(n_a, n_b, z=0.0):
    """Great-circle distance [m] between n-vectors (rows), sphere of radius a - z."""
    c = np.linalg.norm(np.cross(n_a, n_b), axis=-1)
    return (WGS84_A - np.asarray(z)) * np.arctan2(c, np.sum(n_a * n_b, axis=-1))


def simulate(init, T, h_sim, h_imu, rates):
    """Truth and error-free IMU: rates(tm) -> (omg_LB_B_a, v_EB_B_d_a) at step midpoints."""
    t = traj_mod.time_grid(0.0, T, h_sim)
    w, vd = rates(t[:-1] + 0.5 * h_sim)
    truth = traj_mod.simulate_trajectory(init, t, w, vd)
    tv, dth, dv = traj_mod.imu_increments(truth, h_imu)
    return truth, tv, dth, dv, int(round(h_imu / h_sim))


def navigate(init, truth, tv, dth, dv, m, block, reset_vertical=True):
    """Run the navigation equations from the simulator's initial values, block by block (the
    vertical channel optionally reset to the truth after each block).  Returns the truth epoch
    indices and the NavState histories (R_EL, z, R_LB, v_EB_L) at the block ends."""
    s = nq.init_nav_state(init.lat, init.lon, init.wa, init.z, init.roll, init.pitch,
                          init.yaw_north, init.v_EB_B)
    assert nq.first_interval_start(tv) == pytest.approx(truth.t[0], abs=1e-12)
    idx, hist = [], {"R_EL": [], "z": [], "R_LB": [], "v_EB_L": []}
    for k in range(0, len(tv), block):
        k1 = min(k + block, len(tv))
        nq.propagate(s, dth, dv, tv, k, k1, Z3, Z3)
        j = k1 * m
        assert tv[k1 - 1] == pytest.approx(truth.t[j], abs=1e-9)
        idx.append(j)
        for key in hist:
            hist[key].append(np.array(getattr(s, key)).copy())
        if reset_vertical:
            s.z[0] = truth.z[j]
            s.v_EB_L[2] = truth.v_EB_L[j, 2]
    return np.array(idx), {k: np.array(v) for k, v in hist.items()}


def manoeuvres(tm, roll=False):
    """Smooth turns (3 deg/s, raised edges), pitch oscillation (2 deg, 20 s), surge
    accelerations (0.05 m/s^2, 300 s) and optionally a roll oscillation (5 deg, 7 s)."""
    n = len(tm)
    w, vd = np.zeros((n, 3)), np.zeros((n, 3))
    x = np.clip((np.sin(2 * np.pi * tm / 600.0) - 0.6) / 0.2, 0.0, 1.0)
    w[:, 2] = 3 * D * x * x * (3 - 2 * x)
    w[:, 1] = 2 * D * (2 * np.pi / 20) * np.cos(2 * np.pi * tm / 20)
    if roll:
        w[:, 0] = 5 * D * (2 * np.pi / 7) * np.cos(2 * np.pi * tm / 7)
    vd[:, 0] = 0.05 * np.sin(2 * np.pi * tm / 300)
    return w, vd


def test_stationary_one_hour_against_simulator():
    init = traj_mod.InitialState(lat=59.9 * D, lon=10.7 * D, wa=0.3, z=120.0, roll=1 * D,
                                   pitch=-2 * D, yaw_north=200 * D, v_EB_B=(0.0, 0.0, 0.0))
    truth, tv, dth, dv, m = simulate(init, 3600.0, 0.01, 0.01,
                                     lambda tm: (np.zeros((len(tm), 3)), np.zeros((len(tm), 3))))
    assert len(tv) == 360000
    idx, hist = navigate(init, truth, tv, dth, dv, m, block=36000, reset_vertical=False)
    e_h = horizontal_error(truth.n_EB_E[idx], -hist["R_EL"][:, :, 2], init.z)
    assert np.max(e_h) < 1e-3
    assert np.max(np.abs(hist["v_EB_L"][:, :2] - truth.v_EB_L[idx, :2])) < 1e-6
    assert np.max(np.abs(hist["v_EB_L"][:, 2] - truth.v_EB_L[idx, 2])) < 1e-6
    assert np.max(np.abs(hist["z"] - truth.z[idx])) < 1e-3


def test_manoeuvring_one_hour_horizontal_drift():
    init = traj_mod.InitialState(lat=60 * D, lon=10 * D, wa=0.0, z=50.0, roll=0.0, pitch=0.0,
                                   yaw_north=0.3, v_EB_B=(2.0, 0.0, 0.0))
    truth, tv, dth, dv, m = simulate(init, 3600.0, 0.01, 0.01, manoeuvres)
    assert len(tv) == 360000
    # the trajectory really manoeuvres: turns through many revolutions, pitch swings
    assert np.ptp(np.unwrap(truth.yaw_north)) > 5 * 2 * np.pi
    assert np.max(np.abs(truth.pitch)) > 1.5 * D
    idx, hist = navigate(init, truth, tv, dth, dv, m, block=100)
    e_h = horizontal_error(truth.n_EB_E[idx], -hist["R_EL"][:, :, 2], truth.z[idx])
    assert np.max(e_h) < 0.1
    assert np.max(np.abs(hist["v_EB_L"][:, :2] - truth.v_EB_L[idx, :2])) < 1e-3
    dR = np.einsum("nji,njk->nik", truth.R_LB[idx], hist["R_LB"])
    att = np.abs(np.stack([dR[:, 2, 1], dR[:, 0, 2], dR[:, 1, 0]], -1))
    assert np.max(att) < 1e-6


def test_turning_with_roll_oscillation_converges_with_simulator_step():
    """Turns combined with a 5 deg roll oscillation (a coning motion).  With the simulator's
    piecewise-constant rates the truth itself differs from a smooth motion by O(h_sim^2): the
    navigation error must shrink as h_sim^2 (ratio ~4 per halving) and be small at h_sim = 2.5 ms,
    i.e. what remains is the truth model, not the strapdown algorithm."""
    init = traj_mod.InitialState(lat=60 * D, lon=10 * D, wa=0.0, z=50.0, roll=0.0, pitch=0.0,
                                   yaw_north=0.3, v_EB_B=(2.0, 0.0, 0.0))
    errs = []
    for h_sim in (0.005, 0.0025):
        truth, tv, dth, dv, m = simulate(init, 900.0, h_sim, 0.01,
                                         lambda tm: manoeuvres(tm + 250.0, roll=True))
        idx, hist = navigate(init, truth, tv, dth, dv, m, block=100)
        errs.append(np.max(horizontal_error(truth.n_EB_E[idx], -hist["R_EL"][:, :, 2],
                                            truth.z[idx])))
    assert np.max(np.abs(truth.roll)) > 4 * D
    assert 3.0 < errs[0] / errs[1] < 5.0
    assert errs[1] < 0.01


def test_over_north_pole_and_across_date_line():
    """From lat 89.8 deg, lon 0.5 deg heading north at 40 m/s with weaving and pitching: over
    the pole after ~9 min, then south along lon ~ -179.5 (the date line side)."""
    def rates(tm):
        n = len(tm)
        w, vd = np.zeros((n, 3)), np.zeros((n, 3))
        w[:, 2] = 2 * D * (2 * np.pi / 60) * np.cos(2 * np.pi * tm / 60)     # +-2 deg weave
        w[:, 1] = 1 * D * (2 * np.pi / 13) * np.cos(2 * np.pi * tm / 13)
        vd[:, 0] = 0.02 * np.sin(2 * np.pi * tm / 100)
        return w, vd
    init = traj_mod.InitialState(lat=89.8 * D, lon=0.5 * D, wa=0.2, z=10.0, roll=0.0,
                                   pitch=0.0, yaw_north=0.0, v_EB_B=(40.0, 0.0, 0.0))
    truth, tv, dth, dv, m = simulate(init, 1200.0, 0.005, 0.01, rates)
    idx, hist = navigate(init, truth, tv, dth, dv, m, block=100)
    for arr in hist.values():
        assert np.all(np.isfinite(arr))
    lat_max = np.max(truth.lat)
    assert lat_max > 89.99 * D                           # passed (almost) through the pole
    assert np.min(np.abs(truth.lon[idx][-10:])) > 179 * D  # ended on the date-line side
    e_h = horizontal_error(truth.n_EB_E[idx], -hist["R_EL"][:, :, 2], truth.z[idx])
    assert np.max(e_h) < 0.01
    out = nq.nav_outputs(hist["R_EL"], hist["z"], hist["R_LB"], hist["v_EB_L"])
    away = np.abs(truth.lat[idx]) < 89.95 * D                # lon/yaw well defined
    dlon = np.angle(np.exp(1j * (out["long"] - truth.lon[idx])))
    assert np.max(np.abs(dlon[away])) < 1e-6
    dyaw = np.angle(np.exp(1j * (out["yaw"] - truth.yaw_north[idx])))
    assert np.max(np.abs(dyaw[away])) < 1e-5
    dwa = np.angle(np.exp(1j * (out["wander_azimuth"] - truth.wa[idx])))
    assert np.max(np.abs(dwa[away])) < 1e-5
    assert np.max(np.abs(out["v_EB_B"] - truth.v_EB_B[idx])) < 1e-4
