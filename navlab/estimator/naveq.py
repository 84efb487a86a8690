"""Strapdown navigation equations (guide section 2.4; navigation-reference.md sections 3-4).

The computed navigation state (suffix ``_c`` in the guide) is incremented with every IMU sample:

- position as the wander-azimuth orientation ``R_EL`` (n-vector = minus its third column) and the
  depth ``z`` (positive down).  Foucault wander azimuth: ``omg_EL_L`` has no z component and
  ``R_EL <- R_EL exp([omg_EL_L dt]x)``; ``z <- z + v_z dt`` (singular free at the poles and on the
  date line, there is no latitude or longitude inside the loop);
- attitude as the direction cosine matrix ``R_LB``: ``R_LB <- exp(-[zeta]x) R_LB exp([phi]x)`` with
  ``phi`` the coning-compensated body rotation vector and ``zeta`` the rotation of L relative to
  inertial space over the interval;
- velocity ``v_EB_L``: ``v <- v + dv_SF_L + (g_L - (2 omg_IE_L + omg_EL_L) x v) dt``, where
  ``dv_SF_L`` is the sculling- and rotation-compensated specific-force increment (Savage's form with
  the exact rotation term, reference section 4) transformed to L at mid-interval;
- gravity (WGS-84 normal gravity along the ellipsoid normal, ``g_L = [0, 0, gamma]``), Coriolis and
  transport terms are evaluated at mid-interval with a predictor-corrector (trapezoid updates: no
  systematic error from forward or backward Euler);
- both rotation matrices are re-orthonormalised every ``_ORTHO_EVERY`` samples (numeric drift
  control).

Frames (guide Appendix A): E Earth-fixed with NavLab axes (x to the North Pole), L local level
wander azimuth (z down), B body.  Units: radians, metres, seconds.

IMU data convention (agreed with the simulator): ``dtheta[k]`` = integral of omg_IB_B dt [rad] and
``dv[k]`` = integral of f_IB_B dt [m/s], both in the instantaneous body frame B(t), over the sample
interval ``(tv[k-1], tv[k]]``.  The increments are bias-corrected with the current estimates
(``dtheta - b_gyro dt``, ``dv - b_acc dt``) before use.

Time convention: a NavState is valid at a time t_start; IMU samples with tv[k] > t_start are
integrated.  When the whole IMU record is used, ``t_start = tv[0] - (tv[1] - tv[0])``
(:func:`first_interval_start`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from navlab.core.errors import NavlabError
from navlab.core.kernels import (cross3, matvec3, normal_gravity_jit,
                            omg_EL_L_jit, omg_IE_L_jit, orthonormalize_jit)
from navlab.core.nvector import R_EL2n_E_and_wa, n_E2lat_long
from navlab.core.rotation import R_LB_and_wa2rpy_north, rpy_north_and_wa2R_LB, xyz2R

__all__ = ["NavState", "NavArrays", "ImuArrays", "NavRecord", "init_nav_state", "nav_outputs",
           "propagate", "propagate_record", "normalize_state", "first_interval_start",
           "strapdown_inertial",
           "SUM_DTHETA", "SUM_DV", "SUM_DT", "SUM_U_L", "SUM_R_LB", "N_SUMS", "SUM_R_W",
           "SUM_R_F", "N_SUMS_IMU", "no_compensation"]

#: Re-orthonormalise R_EL and R_LB every this many samples (Newton-Schulz, see kernels).
_ORTHO_EVERY = 64

#: Offsets of the ``sums`` array of :func:`_nav_kernel`: the bias-corrected dtheta (3) [rad] and
#: dv (3) [m/s] in B, dt [s], the specific-force increments in L (3) [m/s] and the time integral of
#: R_LB (9, row-major) [s]; its length.
SUM_DTHETA = 0
SUM_DV = 3
SUM_DT = 6
SUM_U_L = 7
SUM_R_LB = 10
N_SUMS = 19
#: Further offsets, filled only when ``sums`` has :data:`N_SUMS_IMU` entries (the IMU scale-factor
#: and misalignment states): the trapezoid integrals ``T_w[a, b, c] = int R_LB[a, b] omg_c dt``
#: [rad] and ``T_f[a, b, c] = int R_LB[a, b] f_c dt`` [m/s] (27 each, index ``9 a + 3 b + c``,
#: omg and f the corrected body rate and specific force): ``int R_LB diag(omg) dt`` is
#: ``T_w[:, c, c]`` and ``int R_LB [omg]x dt`` its contraction with the permutation symbol
#: (docs/estimator.md section 2).
SUM_R_W = 19
SUM_R_F = 46
N_SUMS_IMU = 73

#: numba options of the kernels here: cached; numpy's floating-point error model (no
#: zero-division checks: no division in these kernels can have a zero divisor), ~30 % faster.
_njit = numba.njit(cache=True, error_model="numpy")


# --------------------------------------------------------------------------------------------
# State
# --------------------------------------------------------------------------------------------
@dataclass
class NavState:
    """The computed navigation state (suffix ``_c``), updated in place by :func:`propagate`.

    Attributes
    ----------
    R_EL : (3, 3) orientation of L (wander azimuth) relative to E (position + wander angle) [-].
    z : (1,) depth, positive down, relative to the ellipsoid [m] (an array so numba can update it).
    R_LB : (3, 3) attitude of B relative to L [-].
    v_EB_L : (3,) velocity of B relative to E, decomposed in L [m/s].
    dtheta_l : (3,) previous bias-corrected gyro increment, in B, for coning [rad].
    dv_l : (3,) previous bias-corrected accelerometer increment, in B, for sculling [m/s].
    """

    R_EL: np.ndarray
    z: np.ndarray
    R_LB: np.ndarray
    v_EB_L: np.ndarray
    dtheta_l: np.ndarray
    dv_l: np.ndarray

    def copy(self) -> "NavState":
        """Deep copy (independent arrays)."""
        return NavState(self.R_EL.copy(), self.z.copy(), self.R_LB.copy(), self.v_EB_L.copy(),
                        self.dtheta_l.copy(), self.dv_l.copy())


    def arrays(self) -> "NavArrays":
        """The state arrays as the compiled kernels take them (the same arrays, not copies)."""
        return NavArrays(self.R_EL, self.z, self.R_LB, self.v_EB_L, self.dtheta_l, self.dv_l)


class NavArrays(NamedTuple):
    """The arrays of a :class:`NavState` for the compiled kernels (updated in place)."""

    R_EL: np.ndarray
    z: np.ndarray
    R_LB: np.ndarray
    v_EB_L: np.ndarray
    dtheta_l: np.ndarray
    dv_l: np.ndarray


class ImuArrays(NamedTuple):
    """IMU data for the compiled kernels: ``tv`` (N,) [s], ``dtheta`` (N, 3) [rad], ``dv`` (N, 3)
    [m/s] (module docstring: increments over ``(tv[k-1], tv[k]]`` in B)."""

    tv: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray


class NavRecord(NamedTuple):
    """Where :func:`_nav_kernel` records the state after every ``every``-th sample (``every = 0``:
    no records; the arrays may then be empty): ``R_EL`` (M, 3, 3), ``z`` (M,), ``R_LB`` (M, 3, 3),
    ``v_EB_L`` (M, 3), ``t`` (M,)."""

    every: int
    R_EL: np.ndarray
    z: np.ndarray
    R_LB: np.ndarray
    v_EB_L: np.ndarray
    t: np.ndarray


def no_record() -> NavRecord:
    """A :class:`NavRecord` that records nothing (also callable in compiled code)."""
    e33 = np.empty((0, 3, 3))
    return NavRecord(0, e33, np.empty(0), e33, np.empty((0, 3)), np.empty(0))


no_record_jit = numba.njit(cache=True)(no_record)


def no_compensation() -> np.ndarray:
    """The ``comp`` argument of :func:`_nav_kernel` without scale-factor or misalignment
    correction, (0, 3, 3) (also callable in compiled code)."""
    return np.zeros((0, 3, 3))


no_compensation_jit = numba.njit(cache=True)(no_compensation)


_STATE_SHAPES = (("R_EL", (3, 3)), ("z", (1,)), ("R_LB", (3, 3)), ("v_EB_L", (3,)),
                 ("dtheta_l", (3,)), ("dv_l", (3,)))


def _is_f64(a, shape) -> bool:
    """True if ``a`` is a writeable C-contiguous float64 ndarray of the given shape."""
    return (type(a) is np.ndarray and a.dtype == np.float64 and a.shape == shape
            and a.flags.c_contiguous and a.flags.writeable)


def normalize_state(state: NavState) -> None:
    """Make every state array of ``state`` a writeable C-contiguous float64 array of its shape
    (``R_EL`` (3, 3), ``z`` (1,) [m], ``R_LB`` (3, 3), ``v_EB_L`` (3,) [m/s], ``dtheta_l`` (3,)
    [rad], ``dv_l`` (3,) [m/s]), in place on the dataclass: attributes are replaced only if they
    were not already suitable; the values are unchanged.  (What :func:`propagate` does first;
    without its compiled kernel.)"""
    d = state.__dict__
    for name, shape in _STATE_SHAPES:
        a = d[name]
        if not _is_f64(a, shape):
            d[name] = np.array(a, dtype=np.float64, order="C").reshape(shape)


def _vec3(b):
    """A bias argument as a contiguous float64 (3,) array (scalars broadcast)."""
    if type(b) is np.ndarray and b.dtype == np.float64 and b.shape == (3,) \
            and b.flags.c_contiguous:
        return b
    return np.ascontiguousarray(np.broadcast_to(np.asarray(b, dtype=np.float64), (3,)))


def init_nav_state(lat, long, wander_azimuth, z, roll, pitch, yaw_north, v_EB_B) -> NavState:
    """Initial NavState from geodetic position, Euler angles and body velocity.

    Parameters
    ----------
    lat, long : geodetic latitude and longitude [rad].
    wander_azimuth : angle from north to L's x axis, about L's z (down) axis [rad].
    z : depth, positive down [m].
    roll, pitch, yaw_north : Euler angles (zyx) of B relative to north-east-down N [rad].
    v_EB_B : (3,) velocity of B relative to E, decomposed in B [m/s].

    Returns
    -------
    NavState with ``R_EL = xyz2R(long, -lat, wa) = R_EN Rz(wa)`` (reference section 2; at a pole
    the meridian ``long`` defines north), ``R_LB = R_LN R_NB`` with ``R_NL = Rz(wa)``,
    ``R_NB = zyx2R(yaw_north, pitch, roll)``, ``v_EB_L = R_LB v_EB_B`` and zero previous
    increments (no coning/sculling correction on the first sample).
    """
    R_EL = np.ascontiguousarray(xyz2R(float(long), -float(lat), float(wander_azimuth)),
                                dtype=np.float64)
    R_LB = np.ascontiguousarray(rpy_north_and_wa2R_LB(float(roll), float(pitch),
                                                      float(yaw_north), float(wander_azimuth)),
                                dtype=np.float64)
    v_EB_L = R_LB @ np.asarray(v_EB_B, dtype=np.float64).reshape(3)
    return NavState(R_EL, np.array([float(z)]), R_LB, np.ascontiguousarray(v_EB_L),
                    np.zeros(3), np.zeros(3))


def nav_outputs(R_EL, z, R_LB, v_EB_L) -> dict:
    """Display quantities of navigation states, vectorised over epochs.

    Parameters
    ----------
    R_EL : (N, 3, 3) L to E (NavLab E axes).  z : (N,) depth [m].  R_LB : (N, 3, 3) B to L.
    v_EB_L : (N, 3) velocity relative to E in L [m/s].  Single epochs ((3,3), scalar, ...) are
    accepted and give length-1 outputs.

    Returns
    -------
    dict with ``n_E`` (N, 3) n-vector (minus the third column of R_EL), ``lat``, ``long`` [rad]
    (atan2 forms, singular free), ``z`` [m], ``wander_azimuth`` [rad] (-pi, pi],
    ``roll``, ``pitch``, ``yaw`` [rad] (yaw relative north in (-pi, pi]; R_NB = Rz(wa) R_LB),
    ``v_EB_B`` (N, 3) = R_LB^T v_EB_L [m/s] and ``v_EB_L`` (N, 3) [m/s].
    """
    R_EL = np.asarray(R_EL, dtype=np.float64).reshape(-1, 3, 3)
    R_LB = np.asarray(R_LB, dtype=np.float64).reshape(-1, 3, 3)
    v = np.asarray(v_EB_L, dtype=np.float64).reshape(-1, 3)
    z = np.asarray(z, dtype=np.float64).reshape(-1)
    n_E, wa = R_EL2n_E_and_wa(R_EL)
    lat, long = n_E2lat_long(n_E)
    roll, pitch, yaw = R_LB_and_wa2rpy_north(R_LB, wa)
    v_EB_B = np.einsum("nji,nj->ni", R_LB, v)
    return {"n_E": n_E, "lat": lat, "long": long, "z": z, "wander_azimuth": wa,
            "roll": roll, "pitch": pitch, "yaw": yaw, "v_EB_B": v_EB_B, "v_EB_L": v}


# --------------------------------------------------------------------------------------------
# Numba kernels
# --------------------------------------------------------------------------------------------
@_njit
def _rot_coeffs(a2):
    """``c1 = (1 - cos a)/a^2`` and ``c2 = (1 - sin(a)/a)/a^2`` for ``a2 = a^2`` [rad^2].

    c1 and c2 are the coefficients of Savage's exact rotation term, and ``(1 - a2 c2, c1)`` =
    ``(sin a / a, (1 - cos a)/a^2)`` those of Rodrigues' formula.  Taylor series (to a^8, exact to
    round-off) below a = 0.1, so typical IMU increments need no trigonometric calls.
    """
    if a2 < 1e-2:
        c1 = 0.5 - a2 / 24.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0 * (1.0 - a2 / 90.0)))
        c2 = 1.0 / 6.0 - a2 / 120.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0 * (1.0 - a2 / 110.0)))
    else:
        a = math.sqrt(a2)
        sh = math.sin(0.5 * a) / (0.5 * a)
        c1 = 0.5 * sh * sh
        c2 = (1.0 - math.sin(a) / a) / a2
    return c1, c2


@_njit
def _rotate_right(R, phi0, phi1, phi2):
    """``R <- R exp([phi]x)`` in place (Rodrigues, no temporaries); phi [rad]."""
    a2 = phi0 * phi0 + phi1 * phi1 + phi2 * phi2
    B, c2 = _rot_coeffs(a2)
    A = 1.0 - a2 * c2
    for i in range(3):
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        c0 = r1 * phi2 - r2 * phi1          # row r times [phi]x = r x phi
        c1 = r2 * phi0 - r0 * phi2
        c2_ = r0 * phi1 - r1 * phi0
        R[i, 0] = r0 + A * c0 + B * (c1 * phi2 - c2_ * phi1)
        R[i, 1] = r1 + A * c1 + B * (c2_ * phi0 - c0 * phi2)
        R[i, 2] = r2 + A * c2_ + B * (c0 * phi1 - c1 * phi0)


@_njit
def _rotate_left(R, phi0, phi1, phi2):
    """``R <- exp([phi]x) R`` in place (Rodrigues, no temporaries); phi [rad]."""
    a2 = phi0 * phi0 + phi1 * phi1 + phi2 * phi2
    B, c2 = _rot_coeffs(a2)
    A = 1.0 - a2 * c2
    for j in range(3):
        m0, m1, m2 = R[0, j], R[1, j], R[2, j]
        c0 = phi1 * m2 - phi2 * m1          # [phi]x m = phi x m
        c1 = phi2 * m0 - phi0 * m2
        c2_ = phi0 * m1 - phi1 * m0
        R[0, j] = m0 + A * c0 + B * (phi1 * c2_ - phi2 * c1)
        R[1, j] = m1 + A * c1 + B * (phi2 * c0 - phi0 * c2_)
        R[2, j] = m2 + A * c2_ + B * (phi0 * c1 - phi1 * c0)


@_njit
def _coning_sculling(dth, dv, dth_l, dv_l, phi, dv_sf, t1, t2):
    """Savage's two-speed coning/sculling algorithm with one IMU sample per update cycle.

    Inputs (B frame at the start of the interval): ``dth``, ``dv`` this sample's bias-corrected
    gyro [rad] and accelerometer [m/s] increments, ``dth_l``, ``dv_l`` the previous sample's.
    Outputs: ``phi`` rotation vector of B(t_k) relative to B(t_{k-1}) [rad],
    ``phi = dth + dth_l x dth / 12`` (coning); ``dv_sf`` specific-force velocity increment in
    B(t_{k-1}) [m/s], ``dv_sf = dv + rot + scul`` with the exact rotation term
    ``rot = (1-cos a)/a^2 (dth x dv) + (1 - sin a/a)/a^2 dth x (dth x dv)``, ``a = |dth|``, and the
    sculling term ``scul = (dth_l x dv + dv_l x dth)/12`` (reference section 4; Savage, Strapdown
    Analytics ch. 7 / JGCD 21(1) 1998).  ``t1``, ``t2`` are 3-vector scratch arrays.
    """
    cross3(dth_l, dth, t1)
    for i in range(3):
        phi[i] = dth[i] + t1[i] / 12.0
    a2 = dth[0] * dth[0] + dth[1] * dth[1] + dth[2] * dth[2]
    c1, c2 = _rot_coeffs(a2)
    cross3(dth, dv, t1)                 # alpha x nu
    cross3(dth, t1, t2)                 # alpha x (alpha x nu)
    for i in range(3):
        dv_sf[i] = dv[i] + c1 * t1[i] + c2 * t2[i]
    cross3(dth_l, dv, t1)
    cross3(dv_l, dth, t2)
    for i in range(3):
        dv_sf[i] += (t1[i] + t2[i]) / 12.0


@_njit
def _sf_to_frame(R_LB, dv_sf, zeta, u, t1):
    """Specific-force increment in the navigation frame: ``u = (I - [zeta]x / 2) R_LB dv_sf``.

    ``R_LB`` attitude at the start of the interval, ``dv_sf`` [m/s] in B(t_{k-1}), ``zeta`` [rad]
    the rotation of the navigation frame relative to inertial space over the interval (zero for a
    non-rotating frame).  The half-rotation term makes ``u`` the integral of ``R_LB(t) f_IB_B(t)``
    over the interval to first order in zeta (Savage's velocity-update frame correction).
    """
    matvec3(R_LB, dv_sf, t1)
    cross3(zeta, t1, u)
    for i in range(3):
        u[i] = t1[i] - 0.5 * u[i]


@_njit
def _attitude_update(R_LB, phi, zeta):
    """``R_LB <- exp(-[zeta]x) R_LB exp([phi]x)`` in place: ``phi`` the body rotation vector
    (B(t_k) relative to B(t_{k-1})), ``zeta`` the rotation of the navigation frame relative to
    inertial space over the interval, both [rad]."""
    _rotate_right(R_LB, phi[0], phi[1], phi[2])
    _rotate_left(R_LB, -zeta[0], -zeta[1], -zeta[2])


@_njit
def _inertial_kernel(R_IB, v_I, dth_l, dv_l, dtheta, dv):
    """Attitude/velocity increment algorithm alone, in a non-rotating frame without gravity.

    Runs the same building blocks as the full kernel (:func:`_coning_sculling`,
    :func:`_sf_to_frame`, :func:`_attitude_update`) with zeta = 0.  Updates ``R_IB`` (3x3),
    ``v_I`` [m/s], ``dth_l``, ``dv_l`` in place over all samples of ``dtheta``/``dv`` ((N, 3),
    rad and m/s).  Used by the coning and sculling benchmarks.
    """
    phi = np.zeros(3)
    dv_sf = np.zeros(3)
    u = np.zeros(3)
    t1 = np.zeros(3)
    t2 = np.zeros(3)
    zeta = np.zeros(3)
    dth = np.zeros(3)
    dvk = np.zeros(3)
    for k in range(dtheta.shape[0]):
        for i in range(3):
            dth[i] = dtheta[k, i]
            dvk[i] = dv[k, i]
        _coning_sculling(dth, dvk, dth_l, dv_l, phi, dv_sf, t1, t2)
        _sf_to_frame(R_IB, dv_sf, zeta, u, t1)
        for i in range(3):
            v_I[i] += u[i]
        _attitude_update(R_IB, phi, zeta)
        for i in range(3):
            dth_l[i] = dth[i]
            dv_l[i] = dvk[i]
        if (k + 1) % _ORTHO_EVERY == 0:
            orthonormalize_jit(R_IB)


@_njit
def _nav_kernel(nav, imu, k0, k1, t_prev, b_gyro, b_acc, comp, rec, sums):
    """Strapdown navigation equations over IMU samples k0..k1-1, state updated in place.

    State ``nav`` (:class:`NavArrays`): ``R_EL`` (3x3), ``z`` (1,) [m], ``R_LB`` (3x3), ``v_EB_L``
    [m/s], ``dtheta_l`` [rad], ``dv_l`` [m/s].  Data ``imu`` (:class:`ImuArrays`): ``dtheta``/``dv``
    (N, 3) increments in B [rad, m/s], ``tv`` (N,) [s]; sample k covers (t_prev, tv[k]] for k = k0
    and (tv[k-1], tv[k]] after.  ``b_gyro`` [rad/s] and ``b_acc`` [m/s^2] are subtracted (times
    dt) from the increments.  ``comp`` (2, 3, 3) or (0, 3, 3): when given, the bias-corrected
    increments are multiplied by ``comp[0]`` (gyro) and ``comp[1]`` (accelerometer), the inverse
    of the estimated scale-factor and misalignment errors (``R_BS diag(1 + sf)^-1``, the
    inverse of the simulator's ``diag(1 + sf) R_SB``); (0, 3, 3): no such correction.  When ``rec.every > 0`` the state after every ``every``-th sample is
    written into ``rec`` (:class:`NavRecord`).  ``sums`` (N_SUMS,) returns the sums over the block
    of the corrected dtheta (SUM_DTHETA) [rad] and dv (SUM_DV) [m/s] in B, of dt (SUM_DT) [s], of
    the specific-force increments in L, ``u = (I - [zeta]x/2) R_LB dv_sf`` (SUM_U_L) [m/s] (the
    integral of ``R_LB(t) f_IB_B(t)``: the L-frame specific force the error dynamics need,
    docs/estimator.md section 2), and the trapezoid integral of ``R_LB dt`` (SUM_R_LB, row-major)
    [s] (for the bias couplings and the noise of the error dynamics); when ``sums`` has
    :data:`N_SUMS_IMU` entries also the tensors ``SUM_R_W``, ``SUM_R_F`` (for the scale-factor
    and misalignment couplings).

    Per sample (reference sections 3-4):
    1. phi, dv_sf <- coning/sculling (Savage, exact rotation term);
    2. predictor: rates and gravity at the start (first sample of the block; afterwards the
       previous sample's mid-interval values), mid-interval velocity
       ``v_m = v + (R_LB dv_sf + (g - (2 omg_IE + omg_EL) x v) dt)/2``, mid position
       ``R_EL (I + [omg_EL dt/2]x)`` (first order in an angle < 1e-5 rad: the rates need only
       O(dt^2) accuracy at mid-interval), ``z + v_m,z dt/2``;
    3. omg_IE_L, omg_EL_L, gravity at mid-interval; ``zeta = (omg_IE_L + omg_EL_L) dt``;
    4. ``v <- v + (I - [zeta]x/2) R_LB dv_sf + (g_m - (2 omg_IE_m + omg_EL_m) x v_m) dt``;
    5. corrector: ``omg_EL_L`` from the trapezoid velocity (v + v_new)/2 at mid position;
       ``R_EL <- R_EL exp([omg_EL_L dt]x)``, ``z <- z + (v_z + v_new,z)/2 dt``;
    6. ``R_LB <- exp(-[zeta]x) R_LB exp([phi]x)``; periodic re-orthonormalisation.
    """
    R_EL, z, R_LB, v, dth_l, dv_l = nav
    tv, dtheta, dv = imu.tv, imu.dtheta, imu.dv
    every = rec.every
    phi = np.zeros(3)
    dv_sf = np.zeros(3)
    u = np.zeros(3)
    t1 = np.zeros(3)
    t2 = np.zeros(3)
    zeta = np.zeros(3)
    dth = np.zeros(3)
    dvk = np.zeros(3)
    w_IE = np.zeros(3)
    w_EL = np.zeros(3)
    w_cor = np.zeros(3)
    v_m = np.zeros(3)
    R_ELm = np.zeros((3, 3))
    R_LB0 = np.zeros((3, 3))
    use_comp = comp.shape[0] == 2
    tensors = sums.shape[0] >= N_SUMS_IMU
    for i in range(sums.shape[0]):
        sums[i] = 0.0
    t_last = t_prev
    g_m = 0.0
    j = 0
    for k in range(k0, k1):
        dt = tv[k] - t_last
        t_last = tv[k]
        for i in range(3):
            dth[i] = dtheta[k, i] - b_gyro[i] * dt
            dvk[i] = dv[k, i] - b_acc[i] * dt
        if use_comp:
            for i in range(3):
                t1[i] = dth[i]
                t2[i] = dvk[i]
            for i in range(3):
                dth[i] = comp[0, i, 0] * t1[0] + comp[0, i, 1] * t1[1] + comp[0, i, 2] * t1[2]
                dvk[i] = comp[1, i, 0] * t2[0] + comp[1, i, 1] * t2[1] + comp[1, i, 2] * t2[2]
        for i in range(3):
            sums[SUM_DTHETA + i] += dth[i]
            sums[SUM_DV + i] += dvk[i]
        sums[SUM_DT] += dt
        hdt = 0.5 * dt
        for a in range(3):
            for b in range(3):
                sums[SUM_R_LB + 3 * a + b] += hdt * R_LB[a, b]
        # 1. body increments
        _coning_sculling(dth, dvk, dth_l, dv_l, phi, dv_sf, t1, t2)
        # 2. predictor: rates and gravity at the start of the interval (on later samples of
        #    the block those of the previous mid-interval, half a step old: the predictor needs
        #    them to O(dt) only, as they multiply dt/2)
        zk = z[0]
        if k == k0:
            omg_IE_L_jit(R_EL, w_IE)
            omg_EL_L_jit(R_EL, v, zk, w_EL)
            g0 = normal_gravity_jit(R_EL[0, 2] * R_EL[0, 2], zk)
            for i in range(3):
                w_cor[i] = 2.0 * w_IE[i] + w_EL[i]
        else:
            g0 = g_m
        cross3(w_cor, v, t1)
        matvec3(R_LB, dv_sf, t2)
        for i in range(3):
            v_m[i] = v[i] + 0.5 * (t2[i] - t1[i] * dt)
        v_m[2] += 0.5 * g0 * dt
        # mid position to first order in the small angle: R_ELm = R_EL (I + [w_EL dt/2]x)
        hx = 0.5 * dt * w_EL[0]
        hy = 0.5 * dt * w_EL[1]
        hz = 0.5 * dt * w_EL[2]
        for i in range(3):
            r0, r1, r2 = R_EL[i, 0], R_EL[i, 1], R_EL[i, 2]
            R_ELm[i, 0] = r0 + r1 * hz - r2 * hy
            R_ELm[i, 1] = r1 + r2 * hx - r0 * hz
            R_ELm[i, 2] = r2 + r0 * hy - r1 * hx
        z_m = zk + 0.5 * dt * v_m[2]
        # 3. rates and gravity at mid-interval
        omg_IE_L_jit(R_ELm, w_IE)
        omg_EL_L_jit(R_ELm, v_m, z_m, w_EL)
        g_m = normal_gravity_jit(R_ELm[0, 2] * R_ELm[0, 2], z_m)
        for i in range(3):
            zeta[i] = (w_IE[i] + w_EL[i]) * dt
            w_cor[i] = 2.0 * w_IE[i] + w_EL[i]      # also the next sample's predictor rates
        # 4. velocity
        _sf_to_frame(R_LB, dv_sf, zeta, u, t1)
        cross3(w_cor, v_m, t1)
        for i in range(3):
            t2[i] = v[i]                   # v at the start of the interval
            v[i] += u[i] - t1[i] * dt
            sums[SUM_U_L + i] += u[i]
        v[2] += g_m * dt
        # 5. position from the trapezoid velocity
        for i in range(3):
            v_m[i] = 0.5 * (t2[i] + v[i])
        omg_EL_L_jit(R_ELm, v_m, zk + 0.5 * dt * v_m[2], w_EL)   # corrector
        _rotate_right(R_EL, dt * w_EL[0], dt * w_EL[1], dt * w_EL[2])
        z[0] = zk + dt * v_m[2]
        # 6. attitude
        if tensors:
            for a in range(3):
                for b in range(3):
                    R_LB0[a, b] = R_LB[a, b]
        _attitude_update(R_LB, phi, zeta)
        for a in range(3):
            for b in range(3):
                sums[SUM_R_LB + 3 * a + b] += hdt * R_LB[a, b]
        if tensors:
            for a in range(3):
                for b in range(3):
                    r = 0.5 * (R_LB0[a, b] + R_LB[a, b])
                    for c in range(3):
                        sums[SUM_R_W + 9 * a + 3 * b + c] += r * dth[c]
                        sums[SUM_R_F + 9 * a + 3 * b + c] += r * dvk[c]
        for i in range(3):
            dth_l[i] = dth[i]
            dv_l[i] = dvk[i]
        n = k - k0 + 1
        if n % _ORTHO_EVERY == 0:
            orthonormalize_jit(R_EL)
            orthonormalize_jit(R_LB)
        if every > 0 and n % every == 0:
            for a in range(3):
                for b in range(3):
                    rec.R_EL[j, a, b] = R_EL[a, b]
                    rec.R_LB[j, a, b] = R_LB[a, b]
                rec.v_EB_L[j, a] = v[a]
            rec.z[j] = z[0]
            rec.t[j] = tv[k]
            j += 1
    if k1 > k0:
        orthonormalize_jit(R_EL)
        orthonormalize_jit(R_LB)


# --------------------------------------------------------------------------------------------
# Python API
# --------------------------------------------------------------------------------------------
def first_interval_start(tv) -> float:
    """Start of the first IMU sample's interval, ``tv[0] - (tv[1] - tv[0])`` [s].

    The first interval is taken equal to the next one; with simulated data this is exactly
    sim_starttime (where the initial values hold).  A single sample cannot define it.
    """
    tv = np.asarray(tv, dtype=np.float64)
    if tv.size < 2:
        raise NavlabError("at least two IMU samples are needed to define the first interval",
                          key="IMU_tv")
    return float(2.0 * tv[0] - tv[1])


def _rows_f64(a, k0, k1, ncol):
    """Rows k0..k1-1 of ``a`` as a C-contiguous float64 array (a view when possible: only the
    block is ever converted, so memory-mapped or strided inputs cost O(block))."""
    b = a[k0:k1]
    if not (type(b) is np.ndarray and b.dtype == np.float64 and b.flags.c_contiguous):
        b = np.ascontiguousarray(b, dtype=np.float64)
    if b.shape != ((k1 - k0, ncol) if ncol else (k1 - k0,)):
        raise ValueError(f"IMU arrays must be (N, 3) with tv (N,); got rows of shape {b.shape}")
    return b


def _prepare(state, dtheta, dv, tv, k0, k1, b_gyro, b_acc, t_prev):
    """Check the arguments of propagate/propagate_record; returns the block's rows
    (dtheta, dv, tv), its length, t_prev and the biases."""
    normalize_state(state)
    if not isinstance(tv, np.ndarray):
        tv = np.asarray(tv, dtype=np.float64)
    n = tv.shape[0]
    if tv.ndim != 1 or np.shape(dtheta) != (n, 3) or np.shape(dv) != (n, 3):
        raise ValueError(f"dtheta {np.shape(dtheta)} and dv {np.shape(dv)} must be ({n}, 3) "
                         f"like tv {tv.shape}")
    k0, k1 = int(k0), int(k1)
    if not 0 <= k0 <= k1 <= n:
        raise ValueError(f"sample range {k0}..{k1} outside 0..{n}")
    if t_prev is None:
        t_prev = (tv[k0 - 1] if k0 > 0 else first_interval_start(tv)) if k1 > k0 else 0.0
    return (_rows_f64(dtheta, k0, k1, 3), _rows_f64(dv, k0, k1, 3), _rows_f64(tv, k0, k1, 0),
            k1 - k0, float(t_prev), _vec3(b_gyro), _vec3(b_acc))


def _averages(sums):
    dt = sums[SUM_DT]
    if dt <= 0.0:
        return np.zeros(3), np.zeros(3)
    return sums[SUM_DV:SUM_DV + 3] / dt, sums[SUM_DTHETA:SUM_DTHETA + 3] / dt


def propagate(state: NavState, dtheta, dv, tv, k0, k1, b_gyro, b_acc, t_prev=None):
    """Integrate IMU samples k0..k1-1 into ``state`` in place (one numba kernel).

    Parameters
    ----------
    state : NavState valid at the start of sample k0's interval.
    dtheta : (N, 3) gyro increments, integral of omg_IB_B over each interval, in B(t) [rad].
    dv : (N, 3) accelerometer increments, integral of f_IB_B over each interval, in B(t) [m/s].
    tv : (N,) IMU time vector [s]; sample k covers (tv[k-1], tv[k]].
    k0, k1 : sample range (k1 exclusive).
    b_gyro : (3,) gyro bias estimate in B [rad/s]; b_acc : (3,) accelerometer bias in B [m/s^2];
        the increments are corrected as ``dtheta - b_gyro dt``, ``dv - b_acc dt``.
    t_prev : start of sample k0's interval [s]; default ``tv[k0-1]``, or
        :func:`first_interval_start` for k0 = 0.

    Returns
    -------
    (f_IB_B_a, omg_IB_B_a) : average bias-corrected specific force [m/s^2] and angular rate
    [rad/s], in B, over the block (zeros for an empty block).
    """
    dtheta, dv, tv, n, t_prev, b_gyro, b_acc = _prepare(state, dtheta, dv, tv, k0, k1,
                                                        b_gyro, b_acc, t_prev)
    sums = np.empty(N_SUMS)
    _nav_kernel(state.arrays(), ImuArrays(tv, dtheta, dv), 0, n, t_prev, b_gyro, b_acc,
                no_compensation(), no_record(), sums)
    return _averages(sums)


def propagate_record(state: NavState, dtheta, dv, tv, k0, k1, b_gyro, b_acc, every=1,
                     t_prev=None) -> dict:
    """As :func:`propagate`, and also record the state after every ``every``-th sample.

    The records are taken after samples ``k0 + every - 1, k0 + 2 every - 1, ...`` (< k1), at the
    times ``tv[k]``.

    Returns
    -------
    dict with ``R_EL`` (M, 3, 3), ``z`` (M,) [m], ``R_LB`` (M, 3, 3), ``v_EB_L`` (M, 3) [m/s],
    ``t`` (M,) [s], ``M = (k1 - k0) // every``, and the block averages ``f_IB_B_a`` [m/s^2] and
    ``omg_IB_B_a`` [rad/s] as returned by :func:`propagate`.
    """
    every = int(every)
    if every < 1:
        raise ValueError("every must be >= 1")
    dtheta, dv, tv, n, t_prev, b_gyro, b_acc = _prepare(state, dtheta, dv, tv, k0, k1,
                                                        b_gyro, b_acc, t_prev)
    m = n // every
    r = NavRecord(every, np.empty((m, 3, 3)), np.empty(m), np.empty((m, 3, 3)), np.empty((m, 3)),
                  np.empty(m))
    sums = np.zeros(N_SUMS)
    _nav_kernel(state.arrays(), ImuArrays(tv, dtheta, dv), 0, n, t_prev, b_gyro, b_acc,
                no_compensation(), r, sums)
    rec = {"R_EL": r.R_EL, "z": r.z, "R_LB": r.R_LB, "v_EB_L": r.v_EB_L, "t": r.t}
    rec["f_IB_B_a"], rec["omg_IB_B_a"] = _averages(sums)
    return rec


def strapdown_inertial(R_IB, v_I, dtheta, dv, dtheta_l=None, dv_l=None):
    """Run only the attitude/velocity increment algorithm in a non-rotating frame, no gravity.

    The same coning/sculling/rotation code as :func:`propagate` (with zero frame rotation); used
    for the coning and sculling benchmarks (reference section 4).

    Parameters
    ----------
    R_IB : (3, 3) initial attitude of B relative to the inertial frame I.
    v_I : (3,) initial velocity in I [m/s].
    dtheta, dv : (N, 3) increments in B(t) [rad, m/s].
    dtheta_l, dv_l : (3,) increments preceding the first sample (default zero).

    Returns
    -------
    (R_IB, v_I) after the N samples (new arrays).
    """
    R = np.array(R_IB, dtype=np.float64).reshape(3, 3)
    v = np.array(v_I, dtype=np.float64).reshape(3)
    dth_l = np.zeros(3) if dtheta_l is None else np.array(dtheta_l, dtype=np.float64).reshape(3)
    dv_l_ = np.zeros(3) if dv_l is None else np.array(dv_l, dtype=np.float64).reshape(3)
    _inertial_kernel(R, v, dth_l, dv_l_, np.ascontiguousarray(dtheta, dtype=np.float64),
                     np.ascontiguousarray(dv, dtype=np.float64))
    return R, v
