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

The examples' values agree with FFI's ``nvector`` package (1.2.0, ``R_Ee=nvector.E_rotation('E')``)
and with Gade (2010) example 1.
"""

from __future__ import annotations

import numpy as np

from navlab.core.earth import WGS84_A, WGS84_F


def rad(deg_):
    """Degrees to radians (scalar or array).

    Parameters
    ----------
    deg_ : float or array_like
        Angle(s) [deg].

    Returns
    -------
    float or ndarray
        The same angle(s) [rad], same shape.

    Examples
    --------
    >>> print(rad(180.0))
    3.141592653589793
    """
    return np.deg2rad(deg_)


def deg(rad_):
    """Radians to degrees (scalar or array).

    Parameters
    ----------
    rad_ : float or array_like
        Angle(s) [rad].

    Returns
    -------
    float or ndarray
        The same angle(s) [deg], same shape.

    Examples
    --------
    >>> print(deg(np.pi / 2))
    90.0
    """
    return np.rad2deg(rad_)


def unit(v):
    """Unit vector(s) ``v/|v|`` along the last axis; a zero vector gives NaN.

    Parameters
    ----------
    v : (..., 3) array_like
        Vector(s), any unit.

    Returns
    -------
    (..., 3) ndarray
        ``v`` divided by its Euclidean norm [-]; NaN where ``|v| = 0`` (no warning).

    Examples
    --------
    >>> unit([3.0, 0.0, 4.0])
    array([0.6, 0. , 0.8])
    """
    v = np.asarray(v, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def lat_long2n_E(lat, long):
    """n-vector in E from geodetic latitude and longitude (reference section 2).

    ``n_E = [sin(lat), cos(lat) sin(long), -cos(lat) cos(long)]`` in NavLab E axes.

    Parameters
    ----------
    lat : float or array_like
        Geodetic latitude(s) [rad].
    long : float or array_like
        Longitude(s) [rad], east positive; broadcast with ``lat``.

    Returns
    -------
    n_E : (..., 3) ndarray
        The n-vector(s) (unit normal to the ellipsoid) decomposed in E [-]; ``...`` is the
        broadcast shape of the inputs.

    Examples
    --------
    >>> lat_long2n_E(rad(1.0), rad(2.0))
    array([ 0.01745241,  0.03489418, -0.99923861])

    At lat = lon = 0 the n-vector is minus E's z axis, at the North Pole E's x axis:

    >>> lat_long2n_E(rad([0.0, 90.0]), 0.0).round(12)
    array([[ 0.,  0., -1.],
           [ 1.,  0., -0.]])
    """
    lat, long = np.broadcast_arrays(np.asarray(lat, dtype=float), np.asarray(long, dtype=float))
    cl = np.cos(lat)
    return np.stack((np.sin(lat), cl * np.sin(long), -cl * np.cos(long)), axis=-1)


def long_lat2n_E(long, lat):
    """Guide-order alias of :func:`lat_long2n_E`.

    Parameters
    ----------
    long : float or array_like
        Longitude(s) [rad].
    lat : float or array_like
        Geodetic latitude(s) [rad]; broadcast with ``long``.

    Returns
    -------
    n_E : (..., 3) ndarray
        n-vector(s) in E [-].
    """
    return lat_long2n_E(lat, long)


def n_E2lat_long(n_E):
    """Geodetic latitude and longitude of n-vector(s) in E (reference section 2).

    ``lat = atan2(n_x, sqrt(n_y^2 + n_z^2))`` (well conditioned at the poles),
    ``long = atan2(n_y, -n_z)`` in (-pi, pi]; exactly at a pole ``long = 0``.

    Parameters
    ----------
    n_E : (..., 3) array_like
        n-vector(s) in E [-] (need not be exactly unit length).

    Returns
    -------
    lat : (...) ndarray or float
        Geodetic latitude(s) in [-pi/2, pi/2] [rad].
    long : (...) ndarray
        Longitude(s) in (-pi, pi] [rad] (a 0-d array for a single n-vector).

    Examples
    --------
    >>> lat, long = n_E2lat_long([0.01745240643728351, 0.03489418134011367,
    ...                           -0.9992386149554826])
    >>> print(f"{deg(lat):.12f} {deg(long):.12f}")
    1.000000000000 2.000000000000
    """
    n = np.asarray(n_E, dtype=float)
    lat = np.arctan2(n[..., 0], np.hypot(n[..., 1], n[..., 2]))
    # "+ 0.0" turns -0.0 into +0.0 so that an exact pole gives long = 0 (not pi)
    long = np.arctan2(n[..., 1], -n[..., 2] + 0.0)
    long = np.where(long == -np.pi, np.pi, long)  # atan2 may round to -pi: keep (-pi, pi]
    return lat, long


def n_E2long_lat(n_E):
    """Guide-order alias of :func:`n_E2lat_long`.

    Parameters
    ----------
    n_E : (..., 3) array_like
        n-vector(s) in E [-].

    Returns
    -------
    long : (...) ndarray
        Longitude(s) in (-pi, pi] [rad].
    lat : (...) ndarray or float
        Geodetic latitude(s) [rad].
    """
    lat, long = n_E2lat_long(n_E)
    return long, lat


def n_E2R_EN(n_E):
    """R_EN (north-east-down to E) from n-vector(s) in E (Gade 2010 eq. 9, reference section 2).

    ``N_z = -n``, ``N_y = unit([1,0,0] x n)`` (``[0,1,0]`` exactly at a pole), ``N_x = N_y x N_z``.

    Parameters
    ----------
    n_E : (..., 3) array_like
        Unit n-vector(s) in E [-].

    Returns
    -------
    R_EN : (..., 3, 3) ndarray
        Rotation matrix from N to E (``v_E = R_EN v_N``), columns N_x (north), N_y (east),
        N_z (down) decomposed in E [-].

    Examples
    --------
    With NavLab E axes, N at lat = lon = 0 has the orientation of E:

    >>> np.allclose(n_E2R_EN(lat_long2n_E(0.0, 0.0)), np.eye(3))
    True
    >>> n_E2R_EN(lat_long2n_E(rad(1.0), rad(2.0)))
    array([[ 9.99847695e-01,  0.00000000e+00, -1.74524064e-02],
           [-6.09080201e-04,  9.99390827e-01, -3.48941813e-02],
           [ 1.74417749e-02,  3.48994967e-02,  9.99238615e-01]])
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
    """R_EL (wander-azimuth L to E) from n-vector(s) and wander azimuth angle(s).

    ``R_EL = R_EN Rz(wa) = xyz2R(long, -lat, wa)`` (reference section 2).

    Parameters
    ----------
    n_E : (..., 3) array_like
        Unit n-vector(s) of the position in E [-].
    wa : float or (...) array_like
        Wander azimuth angle(s) [rad]: from north to L's x axis, positive about down.

    Returns
    -------
    R_EL : (..., 3, 3) ndarray
        Rotation matrix from L to E [-]; its third column is ``-n_E``.

    Examples
    --------
    >>> n_E_and_wa2R_EL(lat_long2n_E(rad(1.0), rad(2.0)), rad(3.0))
    array([[ 0.99847744, -0.05232799, -0.01745241],
           [ 0.05169583,  0.99805307, -0.03489418],
           [ 0.01924437,  0.03393884,  0.99923861]])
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

    ``n_E = -R_EL[:, 2]``; ``wa = atan2(N_y . L_x, N_x . L_x)`` in [-pi, pi] with N from
    :func:`n_E2R_EN`.  Away from the poles this equals ``atan2(-R_EL[0,1], R_EL[0,0])``.  At a pole
    the wander azimuth is relative to the module's pole convention (N_y = [0,1,0]); close to a pole
    (cos lat ~ 1e-10) wa is ill-conditioned, but ``n_E_and_wa2R_EL(*R_EL2n_E_and_wa(R))``
    reproduces R to round-off everywhere.

    Parameters
    ----------
    R_EL : (..., 3, 3) array_like
        Rotation matrix (matrices) from L to E [-].

    Returns
    -------
    n_E : (..., 3) ndarray
        n-vector(s) in E [-].
    wa : (...) ndarray or float
        Wander azimuth angle(s) in [-pi, pi] [rad] (``atan2``).

    Examples
    --------
    >>> R_EL = n_E_and_wa2R_EL(lat_long2n_E(rad(1.0), rad(2.0)), rad(3.0))
    >>> n_E, wa = R_EL2n_E_and_wa(R_EL)
    >>> n_E
    array([ 0.01745241,  0.03489418, -0.99923861])
    >>> print(f"{deg(wa):.12f}")
    3.000000000000
    """
    R = np.asarray(R_EL, dtype=float)
    n_E = -R[..., :, 2]
    R_EN = n_E2R_EN(n_E)
    Lx = R[..., :, 0]
    wa = np.arctan2(np.sum(R_EN[..., 1] * Lx, axis=-1), np.sum(R_EN[..., 0] * Lx, axis=-1))
    return n_E, wa


