"""navlab.core.rotation against the nvector package, scipy and published values."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from navlab.core import nvector as nl
from navlab.core import rotation as rot

nv = pytest.importorskip("nvector")
R_Ee = nv.E_rotation("E")

RNG = np.random.default_rng(11)
N = 3000
Z, Y, X = (RNG.uniform(-np.pi, np.pi, N), RNG.uniform(-np.pi / 2, np.pi / 2, N),
           RNG.uniform(-np.pi, np.pi, N))


def test_zyx_xyz_match_oracle():
    R = rot.zyx2R(Z, Y, X)
    assert R.shape == (N, 3, 3)
    assert np.max(np.abs(R - nv.zyx2R(Z, Y, X).transpose(2, 0, 1))) < 1e-15
    Rx = rot.xyz2R(X, Y, Z)
    assert np.max(np.abs(Rx - nv.xyz2R(X, Y, Z).transpose(2, 0, 1))) < 1e-15
    for got, ref in zip(rot.R2zyx(R), nv.R2zyx(R.transpose(1, 2, 0))):
        assert np.max(np.abs(got - ref)) < 1e-12
    for got, ref in zip(rot.R2xyz(Rx), nv.R2xyz(Rx.transpose(1, 2, 0))):
        assert np.max(np.abs(got - ref)) < 1e-12
    z, y, x = rot.R2zyx(R)
    assert np.max(np.abs(rot.zyx2R(z, y, x) - R)) < 1e-14


def test_zyx_against_scipy_and_reference():
    R = rot.zyx2R(Z[:50], Y[:50], X[:50])
    ref = Rotation.from_euler("ZYX", np.c_[Z[:50], Y[:50], X[:50]]).as_matrix()
    assert np.max(np.abs(R - ref)) < 1e-15
    R = rot.zyx2R(*np.deg2rad([10.0, 20.0, 30.0]))
    assert np.allclose(R, [[0.925416578398, 0.018028311236, 0.37852230637],
                           [0.163175911167, 0.882564119259, -0.44096961053],
                           [-0.342020143326, 0.469846310393, 0.813797681349]], atol=1e-11)


def test_gimbal_lock_is_finite_and_consistent():
    for pitch in (np.pi / 2, -np.pi / 2):
        R = rot.zyx2R(0.7, pitch, 0.2)
        z, y, x = rot.R2zyx(R)
        assert x == 0.0 and abs(abs(y) - np.pi / 2) < 1e-15
        assert np.max(np.abs(rot.zyx2R(z, y, x) - R)) < 1e-14


def test_rotvec2R_matches_expm_and_scipy():
    phi = RNG.normal(size=(N, 3))
    phi *= (RNG.uniform(0, np.pi, N) / np.linalg.norm(phi, axis=1))[:, None]
    R = rot.rotvec2R(phi)
    assert np.max(np.abs(R - Rotation.from_rotvec(phi).as_matrix())) < 1e-14
    for k in range(0, N, 300):
        assert np.max(np.abs(R[k] - scipy.linalg.expm(rot.skew(phi[k])))) < 1e-14
    assert np.max(np.abs(rot.R2rotvec(R) - phi)) < 1e-12


def test_rotvec_tiny_and_near_pi():
    for t in (0.0, 1e-300, 1e-12, 1e-8, 1e-5, 1e-4, 1.0001e-4, 1e-3):
        R = rot.rotvec2R([t, 0.0, 0.0])
        assert R[2, 1] == pytest.approx(np.sin(t), rel=2e-16, abs=1e-320)
        assert R[1, 1] == pytest.approx(np.cos(t), rel=2e-16)
        assert np.max(np.abs(R @ R.T - np.eye(3))) < 4e-16
        back = rot.R2rotvec(R)
        assert back[0] == pytest.approx(t, rel=1e-12, abs=1e-320)
    u = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    for t in (np.pi - 1e-3, np.pi - 1e-8, np.pi - 1e-12, np.pi):
        R = Rotation.from_rotvec(t * u).as_matrix()
        back = rot.R2rotvec(R)
        if t == np.pi:
            assert np.allclose(np.abs(back @ u), np.pi, atol=1e-12)
        else:
            assert np.max(np.abs(back - t * u)) < 1e-12
        assert np.max(np.abs(rot.rotvec2R(back) - R)) < 1e-14
    assert rot.R2rotvec(np.eye(3)).tolist() == [0.0, 0.0, 0.0]
    # tiny general-axis vectors: off-diagonal elements relative to scipy (quaternion route)
    phi = RNG.normal(size=(200, 3)) * 10.0 ** RNG.uniform(-12, -3, (200, 1))
    R = rot.rotvec2R(phi)
    ref = Rotation.from_rotvec(phi).as_matrix()
    off = ~np.eye(3, dtype=bool)
    rel = np.abs(R - ref)[:, off] / np.linalg.norm(phi, axis=1)[:, None]
    assert np.max(rel) < 1e-15
    assert np.max(np.abs(rot.R2rotvec(R) - phi) / np.linalg.norm(phi, axis=1)[:, None]) < 1e-12


def test_orthonormalize_is_polar_factor():
    R = rot.rotvec2R(RNG.normal(size=(20, 3)))
    Rp = R + 1e-4 * RNG.normal(size=R.shape)
    Q = rot.orthonormalize(Rp)
    for k in range(20):
        Up, _ = scipy.linalg.polar(Rp[k])
        assert np.max(np.abs(Q[k] - Up)) < 1e-14
    assert np.max(np.abs(Q @ np.swapaxes(Q, 1, 2) - np.eye(3))) < 4e-15


def test_wrap():
    a = np.array([0.0, -0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 2 * np.pi, 1e-20, -1e-20,
                  7.5, -7.5, 1e6, np.nextafter(-np.pi, 0), np.nextafter(-np.pi, -4)])
    w = rot.wrap_pi(a)
    assert np.all((w > -np.pi) & (w <= np.pi))
    assert np.allclose(np.exp(1j * w), np.exp(1j * a), atol=1e-9)
    assert w[2] == np.pi and w[3] == np.pi and w[7] == 1e-20 and w[-2] == a[-2]
    w2 = rot.wrap_2pi(a)
    assert np.all((w2 >= 0) & (w2 < 2 * np.pi))
    assert np.allclose(np.exp(1j * w2), np.exp(1j * a), atol=1e-9)
    assert w2[0] == 0.0 and w2[6] == 0.0 and w2[2] == np.pi
    x = RNG.uniform(-100, 100, 10000)
    assert np.max(np.abs(np.angle(np.exp(1j * (rot.wrap_pi(x) - x))))) < 1e-13


def test_rpy_north_against_oracle():
    n = 500
    lat = np.arcsin(RNG.uniform(-0.99, 0.99, n))
    lon = RNG.uniform(-np.pi, np.pi, n)
    wa = RNG.uniform(-np.pi, np.pi, n)
    roll, pitch, yaw = X[:n], 0.99 * Y[:n], Z[:n]
    n_E = nl.lat_long2n_E(lat, lon)
    R_EN = nv.n_E2R_EN(n_E.T, R_Ee).transpose(2, 0, 1)
    R_EL = nv.n_E_and_wa2R_EL(n_E.T, wa, R_Ee).transpose(2, 0, 1)
    R_NB = nv.zyx2R(yaw, pitch, roll).transpose(2, 0, 1)
    R_LB = np.swapaxes(R_EL, 1, 2) @ R_EN @ R_NB
    r2, p2, y2 = rot.R_LB_and_wa2rpy_north(R_LB, wa)
    assert np.max(np.abs(r2 - roll)) < 1e-12
    assert np.max(np.abs(p2 - pitch)) < 1e-12
    assert np.max(np.abs(y2 - yaw)) < 1e-12
    assert np.all((y2 > -np.pi) & (y2 <= np.pi))
    assert np.max(np.abs(rot.rpy_north_and_wa2R_LB(roll, pitch, yaw, wa) - R_LB)) < 1e-14


def test_skew():
    a, b = RNG.normal(size=(2, 10, 3))
    assert np.allclose(np.einsum("nij,nj->ni", rot.skew(a), b), np.cross(a, b), atol=1e-15)


angles = st.floats(-np.pi, np.pi)


@settings(max_examples=300, deadline=None)
@given(angles, st.floats(-np.pi / 2 + 1e-6, np.pi / 2 - 1e-6), angles)
def test_zyx_xyz_round_trip_property(z, y, x):
    R = rot.zyx2R(z, y, x)
    z2, y2, x2 = rot.R2zyx(R)
    assert np.max(np.abs(rot.zyx2R(z2, y2, x2) - R)) < 1e-14
    assert abs(y2 - y) < 1e-9
    R = rot.xyz2R(x, y, z)
    assert np.max(np.abs(rot.xyz2R(*rot.R2xyz(R)) - R)) < 1e-14


@settings(max_examples=500, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.floats(0, np.pi))
def test_rotvec_round_trip_property(v, t):
    v = np.array(v)
    if np.linalg.norm(v) < 1e-3:
        return
    phi = t * v / np.linalg.norm(v)
    R = rot.rotvec2R(phi)
    assert np.max(np.abs(R @ R.T - np.eye(3))) < 4e-15
    back = rot.R2rotvec(R)
    assert np.max(np.abs(rot.rotvec2R(back) - R)) < 1e-14
    if t < np.pi - 1e-6:
        assert np.max(np.abs(back - phi)) < 1e-10
