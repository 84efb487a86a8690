"""The search of navlab-tune: bounded L-BFGS-B on ln(parameter) within a number of filter passes,
and the Hessian of -ln L by central differences for the 95 % intervals (docs/tuning.md).

Every function takes a :class:`navlab.estimator.tune.Tuner` (its ``evaluate(theta)`` is one
filter pass) and works in theta = ln(value / start value).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

__all__ = ["minimise", "hessian_ci", "MAX_FACTOR", "GRAD_STEP", "HESS_STEP"]

MAX_FACTOR = 100.0          # each parameter within [start / 100, start * 100]
GRAD_STEP = 1e-4            # forward-difference step of the gradient in ln(parameter)
HESS_STEP = 0.05            # central-difference step of the Hessian in ln(parameter)
Z95 = 1.959963984540054     # the standard normal's 97.5 % quantile


class _Budget(Exception):
    """The optimiser used its filter passes."""


def minimise(tuner, p: int, max_evals: int, progress=None):
    """``(theta, converged, message)``: the minimum of -ln L found by L-BFGS-B in the box
    ``|theta_i| <= ln MAX_FACTOR`` (forward-difference gradient of step GRAD_STEP) within
    ``max_evals`` filter passes; on running out, the best theta seen.

    Parameters
    ----------
    tuner : navlab.estimator.tune.Tuner
        The likelihood (anything with ``evaluate(theta).nll`` and ``n_evals``).
    p : int
        Number of parameters.
    max_evals : int
        Filter passes at most.
    progress : callable, optional
        ``progress(n_evals, nll)`` after each pass.
    """
    best = {"f": math.inf, "x": np.zeros(p)}
    used = [0]
    big = [None]

    def f(theta):
        if used[0] >= max_evals:
            raise _Budget
        used[0] += 1
        ev = tuner.evaluate(theta)
        if progress is not None:
            progress(tuner.n_evals, ev.nll)
        val = ev.nll
        if math.isfinite(val):
            if big[0] is None:
                big[0] = abs(val) * 10 + 1e6
            if val < best["f"]:
                best["f"], best["x"] = val, np.array(theta, dtype=float)
            return val
        return big[0] if big[0] is not None else 1e300  # diverged: worse than anything seen

    lim = math.log(MAX_FACTOR)
    try:
        res = minimize(f, np.zeros(p), method="L-BFGS-B", bounds=[(-lim, lim)] * p,
                       options={"eps": GRAD_STEP, "maxfun": 10 * max_evals,
                                "maxiter": max_evals})
    except _Budget:
        return best["x"], False, f"stopped after {max_evals} filter passes (--max-evals)"
    x = np.asarray(res.x, dtype=float)
    if best["f"] < res.fun:
        x = best["x"]
    at_bound = np.abs(x) >= lim * (1 - 1e-6)
    msg = str(res.message)
    if at_bound.any():
        msg += f"; at the bound (a factor {MAX_FACTOR:g} from the start) for parameter(s) " + \
            ", ".join(str(i + 1) for i in np.flatnonzero(at_bound))
    return x, bool(res.success) and not at_bound.any(), msg


def hessian_ci(tuner, theta, f0: float, progress=None):
    """``(H, ci)``: the Hessian (p, p) of -ln L at theta by central differences of step
    HESS_STEP (``2 p^2`` passes: ``f(theta +- h e_i)`` and ``f(theta +- h e_i +- h e_j)``) and
    the 95 % interval of each scale ``exp(theta_i +- 1.96 sqrt((H^-1)_ii))`` (p, 2); NaN rows
    where H is not positive definite (the parameter is not determined by these data).

    Parameters
    ----------
    tuner : navlab.estimator.tune.Tuner
        The likelihood.
    theta : (p,) ndarray
        The estimate, ln(value / start).
    f0 : float
        -ln L at theta.
    progress : callable, optional
        ``progress(n_evals, nll)`` after each pass.
    """
    theta = np.asarray(theta, dtype=float)
    p = theta.size
    h = HESS_STEP
    E = np.eye(p) * h

    def f(x):
        v = tuner.evaluate(x).nll
        if progress is not None:
            progress(tuner.n_evals, v)
        return v

    fp = np.array([f(theta + E[i]) for i in range(p)])
    fm = np.array([f(theta - E[i]) for i in range(p)])
    H = np.empty((p, p))
    for i in range(p):
        H[i, i] = (fp[i] - 2.0 * f0 + fm[i]) / (h * h)
        for j in range(i):
            fpp = f(theta + E[i] + E[j])
            fpm = f(theta + E[i] - E[j])
            fmp = f(theta - E[i] + E[j])
            fmm = f(theta - E[i] - E[j])
            H[i, j] = H[j, i] = (fpp - fpm - fmp + fmm) / (4.0 * h * h)
    ci = np.full((p, 2), np.nan)
    if not np.all(np.isfinite(H)):
        return H, ci
    try:
        np.linalg.cholesky(H)
    except np.linalg.LinAlgError:           # not jointly determined (the curvature of one
        return H, ci                        # parameter alone would understate the width)
    sd = np.sqrt(np.diag(np.linalg.inv(H)))
    ci[:, 0] = np.exp(theta - Z95 * sd)
    ci[:, 1] = np.exp(theta + Z95 * sd)
    return H, ci
