"""Rotation matrices, Euler angles, rotation vectors and angle wrapping (vectorised numpy).

Conventions (guide Appendix A, reference section 2): ``R_AB`` rotates B-coordinates into
A-coordinates, ``v_A = R_AB v_B``.  Angles in radians.  Stacks of matrices are ``(..., 3, 3)``
(time along axis 0: ``(N, 3, 3)``), stacks of vectors ``(..., 3)``; a single ``(3, 3)`` / ``(3,)``
input works too.  The per-sample numba versions are in :mod:`navlab.core.kernels`.

The examples' values agree with FFI's ``nvector`` package (1.2.0: ``zyx2R``, ``xyz2R``,
``R2zyx``, ``R2xyz``) or are exact (quarter turns, wrapping).
"""

from __future__ import annotations

import numpy as np

_EPS = np.finfo(float).eps
_TWO_PI = 2.0 * np.pi


def skew(a):
    """Skew-symmetric matrix ``[a]x`` with ``[a]x b = a x b``.

    Parameters
    ----------
    a : (..., 3) array_like
        Vector(s), any unit (e.g. ``omg_IB_B`` [rad/s]).

    Returns
    -------
    (..., 3, 3) ndarray
        ``[[0, -a_z, a_y], [a_z, 0, -a_x], [-a_y, a_x, 0]]``, unit of ``a``.

    Examples
    --------
    >>> skew([1.0, 2.0, 3.0])
    array([[ 0., -3.,  2.],
           [ 3.,  0., -1.],
           [-2.,  1.,  0.]])
    >>> skew([1.0, 2.0, 3.0]) @ [4.0, 5.0, 6.0]
    array([-3.,  6., -3.])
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
    x = roll.

    Parameters
    ----------
    z : float or array_like
        First angle, about z (yaw) [rad].
    y : float or array_like
        Second angle, about the new y (pitch) [rad].
    x : float or array_like
        Third angle, about the newest x (roll) [rad].  The three broadcast.

    Returns
    -------
    R_AB : (..., 3, 3) ndarray
        Rotation matrix (matrices) from B to A [-], ``...`` the broadcast shape.

    Examples
    --------
    >>> zyx2R(np.deg2rad(10.0), np.deg2rad(20.0), np.deg2rad(30.0))
    array([[ 0.92541658,  0.01802831,  0.37852231],
           [ 0.16317591,  0.88256412, -0.44096961],
           [-0.34202014,  0.46984631,  0.81379768]])
    """
    z, y, x = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (z, y, x)))
    cz, sz, cy, sy, cx, sx = np.cos(z), np.sin(z), np.cos(y), np.sin(y), np.cos(x), np.sin(x)
    return _stack((cz * cy, -sz * cx + cz * sy * sx, sz * sx + cz * sy * cx,
                   sz * cy, cz * cx + sz * sy * sx, -cz * sx + sz * sy * cx,
                   -sy, cy * sx, cy * cx), z.shape)


def xyz2R(x, y, z):
    """Rotation matrix from xyz Euler angles: ``R_AB = Rx(x) Ry(y) Rz(z)`` (reference section 2).

    Rotate about x, then the new y, then the newest z.  ``R_EL = xyz2R(long, -lat, wa)``.

    Parameters
    ----------
    x : float or array_like
        First angle, about x [rad].
    y : float or array_like
        Second angle, about the new y [rad].
    z : float or array_like
        Third angle, about the newest z [rad].  The three broadcast.

    Returns
    -------
    R_AB : (..., 3, 3) ndarray
        Rotation matrix (matrices) from B to A [-].

    Examples
    --------
    >>> xyz2R(np.deg2rad(10.0), np.deg2rad(20.0), np.deg2rad(30.0))
    array([[ 0.81379768, -0.46984631,  0.34202014],
           [ 0.54383814,  0.82317294, -0.16317591],
           [-0.20487413,  0.31879578,  0.92541658]])
    """
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, z)))
    cz, sz, cy, sy, cx, sx = np.cos(z), np.sin(z), np.cos(y), np.sin(y), np.cos(x), np.sin(x)
    return _stack((cy * cz, -cy * sz, sy,
                   sy * sx * cz + cx * sz, -sy * sx * sz + cx * cz, -cy * sx,
                   -sy * cx * cz + sx * sz, sy * cx * sz + sx * cz, cy * cx), x.shape)


