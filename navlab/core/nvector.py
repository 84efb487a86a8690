"""n-vector position representation (Gade 2010, J. Navigation 63(3)), vectorised numpy.

E axes are NavLab's (x to the North Pole, y to lat 0 / lon 90 E, z to lat 0 / lon 180); this is
FFI's n-vector library with ``R_Ee = I``.  N is north-east-down, L is the wander-azimuth frame
(N rotated by the wander azimuth angle ``wa`` about down).  ``z`` is depth below the WGS-84
ellipsoid (positive down), metres.  Angles in radians.  Stacks of vectors are ``(N, 3)``, of
matrices ``(N, 3, 3)``, scalars ``(N,)``; single ``(3,)`` / ``(3, 3)`` inputs work too.

Exactly at a pole the longitude, the east direction and the wander azimuth are undefined.  This
module chooses, consistently everywhere, the limit along the 0 meridian: longitude 0 and
``N_y = [0, 1, 0]`` (as FFI's ``n_E2R_EN``), so that ``R_EL2n_E_and_wa`` and
``n_E_and_wa2R_EL`` are exact inverses also there.
"""

from __future__ import annotations

import numpy as np

from navlab.core.earth import WGS84_A, WGS84_F


def rad(deg_):
    """Degrees to radians (scalar or array)."""
    return np.deg2rad(deg_)


def deg(rad_):
    """Radians to degrees (scalar or array)."""
    return np.rad2deg(rad_)


