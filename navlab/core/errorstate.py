"""The error state of the navigation solution: definitions, feedback operator and true errors.

Computed navigation state (suffix ``_c``): ``R_EL_c, z_c, R_LB_c, v_EB_L_c``
(:class:`navlab.estimator.naveq.NavState`).  Error-state definitions, true minus computed (the
estimator's first nine states; docs/estimator.md derives everything):

* ``dp`` (3, m, in L_c): position error ``R_EL_c^T (p_EB_E_true - p_EB_E_c)`` to first order:
  x/y horizontal metres along L_c x/y (north/east when the wander azimuth is 0), z = depth error.
  Non-singular: horizontally the true n-vector is ``n_c`` rotated by ``rho = [C dp_xy, 0]`` about
  L_c (``R_EL_true = R_EL_c exp([rho]x)``), with ``C`` the transport-rate matrix
  (``omg_EL_L = C v_EB_L_xy``);
* ``dv`` (3, m/s, in L_c): ``R_EL_c^T (v_EB_E_true - v_EB_E_c)``;
* ``eps`` (3, rad, in L_c): attitude error of B relative to E:
  ``R_EB_true = R_EL_c exp([eps]x) R_EL_c^T R_EB_c``.

Compiled kernels (numba, cached) used by the estimator, the measurement models of the sensor
registry, the plots and the batch statistics alike, so every part measures errors the same way.
The examples check analytic values (the transport rate ``v/R`` at the equator) and that
:func:`nav_error_many` inverts the feedback operator :func:`apply_error_jit` exactly.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab.core.kernels import (R2rotvec_jit, expm_skew_jit, mat3copy, mat3mul, mat3tmul,
                                 matvec3, mattvec3, omg_EL_L_jit, skew_jit)

__all__ = ["I_DP", "I_DV", "I_EPS", "DP", "DV", "EPS", "N_NAV", "transport_matrix", "wander_and_tanlat", "yaw_pitch_north",
           "dp_xy_from_n_jit", "apply_error_jit", "apply_error_many", "nav_error_many",
           "horizontal_dp_from_n", "left_jacobian_so3_jit"]

jit = numba.njit(cache=True)

#: first index of the position, velocity and attitude errors in the error state, and its size
I_DP = 0
I_DV = 3
I_EPS = 6
N_NAV = 9
#: their slices
DP = slice(I_DP, I_DP + 3)
DV = slice(I_DV, I_DV + 3)
EPS = slice(I_EPS, I_EPS + 3)


@jit
def transport_matrix(R_EL, z, C):
    """The transport-rate matrix C: ``omg_EL_L_xy = C v_EB_L_xy``; also ``rho_xy = C dp_xy``.

    Built from the singular-free transport rate (navlab.core.kernels.omg_EL_L_jit), which is linear
    in the velocity: column j is ``omg_EL_L_xy`` for a unit velocity along L's axis j.

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E (NavLab E axes) [-].
    z : float
        Depth [m] (positive down).
    C : (2, 2) ndarray
        Output, overwritten.

    Returns
    -------
    C : (2, 2) ndarray
        The same array, ``[[0, rho_N], [-rho_M, 0]]`` rotated by the wander azimuth,
        ``rho = 1/(R + h)`` [1/m] (rad/s per m/s; rad per m).

    Examples
    --------
    At lat = lon = 0, wander azimuth 0 (``R_EL = I``), on the ellipsoid:

    >>> from navlab.core.earth import radii_of_curvature
    >>> R_M, R_N = radii_of_curvature(0.0)
    >>> C = transport_matrix(np.eye(3), 0.0, np.zeros((2, 2)))
    >>> np.allclose(C, [[0.0, 1.0 / R_N], [-1.0 / R_M, 0.0]], rtol=1e-15, atol=0.0)
    True
    """
    e = np.zeros(3)
    w = np.zeros(3)
    for j in range(2):
        e[1 - j] = 0.0
        e[j] = 1.0
        omg_EL_L_jit(R_EL, e, z, w)
        C[0, j] = w[0]
        C[1, j] = w[1]
    return C


@jit
def wander_and_tanlat(R_EL):
    """Wander azimuth angle and tan(latitude) from R_EL (NavLab E axes).

    Non-singular in alpha except exactly at the poles (``cos(lat) < 1e-15``: north is undefined
    and alpha is taken relative to E y, as :func:`navlab.core.nvector.n_E2R_EN`).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-].

    Returns
    -------
    alpha : float
        Wander azimuth angle in [-pi, pi] [rad] (``atan2``).
    tanlat : float
        tan of the geodetic latitude [-] (1e300 within 1e-300 of a pole).

    Examples
    --------
    >>> from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL
    >>> R_EL = n_E_and_wa2R_EL(lat_long2n_E(np.deg2rad(45.0), np.deg2rad(10.0)), np.deg2rad(30.0))
    >>> alpha, tanlat = wander_and_tanlat(R_EL)
    >>> print(f"{np.rad2deg(alpha):.10f} {tanlat:.10f}")
    30.0000000000 1.0000000000
    """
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
    """Yaw relative north and pitch of a (computed) state: ``R_NB = Rz(alpha) R_LB``.

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-] (gives the wander azimuth alpha).
    R_LB : (3, 3) ndarray
        Rotation matrix from B to L [-].

    Returns
    -------
    yaw_north : float
        zyx yaw of B relative to north-east-down, in [-pi, pi] [rad] (``atan2``).
    pitch : float
        zyx pitch [rad].
    """
    alpha, _ = wander_and_tanlat(R_EL)
    ca, sa = math.cos(alpha), math.sin(alpha)
    r00 = ca * R_LB[0, 0] - sa * R_LB[1, 0]
    r10 = sa * R_LB[0, 0] + ca * R_LB[1, 0]
    r20 = R_LB[2, 0]
    return math.atan2(r10, r00), math.atan2(-r20, math.sqrt(r00 * r00 + r10 * r10))


@jit
def dp_xy_from_n_jit(R_EL, z, n_m):
    """Horizontal position of the n-vector ``n_m`` relative to the computed position.

    Exact inversion of ``n_m = R_EL exp([rho]x) (-e_z)``, ``rho = [C dp_xy, 0]`` with C the
    :func:`transport_matrix` at ``R_EL``, ``z`` (non-singular, also at the poles).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Computed rotation matrix from L to E [-].
    z : float
        Computed depth [m] (positive down).
    n_m : (3,) ndarray
        Unit n-vector in E [-] (e.g. a position measurement ``n_EB_E``).

    Returns
    -------
    dp_xy : (2,) ndarray
        Horizontal position of ``n_m`` minus the computed one, along L x/y [m] (north/east when
        the wander azimuth is 0).
    """
    dn = np.empty(3)
    mattvec3(R_EL, n_m, dn)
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


# --- feedback operator and true errors ---------------------------------------------------------
@jit
def apply_error_jit(R_EL, z, R_LB, v_L, dx):
    """Correct one computed state in place with the error estimate dx[0:9] (true = computed + dx).

    ``R_EL <- R_EL exp([rho]x)``, ``rho = [C dp_xy, 0]``; ``z <- z + dz``;
    ``R_LB <- exp(-[rho]x) exp([eps]x) R_LB``; ``v_L <- exp(-[rho]x) (v_L + dv)``
    (the error-state definitions of the module docstring; docs/estimator.md).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-], corrected in place.
    z : (1,) ndarray
        Depth [m] (positive down), corrected in place.
    R_LB : (3, 3) ndarray
        Rotation matrix from B to L [-], corrected in place.
    v_L : (3,) ndarray
        Velocity v_EB_L [m/s], corrected in place.
    dx : (>= 9,) ndarray
        Error estimate; entries 0:9 are used: ``dp`` [m], ``dv`` [m/s], ``eps`` [rad], all in L.
    """
    C = np.zeros((2, 2))
    transport_matrix(R_EL, z[0], C)
    rho = np.zeros(3)
    rho[0] = C[0, 0] * dx[0] + C[0, 1] * dx[1]
    rho[1] = C[1, 0] * dx[0] + C[1, 1] * dx[1]
    Rr = np.empty((3, 3))
    expm_skew_jit(rho, Rr)
    Re = np.empty((3, 3))
    w = np.empty(3)
    for i in range(3):
        w[i] = dx[I_EPS + i]
    expm_skew_jit(w, Re)
    T = np.empty((3, 3))
    mat3copy(mat3mul(R_EL, Rr, T), R_EL)
    M = np.empty((3, 3))
    mat3tmul(Rr, Re, M)
    mat3copy(mat3mul(M, R_LB, T), R_LB)
    z[0] += dx[2]
    for i in range(3):
        w[i] = v_L[i] + dx[I_DV + i]
    mattvec3(Rr, w, v_L)


@jit
def apply_error_many(R_EL, z, R_LB, v_L, dx):
    """:func:`apply_error_jit` over N epochs; the inputs are not changed.

    Parameters
    ----------
    R_EL : (N, 3, 3) ndarray
        Rotation matrices from L to E [-].
    z : (N,) ndarray
        Depths [m] (positive down).
    R_LB : (N, 3, 3) ndarray
        Rotation matrices from B to L [-].
    v_L : (N, 3) ndarray
        Velocities v_EB_L [m/s].
    dx : (N, >= 9) ndarray
        Error estimates per epoch (columns 0:9: ``dp`` [m], ``dv`` [m/s], ``eps`` [rad], in L).

    Returns
    -------
    R_EL, z, R_LB, v_L : ndarray
        Corrected copies, shapes as the inputs.
    """
    N = R_EL.shape[0]
    R1 = R_EL.copy()
    z1 = z.copy()
    B1 = R_LB.copy()
    v1 = v_L.copy()
    zz = np.zeros(1)
    d = np.empty(N_NAV)
    for k in range(N):
        zz[0] = z1[k]
        for i in range(N_NAV):
            d[i] = dx[k, i]
        apply_error_jit(R1[k], zz, B1[k], v1[k], d)
        z1[k] = zz[0]
    return R1, z1, B1, v1


@jit
def nav_error_many(R_EL_c, z_c, R_LB_c, v_L_c, n_E_t, z_t, R_EB_t, v_E_t):
    """True navigation error dx[0:9] (module docstring) of computed states against the truth.

    Horizontal: exact inversion of ``n_t = R_EL_c exp([rho]x) (-e_z)``
    (:func:`dp_xy_from_n_jit`); the rest from the definitions.

    Parameters
    ----------
    R_EL_c : (N, 3, 3) ndarray
        Computed rotation matrices from L to E [-].
    z_c : (N,) ndarray
        Computed depths [m].
    R_LB_c : (N, 3, 3) ndarray
        Computed rotation matrices from B to L [-].
    v_L_c : (N, 3) ndarray
        Computed velocities v_EB_L [m/s].
    n_E_t : (N, 3) ndarray
        True n-vectors n_EB_E [-].
    z_t : (N,) ndarray
        True depths [m].
    R_EB_t : (N, 3, 3) ndarray
        True attitudes, rotation matrices from B to E [-].
    v_E_t : (N, 3) ndarray
        True velocities v_EB_E [m/s].

    Returns
    -------
    dx : (N, 9) ndarray
        True minus computed: ``dp`` [m], ``dv`` [m/s], ``eps`` [rad], decomposed in L_c.

    Examples
    --------
    The inverse of the feedback operator: correcting a state by ``dx`` and measuring the error
    of the original state against the result gives ``dx`` back:

    >>> from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL
    >>> from navlab.core.rotation import zyx2R
    >>> n_E = lat_long2n_E(np.deg2rad([45.0]), np.deg2rad([10.0]))
    >>> R_EL, z = n_E_and_wa2R_EL(n_E, np.deg2rad(30.0)), np.array([50.0])
    >>> R_LB, v_L = zyx2R(np.deg2rad([70.0]), 0.1, -0.05), np.array([[2.0, 0.1, 0.0]])
    >>> dx = np.array([[3.0, -4.0, 0.5, 0.1, -0.2, 0.05, 1e-3, -2e-3, 5e-3]])
    >>> R_EL_t, z_t, R_LB_t, v_L_t = apply_error_many(R_EL, z, R_LB, v_L, dx)
    >>> d = nav_error_many(R_EL, z, R_LB, v_L, -R_EL_t[:, :, 2], z_t, R_EL_t @ R_LB_t,
    ...                    np.einsum("nij,nj->ni", R_EL_t, v_L_t))
    >>> np.allclose(d, dx, rtol=0.0, atol=1e-9)
    True
    """
    N = R_EL_c.shape[0]
    out = np.zeros((N, 9))
    r = np.zeros(3)
    t = np.empty(3)
    u = np.empty(3)
    R_EB_c = np.empty((3, 3))
    M1 = np.empty((3, 3))
    M2 = np.empty((3, 3))
    M = np.empty((3, 3))
    for k in range(N):
        R = R_EL_c[k]
        dp = dp_xy_from_n_jit(R, z_c[k], n_E_t[k])
        out[k, 0] = dp[0]
        out[k, 1] = dp[1]
        out[k, 2] = z_t[k] - z_c[k]
        mat3mul(R, R_LB_c[k], R_EB_c)
        matvec3(R, v_L_c[k], t)                 # dv = R^T (v_E_t - R v_L_c)
        for i in range(3):
            t[i] = v_E_t[k, i] - t[i]
        mattvec3(R, t, u)
        mat3tmul(R, R_EB_t[k], M1)              # M = R^T R_EB_t R_EB_c^T R
        for i in range(3):
            for j in range(3):
                M2[i, j] = (M1[i, 0] * R_EB_c[j, 0] + M1[i, 1] * R_EB_c[j, 1]
                            + M1[i, 2] * R_EB_c[j, 2])
        mat3mul(M2, R, M)
        R2rotvec_jit(M, r)
        for i in range(3):
            out[k, I_DV + i] = u[i]
            out[k, I_EPS + i] = r[i]
    return out


def horizontal_dp_from_n(R_EL_c, z_c, n_E):
    """Horizontal position difference of n-vectors n_E from the computed positions.

    Non-singular (exact inversion of the horizontal rotation, module docstring).

    Parameters
    ----------
    R_EL_c : (N, 3, 3) ndarray
        Computed rotation matrices from L to E [-].
    z_c : (N,) ndarray
        Computed depths [m].
    n_E : (N, 3) ndarray
        Unit n-vectors in E [-].

    Returns
    -------
    dp_xy : (N, 2) ndarray
        ``n_E``'s horizontal position minus the computed one, along L_c x/y [m].
    """
    N = R_EL_c.shape[0]
    eye = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    zero3 = np.zeros((N, 3))
    d = nav_error_many(R_EL_c, z_c, eye, zero3, n_E, z_c, eye, zero3)
    return d[:, 0:2]



@jit
def left_jacobian_so3_jit(phi, J):
    """Left Jacobian of SO(3) at the rotation vector phi.

    ``exp([phi + d]x) = exp([J d]x) exp([phi]x)`` to first order in d;
    ``J = I + (1 - cos a)/a^2 [phi]x + (a - sin a)/a^3 [phi]x^2``, ``a = |phi|`` (series
    below a = 1e-4).

    Parameters
    ----------
    phi : (3,) ndarray
        Rotation vector [rad].
    J : (3, 3) ndarray
        Output [-], overwritten with the Jacobian.
    """
    a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if a2 < 1e-8:
        c1 = 0.5 - a2 / 24.0
        c2 = 1.0 / 6.0 - a2 / 120.0
    else:
        a = math.sqrt(a2)
        c1 = (1.0 - math.cos(a)) / a2
        c2 = (a - math.sin(a)) / (a2 * a)
    S = np.empty((3, 3))
    skew_jit(phi, S)
    S2 = np.empty((3, 3))
    mat3mul(S, S, S2)
    for i in range(3):
        for j in range(3):
            J[i, j] = (1.0 if i == j else 0.0) + c1 * S[i, j] + c2 * S2[i, j]
