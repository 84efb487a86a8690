"""How well any estimator can recover a noise model from a static record: the Cramer-Rao bound.

A static record of one axis sampled at the step ``h`` is modelled as navlab's noise model, white
rate noise plus a first-order Markov bias (IMU_sim.ini / estimator.ini ``pd_mn_*``, ``std_*_bias``,
``T_*_bias``): ``y_k = w_k + b_k`` with ``w_k`` white of variance ``N^2 / h`` and ``b_k`` the exact
discretisation of the Markov process, ``b_k = a b_(k-1) + e_k``, ``a = exp(-h / T)``, stationary
std ``q``.  Its spectral density per sample at the angular frequency ``w`` [rad/sample] is

    ``S(w) = N^2 / h + q^2 (1 - a^2) / (1 - 2 a cos w + a^2)``.

For a Gaussian stationary series of ``n`` samples the Fisher information of the parameters is,
to leading order in ``n`` (Whittle's approximation; Brockwell & Davis, "Time Series: Theory and
Methods", 2nd ed., sec. 10.8),

    ``F_ij = sum over the Fourier frequencies w_k = 2 pi k / n, k = 1 .. n/2, of
    (dS/dtheta_i)(dS/dtheta_j) / S^2``,

and no unbiased estimator has a smaller covariance than ``F^-1`` (the Cramer-Rao bound).
Without white noise the bound on ``T`` is the classical ``sqrt(2 T / L)`` of a record of length
``L = n h`` (tests/test_allan.py checks it), with white noise it is larger: the white noise hides
the Markov spectrum above its corner frequency ``1 / (2 pi T)``.  navlab-allan prints this bound
beside its own fit's std, so a user can tell whether a longer record (or nothing) would help.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["NoiseBound", "noise_model_bound"]

#: Fourier frequencies summed per block (memory bound of the sum, 8 arrays of this length)
_BLOCK = 1 << 20


@dataclass(frozen=True)
class NoiseBound:
    """Cramer-Rao bound of one axis' noise model (:func:`noise_model_bound`): the smallest
    relative 1-sigma uncertainty any unbiased estimator can have on the white-noise coefficient
    ``N``, the Markov std ``q`` and time constant ``T`` from ``n`` samples (no unit:
    ``std / value``); ``inf`` when the parameter is not identifiable (``q = 0``: no Markov
    bias, so neither ``q`` nor ``T``)."""
    N: float
    q: float
    T: float
    n: int

    def within(self, fraction: float, name: str = "T") -> float:
        """Probability that an unbiased Gaussian estimate at the bound is within ``fraction``
        (e.g. 0.1: 10 %) of the truth, for the parameter ``name`` ("N", "q" or "T")."""
        rel = getattr(self, name)
        if not math.isfinite(rel) or rel <= 0.0:
            return 0.0 if not math.isfinite(rel) else 1.0
        return math.erf(fraction / rel / math.sqrt(2.0))


def _fisher(N: float, q: float, T: float, h: float, n: int) -> np.ndarray:
    """Whittle Fisher information of (N, q, T) (module docstring), summed block by block."""
    a = math.exp(-h / T)
    da_dT = a * h / (T * T)
    W = N * N / h
    F = np.zeros((3, 3))
    m = n // 2
    for k0 in range(1, m + 1, _BLOCK):
        c = np.cos(2.0 * np.pi * np.arange(k0, min(k0 + _BLOCK, m + 1)) / n)
        D = 1.0 - 2.0 * a * c + a * a
        M = q * q * (1.0 - a * a) / D
        S = W + M
        dS = (np.full_like(c, 2.0 * N / h),                       # d/dN
              2.0 * M / q,                                         # d/dq
              q * q * (-2.0 * a * D - 2.0 * (1.0 - a * a) * (a - c)) / (D * D) * da_dT)
        for i in range(3):
            for j in range(i, 3):
                F[i, j] += float(np.sum(dS[i] * dS[j] / (S * S)))
    return F + np.triu(F, 1).T


def noise_model_bound(N: float, q: float, T: float, h: float, duration: float) -> NoiseBound:
    """The Cramer-Rao bound of white noise + first-order Markov parameters (module docstring).

    Parameters
    ----------
    N : float
        White rate noise coefficient [unit sqrt(s)] (rad/sqrt(s) for a gyro, m/s^(3/2) for an
        accelerometer: ``pd_mn_*``), > 0.
    q : float
        Stationary std of the Markov bias [unit] (rad/s, m/s^2: ``std_*_bias``), >= 0.
    T : float
        Markov time constant [s] (``T_*_bias``), > 0.
    h : float
        Sample step of the record [s], > 0.
    duration : float
        Record length [s]; ``n = round(duration / h)`` samples (at least 4).

    Returns
    -------
    NoiseBound
        Relative 1-sigma bounds of ``N``, ``q`` and ``T`` and the number of samples.

    Examples
    --------
    A Markov bias alone (white noise negligible): the bound on ``T`` is ``sqrt(2 T / L)``.

    >>> b = noise_model_bound(1e-12, 1e-3, 20.0, 0.01, 6 * 3600.0)
    >>> round(b.T / math.sqrt(2 * 20.0 / (6 * 3600.0)), 2)
    1.0
    """
    if not (N > 0 and q >= 0 and T > 0 and h > 0 and duration > 0):
        raise ValueError(f"need N > 0, q >= 0, T > 0, h > 0, duration > 0: got N={N}, q={q}, "
                         f"T={T}, h={h}, duration={duration}")
    n = max(int(round(duration / h)), 4)
    if q == 0.0:                                   # white noise only: var(N^2) = 2 N^4 / n
        return NoiseBound(N=1.0 / math.sqrt(2.0 * n), q=math.inf, T=math.inf, n=n)
    F = _fisher(N, q, T, h, n)
    scale = np.array([N, q, T])
    Fr = F * np.outer(scale, scale)                # information of the relative parameters
    try:
        rel = np.sqrt(np.maximum(np.diag(np.linalg.inv(Fr)), 0.0))
    except np.linalg.LinAlgError:
        rel = np.full(3, math.inf)
    return NoiseBound(N=float(rel[0]), q=float(rel[1]), T=float(rel[2]), n=n)
