"""Scores of one simulated-and-estimated run: true errors, predicted std and NEES (docs/batch.md).

The true navigation errors are computed in exactly the estimator's error-state definitions
(``dp_L``, ``eps_L`` in L_c, docs/estimator.md section 1) by
:func:`navlab.core.errorstate.nav_error_many` from the simulator's truth
(``data/results/sim``) and the saved estimate (``data/results/est``); the NEES uses the saved
covariance blocks ``sav_P_pos_<src>`` / ``sav_P_att_<src>`` of the same states.

Quantities (true minus estimated, at every KF step): ``h`` horizontal position error |dp_L x/y|
[m], ``depth`` |dz| [m], ``roll``/``pitch``/``yaw`` (yaw relative north) Euler-angle errors
[deg], ``vel`` |v_EB_B error| [m/s].  Statistics: ``rms``, ``p95`` (95th percentile of the
absolute error), ``final`` (absolute error at the last step) and ``std_mean``: the RMS over
the steps of the estimator's predicted std (the guide's "std" is an RMS, Appendix B), directly
comparable with ``rms``.  ``nees_pos`` / ``nees_att``: the mean over the steps of
``e^T P^-1 e`` (3 degrees of freedom each).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError
from navlab.core.errorstate import DP, EPS, I_DP

__all__ = ["QUANTITIES", "STATS", "METRIC_NAMES", "ISSUE_COLUMNS", "RunErrors", "run_errors",
           "nees", "score", "window_name", "anees_bounds"]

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
TIME_TOL_S = 1e-6


@dataclass
class RunErrors:
    """Per KF step: times t (N,) [s], the true 9 navigation error states e (N, 9) (dp_L m,
    dv_L m/s, eps_L rad), absolute errors (N,) per quantity in ``abs_err`` (metres, radians,
    m/s), predicted std (N,) per quantity in ``std`` (same units), and the covariance blocks
    P_pos (N, 3, 3) [m^2] and P_att (N, 3, 3) [rad^2]."""

    t: np.ndarray
    e: np.ndarray
    abs_err: dict
    std: dict
    P_pos: np.ndarray
    P_att: np.ndarray


def _truth_index(t_sim: np.ndarray, t: np.ndarray, store: Path) -> np.ndarray:
    i = np.clip(np.searchsorted(t_sim, t - TIME_TOL_S), 0, t_sim.size - 1)
    bad = np.abs(t_sim[i] - t) > TIME_TOL_S
    if bad.any():
        raise DataFileError(f"KF time {t[bad][0]:.9g} s is not a simulator time step: the "
                            "truth cannot be compared (was data/ rewritten after navlab-sim?)",
                            file=store)
    return i


def run_errors(workdir, src: str = "KF_u") -> RunErrors:
    """True errors, predicted std and covariance blocks of estimate ``src`` (``KF_u`` or
    ``smooth``) in ``workdir`` (which holds both results stores)."""
    from navlab.core.errorstate import nav_error_many
    from navlab.core.nvector import n_E_and_wa2R_EL
    from navlab.core.results import load_results
    from navlab.core.rotation import rpy_north_and_wa2R_LB, wrap_pi
    est = load_results(workdir, "est")
    sim = load_results(workdir, "sim")
    g = lambda name: np.asarray(est[f"sav_{name}_{src}"], dtype=float)
    if f"sav_P_pos_{src}" not in est:
        raise DataFileError(f"the estimator results have no sav_P_pos_{src} (no {src} estimate, "
                            "or made by an older navlab-est)", file=Path(workdir) / "data")
    t = np.asarray(est["KF_tv"], dtype=float)
    i = _truth_index(np.asarray(sim["t"], dtype=float), t, Path(workdir) / "data/results/sim")
    wa = g("wander_azimuth")
    R_EL = np.ascontiguousarray(n_E_and_wa2R_EL(g("n_E"), wa))
    R_LB = np.ascontiguousarray(rpy_north_and_wa2R_LB(g("roll"), g("pitch"), g("yaw"), wa))
    v_B = g("v_EB_B")
    v_L = np.ascontiguousarray(np.einsum("nij,nj->ni", R_LB, v_B))
    z = np.ascontiguousarray(g("z"))
    R_EL_t = np.asarray(sim["R_EL"])[i]
    R_EB_t = np.ascontiguousarray(R_EL_t @ np.asarray(sim["R_LB"])[i])
    v_E_t = np.ascontiguousarray(np.einsum("nij,nj->ni", R_EL_t, np.asarray(sim["v_EB_L"])[i]))
    n_t = np.ascontiguousarray(np.asarray(sim["n_EB_E"])[i])
    z_t = np.ascontiguousarray(np.asarray(sim["z"], dtype=float)[i])
    e = nav_error_many(R_EL, z, R_LB, v_L, n_t, z_t, R_EB_t, v_E_t)
    P_pos, P_att = g("P_pos"), g("P_att")
    abs_err = {"h": np.hypot(e[:, I_DP], e[:, I_DP + 1]), "depth": np.abs(e[:, I_DP + 2])}
    for q, name in (("roll", "roll"), ("pitch", "pitch"), ("yaw", "yaw_north")):
        abs_err[q] = np.abs(wrap_pi(np.asarray(sim[name])[i] - g(q)))
    abs_err["vel"] = np.linalg.norm(np.asarray(sim["v_EB_B"])[i] - v_B, axis=1)
    std = {"h": np.sqrt(P_pos[:, 0, 0] + P_pos[:, 1, 1]), "depth": np.sqrt(P_pos[:, 2, 2]),
           "roll": g("std_roll"), "pitch": g("std_pitch"), "yaw": g("std_yaw"),
           "vel": np.linalg.norm(g("std_v_EB_B"), axis=1)}
    return RunErrors(t=t, e=e, abs_err=abs_err, std=std, P_pos=P_pos, P_att=P_att)


def nees(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared ``e_k^T P_k^-1 e_k`` per step: e (N, d), P (N, d, d)
    -> (N,)."""
    return np.einsum("ni,ni->n", e, np.linalg.solve(P, e[..., None])[..., 0])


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
