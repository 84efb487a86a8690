"""RTS smoothing with feedback (reference section 6) equals the textbook RTS smoother on the
total state, for any reset schedule (linear Gaussian system, exact)."""

import numpy as np
import pytest

from navlab.estimator.smoother import rts_feedback
from navlab.estimator.update import meas_update


def _textbook(Phis, Q, H, R, zs, x0, P0):
    N, n = len(zs), x0.size
    xf, Pf, xp, Pp = [], [], [], []
    x, P = x0.copy(), P0.copy()
    for k in range(N):
        if k > 0:
            x = Phis[k] @ x
            P = Phis[k] @ P @ Phis[k].T + Q
        xp.append(x.copy()); Pp.append(P.copy())
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x = x + K @ (zs[k] - H @ x)
        P = (np.eye(n) - K @ H) @ P
        xf.append(x.copy()); Pf.append(P.copy())
    xs, Ps = [None] * N, [None] * N
    xs[-1], Ps[-1] = xf[-1], Pf[-1]
    for k in range(N - 2, -1, -1):
        C = Pf[k] @ Phis[k + 1].T @ np.linalg.inv(Pp[k + 1])
        xs[k] = xf[k] + C @ (xs[k + 1] - xp[k + 1])
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - Pp[k + 1]) @ C.T
    return np.array(xf), np.array(xs), np.array(Ps)


@pytest.mark.parametrize("n_reset", [1, 3, 1000])
def test_feedback_rts_equals_textbook(n_reset):
    rng = np.random.default_rng(5)
    n, m, N = 5, 2, 60
    Phis = [np.eye(n)] + [np.eye(n) + 0.1 * rng.standard_normal((n, n)) for _ in range(N - 1)]
    A = rng.standard_normal((n, n))
    Q = 0.01 * A @ A.T + 1e-4 * np.eye(n)
    H = rng.standard_normal((m, n))
    R = np.diag([0.3, 0.5])
    P0 = np.eye(n)
    x_true = rng.standard_normal(n)
    zs = []
    for k in range(N):
        if k > 0:
            x_true = Phis[k] @ x_true + np.linalg.cholesky(Q) @ rng.standard_normal(n)
        zs.append(H @ x_true + np.sqrt(np.diag(R)) * rng.standard_normal(m))
    x0 = np.zeros(n)
    xf_ref, xs_ref, Ps_ref = _textbook(Phis, Q, H, R, zs, x0, P0)

    # error-state filter with feedback: reference trajectory + error estimate, reset every n_reset
    ref, dx, P = x0.copy(), np.zeros(n), P0.copy()
    P_u, P_p, Phi_s, Delta, U = (np.zeros((N, n, n)), np.zeros((N, n, n)), np.zeros((N, n, n)),
                                 np.zeros((N, n)), np.zeros((N, n)))
    Pn = np.zeros((n, n))
    for k in range(N):
        if k > 0:
            ref = Phis[k] @ ref
            dx = Phis[k] @ dx
            P = Phis[k] @ P @ Phis[k].T + Q
        P_p[k], Phi_s[k] = P, Phis[k]
        z = zs[k] - H @ ref                      # measured minus computed
        nu, nus = np.zeros(m), np.zeros(m)
        meas_update(dx, P.copy(), Pn, z, H, R, np.array([0, m], dtype=np.int64), Delta[k], nu, nus,
                    np.empty(m))
        P = Pn.copy()
        P_u[k] = P
        U[k] = ref + dx
        if (k + 1) % n_reset == 0:
            ref, dx = ref + dx, np.zeros(n)
    assert np.allclose(U, xf_ref, atol=1e-10)
    dxs, Ps = rts_feedback(P_u, P_p, Phi_s, Delta, False)
    assert np.allclose(U + dxs, xs_ref, atol=1e-9)
    assert np.allclose(Ps, Ps_ref, atol=1e-9)
    # and smoothing helps: smoothed variances never above the filtered ones
    assert np.all(np.einsum("nii->ni", Ps) <= np.einsum("nii->ni", P_u) + 1e-12)
