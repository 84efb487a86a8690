"""Rauch-Tung-Striebel smoother over the KF steps, correct with feedback (reference section 6).

The forward pass stores, per KF step k, the posterior covariance ``P_k``, the prior ``P-_k``, the
transition ``Phi_k`` from step k-1 to k and the update correction ``Delta_k = K_k nu_k``.  The
filtered (corrected) total estimate ``u_k`` and the prior at k+1 differ by what was fed back:
``prior_{k+1} = u_{k+1} - Delta_{k+1}`` in error coordinates, whatever the reset schedule.  The
RTS recursion on the total state, written relative to the corrected filtered states, is

``C_k = P_k Phi_{k+1}^T (P-_{k+1})^-1``
``dxs_N = 0``,  ``dxs_k = C_k (dxs_{k+1} + Delta_{k+1})``
``Ps_N = P_N``, ``Ps_k = P_k + C_k (Ps_{k+1} - P-_{k+1}) C_k^T``

and the smoothed estimate is ``u_k`` corrected with ``dxs_k`` by the filter's own feedback
operator (multiplicatively for attitude, :func:`navlab.estimator.states.apply_error_jit`); the
bias estimates add ``dxs_k`` directly.
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.estimator.states import apply_error_many, sandwich

jit = numba.njit(cache=True)


@jit
def _chol_solve_right(A, Pp):
    """A Pp^-1 for symmetric positive (semi-)definite Pp: Cholesky, or the pseudo-inverse when
    Pp is singular (a state with zero variance: its gain is then zero)."""
    n = Pp.shape[0]
    L = np.zeros((n, n))
    ok = True
    for j in range(n):
        s = Pp[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if s <= 1e-300 or not np.isfinite(s):
            ok = False
            break
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = Pp[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    if ok:
        Y = np.linalg.solve(L, A.T.copy())      # L Y = A^T
        X = np.linalg.solve(L.T.copy(), Y)      # L^T X = Y  ->  X = Pp^-1 A^T
        return X.T.copy()
    return A @ np.linalg.pinv(Pp)


@jit
def rts_feedback(P_u, P_p, Phi, Delta, overwrite):
    """Backward pass.  P_u, P_p, Phi: (N, n, n); Delta: (N, n).

    Returns dxs (N, n), the smoothed correction relative to the filtered states.  The smoothed
    covariances overwrite P_u in place when ``overwrite`` (saves N n^2 doubles); otherwise a new
    (N, n, n) array is returned as the second value.
    """
    N, n, _ = P_u.shape
    dxs = np.zeros((N, n))
    Ps = P_u if overwrite else P_u.copy()
    tmp = np.empty((n, n))
    out = np.empty((n, n))
    Ps_next = np.ascontiguousarray(Ps[N - 1])
    for k in range(N - 2, -1, -1):
        Pk = np.ascontiguousarray(P_u[k]) if not overwrite else Ps[k].copy()
        A = Pk @ Phi[k + 1].T
        C = _chol_solve_right(A, np.ascontiguousarray(P_p[k + 1]))
        dxs[k] = C @ (dxs[k + 1] + Delta[k + 1])
        D = Ps_next - P_p[k + 1]
        sandwich(C, D, out, tmp)
        Pk += out
        Ps[k] = Pk
        Ps_next = Pk
    return dxs, Ps


def smooth(fr, overwrite=True):
    """Smooth a :class:`navlab.estimator.kalman.FilterResult`.

    Returns dict with the smoothed navigation state arrays ``R_EL``, ``z``, ``R_LB``, ``v_L``,
    the bias estimates ``b`` (N, n-9), the correction ``dxs`` (N, n) and the covariances ``P``
    (N, n, n) (the filter's P_u storage reused when ``overwrite``).
    """
    dxs, Ps = rts_feedback(fr.P_u, fr.P_p, fr.Phi, fr.Delta, overwrite)
    R_EL, z, R_LB, v_L = apply_error_many(fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, dxs)
    return {"R_EL": R_EL, "z": z, "R_LB": R_LB, "v_L": v_L, "b": fr.b_u + dxs[:, 9:],
            "dxs": dxs, "P": Ps}