def R2xyz(R_AB):
    """xyz Euler angles ``(x, y, z)`` of ``R_AB`` (inverse of :func:`xyz2R`).

    y in [-pi/2, pi/2], x and z in [-pi, pi] (``atan2``).  At gimbal lock (cos y < 10 eps) only
    x + z (or x - z) is defined: x = 0 is chosen (as FFI's n-vector library).

    Parameters
    ----------
    R_AB : (..., 3, 3) array_like
        Rotation matrix (matrices) from B to A [-].

    Returns
    -------
    x, y, z : (...) ndarray or float
        The three angles [rad], each of the stack's shape.

    Examples
    --------
    >>> x, y, z = R2xyz(xyz2R(np.deg2rad(10.0), np.deg2rad(20.0), np.deg2rad(30.0)))
    >>> print(np.rad2deg([x, y, z]))
    [10. 20. 30.]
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
    """zyx Euler angles ``(z, y, x)`` of ``R_AB`` (inverse of :func:`zyx2R`).

    For ``R_NB``: yaw, pitch, roll.  y in [-pi/2, pi/2], z and x in [-pi, pi]; at gimbal lock
    x = 0 is chosen.

    Parameters
    ----------
    R_AB : (..., 3, 3) array_like
        Rotation matrix (matrices) from B to A [-].

    Returns
    -------
    z, y, x : (...) ndarray or float
        The three angles [rad] (yaw, pitch, roll for ``R_NB``), each of the stack's shape.

    Examples
    --------
    >>> z, y, x = R2zyx(zyx2R(np.deg2rad(10.0), np.deg2rad(20.0), np.deg2rad(30.0)))
    >>> print(np.rad2deg([z, y, x]))
    [10. 20. 30.]
    """
    x, y, z = R2xyz(np.swapaxes(np.asarray(R_AB, dtype=float), -1, -2))
    return -z, -y, -x


def rotvec2R(phi):
    """Rotation matrix ``exp([phi]x)`` of rotation vector(s) phi [rad] (Rodrigues' formula).

    ``R = I + sin(t)/t [phi]x + (1-cos t)/t^2 [phi]x^2``, ``t = |phi|``, with the second
    coefficient as ``0.5 (sin(t/2)/(t/2))^2`` and Taylor series below t = 1e-4: accurate to
    round-off for every angle, including 0.

    Parameters
    ----------
    phi : (..., 3) array_like
        Rotation vector(s): axis times angle [rad].

    Returns
    -------
    (..., 3, 3) ndarray
        Rotation matrix (matrices) [-].

    Examples
    --------
    A quarter turn about z:

    >>> rotvec2R([0.0, 0.0, np.pi / 2]).round(12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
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
    part.  At exactly pi the sign is arbitrary.

    Parameters
    ----------
    R : (..., 3, 3) array_like
        Rotation matrix (matrices) [-].

    Returns
    -------
    phi : (..., 3) ndarray
        Rotation vector(s) [rad], ``|phi| <= pi``.

    Examples
    --------
    >>> R2rotvec(rotvec2R([0.0, 0.0, np.pi / 2]))
    array([0.        , 0.        , 1.57079633])
    >>> R2rotvec(rotvec2R([0.1, -0.2, 0.3]))
    array([ 0.1, -0.2,  0.3])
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

    Parameters
    ----------
    R : (..., 3, 3) array_like
        Nearly orthonormal matrices with positive determinant [-].

    Returns
    -------
    (..., 3, 3) ndarray
        The orthonormal polar factor of each matrix [-].

    Examples
    --------
    The polar factor of a scaled rotation ``s Q`` (s > 0) is ``Q``:

    >>> Q = zyx2R(0.1, 0.2, 0.3)
    >>> np.allclose(orthonormalize(1.001 * Q), Q, rtol=0.0, atol=1e-15)
    True
    """
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    return U @ Vt


def wrap_pi(a):
    """Wrap angle(s) to (-pi, pi]; values already in range are returned unchanged.

    Parameters
    ----------
    a : float or array_like
        Angle(s) [rad].

    Returns
    -------
    ndarray
        ``a`` plus the multiple of 2 pi that brings it into (-pi, pi] [rad], same shape (a 0-d
        array for a scalar).

    Examples
    --------
    >>> print(np.rad2deg(wrap_pi(np.deg2rad([-180.0, 180.0, 270.0, 540.0]))))
    [180. 180. -90. 180.]
    """
    a = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - a, _TWO_PI)
    w = np.where(w <= -np.pi, w + _TWO_PI, w)
    return np.where((a > -np.pi) & (a <= np.pi), a, w)


def wrap_2pi(a):
    """Wrap angle(s) to [0, 2 pi); values already in range are returned unchanged.

    Parameters
    ----------
    a : float or array_like
        Angle(s) [rad].

    Returns
    -------
    ndarray
        ``a`` plus the multiple of 2 pi that brings it into [0, 2 pi) [rad], same shape (a 0-d
        array for a scalar).

    Examples
    --------
    >>> print(np.rad2deg(wrap_2pi(np.deg2rad([-90.0, 360.0, 359.0]))))
    [270.   0. 359.]
    """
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
    R_LB : (N, 3, 3) or (3, 3) array_like
        Rotation matrix from B (body) to L [-].
    wa : (N,) array_like or float
        Wander azimuth angle(s) [rad].

    Returns
    -------
    roll, pitch, yaw_north : (N,) ndarray or float
        zyx Euler angles of B relative to north-east-down [rad]; ``yaw_north`` in (-pi, pi].

    Examples
    --------
    Yaw relative north is yaw relative L plus the wander azimuth angle:

    >>> R_LB = zyx2R(np.deg2rad(70.0), np.deg2rad(5.0), np.deg2rad(-3.0))
    >>> roll, pitch, yaw_north = R_LB_and_wa2rpy_north(R_LB, np.deg2rad(30.0))
    >>> print(np.rad2deg([roll, pitch, yaw_north]).round(12))
    [ -3.   5. 100.]
    """
    R_NB = _Rz(wa) @ np.asarray(R_LB, dtype=float)
    yaw, pitch, roll = R2zyx(R_NB)
    return roll, pitch, wrap_pi(yaw)


def rpy_north_and_wa2R_LB(roll, pitch, yaw_north, wa):
    """R_LB from roll, pitch, yaw relative north and wander azimuth [rad] (inverse of the above).

    ``R_LB = Rz(-wa) zyx2R(yaw_north, pitch, roll) = zyx2R(yaw_north - wa, pitch, roll)``.

    Parameters
    ----------
    roll : float or array_like
        Roll [rad].
    pitch : float or array_like
        Pitch [rad].
    yaw_north : float or array_like
        Yaw relative north [rad].
    wa : float or array_like
        Wander azimuth angle [rad].  The four broadcast.

    Returns
    -------
    R_LB : (..., 3, 3) ndarray
        Rotation matrix (matrices) from B to L [-].

    Examples
    --------
    >>> R_LB = rpy_north_and_wa2R_LB(np.deg2rad(-3.0), np.deg2rad(5.0), np.deg2rad(100.0),
    ...                              np.deg2rad(30.0))
    >>> np.allclose(R_LB, zyx2R(np.deg2rad(70.0), np.deg2rad(5.0), np.deg2rad(-3.0)))
    True
    """
    return zyx2R(np.asarray(yaw_north, dtype=float) - np.asarray(wa, dtype=float), pitch, roll)
