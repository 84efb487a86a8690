"""WGS-84 Earth model: constants, radii of curvature, normal gravity, Earth and transport rates.

Frames (guide Appendix A): E is Earth-fixed with NavLab axes (x to the North Pole, y to lat 0 /
lon 90 E, z to lat 0 / lon 180), L is the local-level wander-azimuth frame (z down, no z component
in the angular velocity of L relative to E).  Units: metres, seconds, radians.

Sources: NIMA TR8350.2 (3rd ed., 2000) for the constants, Somigliana's closed formula and the
height series of normal gravity; navigation-reference.md sections 3 (table of test values).
The numba versions used in the per-sample loops are in :mod:`navlab.core.kernels`.

The examples' values are analytic (``R_N = a`` at the equator, ``R_M = R_N = a^2/b`` at the poles,
the transport rate ``v/R``) or TR8350.2's (normal gravity, navigation-reference.md table).
"""

from __future__ import annotations

import numpy as np

# --- WGS-84 defining and derived constants (TR8350.2 table 3.1 / 3.3) -------------------------
WGS84_A = 6378137.0                      #: semi-major axis a [m]
WGS84_F = 1.0 / 298.257223563            #: flattening f [-]
WGS84_B = WGS84_A * (1.0 - WGS84_F)      #: semi-minor axis b = a(1-f) = 6356752.314245179 m
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)     #: first eccentricity squared e^2 = 2f - f^2 [-]
WGS84_GM = 3.986004418e14                #: geocentric gravitational constant GM [m^3/s^2]
OMEGA_IE = 7.292115e-5                   #: Earth rotation rate omega_ie [rad/s]
GAMMA_E = 9.7803253359                   #: normal gravity at the equator [m/s^2]
GAMMA_P = 9.8321849378                   #: normal gravity at the poles [m/s^2]
SOMIGLIANA_K = 0.00193185265241          #: Somigliana constant k = b gamma_p/(a gamma_e) - 1 (published)
#: m = omega^2 a^2 b / GM = 0.00344978650684 [-]
WGS84_M = OMEGA_IE ** 2 * WGS84_A ** 2 * WGS84_B / WGS84_GM

#: Earth rate omg_IE_E: angular velocity of E relative to inertial space, in E [rad/s].
#: In NavLab E axes the rotation axis is x.  Treat as read-only.
omg_IE_E = np.array([OMEGA_IE, 0.0, 0.0])
omg_IE_E.setflags(write=False)


def radii_of_curvature(sin2_lat):
    """Radii of curvature of the WGS-84 ellipsoid (reference section 3).

    Parameters
    ----------
    sin2_lat : float or array_like
        sin^2 of the geodetic latitude [-] (for an n-vector in NavLab E axes this is
        ``n_E[..., 0]**2``).

    Returns
    -------
    R_M : float or ndarray
        Meridian radius of curvature (north direction) ``a(1-e2)/(1-e2 sin^2 lat)^1.5`` [m], the
        shape of ``sin2_lat``.
    R_N : float or ndarray
        Prime-vertical radius of curvature (east direction) ``a/sqrt(1-e2 sin^2 lat)`` [m].

    Examples
    --------
    At the equator ``R_N = a`` and ``R_M = a(1 - e2)``; at the poles both are ``a^2/b``:

    >>> R_M, R_N = radii_of_curvature(np.array([0.0, 1.0]))
    >>> print(R_M.round(4), R_N.round(4))
    [6335439.3273 6399593.6258] [6378137.     6399593.6258]
    """
    s2 = np.asarray(sin2_lat, dtype=float)
    W2 = 1.0 - WGS84_E2 * s2
    R_N = WGS84_A / np.sqrt(W2)
    R_M = R_N * (1.0 - WGS84_E2) / W2
    return R_M, R_N


def normal_gravity(sin2_lat, z):
    """Magnitude of WGS-84 normal gravity (gravitation + centrifugal) along the ellipsoid normal.

    ``g_N = [0, 0, gamma]`` in NED (and in L, which shares the down axis).  Somigliana's formula
    ``gamma0 = gamma_e (1 + k sin^2 lat)/sqrt(1 - e2 sin^2 lat)`` with the TR8350.2 height series
    ``gamma = gamma0 [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2/a^2]``, ``h = -z``
    (reference section 3, TR8350.2 eqs. 4-1 and 4-3).

    Below the ellipsoid (``z > 0``, an AUV under water) the series simply extrapolates the free-air
    gradient: the real gravity inside the Earth differs by about 1e-6 |h| m/s^2 per metre of depth
    (the mass above is ignored), which is acceptable for AUV depths.

    Parameters
    ----------
    sin2_lat : float or array_like
        sin^2 of the geodetic latitude [-].
    z : float or array_like
        Depth below the ellipsoid (positive down) [m], broadcast with ``sin2_lat``.

    Returns
    -------
    gamma : float or ndarray
        Normal gravity magnitude [m/s^2], the broadcast shape.

    Examples
    --------
    TR8350.2's values at latitudes 0, 30, 45, 60 and 90 deg, on the ellipsoid and 1000 m above
    it:

    >>> sin2_lat = np.sin(np.deg2rad([0.0, 30.0, 45.0, 60.0, 90.0])) ** 2
    >>> print(" ".join(f"{g:.10f}" for g in normal_gravity(sin2_lat, 0.0)))
    9.7803253359 9.7932472692 9.8061977694 9.8191769531 9.8321849379
    >>> print(" ".join(f"{g:.10f}" for g in normal_gravity(sin2_lat, -1000.0)))
    9.7772383665 9.7901613693 9.8031129436 9.8160932060 9.8291022740
    """
    s2 = np.asarray(sin2_lat, dtype=float)
    h = -np.asarray(z, dtype=float)
    gamma0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - WGS84_E2 * s2)
    series = (1.0 - (2.0 / WGS84_A) * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * s2) * h
              + 3.0 * h * h / WGS84_A ** 2)
    return gamma0 * series


