"""navlab.core.kernels (numba) against numpy/scipy and the vectorised navlab versions (1e-15)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from navlab.core import earth, kernels as k, linalg_jit as la, nvector as nl, rotation as rot

RNG = np.random.default_rng(21)


def test_vector_matrix_kernels():
    out = np.empty(3)
    M = np.empty((3, 3))
    for _ in range(50):
        a, b = RNG.normal(size=(2, 3))
        A, B = RNG.normal(size=(2, 3, 3))
        assert np.allclose(k.cross3(a, b, out), np.cross(a, b), rtol=1e-15, atol=1e-15)
        assert k.dot3(a, b) == pytest.approx(a @ b, rel=1e-14, abs=1e-15)
        assert k.norm3(a) == pytest.approx(np.linalg.norm(a), rel=1e-15)
        assert np.allclose(k.matvec3(A, a, out), A @ a, rtol=1e-15, atol=1e-15)
        assert np.allclose(k.mattvec3(A, a, out), A.T @ a, rtol=1e-15, atol=1e-15)
        assert np.allclose(k.mat3mul(A, B, M), A @ B, rtol=1e-15, atol=1e-15)
        assert np.allclose(k.mat3tmul(A, B, M), A.T @ B, rtol=1e-15, atol=1e-15)
        assert np.allclose(k.skew_jit(a, M) @ b, np.cross(a, b), atol=1e-15)
        assert np.array_equal(k.add3(a, b, out), a + b)
        assert np.array_equal(k.sub3(a, b, out), a - b)
        assert np.allclose(k.axpy3(0.3, a, b, out), 0.3 * a + b, atol=1e-15)
    # in-place aliasing allowed for the vector kernels
    a, b = RNG.normal(size=(2, 3))
    ref = np.cross(a, b)
    assert np.allclose(k.cross3(a, b, a), ref, atol=1e-15)


def test_expm_skew_against_scipy_and_numpy_version():
    R = np.empty((3, 3))
    for _ in range(200):
        phi = RNG.normal(size=3)
        phi *= RNG.uniform(0, np.pi) / np.linalg.norm(phi)
        k.expm_skew_jit(phi, R)
        assert np.max(np.abs(R - scipy.linalg.expm(rot.skew(phi)))) < 5e-15  # expm round-off
        assert np.max(np.abs(R - Rotation.from_rotvec(phi).as_matrix())) < 2e-15
        assert np.max(np.abs(R - rot.rotvec2R(phi))) < 1e-15
        assert np.array_equal(k.rotvec2R_jit(phi, np.empty((3, 3))), R)
    for t in (0.0, 1e-200, 1e-10, 1e-5, 9.9e-5, 1.01e-4, 1e-2):
        phi = t * np.array([0.6, -0.8, 0.0])
        k.expm_skew_jit(phi, R)
        ref = Rotation.from_rotvec(phi).as_matrix()
        assert np.max(np.abs(R - ref)) <= max(1e-16 * t, 1e-300) + 2.3e-16
        assert R[2, 0] == pytest.approx(0.8 * np.sin(t), rel=1e-15, abs=1e-310)


def test_R2rotvec_jit_equals_numpy_version():
    out = np.empty(3)
    u = np.array([0.3, -0.4, 0.866])
    u /= np.linalg.norm(u)
    angles = np.r_[RNG.uniform(0, np.pi, 200), 0.0, 1e-12, 1e-5, 2.094, 2.095,
                   np.pi - 1e-9, np.pi - 1e-14]
    for t in angles:
        R = Rotation.from_rotvec(t * u).as_matrix()
        k.R2rotvec_jit(R, out)
        assert np.max(np.abs(out - rot.R2rotvec(R))) < 1e-15
        assert np.max(np.abs(out - t * u)) < 1e-12 + 1e-15 * t


def test_orthonormalize_jit_is_polar_factor():
    for eps in (1e-12, 1e-8, 1e-6):
        R0 = Rotation.random(random_state=int(1e6 * eps) + 1).as_matrix()
        Rp = R0 + eps * RNG.normal(size=(3, 3))
        R = Rp.copy()
        k.orthonormalize_jit(R)
        assert np.max(np.abs(R.T @ R - np.eye(3))) < 1e-15
        assert np.max(np.abs(R - scipy.linalg.polar(Rp)[0])) < 1e-15 + eps ** 2 * 10


def test_zyx2R_jit_equals_numpy_version():
    R = np.empty((3, 3))
    for _ in range(50):
        z, y, x = RNG.uniform(-np.pi, np.pi, 3)
        assert np.max(np.abs(k.zyx2R_jit(z, y, x, R) - rot.zyx2R(z, y, x))) < 1e-16


def test_earth_kernels_equal_numpy_versions():
    s2 = RNG.uniform(0, 1, 500)
    z = RNG.uniform(-1e4, 6e3, 500)
    g = earth.normal_gravity(s2, z)
    R_M, R_N = earth.radii_of_curvature(s2)
    for i in range(500):
        assert k.normal_gravity_jit(s2[i], z[i]) == pytest.approx(g[i], rel=1e-15)
        rm, rn = k.radii_jit(s2[i])
        assert rm == pytest.approx(R_M[i], rel=1e-15) and rn == pytest.approx(R_N[i], rel=1e-15)


def test_omg_kernels_equal_numpy_versions():
    n = 300
    lat = np.arcsin(RNG.uniform(-1, 1, n))
    lat[:2] = [np.pi / 2, -np.pi / 2]
    n_E = nl.lat_long2n_E(lat, RNG.uniform(-np.pi, np.pi, n))
    n_E[2:4] = [[1.0, 0, 0], [-1.0, 0, 0]]
    R_EL = nl.n_E_and_wa2R_EL(n_E, RNG.uniform(-np.pi, np.pi, n))
    v = RNG.normal(0, 3, (n, 3))
    z = RNG.uniform(-100, 5000, n)
    w = earth.omg_EL_L(R_EL, v, z)
    out = np.empty(3)
    for i in range(n):
        Ri = np.ascontiguousarray(R_EL[i])
        k.omg_EL_L_jit(Ri, v[i], z[i], out)
        assert np.all(np.isfinite(out))
        assert np.max(np.abs(out - w[i])) <= 1e-15 * np.max(np.abs(w[i]))
        k.omg_IE_L_jit(Ri, out)
        assert np.max(np.abs(out - Ri.T @ earth.omg_IE_E)) < 1e-20


def test_cholesky_and_row_solve_against_numpy():
    """The filter's and smoother's shared kernels: L equals numpy's factor, the in-place solve
    equals numpy.linalg.solve, and a matrix that is not positive definite is refused."""
    import numpy as np
    from navlab.core.linalg_jit import chol_solve_rows_jit, cholesky_lower_jit
    rng = np.random.default_rng(3)
    for n, c in ((1, 1), (3, 5), (22, 22), (7, 2)):
        A = rng.standard_normal((n, n))
        S = A @ A.T + n * np.eye(n)
        L = np.full((n, n), np.nan)
        assert cholesky_lower_jit(S, L, 0.0)
        np.testing.assert_allclose(L, np.linalg.cholesky(S), rtol=1e-13, atol=1e-14)
        X = rng.standard_normal((n, c))
        Y = X.copy()
        chol_solve_rows_jit(L, Y)
        np.testing.assert_allclose(Y, np.linalg.solve(S, X), rtol=1e-10, atol=1e-12)
    bad = np.diag([1.0, -1e-3, 2.0])
    assert not cholesky_lower_jit(bad, np.zeros((3, 3)), 0.0)
    assert not cholesky_lower_jit(np.diag([1.0, 1e-310]), np.zeros((2, 2)), 1e-300)
    assert not cholesky_lower_jit(np.diag([1.0, np.inf]), np.zeros((2, 2)), 0.0)


def test_matmul_and_mat3copy_against_numpy():
    """matmul_jit equals numpy's product (zeros of A skipped) for square and rectangular shapes;
    mat3copy copies."""
    for n, p, m in ((22, 22, 22), (5, 3, 4), (1, 1, 1)):
        A = RNG.normal(size=(n, p))
        A[RNG.random(size=(n, p)) < 0.5] = 0.0          # the sparsity of Phi and I - K H
        B = RNG.normal(size=(p, m))
        out = np.full((n, m), np.nan)
        assert np.allclose(la.matmul_jit(A, B, out), A @ B, rtol=1e-14, atol=1e-14)
    R = RNG.normal(size=(3, 3))
    assert np.array_equal(k.mat3copy(R, np.empty((3, 3))), R)


@pytest.mark.parametrize("rank", [22, 21, 15, 1, 0])
def test_pinv_sym_against_numpy(rank):
    """pinv_sym_jit equals numpy.linalg.pinv for symmetric positive semi-definite matrices of
    full and deficient rank (a covariance with states of zero variance) and for an indefinite
    one; the four Moore-Penrose conditions hold."""
    n = 22
    G = RNG.normal(size=(n, rank)) * np.logspace(-1, 1, max(rank, 1))[:rank]   # cond ~1e6
    A = G @ G.T
    X = la.pinv_sym_jit(A, np.empty((n, n)))
    ref = np.linalg.pinv(A, hermitian=True)
    scale = np.abs(ref).max() if rank else 1.0
    assert np.abs(X - ref).max() <= 1e-9 * scale
    assert np.allclose(A @ X @ A, A, rtol=0, atol=1e-9 * np.abs(A).max() + 1e-300)
    assert np.allclose(X @ A @ X, X, rtol=0, atol=1e-9 * scale)
    assert np.allclose(A @ X, (A @ X).T, atol=1e-9)
    S = RNG.normal(size=(6, 6))
    S = S + S.T                                         # indefinite, full rank
    assert np.allclose(la.pinv_sym_jit(S, np.empty((6, 6))), np.linalg.inv(S), rtol=1e-10,
                       atol=1e-10)
