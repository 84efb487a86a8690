"""Position wild points (guide C.1.1).

The detector evaluates the horizontal velocity from the *established* position (the last accepted
measurement) to the next measurement; above ``wp_posm_velocity_limit`` the measurement is a wild
point, unless ``wp_posm_n_of_consecutive_wp_limit`` measurements in a row were already rejected, in
which case it is accepted ("to avoid being stuck outside the truth").  The same is run backwards
through the measurements.  Status per measurement (guide C.1.1 table):

=============================  =======  ========
status                         forward  backward
=============================  =======  ========
OK                             0        0
OK since too many rejected     0.3      0.2
wild point                     2        1.8
=============================  =======  ========

and the total status is the sum.

The guide leaves the final decision to the user; navlab's automatic decision
(:func:`decide_wildpoints`, used by "Detect wild-points" and in batch runs) is:

* both passes say wild (total 3.8): wild;
* neither says wild: kept;
* one pass says wild (disputed): tested again, with the same velocity limit, against its nearest
  undisputed neighbours (earlier and later measurements that neither pass called wild); wild if it
  fails against either.  This resolves the guide's example, a wild point after a long gap followed
  by good points: the forward pass accepts the wild point and rejects the good points after it, the
  backward pass rejects only the wild point; re-tested, the good points pass and the wild point
  fails against the first undisputed point after it.

Poor quality (the guide's tip "first remove those with poor HiPAP quality"): a DGPS-HiPAP
measurement with ``HiPAP_qlty`` above :data:`POOR_QUALITY_FACTOR` times the median of the
interval, or any negative (invalid) quality number.

Positions are handled as north/east metres in a local frame at the first measurement (exact
n-vector differences, navlab.core.nvector).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from navlab.core import nvector

__all__ = ["FORWARD_STATUS", "BACKWARD_STATUS", "POOR_QUALITY_FACTOR", "WildpointResult",
           "local_north_east", "velocity_pass", "detect_wildpoints", "decide_wildpoints",
           "poor_quality"]

#: (OK, OK since too many were rejected, wild point) of each pass (guide C.1.1)
FORWARD_STATUS = (0.0, 0.3, 2.0)
BACKWARD_STATUS = (0.0, 0.2, 1.8)
POOR_QUALITY_FACTOR = 3.0


def local_north_east(n_E) -> np.ndarray:
    """(K, 2) north/east [m] of n-vectors (K, 3) relative to the first, in its N frame
    (exact: Gade's p_AB_N at zero depth)."""
    n_E = np.asarray(n_E, float)
    if len(n_E) == 0:
        return np.zeros((0, 2))
    p = nvector.n_EA_E_and_n_EB_E2p_AB_N(np.broadcast_to(n_E[0], n_E.shape), n_E)
    return np.asarray(p, float)[:, :2]


@numba.njit(cache=True)
def _pass(t, x, y, limit, n_limit, s_ok, s_forced, s_wild):
    n = t.size
    status = np.zeros(n)
    if n == 0:
        return status
    ref = 0
    status[0] = s_ok
    consec = 0
    for i in range(1, n):
        dt = abs(t[i] - t[ref])
        d = np.hypot(x[i] - x[ref], y[i] - y[ref])
        too_fast = d > limit * dt
        if too_fast and consec < n_limit:
            status[i] = s_wild
            consec += 1
        else:
            status[i] = s_forced if too_fast else s_ok
            ref = i
            consec = 0
    return status


def velocity_pass(t, ne, limit: float, n_limit: int, statuses, *, backward: bool = False):
    """Status (K,) of one pass of the velocity test over times ``t`` (K,) [s] and positions
    ``ne`` (K, 2) [m]; ``limit`` [m/s], ``n_limit`` most consecutive rejections, ``statuses`` =
    (OK, forced OK, wild) values."""
    t = np.ascontiguousarray(t, float)
    x = np.ascontiguousarray(ne[:, 0], float)
    y = np.ascontiguousarray(ne[:, 1], float)
    args = (float(limit), int(n_limit)) + tuple(float(s) for s in statuses)
    if backward:
        return _pass(t[::-1].copy(), x[::-1].copy(), y[::-1].copy(), *args)[::-1].copy()
    return _pass(t, x, y, *args)


@dataclass
class WildpointResult:
    """Detection on K measurements: forward, backward and total status (K,), and ``wild`` (K,)
    bool from :func:`decide_wildpoints`."""
    forward: np.ndarray
    backward: np.ndarray
    total: np.ndarray
    wild: np.ndarray

    @property
    def forced_forward(self) -> np.ndarray:
        return self.forward == FORWARD_STATUS[1]

    @property
    def forced_backward(self) -> np.ndarray:
        return self.backward == BACKWARD_STATUS[1]


def decide_wildpoints(t, ne, fwd, bwd, limit: float) -> np.ndarray:
    """Wild (K,) bool from the two passes' statuses (module docstring for the rule)."""
    fw = fwd == FORWARD_STATUS[2]
    bw = bwd == BACKWARD_STATUS[2]
    wild = fw & bw
    disputed = fw ^ bw
    good = ~(fw | bw)
    gi = np.flatnonzero(good)
    for i in np.flatnonzero(disputed):
        j = np.searchsorted(gi, i)
        for k in (j - 1, j):
            if 0 <= k < gi.size:
                g = gi[k]
                dt = abs(t[i] - t[g])
                if np.hypot(*(ne[i] - ne[g])) > limit * dt:
                    wild[i] = True
                    break
    return wild


def detect_wildpoints(t, ne, limit: float, n_limit: int) -> WildpointResult:
    """Both passes and the decision on measurements at ``t`` (K,) [s], ``ne`` (K, 2) [m]."""
    fwd = velocity_pass(t, ne, limit, n_limit, FORWARD_STATUS)
    bwd = velocity_pass(t, ne, limit, n_limit, BACKWARD_STATUS, backward=True)
    return WildpointResult(fwd, bwd, fwd + bwd, decide_wildpoints(t, ne, fwd, bwd, limit))


def poor_quality(source, qlty1, qlty2, factor: float = POOR_QUALITY_FACTOR) -> np.ndarray:
    """(K,) bool: DGPS-HiPAP (source 1) with HiPAP_qlty (``qlty2``) above ``factor`` times its
    median, or a negative quality number of any source."""
    source = np.asarray(source)
    q1 = np.asarray(qlty1, float)
    q2 = np.asarray(qlty2, float)
    bad = (q1 < 0) | ((source == 1) & (q2 < 0))
    hp = (source == 1) & ~bad
    if hp.any():
        med = float(np.median(q2[hp]))
        if med > 0:
            bad |= hp & (q2 > factor * med)
    return bad
