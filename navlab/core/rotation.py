"""Rotation matrices, Euler angles, rotation vectors and angle wrapping (vectorised numpy).

Conventions (guide Appendix A, reference section 2): ``R_AB`` rotates B-coordinates into
A-coordinates, ``v_A = R_AB v_B``.  Angles in radians.  Stacks of matrices are ``(..., 3, 3)``
(time along axis 0: ``(N, 3, 3)``), stacks of vectors ``(..., 3)``; a single ``(3, 3)`` / ``(3,)``
input works too.  The per-sample numba versions are in :mod:`navlab.core.kernels`.
"""

from __future__ import annotations

import numpy as np

_EPS = np.finfo(float).eps
_TWO_PI = 2.0 * np.pi


def skew(a):
    """Skew-symmetric matrix ``[a]x`` with ``[a]x b = a x b``.

    a : (..., 3) vector(s), any unit.  Returns (..., 3, 3).
    """
    a = np.asarray(a, dtype=float)
    S = np.zeros(a.shape + (3,))
    S[..., 0, 1] = -a[..., 2]
    S[..., 0, 2] = a[..., 1]
    S[..., 1, 0] = a[..., 2]
    S[..., 1, 2] = -a[..., 0]
    S[..., 2, 0] = -a[..., 1]
    S[..., 2, 1] = a[..., 0]
    return S


def _stack(rows, shape):
    """Assemble a (..., 3, 3) array from 9 broadcastable element arrays in row-major order."""
    R = np.empty(shape + (3, 3))
    for k, r in enumerate(rows):
        R[..., k // 3, k % 3] = r
    return R


def zyx2R(z, y, x):
    """Rotation matrix from zyx Euler angles: ``R_AB = Rz(z) Ry(y) Rx(x)`` (reference section 2).

    Rotate about z, then the new y, then the newest x.  For ``R_NB``: z = yaw, y = pitch,
    x = roll [rad].  Inputs broadcast; returns (..., 3, 3).
    """
    z, y, x = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (z, y, x)))
    cz, sz, cy, sy, cx, sx = np.cos(z), np.sin(z), np.cos(y), np.sin(y), np.cos(x), np.sin(x)
    return _stack((cz * cy, -sz * cx + cz * sy * sx, sz * sx + cz * sy * cx,
                   sz * cy, cz * cx + sz * sy * sx, -cz * sx + sz * sy * cx,
                   -sy, cy * sx, cy * cx), z.shape)


def xyz2R(x, y, z):
    """Rotation matrix from xyz Euler angles: ``R_AB = Rx(x) Ry(y) Rz(z)`` (reference section 2).

    Rotate about x, then the new y, then the newest z [rad].  ``R_EL = xyz2R(long, -lat, wa)``.
    Inputs broadcast; returns (..., 3, 3).
    """
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    cz, sz, cy, sy, cx, sx = np.cos(z), np.sin(z), np.cos(y), np.sin(y), np.cos(x), np.sin(x)
    return _stack((cy * cz, -cy * sz, sy,
                   sy * sx * cz + cx * sz, -sy * sx * sz + cx * cz, -cy * sx,
                   -sy * cx * cz + sx * sz, sy * cx * sz + sx * cz, cy * cx), x.shape)


def R2xyz(R_AB):
    """xyz Euler angles ``(x, y, z)`` [rad] of ``R_AB`` (inverse of :func:`xyz2R`).

    y in [-pi/2, pi/2], x and z in (-pi, pi].  At gimbal lock (cos y < 10 eps) only x + z (or x - z)
    is defined: x = 0 is chosen (as FFI's n-vector library).  R_AB : (..., 3, 3).
    """
    R = np.asarray(R_AB, dtype=float)
    cos_y = np.sqrt((R[..., 0, 0] ** 2 + R[..., 0, 1] ** 2 + R[..., 1, 2] ** 2
                     + R[..., 2, 2] ** 2) / 2.0)
    sin_y = R[..., 0, 2]
    ok = cos_y > 10 * _EPS
    x = np.where(ok, np.arctan2(-R[..., 1, 2], R[..., 2, 2]), 0.0)
    y = np.where(ok, np.arctan2(sin_y, cos_y), np.sign(sin_y) * np.pi / 2)
    z = np.where(ok, np.arctan2(-R[..., 0, 1], R[..., 0, 0]),
                 np.arctan2(R[..., 1, 0], R[..., 1, 1]))
    return x, y, z


def R2zyx(R_AB):
    """zyx Euler angles ``(z, y, x)`` [rad] of ``R_AB`` (inverse of :func:`zyx2R`).

    For ``R_NB``: yaw, pitch, roll.  y in [-pi/2, pi/2], z and x in [-pi, pi]; at gimbal lock
    x = 0 is chosen.  R_AB : (..., 3, 3).
    """
    x, y, z = R2xyz(np.swapaxes(np.asarray(R_AB, dtype=float), -1, -2))
    return -z, -y, -x