def unit(v):
    """Unit vector(s) ``v/|v|`` along the last axis; a zero vector gives NaN.  v : (..., 3)."""
    v = np.asarray(v, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def lat_long2n_E(lat, long):
    """n-vector in E from geodetic latitude and longitude [rad] (reference section 2).

    ``n_E = [sin(lat), cos(lat) sin(long), -cos(lat) cos(long)]``.  Inputs broadcast; returns
    (..., 3).
    """
    lat, long = np.broadcast_arrays(np.asarray(lat, dtype=float), np.asarray(long, dtype=float))
    cl = np.cos(lat)
    return np.stack((np.sin(lat), cl * np.sin(long), -cl * np.cos(long)), axis=-1)


def long_lat2n_E(long, lat):
    """Guide-order alias of :func:`lat_long2n_E`: ``long_lat2n_E(long, lat)`` [rad] -> (..., 3)."""
    return lat_long2n_E(lat, long)


def n_E2lat_long(n_E):
    """Geodetic latitude and longitude [rad] of n-vector(s) in E (reference section 2).

    ``lat = atan2(n_x, sqrt(n_y^2 + n_z^2))`` (well conditioned at the poles),
    ``long = atan2(n_y, -n_z)`` in (-pi, pi]; exactly at a pole ``long = 0``.
    n_E : (..., 3).  Returns (lat, long), each (...).
    """
    n = np.asarray(n_E, dtype=float)
    lat = np.arctan2(n[..., 0], np.hypot(n[..., 1], n[..., 2]))
    # "+ 0.0" turns -0.0 into +0.0 so that an exact pole gives long = 0 (not pi)
    long = np.arctan2(n[..., 1], -n[..., 2] + 0.0)
    long = np.where(long == -np.pi, np.pi, long)  # atan2 may round to -pi: keep (-pi, pi]
    return lat, long


def n_E2long_lat(n_E):
    """Guide-order alias of :func:`n_E2lat_long`: returns (long, lat) [rad]."""
    lat, long = n_E2lat_long(n_E)
    return long, lat


def n_E2R_EN(n_E):
    """R_EN (north-east-down to E) from n-vector(s) in E (Gade 2010 eq. 9, reference section 2).

    ``N_z = -n``, ``N_y = unit([1,0,0] x n)`` (``[0,1,0]`` exactly at a pole), ``N_x = N_y x N_z``.
    n_E : (..., 3) unit vectors.  Returns (..., 3, 3) with columns N_x, N_y, N_z.
    """
    n = np.asarray(n_E, dtype=float)
    ny_dir = np.stack((np.zeros_like(n[..., 0]), -n[..., 2], n[..., 1]), axis=-1)
    r = np.hypot(n[..., 1], n[..., 2])
    pole = r == 0.0
    Ny = ny_dir / np.where(pole, 1.0, r)[..., None]
    Ny[pole] = (0.0, 1.0, 0.0)
    Nz = -n
    Nx = np.cross(Ny, Nz)
    return np.stack((Nx, Ny, Nz), axis=-1)


def n_E_and_wa2R_EL(n_E, wa):
    """R_EL (wander-azimuth L to E) from n-vector(s) and wander azimuth angle(s) [rad].

    ``R_EL = R_EN Rz(wa) = xyz2R(long, -lat, wa)`` (reference section 2).  n_E : (..., 3);
    wa : (...) or scalar.  Returns (..., 3, 3).
    """
    R_EN = n_E2R_EN(n_E)
    wa = np.asarray(wa, dtype=float)
    c, s = np.cos(wa)[..., None], np.sin(wa)[..., None]
    Nx, Ny, Nz = R_EN[..., 0], R_EN[..., 1], R_EN[..., 2]
    Lx = c * Nx + s * Ny
    Ly = c * Ny - s * Nx
    Lz = np.broadcast_to(Nz, Lx.shape)
    return np.stack((Lx, Ly, Lz), axis=-1)


def R_EL2n_E_and_wa(R_EL):
    """n-vector and wander azimuth angle from R_EL (exact inverse of :func:`n_E_and_wa2R_EL`).

    ``n_E = -R_EL[:, 2]``; ``wa = atan2(N_y . L_x, N_x . L_x)`` in (-pi, pi] with N from
    :func:`n_E2R_EN`.  Away from the poles this equals ``atan2(-R_EL[0,1], R_EL[0,0])``.  At a pole
    the wander azimuth is relative to the module's pole convention (N_y = [0,1,0]); close to a pole
    (cos lat ~ 1e-10) wa is ill-conditioned, but ``n_E_and_wa2R_EL(*R_EL2n_E_and_wa(R))``
    reproduces R to round-off everywhere.

    R_EL : (..., 3, 3).  Returns (n_E (..., 3), wa (...)).
    """
    R = np.asarray(R_EL, dtype=float)
    n_E = -R[..., :, 2]
    R_EN = n_E2R_EN(n_E)
    Lx = R[..., :, 0]
    wa = np.arctan2(np.sum(R_EN[..., 1] * Lx, axis=-1), np.sum(R_EN[..., 0] * Lx, axis=-1))
    return n_E, wa


def n_EB_E2p_EB_E(n_EB_E, z=0.0, a=WGS84_A, f=WGS84_F):
    """Earth-fixed position p_EB_E [m] from n-vector and depth, exact (Gade 2010 eq. 22).

    ``den = sqrt(n_x^2 + (n_y^2 + n_z^2)/(1-f)^2)``, ``p_EL_E = (b/den) [n_x, n_y/(1-f)^2,
    n_z/(1-f)^2]``, ``p_EB_E = p_EL_E - n_EB_E z`` with ``b = a(1-f)``.

    n_EB_E : (..., 3) unit n-vector(s) in E; z : (...) or scalar depth [m] (positive down);
    a, f : ellipsoid (WGS-84 default).  Returns (..., 3) [m].
    """
    n = np.asarray(n_EB_E, dtype=float)
    z = np.asarray(z, dtype=float)
    b = a * (1.0 - f)
    s2 = 1.0 / (1.0 - f) ** 2
    den = np.sqrt(n[..., 0] ** 2 + (n[..., 1] ** 2 + n[..., 2] ** 2) * s2)
    scale = np.array([1.0, s2, s2])
    p_EL_E = (b / den)[..., None] * n * scale
    return p_EL_E - n * z[..., None]


def p_EB_E2n_EB_E(p_EB_E, a=WGS84_A, f=WGS84_F):
    """n-vector and depth from Earth-fixed position, exact closed form (Gade 2010 eq. 23).

    No iteration (reference section 2); round trips hold to ~1e-16 in n and ~1e-9 m in depth at
    the poles, on the date line and thousands of km below the surface.  Valid except within about
    ``e2 a`` (~40 km) of the Earth's centre (the evolute of the ellipsoid).

    p_EB_E : (..., 3) position in E [m].  Returns (n_EB_E (..., 3), z (...)) with z the depth [m].
    """
    p = np.asarray(p_EB_E, dtype=float)
    e2 = 2.0 * f - f * f
    px = p[..., 0]
    Ryz2 = p[..., 1] ** 2 + p[..., 2] ** 2
    Rx2 = px * px
    pp = Ryz2 / a ** 2
    q = (1.0 - e2) / a ** 2 * Rx2
    r = (pp + q - e2 ** 2) / 6.0
    s = e2 ** 2 * pp * q / (4.0 * r ** 3)
    t = np.cbrt(1.0 + s + np.sqrt(s * (2.0 + s)))
    u = r * (1.0 + t + 1.0 / t)
    v = np.sqrt(u * u + e2 ** 2 * q)
    w = e2 * (u + v - q) / (2.0 * v)
    k = np.sqrt(u + v + w * w) - w
    d = k * np.sqrt(Ryz2) / (k + e2)
    hyp = np.sqrt(d * d + Rx2)
    height = (k + e2 - 1.0) / k * hyp
    yz = k / (k + e2)
    n = np.stack((px, yz * p[..., 1], yz * p[..., 2]), axis=-1)
    return unit(n), -height


def n_EA_E_and_n_EB_E2p_AB_N(n_EA_E, n_EB_E, z_A=0.0, z_B=0.0):
    """Position of B relative to A, decomposed in A's north-east-down frame [m] (Gade example 1).

    ``p_AB_N = R_EN(n_EA_E)^T (p_EB_E - p_EA_E)``.  n_EA_E, n_EB_E : (..., 3); z_A, z_B : depths
    [m].  Returns (..., 3).
    """
    p_AB_E = n_EB_E2p_EB_E(n_EB_E, z_B) - n_EB_E2p_EB_E(n_EA_E, z_A)
    R_EN = n_E2R_EN(n_EA_E)
    return np.einsum("...ji,...j->...i", R_EN, p_AB_E)
