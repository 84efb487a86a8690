"""Stochastic processes and discretisation: first-order Markov errors, Van Loan, RMS.

First-order Markov process (guide eq. 4.1): ``x_dot = -x/T + w`` with stationary standard
deviation ``std`` and time constant ``T`` [s]; exact discretisation over ``dt`` (reference
section 5): ``x_{k+1} = a x_k + std sqrt(1 - a^2) n_k``, ``a = exp(-dt/T)``, ``n_k ~ N(0, 1)``.
``T = inf`` is a random constant, ``T = 0`` white noise.  Units are those of ``std``; times in s.

The examples' values are analytic: ``exp(-dt/T)``, ``std sqrt(1 - exp(-2 dt/T))``, the Van Loan
result of a double integrator ``q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``, the stationary std and
autocorrelation ``exp(-tau/T)`` of a simulated process.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.linalg


def markov_coefficients(std, T, dt):
    """Exact transition coefficient and driving-noise std of a first-order Markov process.

    Parameters
    ----------
    std : float or array_like
        Stationary standard deviation (any unit).
    T : float or array_like
        Time constant [s] (``inf``: random constant, ``0``: white noise).
    dt : float or array_like
        Time step [s].  ``std``, ``T`` and ``dt`` broadcast.

    Returns
    -------
    a : float or ndarray
        Transition coefficient ``exp(-dt/T)`` [-] (float when all inputs are scalars).
    std_drive : float or ndarray
        Driving-noise std ``std sqrt(1 - a^2)``, computed as ``std sqrt(-expm1(-2 dt/T))``
        (accurate also for dt << T), unit of ``std``.

    Examples
    --------
    >>> a, std_drive = markov_coefficients(2.0, 100.0, 1.0)
    >>> print(f"{a:.12f} {std_drive:.12f}")
    0.990049833749 0.281434373830
    >>> print(f"{np.exp(-0.01):.12f} {2.0 * np.sqrt(1.0 - np.exp(-0.02)):.12f}")
    0.990049833749 0.281434373830

    A random constant (T = inf) and white noise (T = 0):

    >>> markov_coefficients(2.0, np.inf, 1.0), markov_coefficients(2.0, 0.0, 1.0)
    ((1.0, 0.0), (0.0, 2.0))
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
    std : float or (m,) array_like
        Stationary std of each of m independent columns (any unit).
    T : float or (m,) array_like
        Time constant(s) [s]; ``inf`` gives a random constant, 0 white noise.
    dt : float or (n,) array_like
        Sample interval [s]: a scalar, or ``dt[k] = t[k] - t[k-1]`` (``dt[0]`` unused), e.g.
        ``np.diff(tv, prepend=tv[0])``.
    rng : numpy.random.Generator
        Source of the normal draws.
    n : int
        Number of samples.
    x0 : float or (m,) array_like, optional
        Start value(s); default a stationary draw ``N(0, std^2)``.

    Returns
    -------
    x : (n,) or (n, m) ndarray
        The process, (n,) if ``std`` and ``T`` are scalars; unit of ``std``.

    Raises
    ------
    ValueError
        ``dt`` is an array whose length is not ``n``.

    Examples
    --------
    A random constant keeps its start value:

    >>> simulate_markov(1.0, np.inf, 0.1, np.random.default_rng(1), 4, x0=2.5)
    array([2.5, 2.5, 2.5, 2.5])

    A long run has the stationary std and the autocorrelation ``exp(-tau/T)`` (here tau = T):

    >>> x = simulate_markov(1.0, 1.0, 0.1, np.random.default_rng(1), 200000)
    >>> print(round(float(np.std(x)), 1), round(float(np.corrcoef(x[:-10], x[10:])[0, 1]), 1),
    ...       round(float(np.exp(-1.0)), 1))
    1.0 0.4 0.4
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
    F : (n, n) array_like or float
        System matrix [1/s].
    G : (n, p) array_like
        Noise input matrix (reshaped to n rows).
    Qc : (p, p) or (p,) array_like or float
        Spectral density of w (a (p,) vector or a scalar is the diagonal), units of w^2 s.
    dt : float
        Time step [s].

    Returns
    -------
    Phi : (n, n) ndarray
        Transition matrix ``expm(F dt)`` [-].
    Qd : (n, n) ndarray
        Discrete process noise covariance, symmetrised, units of x^2.

    Examples
    --------
    A double integrator driven by white noise of density q (exact: ``Qd = q [[dt^3/3, dt^2/2],
    [dt^2/2, dt]]``), here q = 0.5, dt = 2 s:

    >>> Phi, Qd = van_loan([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.5, 2.0)
    >>> Phi
    array([[1., 2.],
           [0., 1.]])
    >>> Qd
    array([[1.33333333, 1.        ],
           [1.        , 1.        ]])

    A Markov state agrees with :func:`markov_coefficients`:

    >>> Phi, Qd = van_loan(-1.0 / 100.0, 1.0, 2.0 * 2.0 ** 2 / 100.0, 1.0)
    >>> a, std_drive = markov_coefficients(2.0, 100.0, 1.0)
    >>> np.allclose([Phi[0, 0], Qd[0, 0]], [a, std_drive ** 2], rtol=1e-12, atol=0.0)
    True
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

    Parameters
    ----------
    x : array_like
        Values (errors), any unit; NaN entries are left out.
    axis : int or None
        The axis to reduce (time, 0 by default); None for all elements.

    Returns
    -------
    float or ndarray
        The root mean square, unit of ``x``; ``x``'s shape without ``axis``.

    Examples
    --------
    >>> print(rms([3.0, 4.0, np.nan]), np.sqrt((9.0 + 16.0) / 2.0))
    3.5355339059327378 3.5355339059327378
    """
    x = np.asarray(x, dtype=float)
    sq = x * x
    cnt = np.sum(~np.isnan(sq), axis=axis)
    tot = np.nansum(sq, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(cnt > 0, tot / np.where(cnt > 0, cnt, 1), np.nan))
