"""Allan deviation of a static IMU record and the noise model fitted to it (``navlab-allan``).

The overlapping Allan deviation is allantools' ``oadev`` (frequency data = rate samples
``omg_IB_B`` [rad/s] or ``f_IB_B`` [m/s^2] at the constant step ``h``), on a log-spaced grid of
averaging times ``tau = m h``; its 68 % confidence interval is allantools' ``confidence_interval``
with Greenhall's equivalent degrees of freedom (``edf_greenhall``, overlapping, the power-law noise
type ``alpha`` taken from the local slope of the curve).

Noise terms of the Allan variance ``sigma^2(tau)`` (IEEE Std 952-1997 Annex C; El-Sheimy, Hou, Niu,
"Analysis and modeling of inertial sensors using Allan variance", IEEE Trans. Instrum. Meas. 57(1),
2008):

* white rate noise (angle / velocity random walk) ``N^2 / tau``: slope -1/2 of ``sigma``; ``N`` is
  the value of that line at ``tau = 1 s`` [rad/sqrt(s), m/s^(3/2)];
* bias instability (flicker) ``(2 ln2 / pi) B^2``: the flat floor; ``B = sigma_floor / 0.664``,
  read where the slope is flattest in the first run of slopes >= -0.1;
* rate random walk ``K^2 tau / 3``: slope +1/2; ``K`` is the line's value at ``tau = 3 s``;
* first-order Markov bias of stationary std ``q`` and time constant ``T`` (navlab's bias model,
  ``b' = -b/T + w``): with ``x = tau / T``,
  ``sigma^2(tau) = q^2 (2x - 3 + 4 exp(-x) - exp(-2x)) / x^2`` (El-Sheimy et al. 2008 eq. 15 with
  the driving density ``2 q^2 / T``).  Short ``tau``: ``K^2 tau / 3`` with ``K^2 = 2 q^2 / T``;
  long: white noise of density ``2 q^2 T``; maximum ``0.6174 q`` at ``tau = 1.893 T``.

:func:`fit_noise` reads ``N``, ``B``, ``K`` off the curve as the standard prescribes (lines of fixed
slope fitted where the local slope has that value) and fits white noise + Markov (+ rate random walk
when that lowers the information criterion) jointly by least squares on ``log sigma``, each point
weighted by its confidence interval and corrected for the bias of the log of a chi-square
estimate (``scipy.optimize.least_squares``).  The fitted parameters'
relative standard deviations come from the Jacobian, multiplied by the number of grid points per
octave because neighbouring overlapping estimates are correlated (an approximation: see
benchmarks/bench_allan.py for the coverage measured over seeds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.errors import NavlabError

__all__ = ["AllanCurve", "NoiseFit", "allan_curve", "fit_noise", "markov_adev", "model_adev",
           "BI_FACTOR", "MARKOV_PEAK_X", "MARKOV_PEAK_RATIO", "ARW_TAU_S", "RRW_TAU_S"]

BI_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)   # 0.664: flicker floor sigma / B
MARKOV_PEAK_X = 1.8926                                # tau / T at the Markov deviation's maximum
MARKOV_PEAK_RATIO = 0.61736                           # its maximum / q
ARW_TAU_S = 1.0                                       # N is read at tau = 1 s
RRW_TAU_S = 3.0                                       # K is read at tau = 3 s
_CI = 0.6826894921370859                              # 1-sigma confidence level
_SLOPE_TOL = 0.1                                      # |local slope - (-1/2 or +1/2)| in a region


@dataclass(frozen=True)
class AllanCurve:
    """Overlapping Allan deviation of one axis.

    tau (M,) [s] averaging times; adev (M,) in the input's unit (rad/s or m/s^2); lo, hi (M,) its
    68 % confidence interval; edf (M,) Greenhall's degrees of freedom; alpha (M,) the noise type
    used for them; n (M,) number of overlapping differences; h [s] sample step; duration [s]."""
    tau: np.ndarray
    adev: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    edf: np.ndarray
    alpha: np.ndarray
    n: np.ndarray
    h: float
    duration: float


@dataclass(frozen=True)
class NoiseFit:
    """The noise terms of one axis (units of the rate: rad/s or m/s^2).

    N: white-noise coefficient (slope -1/2 line at 1 s) [unit sqrt(s)], NaN without such a region;
    B: bias instability ``sigma_floor / 0.664`` [unit] at ``tau_B`` [s] (``B_at_end``: no floor
    and the lowest point is the longest tau, so B is only an upper bound); K: rate random walk
    (slope +1/2 line at 3 s) [unit / sqrt(s)], NaN without such a region.  Joint fit: ``N_fit`` [unit sqrt(s)], Markov
    ``q`` [unit] and ``T`` [s], ``K_fit`` (0 when the fit left rate random walk out), their
    relative 1-sigma uncertainties ``rel_std`` {name: value} and ``chi2`` per point; ``notes``:
    what makes the fit doubtful (time constant near the record length, ...)."""
    N: float
    B: float
    tau_B: float
    B_at_end: bool
    K: float
    N_fit: float
    q: float
    T: float
    K_fit: float
    rel_std: dict
    chi2: float
    notes: tuple


def _markov_g(x):
    """``2x - 3 + 4 exp(-x) - exp(-2x)`` without cancellation for small x (Taylor below 0.01)."""
    x = np.asarray(x, float)
    small = x < 1e-2
    xs = np.where(small, x, 0.0)
    series = xs**3 * (2.0 / 3.0 - xs * (0.5 - xs * (7.0 / 30.0 - xs / 12.0)))
    xl = np.where(small, 1.0, x)
    direct = 2.0 * xl - 3.0 + 4.0 * np.exp(-xl) - np.exp(-2.0 * xl)
    return np.where(small, series, direct)


def markov_adev(tau, q, T):
    """Allan deviation of a first-order Markov process (module docstring).

    Parameters
    ----------
    tau : array_like, shape (M,)
        Averaging times [s].
    q : float
        Stationary standard deviation of the process [any unit].
    T : float
        Time constant [s].

    Returns
    -------
    numpy.ndarray, shape (M,)
        ``q sqrt(2x - 3 + 4 exp(-x) - exp(-2x)) / x``, ``x = tau / T`` [unit of q].
    """
    x = np.asarray(tau, float) / T
    return q * np.sqrt(np.maximum(_markov_g(x), 0.0)) / x


def model_adev(tau, N, q, T, K=0.0):
    """Allan deviation of white noise ``N`` + Markov ``(q, T)`` + rate random walk ``K``.

    Parameters
    ----------
    tau : array_like, shape (M,)
        Averaging times [s].
    N : float
        White-noise coefficient [unit sqrt(s)] (ini ``pd_mn_*``).
    q, T : float
        Markov bias std [unit] and time constant [s].
    K : float, optional
        Rate random walk coefficient [unit / sqrt(s)].

    Returns
    -------
    numpy.ndarray, shape (M,)
        ``sqrt(N^2/tau + markov_adev^2 + K^2 tau/3)`` [unit].
    """
    tau = np.asarray(tau, float)
    return np.sqrt(N**2 / tau + markov_adev(tau, q, T)**2 + K**2 * tau / 3.0)


def tau_grid(h: float, n: int, per_decade: int = 10, max_fraction: float = 0.125) -> np.ndarray:
    """The averaging grid of :func:`allan_curve`.

    Parameters
    ----------
    h : float
        Sample step [s] (the grid is in samples; ``tau = m h``).
    n : int
        Number of samples.
    per_decade : int, optional
        Points per decade.
    max_fraction : float, optional
        Longest averaging time as a fraction of the record.

    Returns
    -------
    numpy.ndarray of int64, shape (M,)
        Sample counts ``m``, unique, log-spaced from 1 to ``max_fraction * n``.
    """
    top = max(2.0, max_fraction * n)
    m = np.unique(np.round(np.logspace(0.0, math.log10(top), int(per_decade *
                                                             math.log10(top)) + 1)))
    return m.astype(np.int64)


def _alpha_from_slope(log_tau, log_adev) -> np.ndarray:
    """Power-law noise type per point for Greenhall's edf: ``alpha = -mu - 1``, ``mu`` the local
    slope of ``log sigma^2``, rounded and clamped to white (0) .. random walk (-2) frequency
    noise."""
    if log_tau.size < 3:
        return np.zeros(log_tau.size, int)
    mu = 2.0 * np.gradient(log_adev, log_tau)
    return np.clip(np.round(-mu - 1.0), -2, 0).astype(int)


def allan_curve(y, h: float, per_decade: int = 10) -> AllanCurve:
    """Overlapping Allan deviation of rate samples with confidence bounds (allantools).

    Parameters
    ----------
    y : array_like, shape (K,)
        Rate samples at the constant step h (gyro rad/s, accelerometer m/s^2), one axis.
    h : float
        Sample step [s].
    per_decade : int, optional
        Grid points per decade of tau (default 10); tau runs from h to K h / 8.

    Returns
    -------
    AllanCurve

    Raises
    ------
    NavlabError
        Fewer than 64 samples, or a constant record (zero deviation: no noise to analyse).
    """
    import allantools
    y = np.asarray(y, float)
    if y.size < 64:
        raise NavlabError(f"{y.size} samples: the Allan deviation needs at least 64")
    m = tau_grid(h, y.size, per_decade)
    taus, adev, _err, n = allantools.oadev(y - y.mean(), rate=1.0 / h, data_type="freq",
                                           taus=m * h)
    taus, adev, n = np.asarray(taus, float), np.asarray(adev, float), np.asarray(n, int)
    if not np.all(adev > 0) or not np.all(np.isfinite(adev)):
        raise NavlabError("the record has no noise (a constant or repeated signal): zero Allan "
                          "deviation")
    alpha = _alpha_from_slope(np.log(taus), np.log(adev))
    ms = np.round(taus / h).astype(int)
    edf = np.array([allantools.edf_greenhall(alpha=int(a), d=2, m=int(mm), N=y.size,
                                             overlapping=True) for a, mm in zip(alpha, ms)])
    lo, hi = np.array([allantools.confidence_interval(d, e, ci=_CI) for d, e in
                       zip(adev, edf)]).T
    return AllanCurve(taus, adev, lo, hi, edf, alpha, n, float(h), float(y.size * h))


def _log_halfwidth(c: AllanCurve) -> np.ndarray:
    return np.maximum(0.5 * (np.log(c.hi) - np.log(c.lo)), 1e-6)


def _slope_line(c: AllanCurve, slope: float, tau_read: float) -> float:
    """Value at ``tau_read`` of the line of fixed ``slope`` (log-log) fitted, with the confidence
    weights, to the longest run of points whose local slope is within 0.1 of it (NaN: none)."""
    lt, la = np.log(c.tau), np.log(c.adev)
    if lt.size < 3:
        return math.nan
    local = np.gradient(la, lt)
    ok = np.abs(local - slope) < _SLOPE_TOL
    best, start = (0, 0), None
    for i, flag in enumerate(np.append(ok, False)):
        if flag and start is None:
            start = i
        elif not flag and start is not None:
            best = max(best, (i - start, start), key=lambda b: b[0])
            start = None
    length, s0 = best
    if length < 2:
        return math.nan
    sl = slice(s0, s0 + length)
    w = 1.0 / _log_halfwidth(c)[sl]**2
    intercept = np.sum(w * (la[sl] - slope * lt[sl])) / np.sum(w)
    return float(math.exp(intercept + slope * math.log(tau_read)))


def _log_bias(edf) -> np.ndarray:
    """``E[log s] - log sigma`` of a deviation estimate with ``edf`` degrees of freedom
    (``s^2 sigma^-2 edf`` chi-square): ``(digamma(edf/2) - log(edf/2)) / 2``, -0.065 at edf 8."""
    from scipy.special import digamma
    e = np.maximum(np.asarray(edf, float), 0.5)
    return 0.5 * (digamma(e / 2.0) - np.log(e / 2.0))


def _floor_index(c: AllanCurve) -> tuple[int, bool]:
    """Index of the bias-instability reading and whether it is only the curve's end.

    The floor is the first run (two points or more) where the local log-log slope is >= -0.1;
    the reading is its point of the flattest slope (a flicker floor; the plateau of a Markov
    bias; the bottom between white noise and rate random walk).  Without such a run: the lowest
    point of the curve, an upper bound when it is the longest tau."""
    lt, la = np.log(c.tau), np.log(c.adev)
    slope = np.gradient(la, lt) if lt.size >= 3 else np.full(lt.size, -1.0)
    flat = np.append(slope >= -_SLOPE_TOL, False)
    start = None
    for i, f in enumerate(flat):
        if f and start is None:
            start = i
        elif not f and start is not None:
            if i - start >= 2:
                return start + int(np.argmin(np.abs(slope[start:i]))), False
            start = None
    i_min = int(np.argmin(la))
    return i_min, i_min == lt.size - 1


def _residuals(p, lt, la, s, with_k):
    N, q, T = np.exp(p[:3])
    K = math.exp(p[3]) if with_k else 0.0
    return (np.log(model_adev(np.exp(lt), N, q, T, K)) - la) / s


def _fit_one(c: AllanCurve, with_k: bool, n0: float):
    """Best of a multi-start least-squares fit over initial time constants; (result, chi2)."""
    from scipy.optimize import least_squares
    # the log of an estimate is biased low where the degrees of freedom are few: compare the
    # model with the data moved up by that bias
    lt, la, s = np.log(c.tau), np.log(c.adev) - _log_bias(c.edf), _log_halfwidth(c)
    lo_b = [math.log(n0) - 10, math.log(c.adev.min()) - 12, math.log(c.h), -60.0]
    hi_b = [math.log(n0) + 5, math.log(c.adev.max()) + 5, math.log(100 * c.duration), 10.0]
    best = None
    for T0 in np.logspace(math.log10(c.tau[0]), math.log10(c.tau[-1]), 7):
        q0 = max(float(np.interp(math.log(MARKOV_PEAK_X * T0), lt, la, left=la[0],
                                 right=la[-1])), -700.0)
        p0 = [math.log(n0), q0 - math.log(MARKOV_PEAK_RATIO) - 1.0, math.log(T0)]
        if with_k:
            p0.append(la[-1] - 0.5 * (lt[-1] - math.log(RRW_TAU_S)) - 1.0)
        k = len(p0)
        p0 = np.clip(p0, np.array(lo_b[:k]) + 1e-9, np.array(hi_b[:k]) - 1e-9)
        r = least_squares(_residuals, p0, args=(lt, la, s, with_k), bounds=(lo_b[:k], hi_b[:k]),
                          x_scale=1.0, method="trf")
        if best is None or r.cost < best.cost:
            best = r
    return best, 2.0 * best.cost


def _rel_std(r, per_octave: float) -> np.ndarray:
    """Relative 1-sigma of the fitted parameters (the std of their logs) from the Jacobian."""
    J = r.jac
    try:
        cov = np.linalg.pinv(J.T @ J) * per_octave
    except np.linalg.LinAlgError:       # pragma: no cover - pinv of a finite matrix converges
        return np.full(J.shape[1], math.inf)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def fit_noise(c: AllanCurve) -> NoiseFit:
    """The noise terms of one axis from its Allan deviation (module docstring).

    Parameters
    ----------
    c : AllanCurve
        The curve (:func:`allan_curve`); at least 6 grid points.

    Returns
    -------
    NoiseFit

    Raises
    ------
    NavlabError
        Fewer than 6 points on the curve (the record is too short for a fit).
    """
    if c.tau.size < 6:
        raise NavlabError(f"only {c.tau.size} averaging times: the record is too short to fit "
                          "a noise model")
    N = _slope_line(c, -0.5, ARW_TAU_S)
    K = _slope_line(c, 0.5, RRW_TAU_S)
    i_min, at_end = _floor_index(c)
    B, tau_B = float(c.adev[i_min] / BI_FACTOR), float(c.tau[i_min])
    n0 = N if math.isfinite(N) else float(c.adev[0] * math.sqrt(c.tau[0]))
    fits = [_fit_one(c, False, n0), _fit_one(c, True, n0)]
    per_octave = c.tau.size / max(math.log2(c.tau[-1] / c.tau[0]), 1.0)
    per_decade = c.tau.size / max(math.log10(c.tau[-1] / c.tau[0]), 1.0)
    aic = [chi2 / per_octave + 2 * len(r.x) for r, chi2 in fits]
    r, chi2 = fits[int(np.argmin(aic))]
    vals = np.exp(r.x)
    rel = _rel_std(r, per_decade)
    names = ("N", "q", "T", "K")[:len(r.x)]
    notes = []
    T = float(vals[2])
    if T > c.duration / 10:
        notes.append(f"Markov time constant {T:.3g} s is more than a tenth of the record "
                     f"({c.duration:.3g} s): q and T are poorly determined; record longer")
    if T < 3 * c.tau[0]:
        notes.append(f"Markov time constant {T:.3g} s is below the shortest averaging times: "
                     "the bias looks like white noise here")
    for name in ("q", "T"):
        if rel[names.index(name)] > 0.3:
            notes.append(f"Markov {name} uncertain (+-{100 * rel[names.index(name)]:.0f} %): "
                         "record longer")
            break
    return NoiseFit(N=N, B=B, tau_B=tau_B, B_at_end=at_end, K=K,
                    N_fit=float(vals[0]), q=float(vals[1]), T=T,
                    K_fit=float(vals[3]) if len(vals) > 3 else 0.0,
                    rel_std=dict(zip(names, map(float, rel))), chi2=chi2 / c.tau.size,
                    notes=tuple(notes))
