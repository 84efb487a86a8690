"""navlab.core.nvector against FFI's nvector package (oracle, R_Ee = identity) and published values."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.core import nvector as nl

nv = pytest.importorskip("nvector")
R_Ee = nv.E_rotation("E")


def test_oracle_axes_are_navlab_axes():
    assert np.array_equal(R_Ee, np.eye(3))


def _points(n, seed):
    """Random points incl. both poles, the date line, depth to 6000 km, height to 1e7 m."""
    rng = np.random.default_rng(seed)
    lat = np.arcsin(rng.uniform(-1, 1, n))
    lon = rng.uniform(-np.pi, np.pi, n)
    lat[:4] = [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-12]
    lon[4:8] = [np.pi, -np.pi, np.pi - 1e-12, -np.pi + 1e-12]
    z = np.concatenate((rng.uniform(-1e7, 6e6, n // 2), rng.uniform(-1e4, 1e4, n - n // 2)))
    z[8:10] = [6e6, -1e7]
    return lat, lon, z


LAT, LON, Z = _points(4000, 1)
N_E = nl.lat_long2n_E(LAT, LON)


def test_lat_long2n_E_matches_oracle():
    ref = nv.lat_lon2n_E(LAT, LON, R_Ee).T
    assert N_E.shape == (len(LAT), 3)
    assert np.max(np.abs(N_E - ref)) < 1e-15
    assert np.allclose(nl.long_lat2n_E(LON, LAT), N_E, rtol=0, atol=0)


def test_n_E2lat_long_matches_oracle():
    lat, lon = nl.n_E2lat_long(N_E)
    lat_r, lon_r = nv.n_E2lat_lon(N_E.T, R_Ee)
    assert np.max(np.abs(lat - lat_r)) < 1e-12
    not_pole = np.cos(LAT) > 1e-6
    dlon = np.angle(np.exp(1j * (lon - lon_r)))
    assert np.max(np.abs(dlon[not_pole])) < 1e-12
    assert np.max(np.abs(lat - LAT)) < 1e-15
    assert np.all((lon > -np.pi) & (lon <= np.pi))
    lon2, lat2 = nl.n_E2long_lat(N_E)
    assert np.array_equal(lon2, lon) and np.array_equal(lat2, lat)


def test_exact_poles():
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    lat, lon = nl.n_E2lat_long(n)
    assert np.array_equal(lat, [np.pi / 2, -np.pi / 2]) and np.array_equal(lon, [0.0, 0.0])
    R = nl.n_E2R_EN(n)
    assert np.all(np.isfinite(R))
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-15)
    # limit along the 0 meridian (module convention)
    near = nl.n_E2R_EN(nl.lat_long2n_E([np.pi / 2 - 1e-9, -np.pi / 2 + 1e-9], 0.0))
    assert np.max(np.abs(R - near)) < 1e-8
    assert np.allclose(R, nv.n_E2R_EN(n.T, R_Ee).transpose(2, 0, 1), atol=1e-15)


def test_n_E2R_EN_matches_oracle():
    ref = nv.n_E2R_EN(N_E.T, R_Ee).transpose(2, 0, 1)
    assert np.max(np.abs(nl.n_E2R_EN(N_E) - ref)) < 1e-12


def test_R_EL_matches_oracle_and_round_trips():
    rng = np.random.default_rng(2)
    wa = rng.uniform(-np.pi, np.pi, len(LAT))
    R_EL = nl.n_E_and_wa2R_EL(N_E, wa)
    ok = np.cos(LAT) > 1e-6  # oracle goes via lat/long, undefined at the poles
    ref = nv.n_E_and_wa2R_EL(N_E[ok].T, wa[ok], R_Ee).transpose(2, 0, 1)
    assert np.max(np.abs(R_EL[ok] - ref)) < 1e-12
    n_back, wa_back = nl.R_EL2n_E_and_wa(R_EL)
    assert np.max(np.abs(n_back - N_E)) < 1e-15
    assert np.max(np.abs(np.angle(np.exp(1j * (wa_back - wa)))[ok])) < 1e-10
    assert np.max(np.abs(nl.n_E_and_wa2R_EL(n_back, wa_back) - R_EL)) < 1e-14
    assert np.allclose(nv.R_EL2n_E(R_EL[ok].transpose(1, 2, 0)).T, N_E[ok], atol=1e-15)


def test_R_EL_exact_pole_round_trip():
    for n in ([1.0, 0, 0], [-1.0, 0, 0]):
        for wa in (0.0, 1.0, -2.5, np.pi):
            R = nl.n_E_and_wa2R_EL(np.array(n), wa)
            n2, wa2 = nl.R_EL2n_E_and_wa(R)
            assert np.allclose(n2, n, atol=0)
            assert abs(np.angle(np.exp(1j * (wa2 - wa)))) < 1e-15
            assert np.max(np.abs(nl.n_E_and_wa2R_EL(n2, wa2) - R)) < 1e-15


def test_n_EB_E2p_EB_E_matches_oracle():
    p = nl.n_EB_E2p_EB_E(N_E, Z)
    ref = nv.n_EB_E2p_EB_E(N_E.T, depth=Z, R_Ee=R_Ee).T
    assert np.max(np.abs(p - ref)) < 1e-6


def test_p_EB_E2n_EB_E_matches_oracle_and_round_trips():
    p = nv.n_EB_E2p_EB_E(N_E.T, depth=Z, R_Ee=R_Ee).T
    n, z = nl.p_EB_E2n_EB_E(p)
    n_r, z_r = nv.p_EB_E2n_EB_E(p.T, R_Ee=R_Ee)
    assert np.max(np.abs(n - n_r.T)) < 1e-12
    assert np.max(np.abs(z - z_r.ravel())) < 1e-6
    assert np.max(np.abs(n - N_E)) < 1e-12
    assert np.max(np.abs(z - Z)) < 1e-6


def test_p_AB_N_matches_oracle():
    rng = np.random.default_rng(3)
    idx = rng.permutation(len(LAT))
    nA, nB, zA, zB = N_E, N_E[idx], Z, Z[idx]
    ok = np.cos(LAT) > 1e-6  # oracle's N at A needs a defined east direction
    p = nl.n_EA_E_and_n_EB_E2p_AB_N(nA, nB, zA, zB)
    ref = nv.n_EA_E_and_n_EB_E2p_AB_N(nA[ok].T, nB[ok].T, zA[ok], zB[ok], R_Ee=R_Ee).T
    assert np.max(np.abs(p[ok] - ref)) < 1e-6


def test_reference_values():
    r = nl.rad
    assert np.allclose(nl.lat_long2n_E(r(1), r(2)),
                       [0.01745240643728351, 0.03489418134011367, -0.9992386149554826],
                       rtol=0, atol=1e-16)
    assert np.allclose(nl.lat_long2n_E(0, 0), [0, 0, -1], atol=1e-16)
    assert np.allclose(nl.lat_long2n_E(0, r(90)), [0, 1, 0], atol=1e-16)
    assert np.allclose(nl.lat_long2n_E(r(90), 0), [1, 0, 0], atol=1e-16)
    p = nl.n_EB_E2p_EB_E(nl.lat_long2n_E(r(1), r(2)), -3.0)
    assert np.allclose(p, [110568.82718178593, 222560.20067473652, -6373290.277218279],
                       rtol=0, atol=1e-8)
    R_EL = nl.n_E_and_wa2R_EL(nl.lat_long2n_E(r(1), r(2)), r(3))
    ref = [[0.9984774386394599, -0.05232798522331314, -0.01745240643728351],
           [0.05169582911480919, 0.9980530734188116, -0.03489418134011366],
           [0.019244370088830134, 0.03393883618707352, 0.9992386149554826]]
    assert np.allclose(R_EL, ref, rtol=0, atol=1e-15)
    p_AB_N = nl.n_EA_E_and_n_EB_E2p_AB_N(nl.lat_long2n_E(r(1), r(2)),
                                         nl.lat_long2n_E(r(4), r(5)), 3.0, 6.0)
    assert np.allclose(p_AB_N, [331730.23478089, 332997.87498927, 17404.27136194],
                       rtol=0, atol=1e-7)


def test_unit_and_degrees():
    v = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    u = nl.unit(v)
    assert np.allclose(u[0], [0.6, 0.8, 0.0]) and np.all(np.isnan(u[1]))
    assert nl.deg(nl.rad(123.0)) == pytest.approx(123.0, rel=1e-15)
    assert nl.rad(180.0) == np.pi


@settings(max_examples=300, deadline=None)
@given(st.floats(-np.pi / 2, np.pi / 2), st.floats(-np.pi, np.pi),
       st.floats(-1e7, 6e6))
def test_round_trip_property(lat, lon, z):
    n = nl.lat_long2n_E(lat, lon)
    lat2, lon2 = nl.n_E2lat_long(n)
    assert abs(lat2 - lat) < 1e-15
    if np.cos(lat) > 1e-9:
        assert abs(np.angle(np.exp(1j * (lon2 - lon)))) < 1e-15 / np.cos(lat) + 1e-15
    n3, z3 = nl.p_EB_E2n_EB_E(nl.n_EB_E2p_EB_E(n, z))
    assert np.max(np.abs(n3 - n)) < 1e-13
    assert abs(z3 - z) < 1e-6
