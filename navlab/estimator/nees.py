"""The NEES check of an estimate against the simulator's truth, and the chi-square helpers
shared with the innovation check (:mod:`navlab.estimator.consistency`, docs/consistency.md).

With the simulator's truth (``data/results/sim`` of the same KF times) the true errors of the
real-time or smoothed estimate come from :func:`navlab.core.trueerrors.true_errors` (the same
machinery as navlab-batch's scores); the NEES ``e' P^-1 e`` of the position (``dp_L``) and
attitude (``eps_L``) error states is chi2(3) at every KF step for a consistent filter.  One
run's NEES is correlated in time, so its share of steps inside the BAND_P band varies more
than the innovations' windows do (docs/consistency.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from navlab.core.errorstate import DP, EPS

__all__ = ["BAND_P", "SHARE_MIN", "RATIO_P", "NEES_DOF", "mean_ratio_band", "NEES_BLOCK", "chi2_band", "json_float",
           "json_floats", "NeesConsistency", "nees_values", "nees_summary", "nees_of_run"]

#: two-sided probability of a window's band (and of the NEES band)
BAND_P = 0.95
#: a verdict other than "consistent" needs fewer windows (KF steps) than this inside their band
SHARE_MIN = 0.80
#: two-sided probability of the band of a whole run's mean NEES / 3 (:func:`mean_ratio_band`)
RATIO_P = 0.999
#: the NEES's degrees of freedom (position or attitude error, 3 components)
NEES_DOF = 3
#: KF steps per block of the NEES computation
NEES_BLOCK = 65536


def chi2_band(dof, p: float = BAND_P):
    """Two-sided ``p`` band of ``chi2(dof) / dof`` (dof scalar or array): (lo, hi)."""
    dof = np.asarray(dof, dtype=float)
    a = (1.0 - p) / 2.0
    u, inv = np.unique(dof, return_inverse=True)      # windows share few counts: ppf once each
    lo, hi = stats.chi2.ppf(a, u) / u, stats.chi2.ppf(1.0 - a, u) / u
    return lo[inv].reshape(dof.shape), hi[inv].reshape(dof.shape)


def json_float(x) -> float | None:
    """A number for JSON: None when not finite."""
    return float(x) if x is not None and math.isfinite(float(x)) else None


def json_floats(a) -> list:
    """:func:`json_float` of every entry of ``a`` (flattened)."""
    return [json_float(x) for x in np.asarray(a, dtype=float).ravel()]


@dataclass
class NeesConsistency:
    """The NEES of estimate ``src`` (``KF_u`` or ``smooth``): per quantity (``pos``, ``att``)
    the NEES per KF step ``values[q]`` (N,; NaN where P is not positive definite), the share
    of steps inside the chi2(3) BAND_P band ``share[q]``, the mean NEES / 3 ``ratio[q]`` with
    its band ``ratio_band[q]`` (:func:`mean_ratio_band`), and a verdict per quantity: "too
    optimistic" / "too pessimistic" when the mean is outside its band *and* fewer than
    SHARE_MIN of the steps are inside theirs, else "consistent"."""

    src: str
    t: np.ndarray
    values: dict
    share: dict
    ratio: dict
    verdict: dict
    band: tuple
    ratio_band: dict = None

    def line(self) -> str:
        """``consistency NEES <src>: position ..., attitude ...`` for the log."""
        part = {"pos": "position", "att": "attitude"}
        rb = self.ratio_band or {}

        def band(q):
            lo, hi = rb.get(q, (math.nan, math.nan))
            return f" (band {lo:.3g}-{hi:.3g})" if math.isfinite(lo) else ""
        return f"consistency NEES {self.src}: " + ", ".join(
            f"{part[q]} {self.verdict[q]}, {100 * self.share[q]:.0f} % of KF steps in the "
            f"{100 * BAND_P:.0f} % band, NEES/3 {self.ratio[q]:.3g}{band(q)}"
            for q in self.values)

    def record(self) -> dict:
        """Plain JSON types for the store's meta."""
        rb = self.ratio_band or {}
        return {q: {"verdict": self.verdict[q], "share_in_band": json_float(self.share[q]),
                    "nees_ratio": json_float(self.ratio[q]),
                    "nees_ratio_band": json_floats(rb.get(q, (math.nan, math.nan)))}
                for q in self.values} | {
            "band": [float(b) for b in self.band]}


