"""Stochastic processes and discretisation: first-order Markov errors, Van Loan, RMS.

First-order Markov process (guide eq. 4.1): ``x_dot = -x/T + w`` with stationary standard
deviation ``std`` and time constant ``T`` [s]; exact discretisation over ``dt`` (reference
section 5): ``x_{k+1} = a x_k + std sqrt(1 - a^2) n_k``, ``a = exp(-dt/T)``, ``n_k ~ N(0, 1)``.
``T = inf`` is a random constant, ``T = 0`` white noise.  Units are those of ``std``; times in s.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.linalg


def markov_coefficients(std, T, dt):
    """Exact transition coefficient and driving-noise std of a first-order Markov process.

    Parameters
    ----------
    std : stationary standard deviation (any unit); T : time constant [s] (``inf``: random
        constant, ``0``: white noise); dt : time step [s].  All broadcast.

    Returns
    -------
    (a, std_drive) : ``a = exp(-dt/T)``, ``std_drive = std sqrt(1 - a^2)`` (computed as
        ``std sqrt(-expm1(-2 dt/T))``, accurate also for dt << T).
    """
    std = np.asarray(std, dtype=float)
    T = np.asarray(T, dtype=float)
    dt = np.asarray(dt, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(T == 0.0, np.inf, dt / np.where(T == 0.0, 1.0, T))
    a = np.exp(-r)
    std_drive = std * np.sqrt(-np.expm1(-2.0 * r))
    if a.ndim == 0:
        return float(a), float(std_drive)
    return a, std_drive


@numba.njit(cache=True)
def _markov_loop(x, a, sd, w):
    """x[k] = a[k] x[k-1] + sd[k] w[k] in place, k >= 1; a, sd have 1 or len(x) rows."""
    n, m = x.shape
    ra = a.shape[0] > 1
    rs = sd.shape[0] > 1
    for k in range(1, n):
        ka = k if ra else 0
        ks = k if rs else 0
        for j in range(m):
            x[k, j] = a[ka, j] * x[k - 1, j] + sd[ks, j] * w[k, j]
    return x


def simulate_markov(std, T, dt, rng, n, x0=None):
    """Simulate first-order Markov process(es), exact discretisation (guide eq. 4.1).

    Parameters
    ----------
    std : stationary std, scalar or (m,) for m independent columns (any unit).
    T : time constant(s) [s], scalar or (m,); ``inf`` gives a random constant, 0 white noise.
    dt : sample interval [s], scalar, or (n,) with ``dt[k] = t[k] - t[k-1]`` (``dt[0]`` unused),
        e.g. ``np.diff(tv, prepend=tv[0])``.
    rng : numpy.random.Generator.
    n : number of samples.
    x0 : start value(s), scalar or (m,); default a stationary draw ``N(0, std^2)``.

    Returns
    -------
    x : (n,) if std and T are scalars, else (n, m); unit of ``std``.
    """
    std = np.asarray(std, dtype=float)
    T = np.asarray(T, dtype=float)
    scalar = std.ndim == 0 and T.ndim == 0
    m = np.broadcast_shapes(std.shape, T.shape)
    m = m[0] if m else 1
    std_v = np.broadcast_to(std, (m,))
    T_v = np.broadcast_to(T, (m,))
    dt = np.asarray(dt, dtype=float)
    dt2 = dt.reshape(1, 1) if dt.ndim == 0 else dt.reshape(-1, 1)
    if dt.ndim and dt.shape[0] != n:
        raise ValueError(f"dt has {dt.shape[0]} samples, expected {n}")
    a, sd = markov_coefficients(std_v[None, :], T_v[None, :], dt2)
    a = np.ascontiguousarray(np.broadcast_to(a, (dt2.shape[0], m)))
    sd = np.ascontiguousarray(np.broadcast_to(sd, (dt2.shape[0], m)))
    x = np.empty((n, m))
    if n == 0:
        return x[:, 0] if scalar else x
    if x0 is None:
        x[0] = std_v * rng.standard_normal(m)
    else:
        x[0] = np.broadcast_to(np.asarray(x0, dtype=float), (m,))
    w = rng.standard_normal((n, m))
    _markov_loop(x, a, sd, w)
    return x[:, 0] if scalar else x


def van_loan(F, G, Qc, dt):
    """Discretise ``x_dot = F x + G w`` (w white, spectral density Qc) over dt (Van Loan 1978).

    ``M = expm([[-F, G Qc G^T], [0, F^T]] dt)``, ``Phi = M[n:, n:]^T``, ``Qd = Phi M[:n, n:]``
    (reference section 6).  For a Markov state ``F = -1/T``, ``G = 1``, ``Qc = 2 std^2/T`` this gives
    ``Phi = exp(-dt/T)`` and ``Qd = std^2 (1 - Phi^2)`` exactly.

    Parameters
    ----------
    F : (n, n) system matrix [1/s]; G : (n, p) noise input matrix; Qc : (p, p) spectral density,
        or (p,) its diagonal, or a scalar; dt : time step [s].

    Returns
    -------
    (Phi, Qd) : (n, n) transition matrix and (n, n) symmetric discrete process noise covariance.
    """
    F = np.atleast_2d(np.asarray(F, dtype=float))
    n = F.shape[0]
    G = np.asarray(G, dtype=float).reshape(n, -1)
    Qc = np.asarray(Qc, dtype=float)
    if Qc.ndim < 2:
        Qc = np.diag(np.broadcast_to(Qc, (G.shape[1],)))
    A = np.zeros((2 * n, 2 * n))
    A[:n, :n] = -F
    A[:n, n:] = G @ Qc @ G.T
    A[n:, n:] = F.T
    M = scipy.linalg.expm(A * dt)
    Phi = M[n:, n:].T
    Qd = Phi @ M[:n, n:]
    return Phi, 0.5 * (Qd + Qd.T)


def rms(x, axis=0):
    """Root mean square about zero, ignoring NaN: the guide's "std" (Appendix B, eq. B.2).

    ``sqrt(mean(x^2))`` over ``axis``; all-NaN (or empty) slices give NaN without a warning.
    """
    x = np.asarray(x, dtype=float)
    sq = x * x
    cnt = np.sum(~np.isnan(sq), axis=axis)
    tot = np.nansum(sq, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(cnt > 0, tot / np.where(cnt > 0, cnt, 1), np.nan))