def omg_EL_L(R_EL, v_EB_L, z):
    """Transport rate omg_EL_L of the wander-azimuth frame, singularity free (also at the poles).

    Computed from R_EL directly, without extracting latitude or wander azimuth.  With
    ``rho_N = 1/(R_N+h)``, ``rho_M = 1/(R_M+h)`` and ``p = R_EL[0, :]`` (the polar axis in L):
    ``rho_N - rho_M = c cos^2(lat)`` with ``c = -a e2 / (W^3 (R_N+h)(R_M+h))``, and the unnormalised
    north/east directions in L are ``[p_x, p_y]`` / ``[-p_y, p_x]`` (length cos(lat)), so

    ``omg_x =  rho_N v_y - c p_y (p_x v_x + p_y v_y)``,
    ``omg_y = -rho_N v_x + c p_x (p_x v_x + p_y v_y)``, ``omg_z = 0``.

    This equals the reference formula (section 3)
    ``[wx; wy] = R2(alpha)^T [[0, rho_N], [-rho_M, 0]] R2(alpha) [vx; vy]``.

    Parameters
    ----------
    R_EL : (N, 3, 3) or (3, 3) array_like
        Rotation matrix from L to E (NavLab E axes) [-].
    v_EB_L : (N, 3) or (3,) array_like
        Velocity of B relative to E, decomposed in L [m/s].
    z : (N,) array_like or float
        Depth (positive down) [m].

    Returns
    -------
    omg_EL_L : (N, 3) or (3,) ndarray
        Angular velocity of L relative to E, decomposed in L [rad/s]; z component 0.

    Examples
    --------
    At lat = lon = 0 with wander azimuth 0 (``R_EL = I``), 100 m/s north and 100 m/s east on the
    ellipsoid: ``[v_E/R_N, -v_N/R_M, 0]`` with the equator's radii:

    >>> omg_EL_L(np.eye(3), [100.0, 100.0, 0.0], 0.0)
    array([ 1.56785594e-05, -1.57842250e-05,  0.00000000e+00])
    >>> print(f"{100.0 / WGS84_A:.8e} {-100.0 / (WGS84_A * (1.0 - WGS84_E2)):.8e}")
    1.56785594e-05 -1.57842250e-05
    """
    R = np.asarray(R_EL, dtype=float)
    v = np.asarray(v_EB_L, dtype=float)
    h = -np.asarray(z, dtype=float)
    px, py, nx = R[..., 0, 0], R[..., 0, 1], -R[..., 0, 2]
    s2 = nx * nx
    W2 = 1.0 - WGS84_E2 * s2
    W = np.sqrt(W2)
    R_N = WGS84_A / W
    R_M = R_N * (1.0 - WGS84_E2) / W2
    rho_N = 1.0 / (R_N + h)
    c = -WGS84_A * WGS84_E2 / (W2 * W * (R_N + h) * (R_M + h))
    vx, vy = v[..., 0], v[..., 1]
    vn = c * (px * vx + py * vy)
    out = np.zeros(np.broadcast_shapes(R.shape[:-1], v.shape))
    out[..., 0] = rho_N * vy - py * vn
    out[..., 1] = -rho_N * vx + px * vn
    return out


def omg_EL_L_from_wa(v_EB_L, lat, wa, z):
    """Transport rate from latitude and wander azimuth (reference section 3; singular only via lat).

    ``[wx; wy] = R2(wa)^T [[0, 1/(R_N+h)], [-1/(R_M+h), 0]] R2(wa) [vx; vy]``, ``wz = 0``, with
    ``R2(a) = [[cos a, -sin a], [sin a, cos a]]`` and ``h = -z``.  Used to test :func:`omg_EL_L`.

    Parameters
    ----------
    v_EB_L : (N, 3) or (3,) array_like
        Velocity of B relative to E, decomposed in L [m/s].
    lat : (N,) array_like or float
        Geodetic latitude [rad].
    wa : (N,) array_like or float
        Wander azimuth angle (north to L x, about L z) [rad].
    z : (N,) array_like or float
        Depth (positive down) [m].  ``lat``, ``wa`` and ``z`` broadcast over N.

    Returns
    -------
    omg_EL_L : (N, 3) or (3,) ndarray
        Angular velocity of L relative to E, decomposed in L [rad/s]; z component 0.
    """
    v = np.asarray(v_EB_L, dtype=float)
    lat = np.asarray(lat, dtype=float)
    wa = np.asarray(wa, dtype=float)
    h = -np.asarray(z, dtype=float)
    R_M, R_N = radii_of_curvature(np.sin(lat) ** 2)
    ca, sa = np.cos(wa), np.sin(wa)
    vN = ca * v[..., 0] - sa * v[..., 1]
    vE = sa * v[..., 0] + ca * v[..., 1]
    wN = vE / (R_N + h)
    wE = -vN / (R_M + h)
    out = np.zeros(np.broadcast_shapes(v.shape, np.shape(wN) + (3,)))
    out[..., 0] = ca * wN + sa * wE
    out[..., 1] = -sa * wN + ca * wE
    return out
