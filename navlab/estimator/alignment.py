"""Initial yaw at any speed: a bank of Kalman filters at spaced initial yaws (docs/estimator.md
section 6).

The error-state filter is linear in the attitude error: it converges from a few degrees, not from
an initial yaw that is off by up to 180 deg (a walking person or a slow boat gives no usable GNSS
course at the start, and navlab-preproc's suggestion, ``data/initial_yaw.txt``, may be off or
absent).  With ``yaw_search_hypotheses = K > 1`` in estimator.ini the estimator first runs K
filters over the first ``yaw_search_window_s`` seconds, filter k starting at
``yaw_k = yaw_deg + k 360/K`` with the initial yaw std ``180/K`` deg (half the spacing: the truth is
within half a spacing of one hypothesis) and everything else as estimator.ini and cov_matrix.ini
say (navlab-cov's covariance at that yaw).  Each filter's measurement log-likelihood

    ``ln L_k = -1/2 sum over the measurements (nu^T S^-1 nu + ln det S + m ln 2 pi)``

(the innovations of the filter itself: the prediction-error decomposition; ``nu^T S^-1 nu`` is the
squared norm of the standardized innovations, ``ln det S`` is bounded by the sum of the logs of
the innovation variances ``S_rr`` (Hadamard), which is what is used) weighs the hypotheses: with
equal priors the posterior weights of the Gaussian sum are ``w_k ~ L_k``.  The most likely
hypothesis is kept and the whole run is then estimated from it (one ordinary filter and the
smoother, unchanged), so the results and their files are those of a run started at that yaw.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from navlab.core.errors import ConfigError, NavlabError
from navlab.estimator.covariance import make_cov_matrix
from navlab.estimator.inputs import initial_nav_state
from navlab.estimator.kalman import FilterOptions, run_filter
from navlab.sensors import configs

__all__ = ["YawSearch", "log_likelihood", "search_initial_yaw", "search_text"]


class YawSearch(NamedTuple):
    """Result of :func:`search_initial_yaw`: the hypotheses ``yaw_deg`` (K,), their
    log-likelihoods ``log_L`` (K,) and posterior weights ``weights`` (K,), the index ``best``,
    the window end ``t_end`` [s], the initial state ``nav0`` and covariance ``P0`` of the best
    hypothesis and its initial yaw std ``std_deg``."""

    yaw_deg: np.ndarray
    log_L: np.ndarray
    weights: np.ndarray
    best: int
    t_end: float
    nav0: object
    P0: np.ndarray
    std_deg: float


def log_likelihood(innov: dict) -> float:
    """``-1/2 sum (|nu_std|^2 + sum_r ln S_rr + ln 2 pi)`` over every innovation row of a filter
    run (:attr:`navlab.estimator.kalman.FilterResult.innov`: standardized innovations and the
    predicted std per row)."""
    out = 0.0
    for a in innov.values():
        nus, sig = a[2], a[3]
        if nus.size == 0:
            continue
        ok = sig > 0
        out -= 0.5 * float(np.sum(nus[ok] ** 2) + np.sum(np.log(sig[ok] ** 2))
                           + np.count_nonzero(ok) * math.log(2 * math.pi))
    return out


def _window_inputs(inp, window_s: float):
    """The inputs restricted to the first ``window_s`` seconds (IMU samples up to that time)."""
    t_end = inp.t_start + float(window_s)
    k_stop = int(np.searchsorted(inp.imu_tv, t_end, side="right")) - 1
    k_stop = max(min(k_stop, inp.k_stop), inp.k_start + 1)
    return dataclasses.replace(inp, k_stop=k_stop), float(inp.imu_tv[k_stop])


def search_initial_yaw(workdir, inp, opts: FilterOptions, n_hyp: int,
                       window_s: float) -> YawSearch:
    """Run the bank (module docstring) and return the best hypothesis.

    Parameters
    ----------
    workdir : the working directory (its cov_matrix.ini gives the other initial stds).
    inp : :class:`navlab.estimator.inputs.EstimatorInputs` (estimator.ini in ``inp.cfg``).
    opts : the filter options of the run (the bank runs without history).
    n_hyp : K >= 2 hypotheses, spaced 360/K deg from estimator.ini's ``yaw_deg``.
    window_s : length of the bank's run from the start [s].
    """
    cov = configs.load_cov_matrix_config(workdir, required=False)
    if cov is None:
        raise ConfigError("yaw_search_hypotheses > 1 needs cov_matrix.ini (the other initial "
                          "uncertainties of each hypothesis)", file=workdir, key="yaw_search_hypotheses")
    K = int(n_hyp)
    spacing = 360.0 / K
    std_deg = spacing / 2.0
    win, t_end = _window_inputs(inp, window_s)
    bank_opts = dataclasses.replace(opts, keep_history=False)
    cov_k = dataclasses.replace(cov, std_e_LB_L_z_deg=std_deg)
    yaws = np.array([(inp.cfg.yaw_deg + k * spacing + 180.0) % 360.0 - 180.0 for k in range(K)])
    logL = np.empty(K)
    start = []
    for k, yaw in enumerate(yaws):
        cfg_k = dataclasses.replace(inp.cfg, yaw_deg=float(yaw))
        nav0 = initial_nav_state(cfg_k)
        P0 = make_cov_matrix(cfg_k, cov_k, inp.layout)
        start.append((nav0, P0))
        try:
            fr = run_filter(win, nav0, P0, bank_opts)
        except NavlabError as exc:            # a hypothesis whose filter diverges is unlikely
            if "no longer finite" not in str(exc):
                raise
            logL[k] = -np.inf
            continue
        logL[k] = log_likelihood(fr.innov)
        fr.close()
    if not np.isfinite(logL).any():
        raise ConfigError("every initial-yaw hypothesis diverged in the first "
                          f"{window_s:g} s", key="yaw_search_hypotheses")
    w = np.exp(logL - np.max(logL))
    w /= w.sum()
    best = int(np.argmax(logL))
    return YawSearch(yaws, logL, w, best, t_end, start[best][0], start[best][1], std_deg)


def search_text(res: YawSearch) -> str:
    """The bank's result for the log: every hypothesis with its log-likelihood and weight."""
    rows = ", ".join(f"{y:.1f}: {l:.1f} ({w:.3g})" for y, l, w in
                     zip(res.yaw_deg, res.log_L, res.weights))
    return (f"initial yaw search over the first {res.t_end:.6g} s ({res.yaw_deg.size} "
            f"hypotheses, std {res.std_deg:.3g} deg each): best {res.yaw_deg[res.best]:.1f} deg "
            f"(weight {res.weights[res.best]:.3g}); yaw deg: log-likelihood (weight): {rows}")