def nees_values(err) -> dict:
    """NEES of position and attitude per KF step (NaN where P is not positive definite, e.g.
    a perfect initial state).

    Parameters
    ----------
    err : navlab.core.trueerrors.RunErrors
        True errors and covariance blocks of an estimate (N steps).

    Returns
    -------
    dict
        ``{"pos": (N,), "att": (N,)}`` (dimensionless)."""
    from navlab.core.trueerrors import nees
    out = {}
    for q, sl, P in (("pos", DP, err.P_pos), ("att", EPS, err.P_att)):
        P = np.asarray(P, dtype=float)
        v = np.full(P.shape[0], np.nan)
        pd = np.all(np.linalg.eigvalsh(P) > 0.0, axis=1)
        v[pd] = nees(err.e[pd][:, sl], P[pd])
        out[q] = v
    return out


def nees_summary(src: str, t, values: dict) -> NeesConsistency:
    """The NEES check of estimate ``src`` from its NEES per KF step.

    Parameters
    ----------
    src : str
        ``"KF_u"`` or ``"smooth"``.
    t : (N,) array_like
        KF times [s].
    values : dict
        :func:`nees_values`.

    Returns
    -------
    NeesConsistency
    """
    lo, hi = chi2_band(NEES_DOF)
    band = (float(lo * NEES_DOF), float(hi * NEES_DOF))
    share, ratio, verdict, ratio_band = {}, {}, {}, {}
    for q, v in values.items():
        ok = np.isfinite(v)
        share[q] = float(np.mean((v[ok] >= band[0]) & (v[ok] <= band[1]))) if ok.any() \
            else math.nan
        ratio[q] = float(np.mean(v[ok]) / NEES_DOF) if ok.any() else math.nan
        ratio_band[q] = mean_ratio_band(v[ok])
        outside = not (ratio_band[q][0] <= ratio[q] <= ratio_band[q][1])
        verdict[q] = ("consistent" if not (share[q] < SHARE_MIN and outside) else
                      "too optimistic" if ratio[q] > 1.0 else "too pessimistic")
    return NeesConsistency(src, np.asarray(t, dtype=float), values, share, ratio, verdict, band,
                           ratio_band)


def mean_ratio_band(v, p: float = RATIO_P) -> tuple[float, float]:
    """Two-sided ``p`` band of the time average of a consistent run's NEES / 3.

    One run's NEES is correlated from step to step (the errors change slowly), so its average
    over N steps has the spread of chi2(3 N_eff) / (3 N_eff) with the effective number of steps
    ``N_eff = N (1 - rho) / (1 + rho)`` (rho the lag-1 autocorrelation of the NEES series, the
    first-order Markov approximation, as for the innovations' NIS: docs/consistency.md).

    Parameters
    ----------
    v : (N,) ndarray
        The finite NEES values, in time order.
    p : float
        Two-sided probability.

    Returns
    -------
    (lo, hi) : tuple of float
        The band of mean(NEES) / 3; (nan, nan) without values.
    """
    v = np.asarray(v, dtype=float)
    if v.size < 2:
        return (math.nan, math.nan)
    x = v - v.mean()
    den = float(np.dot(x, x))
    rho = float(np.dot(x[1:], x[:-1]) / den) if den > 0 else 0.0
    n_eff = v.size * ((1.0 - rho) / (1.0 + rho) if rho > 0 else 1.0)
    lo, hi = chi2_band(max(NEES_DOF * n_eff, 1e-3), p)
    return (float(lo), float(hi))


class _Rows:
    """The rows k0 .. k1-1 of every variable of a mapping of histories (read on access)."""

    def __init__(self, V, k0: int, k1: int):
        self.V, self.k0, self.k1 = V, k0, k1

    def __contains__(self, name) -> bool:
        return name in self.V

    def __getitem__(self, name):
        return np.asarray(self.V[name][self.k0:self.k1])


def nees_of_run(est, sim, src: str, where) -> NeesConsistency:
    """The NEES of ``src`` over the run, computed NEES_BLOCK KF steps at a time (the true
    errors' temporaries stay bounded on long missions)."""
    from navlab.core.trueerrors import true_errors
    t = np.asarray(est["KF_tv"], dtype=float)
    parts = [nees_values(true_errors(_Rows(est, k0, k0 + NEES_BLOCK), sim, src, where))
             for k0 in range(0, t.size, NEES_BLOCK)]
    return nees_summary(src, t, {q: np.concatenate([p[q] for p in parts]) if parts
                                 else np.empty(0) for q in ("pos", "att")})
