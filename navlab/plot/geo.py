"""Vectorised geometry for plotting: M-frame metres and interpolation of state histories.

Frames (guide Appendix A): E with NavLab axes (x to the North Pole), N north-east-down, M the
Earth-fixed NED frame at the first position of the run (plots only, Table A.1).  All functions take
time along axis 0 ((N, 3) n-vectors, (N,) depths) and work in radians and metres.  The n-vector
conversions are the core's (:mod:`navlab.nvector`, Gade 2010), re-exported here for the figures.
"""

from __future__ import annotations

import numpy as np

from navlab.nvector import lat_long2n_E, n_E2lat_long  # noqa: F401  (re-exported)
from navlab.nvector import n_EA_E_and_n_EB_E2p_AB_N as p_AB_N
from navlab.rotation import wrap_pi  # noqa: F401  (re-exported)


def n_E2M(n_E, z, n_M0_E):
    """Position in the M frame (north, east, down) [m] (N, 3): origin at the Earth's surface
    below ``n_M0_E`` (the first position of the run), axes NED there (guide Table A.1)."""
    return p_AB_N(n_M0_E, n_E, 0.0, z)


def interp(t_new, t, y):
    """Linear interpolation of ``y`` (N,) or (N, k) given at ``t`` to the times ``t_new``.
    Outside ``[t[0], t[-1]]`` the result is NaN (no extrapolation)."""
    t_new = np.asarray(t_new, dtype=float)
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size == 0:
        return np.full(t_new.shape + y.shape[1:], np.nan)
    out = (np.interp(t_new, t, y) if y.ndim == 1
           else np.stack([np.interp(t_new, t, y[:, j]) for j in range(y.shape[1])], axis=1))
    outside = (t_new < t[0]) | (t_new > t[-1])
    out[outside] = np.nan
    return out


def interp_angle(t_new, t, a):
    """Interpolate angles [rad] (unwrapped first, so 359 deg -> 1 deg passes through 0);
    result wrapped to (-pi, pi]."""
    return wrap_pi(interp(t_new, t, np.unwrap(np.asarray(a, dtype=float))))


def interp_n_E(t_new, t, n_E):
    """Interpolate n-vectors componentwise and renormalise (singular free)."""
    n = interp(t_new, t, n_E)
    return n / np.linalg.norm(n, axis=1, keepdims=True)
