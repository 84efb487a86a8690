"""Numba scalar / 3-vector kernels shared by the simulator and the estimator loops.

All kernels are ``@numba.njit(cache=True)`` and work on contiguous float64 arrays.  Most write
into an ``out`` argument (allocation free); ``out`` must not alias an input unless stated.
Frames follow the guide (Appendix A); E axes are NavLab's (x to the North Pole).  Units: radians,
metres, seconds.  The vectorised numpy counterparts are in :mod:`navlab.core.rotation` and
:mod:`navlab.core.earth`; the tests check that both agree to 1e-15.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab.core.earth import (GAMMA_E, OMEGA_IE, SOMIGLIANA_K, WGS84_A, WGS84_E2, WGS84_F,
                          WGS84_M)

_A = WGS84_A
_E2 = WGS84_E2
_F = WGS84_F
_M = WGS84_M
_GE = GAMMA_E
_K = SOMIGLIANA_K
_OMEGA = OMEGA_IE

jit = numba.njit(cache=True)


# --- 3-vectors --------------------------------------------------------------------------------
@jit
def cross3(a, b, out):
    """out = a x b (3-vectors, any unit).

    Parameters
    ----------
    a, b : (3,) ndarray
        The factors, any units.
    out : (3,) ndarray
        Output; may alias ``a`` or ``b`` (all components are computed before writing).

    Returns
    -------
    out : (3,) ndarray
        The same array, ``a x b`` (unit of a times unit of b).
    """
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0] = x
    out[1] = y
    out[2] = z
    return out


@jit
def dot3(a, b):
    """Scalar product a . b of two 3-vectors.

    Parameters
    ----------
    a, b : (3,) ndarray
        The factors, any units.

    Returns
    -------
    float
        ``a . b`` (unit of a times unit of b).
    """
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def norm3(a):
    """Euclidean norm |a| of a 3-vector.

    Parameters
    ----------
    a : (3,) ndarray
        Any unit.

    Returns
    -------
    float
        ``|a|``, unit of ``a``.
    """
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@jit
def add3(a, b, out):
    """out = a + b (3-vectors; out may alias a or b).

    Parameters
    ----------
    a, b : (3,) ndarray
        The terms, one unit.
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, ``a + b``.
    """
    out[0] = a[0] + b[0]
    out[1] = a[1] + b[1]
    out[2] = a[2] + b[2]
    return out


@jit
def sub3(a, b, out):
    """out = a - b (3-vectors; out may alias a or b).

    Parameters
    ----------
    a, b : (3,) ndarray
        The terms, one unit.
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, ``a - b``.
    """
    out[0] = a[0] - b[0]
    out[1] = a[1] - b[1]
    out[2] = a[2] - b[2]
    return out


@jit
def axpy3(alpha, x, y, out):
    """out = alpha * x + y (3-vectors, scalar alpha; out may alias x or y).

    Parameters
    ----------
    alpha : float
        Scale factor (e.g. a time step [s]).
    x, y : (3,) ndarray
        Vectors; ``alpha x`` and ``y`` share a unit.
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, ``alpha x + y``.
    """
    out[0] = alpha * x[0] + y[0]
    out[1] = alpha * x[1] + y[1]
    out[2] = alpha * x[2] + y[2]
    return out


# --- 3x3 matrices -----------------------------------------------------------------------------
@jit
def matvec3(R, v, out):
    """out = R v (3x3 matrix times 3-vector, e.g. v_E = R_EL v_L).

    Parameters
    ----------
    R : (3, 3) ndarray
        Matrix (e.g. a rotation matrix R_AB [-]).
    v : (3,) ndarray
        Vector (e.g. decomposed in B), any unit.
    out : (3,) ndarray
        Output; may alias ``v``.

    Returns
    -------
    out : (3,) ndarray
        The same array, ``R v``.
    """
    x = R[0, 0] * v[0] + R[0, 1] * v[1] + R[0, 2] * v[2]
    y = R[1, 0] * v[0] + R[1, 1] * v[1] + R[1, 2] * v[2]
    z = R[2, 0] * v[0] + R[2, 1] * v[1] + R[2, 2] * v[2]
    out[0] = x
    out[1] = y
    out[2] = z
    return out


@jit
def mattvec3(R, v, out):
    """out = R^T v (transpose of a 3x3 matrix times 3-vector, e.g. v_L = R_EL^T v_E).

    Parameters
    ----------
    R, v, out
        As for :func:`matvec3` (``v`` decomposed in A for a rotation matrix R_AB).

    Returns
    -------
    out : (3,) ndarray
        The same array, ``R^T v``.
    """
    x = R[0, 0] * v[0] + R[1, 0] * v[1] + R[2, 0] * v[2]
    y = R[0, 1] * v[0] + R[1, 1] * v[1] + R[2, 1] * v[2]
    z = R[0, 2] * v[0] + R[1, 2] * v[1] + R[2, 2] * v[2]
    out[0] = x
    out[1] = y
    out[2] = z
    return out


@jit
def mat3mul(A, B, out):
    """out = A B (3x3 matrices; out must not alias A or B).

    Parameters
    ----------
    A, B : (3, 3) ndarray
        The factors (e.g. R_EL and R_LB [-]).
    out : (3, 3) ndarray
        Output, distinct from ``A`` and ``B``.

    Returns
    -------
    out : (3, 3) ndarray
        The same array, ``A B``.
    """
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return out


@jit
def mat3copy(src, out):
    """out = src for 3x3 matrices, entry by entry (no array assignment compiled).

    Parameters
    ----------
    src : (3, 3) ndarray
        The matrix to copy, e.g. R_EL [-].
    out : (3, 3) ndarray
        Output, overwritten.

    Returns
    -------
    out : (3, 3) ndarray
        The same array, equal to ``src``.
    """
    for i in range(3):
        for j in range(3):
            out[i, j] = src[i, j]
    return out


@jit
def mat3tmul(A, B, out):
    """out = A^T B (3x3 matrices; out must not alias A or B).

    Parameters
    ----------
    A, B : (3, 3) ndarray
        The factors.
    out : (3, 3) ndarray
        Output, distinct from ``A`` and ``B``.

    Returns
    -------
    out : (3, 3) ndarray
        The same array, ``A^T B``.
    """
    for i in range(3):
        for j in range(3):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]
    return out


@jit
def skew_jit(a, out):
    """out = [a]x, the 3x3 skew-symmetric matrix with [a]x b = a x b.

    Parameters
    ----------
    a : (3,) ndarray
        Vector, any unit (e.g. ``omg_IB_B`` [rad/s]).
    out : (3, 3) ndarray
        Output, overwritten (all nine entries).

    Returns
    -------
    out : (3, 3) ndarray
        The same array, unit of ``a``.
    """
    out[0, 0] = 0.0
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 1] = 0.0
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    out[2, 2] = 0.0
    return out


# --- rotations --------------------------------------------------------------------------------
@jit
def expm_skew_jit(phi, out):
    """out = exp([phi]x), the rotation matrix of rotation vector phi [rad] (Rodrigues' formula).

    ``R = I + sin(t)/t [phi]x + (1-cos t)/t^2 [phi]x^2`` with ``t = |phi|``; the second coefficient
    is computed as ``0.5 (sin(t/2)/(t/2))^2`` (no cancellation) and both use Taylor series below
    t = 1e-4, so the result is accurate to round-off for any angle, including 0.

    Parameters
    ----------
    phi : (3,) ndarray
        Rotation vector [rad].
    out : (3, 3) ndarray
        Output, overwritten (all nine entries).

    Returns
    -------
    out : (3, 3) ndarray
        The same array, the rotation matrix [-].
    """
    x, y, z = phi[0], phi[1], phi[2]
    t2 = x * x + y * y + z * z
    if t2 < 1e-8:
        A = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0)
        B = 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0)
    else:
        t = math.sqrt(t2)
        A = math.sin(t) / t
        sh = math.sin(0.5 * t) / (0.5 * t)
        B = 0.5 * sh * sh
    out[0, 0] = 1.0 - B * (y * y + z * z)
    out[1, 1] = 1.0 - B * (x * x + z * z)
    out[2, 2] = 1.0 - B * (x * x + y * y)
    bxy = B * x * y
    bxz = B * x * z
    byz = B * y * z
    out[0, 1] = bxy - A * z
    out[1, 0] = bxy + A * z
    out[0, 2] = bxz + A * y
    out[2, 0] = bxz - A * y
    out[1, 2] = byz - A * x
    out[2, 1] = byz + A * x
    return out


@jit
def rotvec2R_jit(phi, out):
    """out = R(phi) = exp([phi]x): rotation vector to rotation matrix (same as expm_skew_jit).

    Parameters
    ----------
    phi : (3,) ndarray
        Rotation vector [rad].
    out : (3, 3) ndarray
        Output, overwritten.

    Returns
    -------
    out : (3, 3) ndarray
        The same array, the rotation matrix [-].
    """
    return expm_skew_jit(phi, out)


@jit
def R2rotvec_jit(R, out):
    """out = rotation vector phi [rad] of rotation matrix R (inverse of rotvec2R_jit), |phi| <= pi.

    Uses the skew part ``v = vee(R - R^T)/2 = sin(t) u`` and ``t = atan2(|v|, (tr R - 1)/2)``
    (well conditioned for small angles); for t > 2 pi/3 the axis comes from the symmetric part
    ``(R + R^T)/2 - cos(t) I = (1 - cos t) u u^T`` (well conditioned near pi), with the sign of
    ``u`` taken from ``v``.  At exactly t = pi the sign is arbitrary (both are valid).

    Parameters
    ----------
    R : (3, 3) ndarray
        Rotation matrix [-].
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, the rotation vector phi [rad].
    """
    vx = 0.5 * (R[2, 1] - R[1, 2])
    vy = 0.5 * (R[0, 2] - R[2, 0])
    vz = 0.5 * (R[1, 0] - R[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    t = math.atan2(s, c)
    if c > -0.5:
        if s < 1e-4:
            f = 1.0 + s * s / 6.0 * (1.0 + 0.45 * s * s)  # t/sin(t) for small t
        else:
            f = t / s
        out[0] = f * vx
        out[1] = f * vy
        out[2] = f * vz
        return out
    # large angle: axis from the symmetric part
    b00 = R[0, 0] - c
    b11 = R[1, 1] - c
    b22 = R[2, 2] - c
    if b00 >= b11 and b00 >= b22:
        ux, uy, uz = b00, 0.5 * (R[0, 1] + R[1, 0]), 0.5 * (R[0, 2] + R[2, 0])
    elif b11 >= b22:
        ux, uy, uz = 0.5 * (R[0, 1] + R[1, 0]), b11, 0.5 * (R[1, 2] + R[2, 1])
    else:
        ux, uy, uz = 0.5 * (R[0, 2] + R[2, 0]), 0.5 * (R[1, 2] + R[2, 1]), b22
    n = math.sqrt(ux * ux + uy * uy + uz * uz)
    if ux * vx + uy * vy + uz * vz < 0.0:
        n = -n
    f = t / n
    out[0] = f * ux
    out[1] = f * uy
    out[2] = f * uz
    return out


@jit
def orthonormalize_jit(R):
    """Re-orthonormalise a nearly orthonormal 3x3 matrix in place; returns R.

    Two steps of ``R <- R (1.5 I - 0.5 R^T R)``, the Newton-Schulz iteration for the polar factor
    ``R (R^T R)^(-1/2)`` (the nearest rotation matrix).  The error ``e = |R^T R - I|`` falls as
    ``~0.75 e^2`` per step, so for the round-off drift of a strapdown loop (e < 1e-6) the result is
    orthonormal to round-off.  Cost about 60 flops.

    Parameters
    ----------
    R : (3, 3) ndarray
        Nearly orthonormal matrix [-], overwritten.

    Returns
    -------
    R : (3, 3) ndarray
        The same array, re-orthonormalised.
    """
    for _ in range(2):
        s00 = R[0, 0] * R[0, 0] + R[1, 0] * R[1, 0] + R[2, 0] * R[2, 0]
        s11 = R[0, 1] * R[0, 1] + R[1, 1] * R[1, 1] + R[2, 1] * R[2, 1]
        s22 = R[0, 2] * R[0, 2] + R[1, 2] * R[1, 2] + R[2, 2] * R[2, 2]
        s01 = R[0, 0] * R[0, 1] + R[1, 0] * R[1, 1] + R[2, 0] * R[2, 1]
        s02 = R[0, 0] * R[0, 2] + R[1, 0] * R[1, 2] + R[2, 0] * R[2, 2]
        s12 = R[0, 1] * R[0, 2] + R[1, 1] * R[1, 2] + R[2, 1] * R[2, 2]
        m00 = 1.5 - 0.5 * s00
        m11 = 1.5 - 0.5 * s11
        m22 = 1.5 - 0.5 * s22
        m01 = -0.5 * s01
        m02 = -0.5 * s02
        m12 = -0.5 * s12
        for i in range(3):
            r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
            R[i, 0] = r0 * m00 + r1 * m01 + r2 * m02
            R[i, 1] = r0 * m01 + r1 * m11 + r2 * m12
            R[i, 2] = r0 * m02 + r1 * m12 + r2 * m22
    return R


@jit
def zyx2R_jit(z, y, x, out):
    """out = Rz(z) Ry(y) Rx(x): Euler angles yaw z, pitch y, roll x to R_NB (guide zyx2R).

    Parameters
    ----------
    z, y, x : float
        Yaw, pitch and roll [rad] (zyx order, as :func:`navlab.core.rotation.zyx2R`).
    out : (3, 3) ndarray
        Output, overwritten.

    Returns
    -------
    out : (3, 3) ndarray
        The same array, the rotation matrix R_AB (R_NB for yaw relative north) [-].
    """
    cz, sz = math.cos(z), math.sin(z)
    cy, sy = math.cos(y), math.sin(y)
    cx, sx = math.cos(x), math.sin(x)
    out[0, 0] = cz * cy
    out[0, 1] = -sz * cx + cz * sy * sx
    out[0, 2] = sz * sx + cz * sy * cx
    out[1, 0] = sz * cy
    out[1, 1] = cz * cx + sz * sy * sx
    out[1, 2] = -cz * sx + sz * sy * cx
    out[2, 0] = -sy
    out[2, 1] = cy * sx
    out[2, 2] = cy * cx
    return out


# --- Earth model ------------------------------------------------------------------------------
@jit
def radii_jit(sin2_lat):
    """(R_M, R_N) [m]: meridian (north) and prime-vertical (east) radii of curvature, WGS-84.

    Same as :func:`navlab.core.earth.radii_of_curvature`; ``sin2_lat = n_E[0]**2`` in NavLab E axes.

    Parameters
    ----------
    sin2_lat : float
        sin^2 of the geodetic latitude [-].

    Returns
    -------
    R_M : float
        Meridian radius of curvature [m].
    R_N : float
        Prime-vertical radius of curvature [m].
    """
    W2 = 1.0 - _E2 * sin2_lat
    R_N = _A / math.sqrt(W2)
    return R_N * (1.0 - _E2) / W2, R_N


@jit
def normal_gravity_jit(sin2_lat, z):
    """WGS-84 normal gravity magnitude [m/s^2] at sin^2(lat) and depth z [m] (positive down).

    Somigliana + TR8350.2 height series with h = -z (reference section 3); below the surface the
    series extrapolates the free-air gradient.  Same as :func:`navlab.core.earth.normal_gravity`.

    Parameters
    ----------
    sin2_lat : float
        sin^2 of the geodetic latitude [-].
    z : float
        Depth below the ellipsoid [m] (positive down).

    Returns
    -------
    float
        Normal gravity magnitude [m/s^2] (along the ellipsoid normal, down).
    """
    h = -z
    gamma0 = _GE * (1.0 + _K * sin2_lat) / math.sqrt(1.0 - _E2 * sin2_lat)
    return gamma0 * (1.0 - (2.0 / _A) * (1.0 + _F + _M - 2.0 * _F * sin2_lat) * h
                     + 3.0 * h * h / (_A * _A))


@jit
def omg_EL_L_jit(R_EL, v_EB_L, z, out):
    """out = omg_EL_L [rad/s], the wander-azimuth transport rate (z component 0), singular free.

    Formula in :func:`navlab.core.earth.omg_EL_L` (no latitude / wander angle extraction; exact at the
    poles).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E (NavLab E axes) [-].
    v_EB_L : (3,) ndarray
        Velocity of B relative to E, decomposed in L [m/s].
    z : float
        Depth [m] (positive down).
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, omg_EL_L [rad/s] (z component 0).
    """
    px = R_EL[0, 0]
    py = R_EL[0, 1]
    nx = R_EL[0, 2]
    W2 = 1.0 - _E2 * nx * nx
    W = math.sqrt(W2)
    R_N = _A / W
    R_M = R_N * (1.0 - _E2) / W2
    h = -z
    rho_N = 1.0 / (R_N + h)
    c = -_A * _E2 / (W2 * W * (R_N + h) * (R_M + h))
    vx = v_EB_L[0]
    vy = v_EB_L[1]
    vn = c * (px * vx + py * vy)
    out[0] = rho_N * vy - py * vn
    out[1] = -rho_N * vx + px * vn
    out[2] = 0.0
    return out


@jit
def omg_IE_L_jit(R_EL, out):
    """out = omg_IE_L = R_EL^T [omega_ie, 0, 0]: Earth rate in L (NavLab E axes).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-].
    out : (3,) ndarray
        Output.

    Returns
    -------
    out : (3,) ndarray
        The same array, angular velocity of E relative to inertial space, decomposed in L [rad/s].
    """
    out[0] = _OMEGA * R_EL[0, 0]
    out[1] = _OMEGA * R_EL[0, 1]
    out[2] = _OMEGA * R_EL[0, 2]
    return out
