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
operator (multiplicatively for attitude, :func:`navlab.core.errorstate.apply_error_jit`); the
bias estimates add ``dxs_k`` directly.
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.core.errorstate import apply_error_many
from navlab.core.linalg_jit import chol_solve_rows_jit, cholesky_lower_jit, matmul_jit, pinv_sym_jit


def jit(fn=None, **kw):
    """numba.njit(cache=True, ...)."""
    if fn is None:
        return lambda f: numba.njit(cache=True, **kw)(f)
    return numba.njit(cache=True)(fn)


#: KF steps per call of the compiled backward pass (the memory-mapped history's pages of each
#: finished block are released between calls)
BLOCK_STEPS = 4096


def rts_feedback(P_u, P_p, Phi, Delta, overwrite, release=None, progress=None):
    """Backward pass of the RTS smoother with feedback (module docstring), in compiled blocks
    of BLOCK_STEPS steps from the end (each step: :func:`_rts_steps`).

    Parameters
    ----------
    P_u : (N, n, n) ndarray
        Posterior covariances of the error state per KF step (units of the states squared);
        in memory or memory-mapped (:class:`navlab.estimator.history.History`).
    P_p : (N, n, n) ndarray
        Prior covariances (``P_p[k]`` predicted for step k).
    Phi : (N, n, n) ndarray
        Transition matrices, ``Phi[k]`` from step k-1 to k [-].
    Delta : (N, n) ndarray
        The update corrections ``K_k nu_k`` fed back at each step [state units].
    overwrite : bool
        Write the smoothed covariances into ``P_u`` (saves N n^2 doubles).
    release : callable or None
        ``release(k0, k1)``, called after each block with the steps no longer needed
        (:meth:`navlab.estimator.history.History.release`).
    progress : callable or None
        ``progress(done, N)``, called after each block (Ctrl-C is answered between blocks).

    Returns
    -------
    dxs : (N, n) ndarray
        The smoothed correction relative to the filtered (corrected) states [state units];
        ``dxs[N-1] = 0``.
    Ps : (N, n, n) ndarray
        The smoothed covariances (``P_u`` itself when ``overwrite``).
    """
    N, n, _ = P_u.shape
    dxs = np.zeros((N, n))
    Ps = P_u if overwrite else P_u.copy()
    hi = N - 2
    while hi >= 0:
        lo = max(0, hi - BLOCK_STEPS + 1)
        _rts_steps(Ps, P_p, Phi, Delta, dxs, hi, lo)
        if release is not None:
            release(lo + 1, hi + 2)
        if progress is not None:
            progress(N - 1 - lo, N)
        hi = lo - 1
    if release is not None:
        release(0, 1)
    return dxs, Ps


