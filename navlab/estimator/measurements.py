"""Aiding measurements for the error-state Kalman filter: each returns ``(z, H, R)`` for one row.

``z`` is "measured minus predicted from the computed navigation state and the current bias
estimates"; the filter's innovation is ``z - H x`` (x the error state, nonzero between resets).
Error-state definitions and state order: :mod:`navlab.estimator.states`.  Derivations of every H
are in docs/estimator.md section 3; tests check each H against the exact measurement function
perturbed with the feedback operator
(tests/test_kf_states.py::test_measurement_H_against_exact_functions).

Sensors (guide D.2), all in SI units:
* posm: n-vector ``sav_n_E_posm_m`` -> horizontal difference in L_c (m), non-singular;
  ``z = dp_xy(n_m) - b_posm``, ``H = [I2 0 ...| I2 (posm bias)]``.
* depthm: ``z = z_m - z_c - b_depthm``, ``H[dz] = 1``, ``H[depthm bias] = 1``.
* DVL: ``v_EB_B``; ``z = v_m - b_DVL - R_LB^T v_L``,
  ``H = [0 | R_BL | R_BL [v_L]x | ... | I3]`` (no lever arm: preproc compensates it).
* cmps: yaw relative north; ``z = wrap(yaw_m - b_cmps - yaw_c)`` to (-pi, pi];
  ``d yaw = a . (eps_N - beta_N)`` with ``a = [tan(pitch) cos(yaw), tan(pitch) sin(yaw), 1]``,
  ``eps_N = Rz(alpha) eps``, ``beta_N`` the rotation of the north frame by the position error.
* ZUPT: ``z = -v_L`` (true velocity zero), ``H[dv] = I3``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navlab.estimator.states import StateLayout, nav_error_many, transport_matrix

jit = numba.njit(cache=True)

#: measurement dimension of each source
DIMS = {"posm": 2, "depthm": 1, "DVL": 3, "cmps": 1, "ZUPT": 3}


@jit
def wander_and_tanlat(R_EL):
    """(wander azimuth alpha [rad], tan(lat)) from R_EL (NavLab E axes), non-singular in alpha
    except exactly at the poles (where north is undefined and alpha is taken relative to E y)."""
    nx = -R_EL[0, 2]
    ny = -R_EL[1, 2]
    nz = -R_EL[2, 2]
    c = math.sqrt(ny * ny + nz * nz)
    if c < 1e-15:
        Ny = np.array([0.0, 1.0, 0.0])
    else:
        Ny = np.array([0.0, -nz / c, ny / c])
    # Nx = Ny x Nz, Nz = -n
    Nz = np.array([-nx, -ny, -nz])
    Nx = np.array([Ny[1] * Nz[2] - Ny[2] * Nz[1], Ny[2] * Nz[0] - Ny[0] * Nz[2],
                   Ny[0] * Nz[1] - Ny[1] * Nz[0]])
    Lx0, Lx1, Lx2 = R_EL[0, 0], R_EL[1, 0], R_EL[2, 0]
    alpha = math.atan2(Ny[0] * Lx0 + Ny[1] * Lx1 + Ny[2] * Lx2,
                       Nx[0] * Lx0 + Nx[1] * Lx1 + Nx[2] * Lx2)
    tanlat = nx / c if c > 1e-300 else 1e300
    return alpha, tanlat


@jit
def yaw_pitch_north(R_EL, R_LB):
    """(yaw relative north, pitch) [rad] of the computed state; R_NB = Rz(alpha) R_LB."""
    alpha, _ = wander_and_tanlat(R_EL)
    ca, sa = math.cos(alpha), math.sin(alpha)
    r00 = ca * R_LB[0, 0] - sa * R_LB[1, 0]
    r10 = sa * R_LB[0, 0] + ca * R_LB[1, 0]
    r20 = R_LB[2, 0]
    return math.atan2(r10, r00), math.atan2(-r20, math.sqrt(r00 * r00 + r10 * r10))


@jit
def cmps_H_row(R_EL, z, R_LB, H, row, o_cmps):
    """Fill H[row] for the compass (yaw relative north) and return the computed yaw_north."""
    alpha, tanlat = wander_and_tanlat(R_EL)
    yaw, pitch = yaw_pitch_north(R_EL, R_LB)
    ca, sa = math.cos(alpha), math.sin(alpha)
    tp = math.tan(pitch)
    a = np.array([tp * math.cos(yaw), tp * math.sin(yaw), 1.0])
    # a T with T = Rz(alpha): H_eps
    T = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    aT = np.zeros(3)
    for j in range(3):
        aT[j] = a[0] * T[0, j] + a[1] * T[1, j] + a[2] * T[2, j]
    for j in range(3):
        H[row, 6 + j] = aT[j]
    # position: (-a T + tan(lat) e1^T T)[:, 0:2] C
    C = np.zeros((2, 2))
    transport_matrix(R_EL, z, C)
    g0 = -aT[0] + tanlat * T[0, 0]
    g1 = -aT[1] + tanlat * T[0, 1]
    H[row, 0] = g0 * C[0, 0] + g1 * C[1, 0]
    H[row, 1] = g0 * C[0, 1] + g1 * C[1, 1]
    if o_cmps >= 0:
        H[row, o_cmps] = 1.0
    return yaw


@jit
def dvl_rows(R_LB, v_L, H, r0, o_dvl, zout):
    """Fill H[r0:r0+3] for the DVL and return v_EB_B_c in zout (3,)."""
    for i in range(3):
        s = 0.0
        for k in range(3):
            s += R_LB[k, i] * v_L[k]
        zout[i] = s
    # R_BL [v_L]x
    vx = np.array([[0.0, -v_L[2], v_L[1]], [v_L[2], 0.0, -v_L[0]], [-v_L[1], v_L[0], 0.0]])
    for i in range(3):
        for j in range(3):
            H[r0 + i, 3 + j] = R_LB[j, i]
            s = 0.0
            for k in range(3):
                s += R_LB[k, i] * vx[k, j]
            H[r0 + i, 6 + j] = s
        if o_dvl >= 0:
            H[r0 + i, o_dvl + i] = 1.0


def wrap_pi(a):
    """Angle(s) wrapped to (-pi, pi] [rad]."""
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


@dataclass
class SensorSeries:
    """One aiding sensor's measurement series with its per-measurement model (guide 5.2.2).

    tv (N,) s; values (N, d) in SI units (n-vector for posm, m for depthm, m/s for DVL, rad yaw
    north for cmps); std_w (N, d) white-noise std; std_b (N, d) bias std; T_b (N, d) bias time
    constant [s]; quality_varies: True when a quality file gave per-row values;
    depth_dependent_angle: posm bias std = depth * tan(angle) when not None [rad].
    """
    sensor: str
    tv: np.ndarray
    values: np.ndarray
    std_w: np.ndarray
    std_b: np.ndarray
    T_b: np.ndarray
    files: tuple = ()
    quality_varies: bool = False
    depth_dependent_angle: float | None = None

    @property
    def dim(self) -> int:
        return DIMS[self.sensor]


def measurement(sensor: str, layout: StateLayout, row, state, b_hat, series=None, std_zupt=0.01):
    """``(z, H, R)`` of one measurement (module docstring) for the computed state and biases.

    sensor: 'posm' | 'depthm' | 'DVL' | 'cmps' | 'ZUPT'; row: the row of ``series`` (ignored for
    ZUPT); state: NavState (R_EL, z, R_LB, v_EB_L); b_hat: current bias estimates, indexed like
    the error state (entries 9..n-1 used).  Returns (z (d,), H (d, n), R (d, d)).
    """
    d = DIMS[sensor]
    H = np.zeros((d, layout.n))
    o = layout.offset(sensor) if sensor != "ZUPT" else -1
    if sensor == "ZUPT":
        z = -state.v_EB_L.copy()
        H[:, 3:6] = np.eye(3)
        return z, H, np.eye(3) * std_zupt ** 2
    sw = series.std_w[row]
    R = np.zeros((d, d))
    for i in range(d):
        R[i, i] = sw[i] * sw[i]
    if sensor == "posm":
        dp = _posm_dp(state.R_EL, state.z[0], series.values[row])
        z = dp - b_hat[o:o + 2]
        H[0, 0] = H[1, 1] = 1.0
        H[0, o] = H[1, o + 1] = 1.0
    elif sensor == "depthm":
        z = np.array([series.values[row, 0] - state.z[0] - b_hat[o]])
        H[0, 2] = 1.0
        H[0, o] = 1.0
    elif sensor == "DVL":
        vB = np.zeros(3)
        dvl_rows(state.R_LB, state.v_EB_L, H, 0, o, vB)
        z = series.values[row] - b_hat[o:o + 3] - vB
    elif sensor == "cmps":
        yaw = cmps_H_row(state.R_EL, state.z[0], state.R_LB, H, 0, o)
        w = math.remainder(series.values[row, 0] - b_hat[o] - yaw, 2.0 * math.pi)
        z = np.array([math.pi if w == -math.pi else w])
    else:
        raise ValueError(sensor)
    return z, H, R


@jit
def _posm_dp(R_EL, z, n_m):
    """Horizontal difference [m, L x/y] of measured n-vector n_m from the computed position."""
    dn = R_EL.T @ n_m
    s = math.sqrt(dn[0] * dn[0] + dn[1] * dn[1])
    th = math.atan2(s, -dn[2])
    f = th / s if s > 1e-300 else 1.0
    rx = f * dn[1]
    ry = -f * dn[0]
    C = np.zeros((2, 2))
    transport_matrix(R_EL, z, C)
    det = C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0]
    out = np.zeros(2)
    out[0] = (C[1, 1] * rx - C[0, 1] * ry) / det
    out[1] = (-C[1, 0] * rx + C[0, 0] * ry) / det
    return out


__all__ = ["DIMS", "SensorSeries", "measurement", "wrap_pi", "yaw_pitch_north",
           "wander_and_tanlat", "nav_error_many"]
