"""navlab.core.earth against TR8350.2 published values, the nvector package and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.core import earth
from navlab.core import nvector as nl

nv = pytest.importorskip("nvector")
R_Ee = nv.E_rotation("E")


def test_constants_published():
    assert earth.WGS84_B == pytest.approx(6356752.314245179, rel=1e-15)
    assert earth.WGS84_E2 == pytest.approx(6.69437999014e-3, rel=1e-11)
    assert earth.WGS84_M == pytest.approx(0.00344978650684, rel=1e-11)
    # Somigliana k = b gamma_p / (a gamma_e) - 1 (TR8350.2 eq. 4-2), to the published digits
    k = earth.WGS84_B * earth.GAMMA_P / (earth.WGS84_A * earth.GAMMA_E) - 1.0
    assert k == pytest.approx(earth.SOMIGLIANA_K, abs=1e-11)
    assert earth.WGS84_B == pytest.approx(nv.polar_radius(earth.WGS84_A, earth.WGS84_F), rel=1e-15)
    assert np.array_equal(earth.omg_IE_E, [7.292115e-5, 0, 0])
    assert not earth.omg_IE_E.flags.writeable


GRAVITY_TABLE = [  # lat deg, gamma(h=0), gamma(h=1000 m)  (reference section 3)
    (0, 9.7803253359, 9.7772383665),
    (30, 9.7932472692, 9.7901613693),
    (45, 9.8061977694, 9.8031129436),
    (60, 9.8191769531, 9.8160932060),
    (90, 9.8321849379, 9.8291022740),
]


def test_normal_gravity_table():
    lat = np.deg2rad([r[0] for r in GRAVITY_TABLE])
    s2 = np.sin(lat) ** 2
    g0 = earth.normal_gravity(s2, 0.0)
    g1 = earth.normal_gravity(s2, -1000.0)
    assert np.max(np.abs(g0 - [r[1] for r in GRAVITY_TABLE])) < 1e-9
    assert np.max(np.abs(g1 - [r[2] for r in GRAVITY_TABLE])) < 1e-9
    # Somigliana end points are the defining constants
    assert earth.normal_gravity(0.0, 0.0) == pytest.approx(earth.GAMMA_E, abs=1e-12)
    assert earth.normal_gravity(1.0, 0.0) == pytest.approx(earth.GAMMA_P, abs=2e-10)


def test_normal_gravity_free_air_gradient_and_depth():
    s2 = np.sin(np.deg2rad(45.0)) ** 2
    z = np.array([-10.0, 0.0, 10.0, 6000.0])
    g = earth.normal_gravity(s2, z)
    grad = (g[0] - g[2]) / 20.0  # d gamma / dh
    assert grad == pytest.approx(-3.086e-6, rel=2e-3)  # textbook free-air gradient
    assert g[3] > g[1]  # below the surface the series extrapolates the gradient
    assert earth.normal_gravity(np.full(5, s2), np.zeros(5)).shape == (5,)


def test_radii_against_geometry_from_oracle():
    lat = np.deg2rad(np.array([-89.0, -60.0, -10.0, 0.0, 20.0, 45.0, 80.0]))
    R_M, R_N = earth.radii_of_curvature(np.sin(lat) ** 2)
    # prime vertical: distance to the polar axis / cos(lat)
    p = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat, 0.3 * np.ones_like(lat), R_Ee), R_Ee=R_Ee)
    assert np.allclose(R_N, np.hypot(p[1], p[2]) / np.cos(lat), rtol=1e-14)
    # meridian: arc length per radian of latitude (central chord, error ~ d^2/24)
    d = 1e-5
    pp = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat + d, 0.3 * np.ones_like(lat), R_Ee), R_Ee=R_Ee)
    pm = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(lat - d, 0.3 * np.ones_like(lat), R_Ee), R_Ee=R_Ee)
    assert np.allclose(R_M, np.linalg.norm(pp - pm, axis=0) / (2 * d), rtol=1e-9)


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    lat = np.arcsin(rng.uniform(-0.999, 0.999, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    wa = rng.uniform(-np.pi, np.pi, n)
    v = rng.normal(0, 5, (n, 3))
    z = rng.uniform(-1e4, 6e3, n)
    return lat, lon, wa, v, z


def test_transport_rate_singular_free_equals_alpha_formula():
    lat, lon, wa, v, z = _random_states(5000, 4)
    R_EL = nv.n_E_and_wa2R_EL(nv.lat_lon2n_E(lat, lon, R_Ee), wa, R_Ee).transpose(2, 0, 1)
    w = earth.omg_EL_L(R_EL, v, z)
    w_ref = earth.omg_EL_L_from_wa(v, lat, wa, z)
    rel = np.linalg.norm(w - w_ref, axis=1) / np.linalg.norm(w_ref, axis=1)
    assert np.max(rel) < 2e-15
    assert np.all(w[:, 2] == 0.0)


def test_transport_rate_against_finite_difference_of_oracle_R_EN():
    """Horizontal N-frame rotation rate from differentiating nvector's R_EN along a path."""
    lat, lon, _, v, z = _random_states(50, 5)
    v[:, 2] = 0.0  # level path
    n0 = nv.lat_lon2n_E(lat, lon, R_Ee)
    R_EN0 = nv.n_E2R_EN(n0, R_Ee).transpose(2, 0, 1)
    p0 = nv.n_EB_E2p_EB_E(n0, depth=z, R_Ee=R_Ee).T
    v_E = np.einsum("nij,nj->ni", R_EN0, v)
    dt = 1.0
    R = []
    for s in (-dt, dt):
        n_s, _ = nv.p_EB_E2n_EB_E((p0 + s * v_E).T, R_Ee=R_Ee)
        R.append(nv.n_E2R_EN(n_s, R_Ee).transpose(2, 0, 1))
    Omega = np.swapaxes(R_EN0, 1, 2) @ (R[1] - R[0]) / (2 * dt)  # [omg_EN_N]x
    w_fd = np.stack((Omega[:, 2, 1], Omega[:, 0, 2]), axis=1)
    w = earth.omg_EL_L(R_EN0, v, z)[:, :2]  # wander azimuth 0: L = N
    assert np.max(np.abs(w - w_fd) / np.abs(w).max(axis=1, keepdims=True)) < 1e-7