def n_EB_E2p_EB_E(n_EB_E, z=0.0, a=WGS84_A, f=WGS84_F):
    """Earth-fixed position p_EB_E from n-vector and depth, exact (Gade 2010 eq. 22).

    ``den = sqrt(n_x^2 + (n_y^2 + n_z^2)/(1-f)^2)``, ``p_EL_E = (b/den) [n_x, n_y/(1-f)^2,
    n_z/(1-f)^2]``, ``p_EB_E = p_EL_E - n_EB_E z`` with ``b = a(1-f)`` (reference section 2).

    Parameters
    ----------
    n_EB_E : (..., 3) array_like
        Unit n-vector(s) of B in E [-].
    z : float or (...) array_like
        Depth(s) of B below the ellipsoid [m] (positive down; ``-z`` is the height).
    a : float
        Semi-major axis of the ellipsoid [m] (WGS-84 by default).
    f : float
        Flattening of the ellipsoid [-] (WGS-84 by default).

    Returns
    -------
    p_EB_E : (..., 3) ndarray
        Position of B relative to the Earth's centre, decomposed in E (NavLab axes) [m].

    Examples
    --------
    Latitude 1 deg, longitude 2 deg, 3 m above the ellipsoid:

    >>> n_EB_E2p_EB_E(lat_long2n_E(rad(1.0), rad(2.0)), z=-3.0)
    array([  110568.82718179,   222560.20067474, -6373290.27721828])

    At the North Pole the distance from the centre is the semi-minor axis b:

    >>> print(n_EB_E2p_EB_E([1.0, 0.0, 0.0]))
    [6356752.31424518       0.               0.        ]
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

    Parameters
    ----------
    p_EB_E : (..., 3) array_like
        Position(s) of B relative to the Earth's centre, decomposed in E [m].
    a : float
        Semi-major axis of the ellipsoid [m] (WGS-84 by default).
    f : float
        Flattening of the ellipsoid [-] (WGS-84 by default).

    Returns
    -------
    n_EB_E : (..., 3) ndarray
        Unit n-vector(s) of B in E [-].
    z : (...) ndarray or float
        Depth(s) below the ellipsoid [m] (positive down).

    Examples
    --------
    The inverse of the example of :func:`n_EB_E2p_EB_E`:

    >>> n_EB_E, z = p_EB_E2n_EB_E([110568.82718178593, 222560.20067473652, -6373290.277218279])
    >>> n_EB_E
    array([ 0.01745241,  0.03489418, -0.99923861])
    >>> print(f"{z:.6f}")
    -3.000000

    100 m below the ellipsoid at the North Pole:

    >>> n_EB_E, z = p_EB_E2n_EB_E([6356752.314245179 - 100.0, 0.0, 0.0])
    >>> print(n_EB_E, f"{z:.6f}")
    [1. 0. 0.] 100.000000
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
    """Position of B relative to A, decomposed in A's north-east-down frame (Gade 2010 example 1).

    ``p_AB_N = R_EN(n_EA_E)^T (p_EB_E - p_EA_E)``, both positions exact (Gade 2010 eq. 22,
    WGS-84).

    Parameters
    ----------
    n_EA_E : (..., 3) array_like
        Unit n-vector(s) of A in E [-].
    n_EB_E : (..., 3) array_like
        Unit n-vector(s) of B in E [-]; broadcast with ``n_EA_E``.
    z_A : float or (...) array_like
        Depth(s) of A [m] (positive down).
    z_B : float or (...) array_like
        Depth(s) of B [m] (positive down).

    Returns
    -------
    p_AB_N : (..., 3) ndarray
        Vector from A to B, decomposed in N at A (north, east, down) [m].

    Examples
    --------
    Gade (2010) example 1: A at lat 1 deg, lon 2 deg, depth 3 m; B at lat 4 deg, lon 5 deg,
    depth 6 m:

    >>> n_EA_E_and_n_EB_E2p_AB_N(lat_long2n_E(rad(1.0), rad(2.0)),
    ...                          lat_long2n_E(rad(4.0), rad(5.0)), z_A=3.0, z_B=6.0)
    array([331730.23478089, 332997.87498927,  17404.27136194])
    """
    p_AB_E = n_EB_E2p_EB_E(n_EB_E, z_B) - n_EB_E2p_EB_E(n_EA_E, z_A)
    R_EN = n_E2R_EN(n_EA_E)
    return np.einsum("...ji,...j->...i", R_EN, p_AB_E)
