"""The smoother's compiled backward pass against the RTS recursion written directly with numpy
(``C = P Phi^T inv(P-)``, scipy/numpy linear algebra), including a singular prior covariance
(pseudo-inverse branch) and the copy/overwrite modes; the sandwich and discretisation kernels
against numpy products and scipy's matrix exponential."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from navlab.estimator import smoother as S
from navlab.estimator import dynamics as st


def _spd(rng, n, N):
    A = rng.standard_normal((N, n, n))
    return A @ A.transpose(0, 2, 1) / n + 0.1 * np.eye(n)


def _reference_rts(P_u, P_p, Phi, Delta):
    N, n, _ = P_u.shape
    dxs = np.zeros((N, n))
    Ps = P_u.copy()
    for k in range(N - 2, -1, -1):
        C = P_u[k] @ Phi[k + 1].T @ np.linalg.pinv(P_p[k + 1])
        dxs[k] = C @ (dxs[k + 1] + Delta[k + 1])
        D = C @ (Ps[k + 1] - P_p[k + 1]) @ C.T
        Ps[k] = P_u[k] + 0.5 * (D + D.T)
    return dxs, Ps


@pytest.mark.parametrize("singular", [False, True])
def test_rts_kernel_equals_numpy_recursion(singular):
    rng = np.random.default_rng(1)
    n, N = 22, 40
    P_u = _spd(rng, n, N)
    P_p = _spd(rng, n, N)
    if singular:                      # a state with zero variance: Cholesky fails, pinv is used
        P_p[:, 20, :] = P_p[:, :, 20] = 0.0
        P_u[:, 20, :] = P_u[:, :, 20] = 0.0
    Phi = np.eye(n) + 0.05 * rng.standard_normal((N, n, n))
    Delta = rng.standard_normal((N, n))
    want_dxs, want_Ps = _reference_rts(P_u, P_p, Phi, Delta)
    dxs, Ps = S.rts_feedback(P_u.copy(), P_p, Phi, Delta, False)
    scale = np.abs(want_Ps).max()
    assert np.abs(dxs - want_dxs).max() <= 1e-9 * np.abs(want_dxs).max()
    assert np.abs(Ps - want_Ps).max() <= 1e-10 * scale
    P_in = P_u.copy()
    dxs2, Ps2 = S.rts_feedback(P_in, P_p, Phi, Delta, True)
    assert Ps2 is P_in or np.shares_memory(Ps2, P_in)
    assert np.array_equal(dxs2, dxs) and np.array_equal(Ps2, Ps)


def test_sandwich_and_discretize_against_numpy_scipy():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((22, 22))
    X = _spd(rng, 22, 1)[0]
    out, tmp = np.empty((22, 22)), np.empty((22, 22))
    st.sandwich(A, X, out, tmp)
    want = A @ X @ A.T
    assert np.abs(out - want).max() <= 1e-12 * np.abs(want).max()
    assert np.array_equal(out, out.T)
    F = np.where(rng.random((15, 15)) < 0.35, rng.standard_normal((15, 15)), 0.0)
    Q = _spd(rng, 15, 1)[0] * 1e-6
    for dt in (0.01, 0.5, 3.0):
        Phi, Qd = np.empty((15, 15)), np.empty((15, 15))
        st.discretize(F, Q, dt, Phi, Qd)
        M = scipy.linalg.expm(np.block([[-F, Q], [np.zeros((15, 15)), F.T]]) * dt)
        Phi_r = M[15:, 15:].T
        Qd_r = Phi_r @ M[:15, 15:]
        assert np.abs(Phi - Phi_r).max() <= 1e-12 * np.abs(Phi_r).max()
        assert np.abs(Qd - Qd_r).max() <= 1e-11 * np.abs(Qd_r).max()