def test_transport_rate_at_and_near_poles():
    v = np.array([3.0, -4.0, 1.0])
    for sign in (1.0, -1.0):
        for wa in (0.0, 1.2, -3.0):
            R_pole = nl.n_E_and_wa2R_EL(np.array([sign, 0.0, 0.0]), wa)
            w = earth.omg_EL_L(R_pole, v, 100.0)
            assert np.all(np.isfinite(w))
            R_M, R_N = earth.radii_of_curvature(1.0)
            assert R_M == pytest.approx(R_N, rel=1e-15)
            rho = 1.0 / (R_N - 100.0)
            assert np.allclose(w, [rho * v[1], -rho * v[0], 0.0], rtol=1e-15, atol=0)
            # continuity: a point 1e-7 rad from the pole, same L orientation limit
            n_near = nl.lat_long2n_E(sign * (np.pi / 2 - 1e-7), 0.0)
            w_near = earth.omg_EL_L(nl.n_E_and_wa2R_EL(n_near, wa), v, 100.0)
            assert np.max(np.abs(w_near - w)) < 1e-13 * np.abs(w).max()


def test_earth_rate_in_N():
    lat = np.deg2rad(np.array([-90.0, -33.0, 0.0, 59.9, 90.0]))
    R_EN = nv.n_E2R_EN(nv.lat_lon2n_E(lat, 0.7 * np.ones_like(lat), R_Ee), R_Ee)
    w_N = np.einsum("jin,j->ni", R_EN, earth.omg_IE_E)
    ref = np.stack((earth.OMEGA_IE * np.cos(lat), 0 * lat, -earth.OMEGA_IE * np.sin(lat)), axis=1)
    assert np.max(np.abs(w_N - ref)) < 1e-20
