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

from navlab.estimator.states import (StateLayout, apply_error_jit, nav_error_many,
                                     transport_matrix)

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


#: sensor codes of the compiled stacking kernel (:func:`stack_measurements_jit`)
CODES = {"posm": 0, "depthm": 1, "DVL": 2, "cmps": 3, "ZUPT": 4}
_CODE_DIMS = np.array([2, 1, 3, 1, 3], dtype=np.int64)


@jit
def _left_jacobian_so3(phi, J):
    """Left Jacobian of SO(3) at the rotation vector phi [rad]: ``exp([phi + d]x) =
    exp([J d]x) exp([phi]x)`` to first order in d;
    ``J = I + (1 - cos a)/a^2 [phi]x + (a - sin a)/a^3 [phi]x^2``, ``a = |phi|`` (series
    below a = 1e-4)."""
    a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if a2 < 1e-8:
        c1 = 0.5 - a2 / 24.0
        c2 = 1.0 / 6.0 - a2 / 120.0
    else:
        a = math.sqrt(a2)
        c1 = (1.0 - math.cos(a)) / a2
        c2 = (a - math.sin(a)) / (a2 * a)
    S = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    S2 = S @ S
    for i in range(3):
        for j in range(3):
            J[i, j] = (1.0 if i == j else 0.0) + c1 * S[i, j] + c2 * S2[i, j]


@jit
def stack_measurements_jit(codes, vals, sw, offsets, R_EL, z, R_LB, v_L, x, b_hat, relin,
                           std_zupt):
    """Compiled :func:`measurement` for all measurements of one KF step, stacked.

    codes (E,): sensor codes (:data:`CODES`); vals (E, 3): measured values (posm n-vector,
    depthm [m], DVL v_EB_B [m/s], cmps yaw north [rad], unused entries ignored); sw (E, 3):
    white-noise std per component; offsets (5,): first state index of each code's bias (-1
    none).  Computed state R_EL, z (1,) [m], R_LB, v_L [m/s]; x (n,) current error estimate;
    b_hat (n,) bias estimates (entries 9..).  ``relin``: evaluate at ``c (+) x`` with the biases
    ``b_hat + x`` and return ``z + H x`` with H times the composition Jacobian (kalman module
    docstring), so that ``z - H x`` is the innovation there; otherwise at c (``z - H x`` the
    linearised innovation).  Returns (z (m,), H (m, n), R (m, m), blocks (E+1,) row offsets).
    """
    E = codes.shape[0]
    n = x.shape[0]
    blocks = np.zeros(E + 1, dtype=np.int64)
    for e in range(E):
        blocks[e + 1] = blocks[e] + _CODE_DIMS[codes[e]]
    m = blocks[E]
    zv = np.zeros(m)
    H = np.zeros((m, n))
    R = np.zeros((m, m))
    A = R_EL.copy()
    zc = z.copy()
    B = R_LB.copy()
    v = v_L.copy()
    b = b_hat.copy()
    if relin:
        apply_error_jit(A, zc, B, v, x)
        for i in range(9, n):
            b[i] += x[i]
    vB = np.zeros(3)
    for e in range(E):
        c = codes[e]
        r0 = blocks[e]
        o = offsets[c]
        d = _CODE_DIMS[c]
        for i in range(d):
            R[r0 + i, r0 + i] = (std_zupt * std_zupt if c == 4 else sw[e, i] * sw[e, i])
        bo = b[o] if o >= 0 else 0.0
        if c == 0:
            dp = _posm_dp(A, zc[0], vals[e])
            for i in range(2):
                H[r0 + i, i] = 1.0
                zv[r0 + i] = dp[i]
                if o >= 0:
                    zv[r0 + i] -= b[o + i]
                    H[r0 + i, o + i] = 1.0
        elif c == 1:
            zv[r0] = vals[e, 0] - zc[0] - bo
            H[r0, 2] = 1.0
            if o >= 0:
                H[r0, o] = 1.0
        elif c == 2:
            dvl_rows(B, v, H, r0, o, vB)
            for i in range(3):
                zv[r0 + i] = vals[e, i] - vB[i] - (b[o + i] if o >= 0 else 0.0)
        elif c == 3:
            yaw = cmps_H_row(A, zc[0], B, H, r0, o)
            a = vals[e, 0] - bo - yaw            # wrapped to (-pi, pi] as math.remainder
            w = a - 2.0 * math.pi * np.rint(a / (2.0 * math.pi))
            zv[r0] = math.pi if w <= -math.pi else w
        else:
            for i in range(3):
                zv[r0 + i] = -v[i]
                H[r0 + i, 3 + i] = 1.0
    if relin:
        J = np.empty((3, 3))
        _left_jacobian_so3(x[6:9].copy(), J)
        for r in range(m):
            h0, h1, h2 = H[r, 6], H[r, 7], H[r, 8]
            for j in range(3):
                H[r, 6 + j] = h0 * J[0, j] + h1 * J[1, j] + h2 * J[2, j]
        for r in range(m):
            s = 0.0
            for j in range(n):
                s += H[r, j] * x[j]
            zv[r] += s
    return zv, H, R, blocks