def rotvec2R(phi):
    """Rotation matrix ``exp([phi]x)`` of rotation vector(s) phi [rad] (Rodrigues' formula).

    ``R = I + sin(t)/t [phi]x + (1-cos t)/t^2 [phi]x^2``, ``t = |phi|``, with the second
    coefficient as ``0.5 (sin(t/2)/(t/2))^2`` and Taylor series below t = 1e-4: accurate to
    round-off for every angle, including 0.  phi : (..., 3); returns (..., 3, 3).
    """
    phi = np.asarray(phi, dtype=float)
    t2 = np.sum(phi * phi, axis=-1)
    small = t2 < 1e-8
    t = np.sqrt(np.where(small, 1.0, t2))
    A = np.where(small, 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0), np.sin(t) / t)
    sh = np.sin(0.5 * t) / (0.5 * t)
    B = np.where(small, 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0), 0.5 * sh * sh)
    K = skew(phi)
    R = A[..., None, None] * K + B[..., None, None] * (K @ K)
    R[..., [0, 1, 2], [0, 1, 2]] += 1.0
    return R


def R2rotvec(R):
    """Rotation vector phi [rad], ``|phi| <= pi``, of rotation matrix R (inverse of rotvec2R).

    Small and moderate angles from the skew part ``vee(R - R^T)/2 = sin(t) u`` with
    ``t = atan2(|v|, (tr R - 1)/2)``; above 2 pi/3 the axis comes from the symmetric part
    ``(R + R^T)/2 - cos(t) I = (1 - cos t) u u^T`` (well conditioned near pi), sign from the skew
    part.  At exactly pi the sign is arbitrary.  R : (..., 3, 3); returns (..., 3).
    """
    R = np.asarray(R, dtype=float)
    v = 0.5 * np.stack((R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                        R[..., 1, 0] - R[..., 0, 1]), axis=-1)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    t = np.arctan2(s, c)
    small = s < 1e-4
    f = np.where(small, 1.0 + s * s / 6.0 * (1.0 + 0.45 * s * s), t / np.where(small, 1.0, s))
    phi = f[..., None] * v
    large = c <= -0.5
    if np.any(large):
        Rl, cl, vl, tl = R[large], c[large], v[large], t[large]
        Bm = 0.5 * (Rl + np.swapaxes(Rl, -1, -2))
        Bm[:, [0, 1, 2], [0, 1, 2]] -= cl[:, None]
        i = np.argmax(np.diagonal(Bm, axis1=-2, axis2=-1), axis=-1)
        u = Bm[np.arange(len(i)), :, i]
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        u *= np.where(np.sum(u * vl, axis=-1) < 0.0, -1.0, 1.0)[:, None]
        phi[large] = tl[:, None] * u
    return phi


def orthonormalize(R):
    """Nearest rotation matrix (polar factor ``R (R^T R)^(-1/2)``, via SVD: ``U V^T``).

    R : (..., 3, 3) nearly orthonormal matrices with positive determinant.  Returns (..., 3, 3).
    """
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    return U @ Vt


def wrap_pi(a):
    """Wrap angle(s) [rad] to (-pi, pi]; values already in range are returned unchanged."""
    a = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - a, _TWO_PI)
    w = np.where(w <= -np.pi, w + _TWO_PI, w)
    return np.where((a > -np.pi) & (a <= np.pi), a, w)


def wrap_2pi(a):
    """Wrap angle(s) [rad] to [0, 2 pi); values already in range are returned unchanged."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a, _TWO_PI)
    w = np.where(w >= _TWO_PI, 0.0, w)
    return np.where((a >= 0.0) & (a < _TWO_PI), a, w)


def _Rz(angle):
    """Rotation about z by angle [rad]: (..., 3, 3)."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    o, l = np.zeros_like(c), np.ones_like(c)
    return _stack((c, -s, o, s, c, o, o, o, l), c.shape)


def R_LB_and_wa2rpy_north(R_LB, wa):
    """Roll, pitch and yaw relative to north from R_LB and the wander azimuth angle.

    ``R_NB = Rz(wa) R_LB`` (L is N rotated by wa about down), then ``(yaw, pitch, roll) =
    R2zyx(R_NB)``.  Yaw relative north is returned in (-pi, pi] (use :func:`wrap_2pi` for a
    compass-style [0, 2 pi) display).

    Parameters
    ----------
    R_LB : (N, 3, 3) or (3, 3) body-to-L rotation.  wa : (N,) or scalar wander azimuth [rad].

    Returns
    -------
    (roll, pitch, yaw_north) [rad], each (N,) or scalar.
    """
    R_NB = _Rz(wa) @ np.asarray(R_LB, dtype=float)
    yaw, pitch, roll = R2zyx(R_NB)
    return roll, pitch, wrap_pi(yaw)


def rpy_north_and_wa2R_LB(roll, pitch, yaw_north, wa):
    """R_LB from roll, pitch, yaw relative north and wander azimuth [rad] (inverse of the above).

    ``R_LB = Rz(-wa) zyx2R(yaw_north, pitch, roll) = zyx2R(yaw_north - wa, pitch, roll)``.
    Inputs broadcast; returns (..., 3, 3).
    """
    return zyx2R(np.asarray(yaw_north, dtype=float) - np.asarray(wa, dtype=float), pitch, roll)
