"""Scores of one simulated-and-estimated run: true errors, predicted std and NEES (docs/batch.md).

The true navigation errors (:mod:`navlab.core.trueerrors`, shared with the estimator's
consistency check) are computed in exactly the estimator's error-state definitions (``dp_L``,
``eps_L`` in L_c, docs/estimator.md section 1) by :func:`navlab.core.errorstate.nav_error_many`
from the simulator's truth (``data/results/sim``) and the saved estimate (``data/results/est``);
the NEES uses the saved covariance blocks ``sav_P_pos_<src>`` / ``sav_P_att_<src>`` of the same
states.

Quantities (true minus estimated, at every KF step): ``h`` horizontal position error |dp_L x/y|
[m], ``depth`` |dz| [m], ``roll``/``pitch``/``yaw`` (yaw relative north) Euler-angle errors
[deg], ``vel`` |v_EB_B error| [m/s].  Statistics: ``rms``, ``p95`` (95th percentile of the
absolute error), ``final`` (absolute error at the last step) and ``std_mean``: the RMS over
the steps of the estimator's predicted std (the guide's "std" is an RMS, Appendix B), directly
comparable with ``rms``.  ``nees_pos`` / ``nees_att``: the mean over the steps of
``e^T P^-1 e`` (3 degrees of freedom each).
"""

from __future__ import annotations

import numpy as np

from navlab.core.errorstate import DP, EPS
from navlab.core.trueerrors import TIME_TOL_S, RunErrors, nees, run_errors  # noqa: F401

__all__ = ["QUANTITIES", "STATS", "METRIC_NAMES", "ISSUE_COLUMNS", "RunErrors", "run_errors",
           "nees", "score", "window_name", "anees_bounds", "CONSISTENCY_STATS",
           "consistency_columns", "consistency_name"]

#: quantity -> column unit suffix
QUANTITIES = {"h": "m", "depth": "m", "roll": "deg", "pitch": "deg", "yaw": "deg",
              "vel": "m_s"}
STATS = ("rms", "p95", "final", "std_mean")
#: the columns of study_results.csv in the order of issue 14, after case, the varied keys, seed
ISSUE_COLUMNS = ("h_rms_m", "h_p95_m", "h_final_m", "depth_rms_m", "roll_rms_deg",
                 "pitch_rms_deg", "yaw_rms_deg", "h_std_mean_m", "nees_pos", "nees_att")
#: every metric of a run: the issue's first, then the other quantity/statistic pairs
METRIC_NAMES = ISSUE_COLUMNS + tuple(
    f"{q}_{s}_{u}" for q, u in QUANTITIES.items() for s in STATS
    if f"{q}_{s}_{u}" not in ISSUE_COLUMNS)


def score(err: RunErrors, window: tuple | None = None) -> dict:
    """{metric name: value} over the whole run or over the steps with t0 <= t <= t1
    (``window = (t0, t1)`` [s]); NaN for every metric of a window without a KF step.  Angles
    in degrees."""
    mask = np.ones(err.t.size, bool) if window is None else \
        (err.t >= window[0] - TIME_TOL_S) & (err.t <= window[1] + TIME_TOL_S)
    out = {}
    if not mask.any():
        return {name: float("nan") for name in METRIC_NAMES}
    for q, unit in QUANTITIES.items():
        f = np.degrees if unit == "deg" else (lambda x: x)
        a = err.abs_err[q][mask]
        s = err.std[q][mask]
        out[f"{q}_rms_{unit}"] = float(f(np.sqrt(np.mean(a ** 2))))
        out[f"{q}_p95_{unit}"] = float(f(np.percentile(a, 95)))
        out[f"{q}_final_{unit}"] = float(f(a[-1]))
        out[f"{q}_std_mean_{unit}"] = float(f(np.sqrt(np.mean(s ** 2))))
    out["nees_pos"] = float(np.mean(nees(err.e[mask, DP], err.P_pos[mask])))
    out["nees_att"] = float(np.mean(nees(err.e[mask, EPS], err.P_att[mask])))
    return {name: out[name] for name in METRIC_NAMES}


def window_name(name: str, window: tuple) -> str:
    """Column name of metric ``name`` over ``window``: ``h_rms_m@600-1200``."""
    return f"{name}@{window[0]:g}-{window[1]:g}"


def anees_bounds(n_seeds: int, dof: int = 3, p: float = 0.95) -> tuple[float, float]:
    """Two-sided ``p`` bounds of the ANEES over ``n_seeds`` consistent runs:
    ``n_seeds * ANEES ~ chi2(n_seeds * dof)`` at each step."""
    from scipy import stats
    lo, hi = stats.chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * n_seeds) / n_seeds
    return float(lo), float(hi)


#: the per-measurement consistency columns of a run (navlab-est's verdict, docs/consistency.md):
#: the mean NIS / d, the share of the sliding windows inside their 95 % band, the verdict
CONSISTENCY_STATS = ("nis_ratio", "nis_share", "verdict")


def consistency_name(stat: str, measurement: str) -> str:
    """Column name of a consistency statistic: ``nis_ratio_DVL``."""
    return f"{stat}_{measurement}"


def consistency_columns(workdir) -> dict:
    """{column: value} of the consistency record navlab-est saved in the store's meta
    (``consistency``): per measurement the mean NIS / d, the share of windows in band, the
    verdict; empty when the store has none (an older navlab-est)."""
    from navlab.core.results import load_results
    meta = load_results(workdir, "est").meta.get("consistency") or {}
    out = {}
    for s, m in (meta.get("measurements") or {}).items():
        out[consistency_name("nis_ratio", s)] = m.get("nis_ratio")
        out[consistency_name("nis_share", s)] = m.get("share_in_band")
        out[consistency_name("verdict", s)] = m.get("verdict")
    return out
