"""Exact IMU increments of a swaying body held at a fixed position (test helper).

The body's attitude relative to north-east-down is ``R_NB(t) = zyx2R(yaw0 + A_y sin(w_y t +
p_y), A_p sin(w_p t + p_p), A_r sin(w_r t + p_r))`` and its depth ``z0 - A_h sin(w_h t + p_h)``
(heave) at a fixed latitude and longitude.  The true rates are analytic:

* ``omg_IB_B = omg_NB_B + R_BN omg_IE_N`` (no transport rate: the velocity is vertical), with
  the zyx Euler-rate relation ``omg_NB_B = [r' - y' sin p, p' cos r + y' sin r cos p,
  -p' sin r + y' cos r cos p]`` (r, p, y: roll, pitch, yaw);
* ``f_IB_B = R_BN (a_N + 2 omg_IE_N x v_N - g_N(z))``, ``v_N = [0, 0, z']``, ``a_N = [0, 0,
  z'']``, g the normal gravity at the depth (plumb line, centripetal included).

The increments are their integrals over each step by 6-point Gauss-Legendre quadrature (the
functions are smooth: error far below the sensor noise).  Sensor errors: per-axis random
constants and white noise (``pd sqrt(dt)`` per increment) drawn from ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.earth import OMEGA_IE
from navlab.core.earth import normal_gravity
from navlab.core.rotation import zyx2R


@dataclass(frozen=True)
class Sway:
    """Amplitudes [rad, m] and periods [s] of the roll, pitch, yaw and heave oscillations."""
    roll: float = math.radians(5.0)
    roll_T: float = 8.0
    pitch: float = math.radians(2.0)
    pitch_T: float = 6.0
    yaw: float = math.radians(1.0)
    yaw_T: float = 20.0
    heave: float = 0.5
    heave_T: float = 7.0


STATIC = Sway(0.0, 8.0, 0.0, 6.0, 0.0, 20.0, 0.0, 7.0)


def _osc(A, T, ph, t):
    w = 2 * math.pi / T
    return A * np.sin(w * t + ph), A * w * np.cos(w * t + ph), -A * w * w * np.sin(w * t + ph)


def _move(t, move):
    """(v_N, a_N) (n, 3) of a horizontal move-off: ``move = (t_start, accel, duration, course,
    yaw_rate)``, accel [m/s^2] along course [rad] during duration [s], then constant speed."""
    t_s, acc, dur, course, _ = move
    u = np.array([math.cos(course), math.sin(course), 0.0])
    on = (t >= t_s) & (t < t_s + dur)
    speed = acc * np.clip(t - t_s, 0.0, dur)
    return speed[:, None] * u, (acc * on)[:, None] * u


def _lever(t, lat, yaw0, sway, phases, roll0, pitch0, lever, move):
    """(v_N, a_N) (n, 3) of the IMU at ``lever`` (3,) [m, B] from the swaying body's fixed
    point: ``p_N = R_NB l``, differentiated by central differences (step 1 ms: error ~1e-9)."""
    d = 1e-3
    p = [zyx2R(*_angles(t + k * d, yaw0, sway, phases, roll0, pitch0, move)[::-1]) @ lever
         for k in (-1, 0, 1)]
    return (p[2] - p[0]) / (2 * d), (p[2] - 2 * p[1] + p[0]) / (d * d)


def _angles(t, yaw0, sway, phases, roll0, pitch0, move):
    r = _osc(sway.roll, sway.roll_T, phases[0], t)[0] + roll0
    p = _osc(sway.pitch, sway.pitch_T, phases[1], t)[0] + pitch0
    y = _osc(sway.yaw, sway.yaw_T, phases[2], t)[0] + yaw0
    if move is not None:
        y = y + move[4] * np.clip(t - move[0], 0.0, None)
    return r, p, y


def true_rates(t, lat, yaw0, sway: Sway, phases, z0=0.0, roll0=0.0, pitch0=0.0, move=None,
               lever=None):
    """(omg_IB_B, f_IB_B) (n, 3) [rad/s, m/s^2] and (roll, pitch, yaw) at times t (n,).

    move: None, or a horizontal move-off and a steady turn (:func:`_move`; yaw_rate [rad/s]
    from t_start): the latitude is kept (not exact: for the refusal tests only).  lever: None,
    or the IMU's position (3,) [m, B] from the point held fixed (its sway velocity and
    acceleration enter the specific force; the transport rate and the gravity change of the
    ~0.3 m excursion are left out)."""
    r, rd, _ = _osc(sway.roll, sway.roll_T, phases[0], t)
    p, pd, _ = _osc(sway.pitch, sway.pitch_T, phases[1], t)
    y, yd, _ = _osc(sway.yaw, sway.yaw_T, phases[2], t)
    h, hd, hdd = _osc(sway.heave, sway.heave_T, phases[3], t)
    r, p, y = r + roll0, p + pitch0, y + yaw0
    if move is not None:
        y = y + move[4] * np.clip(t - move[0], 0.0, None)
        yd = yd + move[4] * (t >= move[0])
    omg_NB_B = np.column_stack([rd - yd * np.sin(p), pd * np.cos(r) + yd * np.sin(r) * np.cos(p),
                                -pd * np.sin(r) + yd * np.cos(r) * np.cos(p)])
    R_NB = zyx2R(y, p, r)
    w_N = OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    z = z0 - h
    g = normal_gravity(math.sin(lat) ** 2, z)
    v_N = np.column_stack([0 * t, 0 * t, -hd])
    a_N = np.column_stack([0 * t, 0 * t, -hdd])
    if move is not None:
        vm, am = _move(t, move)
        v_N, a_N = v_N + vm, a_N + am
    if lever is not None:
        vl, al = _lever(t, lat, yaw0, sway, phases, roll0, pitch0, np.asarray(lever, float),
                        move)
        v_N, a_N = v_N + vl, a_N + al
    f_N = a_N + 2 * np.cross(w_N, v_N) - np.column_stack([0 * t, 0 * t, g])
    omg = omg_NB_B + np.einsum("nji,j->ni", R_NB, w_N)
    f = np.einsum("nji,nj->ni", R_NB, f_N)
    return omg, f, (r, p, y)


def imu_increments(T, dt, lat, yaw0, sway: Sway, rng, *, gyro_bias, gyro_white, acc_bias,
                   acc_white, z0=0.0, roll0=0.0, pitch0=0.0, move=None, lever=None):
    """(tv (n,), dtheta, dv (n, 3), truth dict) of a swaying IMU over (0, T] at step dt [s]; the
    phases of the oscillations are drawn from rng, then the sensor errors (random constants of
    std gyro_bias [rad/s] / acc_bias [m/s^2], white noise gyro_white [rad/sqrt(s)] / acc_white
    [m/s^1.5]); move, lever: see :func:`true_rates`.  truth: roll, pitch, yaw at t = 0 [rad], the
    biases."""
    phases = rng.uniform(0, 2 * math.pi, 4)
    n = int(round(T / dt))
    tv = dt * np.arange(1, n + 1)
    xg, wg = np.polynomial.legendre.leggauss(6)
    dth = np.zeros((n, 3))
    dv = np.zeros((n, 3))
    for x, w in zip(xg, wg):
        ts = tv - dt + 0.5 * dt * (x + 1.0)
        omg, f, _ = true_rates(ts, lat, yaw0, sway, phases, z0, roll0, pitch0, move, lever)
        dth += 0.5 * dt * w * omg
        dv += 0.5 * dt * w * f
    bg = gyro_bias * rng.standard_normal(3)
    ba = acc_bias * rng.standard_normal(3)
    dth += bg * dt + gyro_white * math.sqrt(dt) * rng.standard_normal((n, 3))
    dv += ba * dt + acc_white * math.sqrt(dt) * rng.standard_normal((n, 3))
    _, _, (r, p, y) = true_rates(np.array([0.0]), lat, yaw0, sway, phases, z0, roll0, pitch0)
    return tv, dth, dv, {"roll": float(r[0]), "pitch": float(p[0]), "yaw": float(y[0]),
                         "gyro_bias": bg, "acc_bias": ba}