@jit
def jacobian_change(x_new, x_lin, v_L):
    """Relative change of the measurement Jacobians when the linearisation point moves from
    ``c (+) x_lin`` to ``c (+) x_new``: the attitude columns (DVL, compass) rotate by the
    attitude change [rad], the DVL's attitude columns ``R_BL [v_L]x`` change by the velocity
    change over the speed (at least 0.1 m/s); the position terms (transport rate, tan(lat)
    over the Earth radius) are ~1e-7 per metre and are left out.

    Why a threshold of 1e-3 suffices: a relative Jacobian error eta leaks eta times the std of
    the loosest error combination (yaw times speed, ~0.03 m/s for the guide's DVL) into the
    measured one, 3e-5 m/s against the DVL's 6e-3 m/s noise."""
    de = 0.0
    dv = 0.0
    for i in range(3):
        de = max(de, abs(x_new[6 + i] - x_lin[6 + i]))
        dv = max(dv, abs(x_new[3 + i] - x_lin[3 + i]))
    speed = math.sqrt(v_L[0] * v_L[0] + v_L[1] * v_L[1] + v_L[2] * v_L[2])
    return max(de, dv / max(speed, 0.1))


def gather_events(sch, series: dict, layout: StateLayout):
    """Per measurement event of the kalman.Schedule ``sch`` (in event order): sensor code
    (:data:`CODES`), measured values (E, 3) and white-noise std (E, 3) in SI units (unused
    entries zero), and the first bias-state index of each code (5,), for
    :func:`stack_measurements_jit`."""
    E = sch.ev_step.size
    codes = np.empty(E, dtype=np.int64)
    vals = np.zeros((E, 3))
    sw = np.zeros((E, 3))
    for i, sname in enumerate(sch.sensors):
        sel = np.flatnonzero(sch.ev_sensor == i)
        codes[sel] = CODES[sname]
        if sname == "ZUPT":
            continue
        rows = sch.ev_row[sel]
        v = np.asarray(series[sname].values, dtype=float).reshape(len(series[sname].tv), -1)
        w = np.asarray(series[sname].std_w, dtype=float).reshape(len(series[sname].tv), -1)
        vals[sel, :v.shape[1]] = v[rows]
        sw[sel, :w.shape[1]] = w[rows]
    offsets = np.array([layout.offset(s) if s != "ZUPT" else -1 for s in CODES],
                       dtype=np.int64)
    return codes, vals, sw, offsets


__all__ = ["DIMS", "CODES", "SensorSeries", "measurement", "stack_measurements_jit",
           "gather_events", "jacobian_change", "wrap_pi", "yaw_pitch_north",
           "wander_and_tanlat", "nav_error_many"]