@jit(nogil=True)
def _rts_steps(Ps, P_p, Phi, Delta, dxs, k_hi, k_lo):
    """RTS steps k = k_hi down to k_lo (Ps[k+1] and dxs[k+1] already smoothed; Ps[k] holds P_k
    and is overwritten by the smoothed covariance; dxs[k] is added to).  Per step: ``C = P_k Phi_{k+1}^T
    (P-_{k+1})^-1`` by Cholesky ``P- = L L^T`` (pseudo-inverse if P- is singular),
    ``dxs_k = C (dxs_{k+1} + Delta_{k+1})``, ``Ps_k = P_k + C (Ps_{k+1} - P-_{k+1}) C^T`` (the
    added term symmetrised).  Explicit loops on preallocated work arrays, every inner loop a
    contiguous ``row += scalar * row`` (vectorised by LLVM); C is kept transposed (Ct = C^T).

    Parameters
    ----------
    Ps : (N, n, n) ndarray
        The filter's posterior covariances, overwritten from ``k_hi`` down to ``k_lo`` by the
        smoothed ones (``Ps[k_hi + 1]`` already smoothed).
    P_p, Phi, Delta : (N, n, n), (N, n, n), (N, n) ndarray
        Prior covariances, transition matrices, update corrections (as for
        :func:`rts_feedback`).
    dxs : (N, n) ndarray
        The smoothed corrections, filled from ``k_hi`` down to ``k_lo`` (``dxs[k_hi + 1]``
        given).
    k_hi, k_lo : int
        The steps of this block, ``k_hi >= k_lo >= 0``.
    """
    n = Ps.shape[1]
    Pk = np.empty((n, n))
    PkT = np.empty((n, n))
    Ct = np.empty((n, n))
    L = np.zeros((n, n))
    D = np.empty((n, n))
    T = np.empty((n, n))
    O = np.empty((n, n))
    Pp = np.empty((n, n))
    y = np.empty(n)
    for k in range(k_hi, k_lo - 1, -1):
        Pa = Ps[k]
        Pb = P_p[k + 1]
        for i in range(n):
            for j in range(n):
                Pk[i, j] = Pa[i, j]
                Pp[i, j] = Pb[i, j]
        F = Phi[k + 1]
        for i in range(n):
            for j in range(n):
                PkT[i, j] = Pk[j, i]
        matmul_jit(F, PkT, Ct)             # Ct = A^T = Phi P_k^T
        if cholesky_lower_jit(Pp, L, 1e-300):
            chol_solve_rows_jit(L, Ct)     # C L L^T = A  <=>  (L L^T) C^T = A^T, rows in place
        else:                              # C^T = pinv(P-) A^T (pinv symmetric)
            matmul_jit(pinv_sym_jit(Pp, D), Ct, T)
            for i in range(n):
                for c in range(n):
                    Ct[i, c] = T[i, c]
        for i in range(n):
            y[i] = dxs[k + 1, i] + Delta[k + 1, i]
        for m in range(n):                 # dxs_k = C y = sum_m y_m Ct[m, :]
            ym = y[m]
            for c in range(n):
                dxs[k, c] += ym * Ct[m, c]
        Pn = Ps[k + 1]
        for i in range(n):
            for j in range(n):
                D[i, j] = Pn[i, j] - Pp[i, j]
        for i in range(n):                 # T = C D, O = T C^T
            for c in range(n):
                T[i, c] = 0.0
                O[i, c] = 0.0
            for m in range(n):
                cm = Ct[m, i]
                for c in range(n):
                    T[i, c] += cm * D[m, c]
            for m in range(n):
                t = T[i, m]
                for c in range(n):
                    O[i, c] += t * Ct[m, c]
        for i in range(n):
            Pk[i, i] += O[i, i]
            for j in range(i + 1, n):
                s = 0.5 * (O[i, j] + O[j, i])
                Pk[i, j] += s
                Pk[j, i] += s
        for i in range(n):
            for j in range(n):
                Pa[i, j] = Pk[i, j]


def smooth(fr, overwrite=True, progress=None):
    """The Rauch-Tung-Striebel smoother over a Kalman filter run (module docstring).

    Parameters
    ----------
    fr : navlab.estimator.kalman.FilterResult
        A forward pass with its history (``P_u``, ``P_p``, ``Phi`` (N, n, n), ``Delta`` (N, n)),
        in memory or in temporary files (``fr.history``, max_memory_MB).
    overwrite : bool
        Reuse the filter's ``P_u`` storage for the smoothed covariances (saves N n^2 doubles).
    progress : callable or None
        ``progress(done, N)``, called between the compiled blocks (a progress bar; Ctrl-C is
        answered there).

    Returns
    -------
    dict
        The smoothed navigation states ``R_EL`` (N, 3, 3), ``z`` (N,) [m], ``R_LB`` (N, 3, 3),
        ``v_L`` (N, 3) [m/s, v_EB_L], the bias estimates ``b`` (N, n - 9) [state units], the
        correction ``dxs`` (N, n) relative to the filtered states and the covariances ``P``
        (N, n, n) of the error state at each KF step.
    """
    hist = getattr(fr, "history", None)
    dxs, Ps = rts_feedback(fr.P_u, fr.P_p, fr.Phi, fr.Delta, overwrite,
                           release=hist.release if hist is not None else None,
                           progress=progress)
    R_EL, z, R_LB, v_L = apply_error_many(fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, dxs)
    b = fr.layout.n_nav
    return {"R_EL": R_EL, "z": z, "R_LB": R_LB, "v_L": v_L, "b": fr.b_u + dxs[:, b:],
            "dxs": dxs, "P": Ps}
