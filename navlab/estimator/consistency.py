"""Is the run consistent?  A verdict per measurement from the filter's own innovations, and the
NEES against the truth when the working directory has one (docs/consistency.md).

For every measurement the filter processed (whatever :attr:`FilterResult.innov
<navlab.estimator.kalman.FilterResult>` holds: aiding sensors and pseudo-measurements alike) the
standardized innovations ``w = L_s^-1 nu`` of each event are, for a filter whose R and Q fit the
data, independent N(0, I_d) vectors (the innovation sequence of an optimal filter is white).
From them:

* the normalised innovation squared of each event ``NIS = |w|^2 ~ chi2(d)``;
* over a sliding window of ``window_s`` seconds (ending at each event once the run is that long)
  the mean ``NIS / d`` against the two-sided 95 % band ``chi2.ppf([0.025, 0.975], n d) / (n d)``
  of the n events in it; ``share_in_band`` the fraction of window positions inside;
* ``nis_ratio`` the mean NIS / d over all events, against the 99.9 % two-sided band of
  ``chi2(N_eff d) / (N_eff d)``, N_eff the effective sample size ``N (1 - rho) / (1 + rho)``
  of an AR(1) sequence with the measured lag-1 autocorrelation rho (rho > 0; else N);
* ``lag1`` the lag-1 autocorrelation of each component of w over the event sequence; for a white
  sequence it is N(0, 1/N), so ``|rho| > 3.29 / sqrt(N)`` is significant at 99.9 %;
* ``r_factor`` the suggested measurement-noise variance factor: ``S_rr = (H P H')_rr + R_rr``,
  and the factor f that brings the innovations' normalised mean square to 1 lies between the
  one that holds H P H' fixed (``mean(nu_r^2 / ((H P H')_rr + f R_rr)) = 1``) and the one that
  scales all of S (``mean(nu_r^2 / S_rr)``); the suggestion is their geometric mean
  (:func:`r_factors`; ``sqrt(f)`` for the std keys).

The verdict (thresholds: module constants, reasons in docs/consistency.md): "too optimistic" /
"too pessimistic" when the mean NIS / d is beyond its 99.9 % band above / below *and* fewer than
SHARE_MIN of the windows are inside their 95 % band; else "not white" when a component's
``|lag1|`` is both significant and above RHO_MIN (a correlated error the model lacks); else
"consistent".  ``white`` says the whiteness test alone (the line adds "also not white" to a
too optimistic / pessimistic verdict).

With the simulator's truth (``data/results/sim`` of the same time steps) the NEES of position
and attitude (3 degrees of freedom each, :func:`navlab.core.trueerrors.nees`) of the real-time
and the smoothed estimate at every KF step against the chi2(3) 95 % band
(:mod:`navlab.estimator.nees`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from navlab.estimator.nees import (BAND_P, SHARE_MIN, NeesConsistency, chi2_band, json_float,
                                   json_floats, nees_of_run, nees_summary, nees_values)
from navlab.sensors import registry

__all__ = ["WINDOW_S", "BAND_P", "RATIO_P", "SHARE_MIN", "RHO_MIN", "WHITE_Z", "FACTOR_FLOOR",
           "FACTOR_CAP", "MeasurementConsistency", "NeesConsistency", "ConsistencyReport",
           "windowed_nis", "lag1_autocorrelation", "r_factors", "assess_measurement",
           "nees_values", "nees_summary", "chi2_band", "assess_run", "white_keys", "check_run"]

#: sliding-window length [s] of the windowed NIS
WINDOW_S = 60.0
#: two-sided probability of the band of the mean NIS / d over the run
RATIO_P = 0.999
#: "not white" needs a lag-1 autocorrelation above this (and significant)
RHO_MIN = 0.3
#: the 99.9 % two-sided normal quantile: a white sequence's lag-1 bound is WHITE_Z / sqrt(N)
WHITE_Z = float(stats.norm.ppf(0.9995))
#: the smallest R factor suggested (when the innovations are smaller than H P H' alone)
FACTOR_FLOOR = 0.01
#: the largest R factor suggested
FACTOR_CAP = 1e4


def windowed_nis(t, nis, dim: int, window_s: float = WINDOW_S, n_eff_scale: float = 1.0):
    """Mean NIS / d over the sliding window ``(t_k - window_s, t_k]`` ending at each event k
    whose window lies inside the run (all events when the run is shorter than a window: then
    the window is the run).

    Parameters
    ----------
    t : (M,) array_like
        Event times [s], increasing.
    nis : (M,) array_like
        Normalised innovation squared ``|w|^2`` of each event (dimensionless).
    dim : int
        Rows per event d.
    window_s : float
        Window length [s].
    n_eff_scale : float
        Effective share of independent events (1 for a white sequence): the band's degrees of
        freedom are ``n d n_eff_scale``.

    Returns
    -------
    tw, ratio, lo, hi : (K,) ndarray
        The window ends [s], the mean NIS / d in each window and its two-sided BAND_P band.
    """
    t = np.asarray(t, dtype=float)
    nis = np.asarray(nis, dtype=float)
    if t.size == 0:
        e = np.empty(0)
        return e, e, e, e
    w = min(float(window_s), float(t[-1] - t[0]))
    c = np.concatenate([[0.0], np.cumsum(nis)])
    k = np.flatnonzero(t - t[0] >= w - 1e-9)
    j0 = np.searchsorted(t, t[k] - w, side="right") if w > 0 else k
    j0 = np.minimum(j0, k)
    if w >= t[-1] - t[0]:
        j0 = np.zeros_like(k)                 # the run shorter than a window: all of it
    n = (k + 1 - j0).astype(float)
    ratio = (c[k + 1] - c[j0]) / (n * dim)
    lo, hi = chi2_band(np.maximum(n * dim * n_eff_scale, 1e-3))
    return t[k], ratio, lo, hi


def lag1_autocorrelation(w) -> np.ndarray:
    """Lag-1 autocorrelation of each component over the event sequence.

    Parameters
    ----------
    w : (M, d) array_like
        Standardized innovations (dimensionless).

    Returns
    -------
    (d,) ndarray
        ``sum_k (w_k - m)(w_{k+1} - m) / sum_k (w_k - m)^2`` per component (NaN with fewer
        than 3 events)."""
    w = np.asarray(w, dtype=float)
    if w.shape[0] < 3:
        return np.full(w.shape[1], np.nan)
    x = w - w.mean(axis=0)
    den = np.sum(x * x, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, np.sum(x[1:] * x[:-1], axis=0) / den, np.nan)


def r_factors(nu, sig, rsig):
    """The measurement-noise variance factor per component that would make the innovations'
    normalised mean square what the filter predicts, between its two bounding estimates.

    With ``S_rr = (H P H')_rr + R_rr`` per event, changing R to ``f R`` changes the filter's
    own ``H P H'`` too, by an amount the record cannot tell.  The two extremes:

    * ``f_fixed``: H P H' unchanged (the innovation-based estimate ``R' = E[nu^2] - H P H'``):
      f solves ``mean_k(nu_r^2 / ((H P H')_rr + f R_rr)) = 1`` (the mean of ``nu^2 / S`` rather
      than ``mean(nu^2) - mean(H P H')``, so that the large S of the first events, before the
      filter has forgotten P0, do not dominate);
    * ``f_scaled``: H P H' scales with R (the whole S does): ``f = mean_k(nu_r^2 / S_rr)``.

    The first overshoots (a filter with too small an R also has too small an H P H'), the
    second falls short when H P H' is partly the other sensors' and Q's; the suggestion is
    their geometric mean ``f = sqrt(f_fixed f_scaled)`` (docs/consistency.md: the right factor
    was between the two in 70-100 % of the seeds).

    Parameters
    ----------
    nu : (M, d) array_like
        Innovations (measurement unit).
    sig : (M, d) array_like
        Their predicted std ``sqrt(S_rr)`` (same unit).
    rsig : (M, d) array_like
        The measurement noise std ``sqrt(R_rr)`` used (same unit).

    Returns
    -------
    f, f_fixed, f_scaled : (d,) ndarray
        Per component, each in [FACTOR_FLOOR, FACTOR_CAP] (NaN where R is 0)."""
    from scipy.optimize import brentq
    nu, sig, rsig = (np.asarray(a, dtype=float) for a in (nu, sig, rsig))
    R = rsig ** 2
    S = sig ** 2
    HPH = np.maximum(S - R, 0.0)
    fixed = np.full(nu.shape[1], np.nan)
    scaled = np.full(nu.shape[1], np.nan)
    for r in range(nu.shape[1]):
        if not np.any(R[:, r] > 0):
            continue
        n2, h, q = nu[:, r] ** 2, HPH[:, r], R[:, r]
        g = lambda f: float(np.mean(n2 / np.maximum(h + f * q, 1e-300))) - 1.0  # noqa: E731
        if g(FACTOR_FLOOR) <= 0.0:
            fixed[r] = FACTOR_FLOOR
        elif g(FACTOR_CAP) >= 0.0:
            fixed[r] = FACTOR_CAP
        else:
            fixed[r] = brentq(g, FACTOR_FLOOR, FACTOR_CAP, xtol=1e-6, rtol=1e-6)
        scaled[r] = float(np.clip(np.mean(n2 / np.maximum(S[:, r], 1e-300)), FACTOR_FLOOR,
                                  FACTOR_CAP))
    return np.sqrt(fixed * scaled), fixed, scaled


def white_keys(name: str) -> tuple[str, ...]:
    """The estimator.ini white-noise std keys of measurement ``name``: its definition's
    ``white_keys``, else its own keys named ``std_w_...`` (one per component, or one for all)."""
    m = registry.get(name)
    keys = tuple(getattr(m, "white_keys", ()) or ())
    if not keys:
        keys = tuple(k for k, _, _ in m.est_keys if k.startswith("std_w_"))
    return keys


@dataclass
class MeasurementConsistency:
    """The consistency of one measurement (module docstring for each figure): ``n_events``,
    ``dim``, ``window_s``, ``n_windows`` (window positions), ``share_in_band``, ``nis_ratio``
    (mean NIS / d) with its band ``ratio_band``, ``n_eff``, ``lag1`` (d,) and ``lag1_bound``,
    ``r_factor`` (d,; NaN without the R record) and ``r_factor_range`` (its two bounding
    estimates, (d,) each: H P H' fixed, S scaled), ``verdict``, ``white`` (the whiteness test
    passed), ``nis_rows`` (d,) the mean ``w_r^2`` of each row, ``r_varies`` (the R came from
    a quality file or changed from event to event, a rate-dependent model: no single ini key
    sets it), ``keys`` [(key, value, suggested)]
    in estimator.ini units; ``windows`` (tw, ratio, lo, hi) for the figure."""

    name: str
    dim: int
    n_events: int
    window_s: float
    n_windows: int
    share_in_band: float
    nis_ratio: float
    ratio_band: tuple
    n_eff: float
    lag1: np.ndarray
    lag1_bound: float
    r_factor: np.ndarray
    verdict: str
    white: bool = True
    r_factor_range: tuple = ()
    r_varies: bool = False
    nis_rows: np.ndarray | None = None
    keys: list = field(default_factory=list)
    windows: tuple = ()

    @property
    def factor(self) -> float:
        """The R factor of the whole measurement (the mean over its components)."""
        return _mean(self.r_factor)

    @property
    def factor_range(self) -> tuple[float, float]:
        """The two bounding estimates of :attr:`factor` (means over the components), low first."""
        if not self.r_factor_range:
            return math.nan, math.nan
        a, b = (_mean(x) for x in self.r_factor_range)
        return (min(a, b), max(a, b))

    def line(self) -> str:
        """``consistency <name>: <verdict>, ...`` for the log (one line)."""
        lag = np.nanmax(np.abs(self.lag1)) if np.isfinite(self.lag1).any() else math.nan
        also = "" if self.white or self.verdict == "not white" else " (also not white)"
        text = (f"consistency {self.name}: {self.verdict}{also}, "
                f"{100 * self.share_in_band:.0f} % of {self.window_s:g}-s windows in the "
                f"{100 * BAND_P:.0f} % band, NIS/d {self.nis_ratio:.3g} "
                f"(band {self.ratio_band[0]:.3g}-{self.ratio_band[1]:.3g}), lag-1 {lag:.2f} "
                f"(bound {max(self.lag1_bound, RHO_MIN):.2f}), {self.n_events} events")
        if self.verdict != "consistent" and math.isfinite(self.factor):
            lo, hi = self.factor_range
            text += (f"; R x {self.factor:.3g} suggested (between {lo:.3g} and {hi:.3g}; std x "
                     f"{math.sqrt(self.factor):.3g}"
                     + "".join(f", {k} {v:.4g} -> {s:.4g}" for k, v, s in self.keys)
                     + (", R varies from event to event (a quality file such as "
                        f"{self.name}_est_quality.txt, or a model of the step length): scale it"
                        if self.r_varies else "") + ")")
        return text

    def record(self) -> dict:
        """The figures as plain JSON types (the results store's meta ``consistency``)."""
        return {"verdict": self.verdict, "n_events": self.n_events, "dim": self.dim,
                "window_s": self.window_s, "n_windows": self.n_windows,
                "share_in_band": self.share_in_band, "nis_ratio": self.nis_ratio,
                "nis_ratio_lo": float(self.ratio_band[0]),
                "nis_ratio_hi": float(self.ratio_band[1]), "n_eff": self.n_eff,
                "lag1": json_floats(self.lag1), "lag1_bound": self.lag1_bound,
                "r_factor": json_floats(self.r_factor), "r_factor_mean": json_float(self.factor),
                "r_factor_lo": json_float(self.factor_range[0]),
                "r_factor_hi": json_float(self.factor_range[1]), "white": bool(self.white),
                "r_varies": bool(self.r_varies),
                "nis_ratio_rows": json_floats(self.nis_rows if self.nis_rows is not None
                                              else []),
                "suggested": {k: {"value": v, "suggested": s} for k, v, s in self.keys}}


def _mean(a) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.mean(a)) if a.size else math.nan


def _is_white(lag1, lag1_bound) -> bool:
    lag = np.abs(lag1[np.isfinite(lag1)])
    return not (lag.size and lag.max() > max(lag1_bound, RHO_MIN))


def _verdict(ratio, band, share, white: bool) -> str:
    if share < SHARE_MIN and ratio > band[1]:
        return "too optimistic"
    if share < SHARE_MIN and ratio < band[0]:
        return "too pessimistic"
    return "consistent" if white else "not white"


def _suggest(name: str, factors: np.ndarray, cfg) -> list:
    """[(key, value, suggested value)] of the measurement's white-noise std keys (ini units)."""
    keys = white_keys(name)
    if cfg is None or not keys or not np.isfinite(factors).any():
        return []
    out = []
    for i, k in enumerate(keys):
        try:
            v = float(getattr(cfg, k))
        except (AttributeError, TypeError, ValueError):
            continue
        f = factors[i] if len(keys) == factors.size else np.nanmean(factors)
        if np.isfinite(f):
            out.append((k, v, v * math.sqrt(f)))
    return out


def _r_part(rec, ok, d: int):
    """(suggested factor (d,), its two bounds, R varied per event) of an innovation record
    with the R column (NaN and no bounds without it)."""
    if len(rec) <= 4 or not ok.any():
        return np.full(d, np.nan), (), False
    nu, sig, rs = (np.asarray(rec[i], dtype=float).reshape(ok.size, -1)[ok] for i in (1, 3, 4))
    f, f_fixed, f_scaled = r_factors(nu, sig, rs)
    varies = bool(np.any(np.ptp(rs, axis=0) > 1e-9 * np.max(np.abs(rs), axis=0)))
    return f, (f_fixed, f_scaled), varies


def assess_measurement(name: str, rec, window_s: float = WINDOW_S,
                       cfg=None, r_from_file: bool = False) -> MeasurementConsistency:
    """The consistency of measurement ``name`` from its innovation record.

    Parameters
    ----------
    name : str
        The measurement (a registry name).
    rec : tuple
        ``(t (M,) [s], nu (M, d), w (M, d) standardized, sqrt(S_rr) (M, d)[, sqrt(R_rr)
        (M, d)])`` as :attr:`navlab.estimator.kalman.FilterResult.innov` holds it.
    window_s : float
        Sliding-window length [s].
    cfg : EstimatorConfig, optional
        estimator.ini, for the suggested values of the white-noise keys.
    r_from_file : bool
        A quality file (``<name>_est_quality.txt``) gave the R: its ini keys are not in use, so
        none is suggested (``r_varies`` True).

    Returns
    -------
    MeasurementConsistency
    """
    t = np.asarray(rec[0], dtype=float)
    w = np.asarray(rec[2], dtype=float).reshape(t.size, -1)
    d = w.shape[1]
    ok = np.all(np.isfinite(w), axis=1)
    t, w = t[ok], w[ok]
    M = int(t.size)
    nis = np.sum(w * w, axis=1)
    lag1 = lag1_autocorrelation(w) if M else np.full(d, np.nan)
    rho = float(np.nanmean(lag1)) if np.isfinite(lag1).any() else 0.0
    scale = (1.0 - rho) / (1.0 + rho) if rho > 0 else 1.0
    n_eff = M * scale
    ratio = float(np.mean(nis) / d) if M else math.nan
    band = tuple(float(b) for b in chi2_band(max(n_eff * d, 1e-3), RATIO_P)) if M else \
        (math.nan, math.nan)
    win = windowed_nis(t, nis, d, window_s, scale)
    inside = (win[1] >= win[2]) & (win[1] <= win[3])
    share = float(np.mean(inside)) if inside.size else math.nan
    bound = WHITE_Z / math.sqrt(M) if M else math.inf
    f, f_range, varies = _r_part(rec, ok, d)
    varies = varies or bool(r_from_file)
    white = bool(_is_white(lag1, bound))
    verdict = _verdict(ratio, band, share, white) if M >= 3 else "too few events"
    mc = MeasurementConsistency(name=name, dim=d, n_events=M, window_s=float(window_s),
                                n_windows=int(inside.size), share_in_band=share,
                                nis_ratio=ratio, ratio_band=band, n_eff=float(n_eff),
                                lag1=lag1, lag1_bound=float(bound), r_factor=f,
                                verdict=verdict, white=white, r_factor_range=f_range,
                                r_varies=varies, windows=win,
                                nis_rows=np.mean(w * w, axis=0) if M else np.full(d, np.nan))
    mc.keys = [] if varies else _suggest(name, f, cfg)
    return mc


@dataclass
class ConsistencyReport:
    """:func:`assess_run`'s result: ``measurements`` name -> MeasurementConsistency,
    ``nees`` src -> NeesConsistency (empty without truth), ``no_nees`` why not (or "")."""

    measurements: dict
    nees: dict
    window_s: float
    no_nees: str = ""

    def lines(self) -> list[str]:
        """One line per measurement, then one per NEES source."""
        return [m.line() for m in self.measurements.values()] + \
            [n.line() for n in self.nees.values()]

    def meta(self) -> dict:
        """The store's meta ``consistency`` (docs/results.md)."""
        out = {"window_s": self.window_s, "band_p": BAND_P, "ratio_p": RATIO_P,
               "share_min": SHARE_MIN, "rho_min": RHO_MIN,
               "measurements": {s: m.record() for s, m in self.measurements.items()},
               "nees": {s: n.record() for s, n in self.nees.items()}}
        if self.no_nees:
            out["no_nees"] = self.no_nees
        return out

    def variables(self, V: dict, U: dict) -> None:
        """The figure's histories into V (units into U): ``<s>_nis_window_tv`` [s],
        ``sav_nis_window_<s>`` (mean NIS / d), ``sav_nis_window_lo_<s>`` /
        ``sav_nis_window_hi_<s>`` (its band); ``sav_nees_pos_<src>``, ``sav_nees_att_<src>``
        on ``KF_tv``."""
        for s, m in self.measurements.items():
            if not m.windows:
                continue
            tw, r, lo, hi = m.windows
            for name, a, u in ((f"{s}_nis_window_tv", tw, "s"), (f"sav_nis_window_{s}", r, ""),
                               (f"sav_nis_window_lo_{s}", lo, ""),
                               (f"sav_nis_window_hi_{s}", hi, "")):
                V[name] = np.asarray(a, dtype=float)
                U[name] = u
        for src, n in self.nees.items():
            for q, v in n.values.items():
                V[f"sav_nees_{q}_{src}"] = v
                U[f"sav_nees_{q}_{src}"] = ""


def assess_run(innov: dict, *, est=None, sim=None, cfg=None, window_s: float = WINDOW_S,
               where=None, from_file=()) -> ConsistencyReport:
    """The consistency report of a filter run.

    Parameters
    ----------
    innov : dict
        Measurement -> innovation record (:attr:`navlab.estimator.kalman.FilterResult.innov`).
    est : mapping, optional
        The estimator's variables (``KF_tv``, ``sav_*_KF_u``/``_smooth``, ``sav_P_pos_*``, ...)
        for the NEES.
    sim : mapping, optional
        The simulator's truth (``data/results/sim``); no NEES without it.
    cfg : EstimatorConfig, optional
        For the suggested white-noise values.
    window_s : float
        Sliding-window length [s].
    where : path-like, optional
        The data folder, named in messages.
    from_file : collection of str
        The measurements whose R a quality file gave (no ini key suggested for them).

    Returns
    -------
    ConsistencyReport
    """
    from navlab.core.errors import NavlabError
    meas = {s: assess_measurement(s, rec, window_s, cfg, s in from_file)
            for s, rec in innov.items() if np.asarray(rec[0]).size}
    nees_out, why = {}, ""
    if sim is None or est is None:
        why = "no simulator truth (data/results/sim)"
    else:
        for src in ("KF_u", "smooth"):
            if f"sav_P_pos_{src}" not in est:
                continue
            try:
                nees_out[src] = nees_of_run(est, sim, src, where)
            except (NavlabError, KeyError) as exc:
                why = f"the truth does not fit this run ({exc})"
                break
        if not nees_out and not why:
            why = "no covariance history (make_smoothed_estimates = 0)"
    return ConsistencyReport(meas, nees_out, float(window_s), why)


def check_run(workdir, innov: dict, V: dict, U: dict, cfg, log) -> dict:
    """navlab-est's consistency step: the report of the run in ``workdir`` (its simulator truth
    when ``data/results/sim`` exists), one log line per measurement and NEES source ("consistent"
    as information, any other verdict as a warning), the figure's histories into V/U.

    Parameters
    ----------
    workdir : path-like
        The working directory.
    innov : dict
        :attr:`navlab.estimator.kalman.FilterResult.innov`.
    V, U : dict
        The run's variables and units (read for the NEES, the histories added).
    cfg : EstimatorConfig
        estimator.ini.
    log : navlab.core.log.RunLog
        The run's log.

    Returns
    -------
    dict
        :meth:`ConsistencyReport.meta`, for the results store's meta ``consistency``.
    """
    from navlab.core.datafiles import est_quality_name
    from navlab.core.results import load_results, results_exist
    from navlab.core.workdir import data_dir, find_file_ci
    sim = load_results(workdir, "sim") if results_exist(workdir, "sim") else None
    from_file = {s for s in innov if find_file_ci(workdir, est_quality_name(s)) is not None}
    rep = assess_run(innov, est=V, sim=sim, cfg=cfg, where=data_dir(workdir),
                     from_file=from_file)
    for m in rep.measurements.values():
        (log.info if m.verdict == "consistent" else log.warning)(m.line())
    for n in rep.nees.values():
        ok = all(v == "consistent" for v in n.verdict.values())
        (log.info if ok else log.warning)(n.line())
    if rep.no_nees and sim is not None:
        log.info(f"consistency: no NEES: {rep.no_nees}")
    rep.variables(V, U)
    return rep.meta()
