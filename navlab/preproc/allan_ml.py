"""Maximum-likelihood noise model of a static record: Whittle's likelihood of the periodogram.

navlab's IMU noise model of one axis (IMU_sim.ini / estimator.ini ``pd_mn_*``, ``std_*_bias``,
``T_*_bias``) is white rate noise of density ``N`` plus a first-order Markov bias of stationary
std ``q`` and time constant ``T``, sampled at the step ``h``: ``y_k = w_k + b_k``, ``w_k`` white of
variance ``N^2 / h``, ``b_k = a b_(k-1) + e_k`` with ``a = exp(-h / T)`` (the exact
discretisation the simulator draws, navlab.core.stochastic).  The fit works on the averages of
blocks of ``m`` samples (``m = 1`` up to :data:`MAX_SAMPLES` samples; longer records are averaged
so that memory stays bounded).  The block averages at the step ``H = m h`` are white noise of
variance ``N^2 / H`` plus the block averages of the AR(1) process, whose autocovariance is
``g0 / m^2`` at lag 0 and ``(c1 / m^2) A^(l-1)`` at lag ``l >= 1``, with ``A = a^m``,

    ``g0 = q^2 [m (1 + a) / (1 - a) - 2 a (1 - a^m) / (1 - a)^2]``,
    ``c1 = q^2 a (1 - a^m)^2 / (1 - a)^2``,

so their spectral density per sample at the angular frequency ``w`` [rad/sample] is, exactly
(aliasing included),

    ``S(w) = N^2 / H + [g0 + 2 c1 (cos w - A) / (1 - 2 A cos w + A^2)] / m^2``

(``m = 1``: ``N^2 / h + q^2 (1 - a^2) / (1 - 2 a cos w + a^2)``, navlab.preproc.allan_bound).
Whittle's approximation of the Gaussian likelihood (Brockwell & Davis, "Time Series: Theory and
Methods", 2nd ed., sec. 10.8) treats the periodogram ordinates ``I_j = |sum_k z_k exp(-i w_j k)|^2
/ n`` at the Fourier frequencies ``w_j = 2 pi j / n``, ``j = 1 .. (n-1)/2``, as independent
``S(w_j)`` times a unit exponential: ``-log L = sum_j [log S(w_j) + I_j / S(w_j)]``.  It is
minimised over ``(log N, log q, log T)`` (``scipy.optimize.minimize``, trust region with the
expected information as the Hessian, from the best of a start grid over ``T`` on a band-averaged
periodogram), and the parameters' covariance is the inverse of the expected (Fisher) information
``sum_j (dS/dtheta_i)(dS/dtheta_j) / S^2`` at the estimate: for ``m = 1`` the Cramer-Rao bound of
allan_bound at the estimate, so the fit is efficient (benchmarks/bench_allan.py measures its
spread over seeds against the bound).

Does the model fit?  At the estimate the ratios ``I_j / S_j`` are independent unit exponentials.
Over log-spaced frequency bands of at least :data:`MIN_BAND` ordinates, the deviance of a free
power level per band, ``G = sum_b 2 c_b (r_b - 1 - ln r_b) / (1 + 1 / (6 c_b))`` (``r_b`` the
band's mean ratio, ``c_b`` its ordinates, Bartlett's correction), is chi-square with (bands - 3)
degrees of freedom when the model holds.  A p-value below :data:`P_MISFIT` says the record is
not white noise + one Markov bias (a random walk, flicker, several processes, a trend ...): then
the report says so, names the band of the worst mismatch, and its ``T`` is not to be trusted.
A spectrum test cannot tell a Markov bias whose time constant is a sizeable part of the record
from a random walk, nor a weak bias from none: twice the log-likelihood ratio of the estimate
over the random-walk limit (``T`` a thousand records, ``N`` and ``q`` refitted) and over white
noise alone must reach :data:`LR_LIMIT` (the 99 % point of chi-square with one degree of
freedom), else the report says that ``T`` has no upper limit (or that there is no bias) and the
ini lines do not take the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from navlab.core.errors import NavlabError

__all__ = ["MLFit", "fit_ml", "block_spectrum", "block_fisher", "block_length", "periodogram",
           "MAX_SAMPLES", "MIN_BAND", "P_MISFIT", "LR_LIMIT"]

#: most samples the periodogram is taken of (longer records are block-averaged: 32 MB of rfft)
MAX_SAMPLES = 1 << 22
#: fewest periodogram ordinates per band of the goodness-of-fit test
MIN_BAND = 32
#: p-value below which the model is said not to fit
P_MISFIT = 1e-3
#: likelihood ratio (chi-square, 1 degree of freedom, 99 %) below which the record cannot tell
#: the Markov bias from white noise (q = 0) or from a random walk (T beyond the record)
LR_LIMIT = 6.63
_BANDS_PER_DECADE = 8
_MAX_ITER = 200


@dataclass(frozen=True)
class MLFit:
    """The maximum-likelihood white + Markov model of one axis (module docstring).

    N [unit sqrt(s)], q [unit], T [s]: the estimate (unit: rad/s or m/s^2); rel_std {"N", "q",
    "T": relative 1-sigma} from the expected information at the estimate (the Cramer-Rao bound
    of the data used); cov (3, 3) covariance of (ln N, ln q, ln T); m samples per block, H = m h
    [s] the step of the data used, n their number; nll the minimised ``-log L``; deviance G, dof,
    p_fit its p-value; worst_hz, worst_ratio the band centre [Hz] and the data/model power ratio
    of the worst band; lr_white, lr_rw: twice the log-likelihood the estimate gains over white
    noise alone (q = 0) and over the random-walk limit (T a thousand records); fits: the model
    fits (p_fit >= P_MISFIT), both ratios reach LR_LIMIT and T is determined; notes: why not,
    or what else to know."""
    N: float
    q: float
    T: float
    rel_std: dict
    cov: np.ndarray
    m: int
    H: float
    n: int
    nll: float
    deviance: float
    dof: int
    p_fit: float
    worst_hz: float
    worst_ratio: float
    lr_white: float
    lr_rw: float
    fits: bool
    notes: tuple


def block_length(n: int, max_samples: int = MAX_SAMPLES) -> int:
    """Samples per block so that at most ``max_samples`` block averages remain.

    Parameters
    ----------
    n : int
        Samples in the record.
    max_samples : int, optional
        Most block averages.

    Returns
    -------
    int
        ``ceil(n / max_samples)`` (1 for records up to ``max_samples``).
    """
    return max(1, -(-int(n) // int(max_samples)))


def _ar_terms(q, T, h, m):
    """(g0, c1, A, 1 - A) of the block-averaged AR(1) part (module docstring), in forms without
    cancellation for ``h << T`` (geometric sums); a complex T is allowed (complex-step
    derivative)."""
    x = h / T
    a = np.exp(-x)
    one_A = -np.expm1(-m * x)
    s = one_A / -np.expm1(-x) if m > 1 else 1.0          # sum of a^k, k = 0 .. m-1
    k = np.arange(1, m)
    g0 = q * q * (m + 2.0 * np.sum((m - k) * np.exp(-np.outer(x, k)))) if m > 1 else q * q
    return g0, q * q * a * s * s, np.exp(-m * x), one_A


def block_spectrum(N: float, q: float, T: float, h: float, m: int, vers_w, derivs: bool = False):
    """Spectral density per sample of ``m``-sample block averages of white + Markov samples.

    Parameters
    ----------
    N : float
        White-noise density [unit sqrt(s)].
    q : float
        Markov stationary std [unit].
    T : float
        Markov time constant [s].
    h : float
        Sample step of the record [s].
    m : int
        Samples per block (1: the samples themselves).
    vers_w : numpy.ndarray, shape (J,)
        ``1 - cos w = 2 sin^2(w / 2)`` of the angular frequencies ``w`` [rad per block] (so the
        lowest frequencies keep their precision).
    derivs : bool, optional
        Also return the derivatives with respect to ``ln N``, ``ln q``, ``ln T``.

    Returns
    -------
    S : numpy.ndarray, shape (J,)
        ``S(w)`` [unit^2] (module docstring).
    dS : numpy.ndarray, shape (3, J)
        Only with ``derivs``: ``dS / d(ln N, ln q, ln T)``.
    """
    H = m * h
    g0, c1, A, one_A = _ar_terms(q, T, h, m)
    cA = one_A - vers_w                                   # cos w - A
    D = one_A * one_A + 2.0 * A * vers_w                  # 1 - 2 A cos w + A^2
    g = cA / D
    M = (g0 + 2.0 * c1 * g) / (m * m)
    S = N * N / H + M
    if not derivs:
        return S
    eps = 1e-20 * T                                       # complex step in T: exact derivatives
    g0c, c1c, Ac, _ = _ar_terms(q, T + 1j * eps, h, m)
    dg0, dc1, dA = (float(np.imag(v)) / eps * T for v in (g0c, c1c, Ac))   # d / d ln T
    dg_dA = (2.0 * cA * cA - D) / (D * D)
    dT = (dg0 + 2.0 * dc1 * g + 2.0 * c1 * dg_dA * dA) / (m * m)
    return S, np.stack([np.full_like(vers_w, 2.0 * N * N / H), 2.0 * M, dT])


def block_fisher(N: float, q: float, T: float, h: float, m: int, n: int) -> np.ndarray:
    """Whittle's expected information of ``(ln N, ln q, ln T)`` from ``n`` block averages.

    Parameters
    ----------
    N, q, T : float
        The model [unit sqrt(s)], [unit], [s].
    h : float
        Sample step [s].
    m : int
        Samples per block.
    n : int
        Number of block averages.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``sum_j dS_i dS_j / S^2`` over ``w_j = 2 pi j / n``, ``j = 1 .. (n-1)/2``; its inverse is
        the covariance of the relative errors (the Cramer-Rao bound of those data).
    """
    F = np.zeros((3, 3))
    J = (n - 1) // 2
    for j0 in range(1, J + 1, 1 << 20):              # bounded memory
        v = _versine(np.arange(j0, min(j0 + (1 << 20), J + 1)), n)
        S, dS = block_spectrum(N, q, T, h, m, v, derivs=True)
        u = dS / S
        F += u @ u.T
    return F


def _versine(j, n):
    """``1 - cos(2 pi j / n)`` without cancellation."""
    return 2.0 * np.sin(np.pi * np.asarray(j, float) / n)**2


def periodogram(y, h: float, max_samples: int = MAX_SAMPLES):
    """Block averages' periodogram of one axis (module docstring).

    Parameters
    ----------
    y : array_like, shape (K,)
        Rate samples at the step h [unit].
    h : float
        Sample step [s].
    max_samples : int, optional
        Most block averages (:func:`block_length`).

    Returns
    -------
    I : numpy.ndarray, shape (J,)
        ``|rfft|^2 / n`` at ``j = 1 .. (n-1)/2`` [unit^2].
    vers_w : numpy.ndarray, shape (J,)
        ``1 - cos(2 pi j / n)``.
    m : int
        Samples per block.
    n : int
        Number of block averages used.
    """
    import scipy.fft
    y = np.asarray(y, float)
    m = block_length(y.size, max_samples)
    n = y.size // m
    z = y[:n * m].reshape(n, m).mean(axis=1) if m > 1 else y
    J = (n - 1) // 2
    X = scipy.fft.rfft(z - z.mean(), workers=1)[1:J + 1]
    I = (X.real**2 + X.imag**2) / n
    return I, _versine(np.arange(1, J + 1), n), m, n


def _bands(J: int) -> np.ndarray:
    """Edges (0-based ordinate indices) of log-spaced bands of at least MIN_BAND ordinates."""
    top = math.log10(max(J, 2))
    raw = np.unique(np.round(np.logspace(0.0, top, int(_BANDS_PER_DECADE * top) + 2)).astype(int))
    edges = [0]
    for e in raw:
        if e - edges[-1] >= MIN_BAND and J - e >= MIN_BAND:
            edges.append(int(e))
    edges.append(J)
    return np.asarray(edges)


def _band_means(x, edges):
    cs = np.concatenate([[0.0], np.cumsum(x)])
    c = np.diff(edges)
    return (cs[edges[1:]] - cs[edges[:-1]]) / c, c


class _Whittle(NamedTuple):
    """What the likelihood is evaluated on: periodogram I (J,), 1 - cos w (J,), the record step
    h [s], samples per block m, per-ordinate weights (None, or the band sizes of a
    band-averaged periodogram) and the box (lo, hi) of (ln N, ln q, ln T) kept to (so that a
    record whose bias is a random walk sends T to the box, not to overflow)."""
    I: np.ndarray
    vers_w: np.ndarray
    h: float
    m: int
    weights: np.ndarray | None
    lo: np.ndarray
    hi: np.ndarray


def _objective(p, d: _Whittle):
    """(-log L / J, its gradient, the expected information / J) at ``p = ln(N, q, T)``."""
    N, q, T = np.exp(np.clip(p, d.lo, d.hi))
    S, dS = block_spectrum(N, q, T, d.h, d.m, d.vers_w, derivs=True)
    w = 1.0 if d.weights is None else d.weights
    r = d.I / S
    u = dS / S
    scale = float(np.sum(w * np.ones_like(S)))
    f = float(np.sum(w * (np.log(S) + r))) / scale
    g = (u * (w * (1.0 - r))).sum(axis=1) / scale
    F = (u * w) @ u.T / scale
    return f, g, F


def _minimise(p0, d: _Whittle):
    from scipy.optimize import minimize
    cache = {}

    def ev(p):
        key = tuple(p)
        if key not in cache:
            cache.clear()
            cache[key] = _objective(p, d)
        return cache[key]
    return minimize(lambda p: ev(p)[0], p0, jac=lambda p: ev(p)[1], hess=lambda p: ev(p)[2],
                    method="trust-exact", options={"maxiter": _MAX_ITER, "gtol": 1e-9})


def _start(d: _Whittle, n: int, start):
    """Start values: the best over a grid of T of the band-averaged Whittle fit (and ``start``)."""
    H = d.m * d.h
    J = d.I.size
    edges = _bands(J)
    Ib, c = _band_means(d.I, edges)
    vb, _ = _band_means(d.vers_w, edges)
    white = float(np.mean(d.I[J // 2:]))
    low = float(np.mean(d.I[:max(J // 1000, 4)]))
    starts = []
    for T0 in np.logspace(math.log10(3 * H), math.log10(n * H / 10), 6):
        q0 = math.sqrt(max(low - white, 0.05 * white) * H / (2.0 * T0))
        starts.append(np.log([math.sqrt(white * H), q0, T0]))
    if start is not None and all(v > 0 and math.isfinite(v) for v in start):
        starts.append(np.clip(np.log(np.asarray(start, float)), d.lo, d.hi))
    banded = d._replace(I=Ib, vers_w=vb, weights=c.astype(float))
    best = None
    for p0 in starts:
        r = _minimise(p0, banded)
        if np.all(np.isfinite(r.x)) and (best is None or r.fun < best.fun):
            best = r
    return np.clip(best.x, d.lo, d.hi)


def _polish(x, d: _Whittle, steps: int = 20):
    """Fisher-scoring steps (halved while they do not lower the objective) until the Newton
    decrement ``g' F^-1 g`` of the full likelihood is below 1e-8 (the step is then far below a
    thousandth of a standard deviation); a parameter at its box with the gradient pushing out
    (white noise below what the record resolves, a random walk's T) is held there.
    Returns (x, converged)."""
    J = d.I.size if d.weights is None else float(np.sum(d.weights))
    f, g, F = _objective(x, d)
    for _ in range(steps + 1):
        held = ((x <= d.lo + 1e-9) & (g > 0)) | ((x >= d.hi - 1e-9) & (g < 0))
        free = ~held
        step = np.zeros(3)
        try:
            step[free] = -np.linalg.solve(F[np.ix_(free, free)], g[free])
        except np.linalg.LinAlgError:
            return x, False
        if J * float(-g @ step) < 1e-8:
            return x, True
        t = 1.0
        for _ in range(30):
            x1 = np.clip(x + t * step, d.lo, d.hi)
            f1, g1, F1 = _objective(x1, d)
            if np.isfinite(f1) and f1 < f:
                break
            t *= 0.5
        else:
            return x, False
        x, f, g, F = x1, f1, g1, F1
    return x, False


def _goodness(I, S, h, m, n):
    """(deviance, dof, p, worst band centre Hz, its power ratio) of the band test."""
    from scipy.stats import chi2
    edges = _bands(I.size)
    r, c = _band_means(I / S, edges)
    G_b = 2.0 * c * (r - 1.0 - np.log(r)) / (1.0 + 1.0 / (6.0 * c))
    dof = max(r.size - 3, 1)
    G = float(G_b.sum())
    i = int(np.argmax(G_b))
    centre = 0.5 * (edges[i] + edges[i + 1]) + 1.0
    return G, dof, float(chi2.sf(G, dof)), centre / (n * m * h), float(r[i])


def fit_ml(y, h: float, *, start=None, max_samples: int = MAX_SAMPLES) -> MLFit:
    """Maximum-likelihood white noise + first-order Markov model of one axis (module docstring).

    Parameters
    ----------
    y : array_like, shape (K,)
        Rate samples at the constant step h (gyro rad/s, accelerometer m/s^2), one axis, at rest.
    h : float
        Sample step [s].
    start : tuple of float, optional
        ``(N, q, T)`` to try as a start as well (e.g. the Allan fit's).
    max_samples : int, optional
        Most block averages (:data:`MAX_SAMPLES`: 6 h at 100 Hz are used sample by sample).

    Returns
    -------
    MLFit

    Raises
    ------
    NavlabError
        Fewer than 64 block averages, or no noise (a constant record).
    """
    y = np.asarray(y, float)
    if y.size < 64 or not np.all(np.isfinite(y)):
        raise NavlabError(f"{y.size} samples (or not all finite): the likelihood fit needs at "
                          "least 64 finite samples")
    I, vers_w, m, n = periodogram(y, h, max_samples)
    if not np.any(I > 0):
        raise NavlabError("the record has no noise (a constant signal): nothing to fit")
    I = np.maximum(I, np.max(I) * 1e-30)
    H, L = m * h, n * m * h
    sd = math.sqrt(float(np.mean(I)))                 # the std of the data [unit]
    lo = np.log([sd * math.sqrt(H) * 1e-8, sd * 1e-8, H / 10.0])
    hi = np.log([sd * math.sqrt(H) * 1e2, sd * 1e4, 1e3 * L])
    d = _Whittle(I, vers_w, h, m, None, lo, hi)
    x, converged = _polish(_start(d, n, start), d)
    if not converged:                  # far from the start: the trust region on the full data
        x, converged = _polish(_minimise(x, d).x, d)
    x = np.clip(x, lo, hi)
    N, q, T = (float(v) for v in np.exp(x))
    S = block_spectrum(N, q, T, h, m, vers_w)
    F = block_fisher(N, q, T, h, m, n)
    try:
        cov = np.linalg.inv(F)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    rel = np.sqrt(np.where(np.diag(cov) >= 0, np.diag(cov), np.inf))
    G, dof, p, worst_hz, worst_ratio = _goodness(I, S, h, m, n)
    f_hat = _objective(x, d)[0]
    lr_white = 2.0 * I.size * (math.log(float(np.mean(I))) + 1.0 - f_hat)
    lr_rw = 2.0 * I.size * (_random_walk_nll(x, d) - f_hat)
    notes = _notes(N, q, T, rel, H, L, p, worst_hz, worst_ratio, converged, lr_white, lr_rw)
    fits = not any(s.startswith("!") for s in notes)
    return MLFit(N=N, q=q, T=T, rel_std=dict(zip("NqT", map(float, rel))), cov=cov, m=m,
                 H=H, n=n, nll=f_hat * I.size, deviance=G, dof=dof, p_fit=p,
                 worst_hz=worst_hz, worst_ratio=worst_ratio, lr_white=max(lr_white, 0.0),
                 lr_rw=max(lr_rw, 0.0), fits=fits, notes=tuple(s.lstrip("!") for s in notes))


def _random_walk_nll(x, d: _Whittle) -> float:
    """``-log L / J`` of the random-walk limit: T held at the box's top (a thousand records), N
    and q refitted (q starting where ``q^2 / T``, the rate random walk, is the estimate's): the
    band-averaged fit, then Fisher scoring on the full likelihood."""
    lnT = float(d.hi[2])
    p0 = np.array([x[0], min(x[1] + 0.5 * (lnT - x[2]), d.hi[1]), lnT])
    rw = d._replace(lo=np.array([d.lo[0], d.lo[1], lnT]), hi=d.hi.copy())
    edges = _bands(d.I.size)
    Ib, c = _band_means(d.I, edges)
    vb, _ = _band_means(d.vers_w, edges)
    banded = rw._replace(I=Ib, vers_w=vb, weights=c.astype(float))
    p1, _ = _polish(p0, banded, steps=60)
    p2, _ = _polish(p1, rw)
    return float(min(_objective(p2, rw)[0], _objective(p0, rw)[0]))


def _notes(N, q, T, rel, H, L, p, worst_hz, worst_ratio, converged, lr_white, lr_rw) -> list:
    """What makes the estimate untrustworthy ("!" first: the ini lines must not take it)."""
    out = []
    if lr_rw < LR_LIMIT and T <= L / 10:
        out.append(f"!this record does not tell the bias from a random walk (likelihood ratio "
                   f"{max(lr_rw, 0.0):.3g} < {LR_LIMIT}: T = {T:.3g} s has no upper limit); "
                   "record longer, or model it as a random walk")
    if lr_white < LR_LIMIT:
        out.append(f"!no Markov bias distinct from white noise (likelihood ratio "
                   f"{max(lr_white, 0.0):.3g} < {LR_LIMIT})")
    if p < P_MISFIT:
        more = "more" if worst_ratio > 1 else "less"
        out.append(f"!white noise + one Markov bias does not fit this record's spectrum "
                   f"(p = {p:.2g}; near {worst_hz:.3g} Hz the data have {worst_ratio:.3g} times "
                   f"the model's power, {more}): a random walk, flicker, a trend or several "
                   "processes; T is not to be trusted")
    if not converged:
        out.append("!the likelihood maximisation did not converge")
    if not rel[0] < 0.5:
        out.append(f"white noise not resolved (N = {N:.3g} +-{100 * rel[0]:.3g} %): the Markov "
                   "bias dominates up to the highest frequency of the record")
    if T > L / 10:
        out.append(f"!Markov time constant {T:.3g} s is more than a tenth of the record "
                   f"({L:.3g} s): the bias looks like a random walk (rate random walk) here, "
                   "not a Markov process; record longer, or model it as a random walk")
    elif T < 3 * H:
        out.append(f"!Markov time constant {T:.3g} s is below three sample steps ({H:.3g} s): "
                   "the bias looks like white noise here")
    elif (not np.all(np.isfinite(rel)) or rel[1] > 0.5 or rel[2] > 0.5) and lr_white >= LR_LIMIT:
        out.append(f"!the Markov bias is not determined (q +-{100 * rel[1]:.3g} %, T "
                   f"+-{100 * rel[2]:.3g} %): no bias distinct from white noise over this record")
    return out
