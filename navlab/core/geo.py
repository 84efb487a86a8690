"""Vectorised geometry: M-frame metres, north-east-down differences and interpolation of histories.

Frames (guide Appendix A): E with NavLab axes (x to the North Pole), N north-east-down, M the
Earth-fixed NED frame at the first position of the run (plots only, Table A.1).  All functions take
time along axis 0 ((N, 3) n-vectors, (N,) depths) and work in radians and metres.  The n-vector
conversions are the core's (:mod:`navlab.core.nvector`, Gade 2010), re-exported here for the figures.

Long runs (5 h at 100 Hz: 1.8 million samples) are interpolated with :class:`Interpolator`: the
bracketing samples and weights are found once (one ``searchsorted``) and reused for every column
of every quantity, instead of one binary search per column.

The examples' values are Gade (2010) example 1 (``nvector`` 1.2.0 gives the same) and exact
linear interpolation.
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.core.earth import WGS84_A, WGS84_F
from navlab.core.nvector import lat_long2n_E, n_E2lat_long  # noqa: F401  (re-exported)
from navlab.core.rotation import wrap_pi  # noqa: F401  (re-exported)


#: Below this many epochs the geometry is computed by numpy (:func:`_p_AB_N_columns`,
#: :func:`_bracket_columns`, :func:`_apply_columns`: the kernels' operations in the same order,
#: so the same values bit for bit), which spares a first run (navlab-demo's figures) the
#: kernels' compilation; longer histories use the kernels (no whole-column temporaries).
_SMALL_ROWS = 1 << 16


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (``a`` itself untouched): every kernel argument has one numba
    type whatever the caller passed (memory-mapped, computed or broadcast arrays), so each
    kernel compiles once."""
    v = a.view()
    v.setflags(write=False)
    return v


@numba.njit(cache=True)
def _p_AB_N_kernel(na, nb, z_A, z_B, out):
    """Per-epoch kernel of :func:`p_AB_N`: na, nb (N, 3) unit n-vectors, z_A, z_B (N,) [m]."""
    b = WGS84_A * (1.0 - WGS84_F)
    s2 = 1.0 / (1.0 - WGS84_F) ** 2
    for k in range(nb.shape[0]):
        ax, ay, az = na[k, 0], na[k, 1], na[k, 2]
        bx, by, bz = nb[k, 0], nb[k, 1], nb[k, 2]
        ka = b / np.sqrt(ax * ax + (ay * ay + az * az) * s2)
        kb = b / np.sqrt(bx * bx + (by * by + bz * bz) * s2)
        # p_EB_E - p_EA_E (Gade 2010 eq. 22 for both points)
        dx = (kb - z_B[k]) * bx - (ka - z_A[k]) * ax
        dy = (kb * s2 - z_B[k]) * by - (ka * s2 - z_A[k]) * ay
        dz = (kb * s2 - z_B[k]) * bz - (ka * s2 - z_A[k]) * az
        r = np.sqrt(ay * ay + az * az)
        if r == 0.0:                       # pole: N_y = (0, 1, 0) as navlab.core.nvector.n_E2R_EN
            yy, yz = 1.0, 0.0
        else:
            yy, yz = -az / r, ay / r
        # N_x = N_y x N_z with N_z = -n_EA_E
        out[k, 0] = (-yy * az + yz * ay) * dx - yz * ax * dy + yy * ax * dz
        out[k, 1] = yy * dy + yz * dz
        out[k, 2] = -(ax * dx + ay * dy + az * dz)


def _p_AB_N_columns(na, nb, z_A, z_B, out):
    """:func:`_p_AB_N_kernel` on whole columns (numpy; the same operations in the same order)."""
    b = WGS84_A * (1.0 - WGS84_F)
    s2 = 1.0 / (1.0 - WGS84_F) ** 2
    ax, ay, az = na[:, 0], na[:, 1], na[:, 2]
    bx, by, bz = nb[:, 0], nb[:, 1], nb[:, 2]
    ka = b / np.sqrt(ax * ax + (ay * ay + az * az) * s2)
    kb = b / np.sqrt(bx * bx + (by * by + bz * bz) * s2)
    dx = (kb - z_B) * bx - (ka - z_A) * ax
    dy = (kb * s2 - z_B) * by - (ka * s2 - z_A) * ay
    dz = (kb * s2 - z_B) * bz - (ka * s2 - z_A) * az
    r = np.sqrt(ay * ay + az * az)
    pole = r == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        yy = np.where(pole, 1.0, -az / r)
        yz = np.where(pole, 0.0, ay / r)
    out[:, 0] = (-yy * az + yz * ay) * dx - yz * ax * dy + yy * ax * dz
    out[:, 1] = yy * dy + yz * dz
    out[:, 2] = -(ax * dx + ay * dy + az * dz)


def p_AB_N(n_EA_E, n_EB_E, z_A=0.0, z_B=0.0):
    """Position of B relative to A decomposed in A's north-east-down frame [m], (N, 3).

    ``p_AB_N = R_EN(n_EA_E)^T (p_EB_E - p_EA_E)`` exactly as
    :func:`navlab.core.nvector.n_EA_E_and_n_EB_E2p_AB_N` (Gade 2010 example 1, WGS-84), as a numba
    loop so that millions of epochs cost milliseconds: ``N_y = (0, -n_z, n_y)/hypot(n_y, n_z)``
    (``(0, 1, 0)`` at a pole), ``N_z = -n_EA_E``, ``N_x = N_y x N_z``.

    Parameters
    ----------
    n_EA_E : (N, 3) or (3,) array_like
        Unit n-vector(s) of A in E [-].
    n_EB_E : (N, 3) or (3,) array_like
        Unit n-vector(s) of B in E [-]; a single vector is used for every epoch.
    z_A : (N,) array_like or float
        Depth(s) of A [m] (positive down).
    z_B : (N,) array_like or float
        Depth(s) of B [m] (positive down).

    Returns
    -------
    p_AB_N : (N, 3) ndarray
        Vector from A to B decomposed in N at A (north, east, down) [m]; (1, 3) when both
        n-vectors are single.

    Examples
    --------
    Gade (2010) example 1: A at lat 1 deg, lon 2 deg, depth 3 m; B at lat 4 deg, lon 5 deg,
    depth 6 m:

    >>> from navlab.core.nvector import rad
    >>> p_AB_N(lat_long2n_E(rad(1.0), rad(2.0)), lat_long2n_E(rad(4.0), rad(5.0)), 3.0, 6.0)
    array([[331730.23478089, 332997.87498927,  17404.27136194]])
    """
    nb = np.atleast_2d(np.asarray(n_EB_E, dtype=float))
    na = np.atleast_2d(np.asarray(n_EA_E, dtype=float))
    n = max(nb.shape[0], na.shape[0])
    nb = np.ascontiguousarray(np.broadcast_to(nb, (n, 3)))
    na = np.ascontiguousarray(np.broadcast_to(na, (n, 3)))
    z_A = np.ascontiguousarray(np.broadcast_to(np.asarray(z_A, dtype=float), (n,)))
    z_B = np.ascontiguousarray(np.broadcast_to(np.asarray(z_B, dtype=float), (n,)))
    out = np.empty((n, 3))
    if n < _SMALL_ROWS:
        with np.errstate(all="ignore"):          # as the kernel: NaN/inf, no warnings
            _p_AB_N_columns(na, nb, z_A, z_B, out)
    else:
        _p_AB_N_kernel(_readonly(na), _readonly(nb), _readonly(z_A), _readonly(z_B), out)
    return out


def n_E2M(n_E, z, n_M0_E):
    """Position in the M frame (north, east, down): origin at the Earth's surface below
    ``n_M0_E`` (the first position of the run), axes NED there (guide Table A.1).

    Parameters
    ----------
    n_E : (N, 3) or (3,) array_like
        Unit n-vector(s) of the positions in E [-].
    z : (N,) array_like or float
        Their depths [m] (positive down).
    n_M0_E : (3,) array_like
        Unit n-vector of M's origin in E [-] (its depth is 0: on the ellipsoid).

    Returns
    -------
    p_MB_M : (N, 3) ndarray
        Positions relative to M's origin, decomposed in M (north, east, down) [m].

    Examples
    --------
    The first position itself, at 50 m depth, is 50 m straight below M's origin:

    >>> n_M0_E = lat_long2n_E(np.deg2rad(60.0), np.deg2rad(10.0))
    >>> n_E2M(n_M0_E, 50.0, n_M0_E).round(6)
    array([[ 0.,  0., 50.]])
    """
    return p_AB_N(n_M0_E, n_E, 0.0, z)


@numba.njit(cache=True)
def _bracket(t, tq, i0, i1, w):
    """For each query ``tq[k]``: samples ``i0 <= i1`` of ``t`` around it and the weight of
    ``i1`` (0 or 1 exactly at a sample time; NaN outside ``[t[0], t[-1]]``).  Sorted queries
    walk forward (O(N + M)); unsorted ones fall back to a binary search."""
    n = t.size
    j = 0
    for k in range(tq.size):
        x = tq[k]
        if not (t[0] <= x <= t[n - 1]):
            i0[k], i1[k], w[k] = 0, 0, np.nan
            continue
        if j > 0 and x < t[j]:
            lo, hi = 0, j                  # unsorted query: binary search below j
            while lo < hi:
                mid = (lo + hi) // 2
                if t[mid] <= x:
                    lo = mid + 1
                else:
                    hi = mid
            j = max(lo - 1, 0)
        while j + 1 < n and t[j + 1] <= x:
            j += 1
        if t[j] == x or j + 1 >= n:
            i0[k], i1[k], w[k] = j, j, 0.0
        else:
            i0[k], i1[k], w[k] = j, j + 1, (x - t[j]) / (t[j + 1] - t[j])


def _bracket_columns(t, tq, i0, i1, w):
    """:func:`_bracket` on whole columns (numpy; the same samples and weights: the last sample
    at or before each query, ``t`` increasing)."""
    n = t.size
    inside = (t[0] <= tq) & (tq <= t[n - 1])
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, n - 1)
    j1 = np.minimum(j + 1, n - 1)
    exact = (t[j] == tq) | (j + 1 >= n)
    with np.errstate(divide="ignore", invalid="ignore"):
        wj = (tq - t[j]) / (t[j1] - t[j])
    i0[:] = np.where(inside, j, 0)
    i1[:] = np.where(inside, np.where(exact, j, j1), 0)
    w[:] = np.where(inside, np.where(exact, 0.0, wj), np.nan)


def _apply_columns(y, i0, i1, w, out):
    """:func:`_apply` on whole columns (numpy; the same operations)."""
    a, b, wk = y[i0], y[i1], w[:, None]
    with np.errstate(invalid="ignore", over="ignore"):
        v = a + (b - a) * wk
    out[:] = np.where(wk != wk, np.nan, np.where(wk == 0.0, a, v))


@numba.njit(cache=True)
def _apply(y, i0, i1, w, out):
    """out[k] = y[i0] + (y[i1] - y[i0]) w (NaN where w is NaN); y, out 2-D."""
    for k in range(w.size):
        a, b, wk = i0[k], i1[k], w[k]
        for c in range(y.shape[1]):
            if wk != wk:
                out[k, c] = np.nan
            elif wk == 0.0:
                out[k, c] = y[a, c]
            else:
                out[k, c] = y[a, c] + (y[b, c] - y[a, c]) * wk


class Interpolator:
    """Linear interpolation from the sample times ``t`` (increasing, [s]) to the times ``t_new``.

    The bracketing samples and weights are found once (a forward walk for sorted queries); each
    call then costs one pass per column.  A query equal to a sample time returns that sample
    exactly.  Outside ``[t[0], t[-1]]`` the result is NaN (no extrapolation).

    Parameters
    ----------
    t_new : array_like
        Query times [s], any shape (sorted queries are fastest).
    t : (N,) array_like
        Sample times [s], strictly increasing.

    Examples
    --------
    >>> f = Interpolator([0.5, 2.5], [0.0, 1.0, 2.0])
    >>> f([0.0, 10.0, 30.0])
    array([ 5., nan])
    """

    def __init__(self, t_new, t):
        t_new = np.asarray(t_new, dtype=float)
        t = np.ascontiguousarray(t, dtype=float)
        self.shape = t_new.shape
        tq = np.ascontiguousarray(t_new.reshape(-1))
        self.i0 = np.zeros(tq.size, np.int64)
        self.i1 = np.zeros(tq.size, np.int64)
        self.w = np.full(tq.size, np.nan)
        if t.size and tq.size < _SMALL_ROWS:
            _bracket_columns(t, tq, self.i0, self.i1, self.w)
        elif t.size:
            _bracket(_readonly(t), _readonly(tq), self.i0, self.i1, self.w)

    def __call__(self, y):
        """The values of ``y`` at ``t_new`` (NaN outside ``[t[0], t[-1]]``).

    Parameters
    ----------
    y : (N,) or (N, ...) array_like
        Samples at ``t``, any unit.

    Returns
    -------
    ndarray
        ``t_new.shape + y.shape[1:]``, unit of ``y``.
    """
        y = np.asarray(y, dtype=float)
        tail = y.shape[1:]
        y2 = np.ascontiguousarray(y.reshape(y.shape[0], -1))
        out = np.empty((self.w.size, y2.shape[1]))
        if y2.shape[0] == 0:
            out[:] = np.nan
        elif self.w.size < _SMALL_ROWS:
            _apply_columns(y2, self.i0, self.i1, self.w, out)
        else:
            _apply(_readonly(y2), self.i0, self.i1, self.w, out)
        return out.reshape(self.shape + tail)


def interp(t_new, t, y):
    """Linear interpolation of ``y`` given at ``t`` to the times ``t_new`` (:class:`Interpolator`).

    Outside ``[t[0], t[-1]]`` the result is NaN (no extrapolation).

    Parameters
    ----------
    t_new : array_like
        Query times [s], any shape.
    t : (N,) array_like
        Sample times [s], strictly increasing.
    y : (N,) or (N, k) array_like
        Samples at ``t``, any unit.

    Returns
    -------
    ndarray
        ``t_new.shape + y.shape[1:]``, unit of ``y``.

    Examples
    --------
    >>> interp([0.5, 1.5, 3.0], [0.0, 1.0, 2.0], [0.0, 10.0, 30.0])
    array([ 5., 20., nan])
    """
    return Interpolator(t_new, t)(y)


def interp_angle(t_new, t, a, *, unwrapped=False):
    """Interpolate angles (unwrapped first, so 359 deg -> 1 deg passes through 0).

    Parameters
    ----------
    t_new : array_like
        Query times [s].
    t : (N,) array_like
        Sample times [s], strictly increasing.
    a : (N,) array_like
        Angles at ``t`` [rad] (unwrapped with ``numpy.unwrap``, which works along the last
        axis: one angle per sample).
    unwrapped : bool
        ``a`` is already unwrapped: interpolate it as it is.

    Returns
    -------
    ndarray
        Interpolated angles wrapped to (-pi, pi] [rad]; NaN outside ``[t[0], t[-1]]``.

    Examples
    --------
    >>> np.rad2deg(interp_angle([0.25, 0.5], [0.0, 1.0], np.deg2rad([358.0, 2.0])))
    array([-1.,  0.])
    """
    a = np.asarray(a, dtype=float)
    return wrap_pi(interp(t_new, t, a if unwrapped else np.unwrap(a)))


def interp_n_E(t_new, t, n_E):
    """Interpolate n-vectors componentwise and renormalise (singular free).

    Parameters
    ----------
    t_new : (M,) array_like
        Query times [s].
    t : (N,) array_like
        Sample times [s], strictly increasing.
    n_E : (N, 3) array_like
        Unit n-vectors in E at ``t`` [-].

    Returns
    -------
    n_E : (M, 3) ndarray
        Unit n-vectors in E at ``t_new`` [-]; NaN outside ``[t[0], t[-1]]``.

    Examples
    --------
    Halfway between (lat 0, lon 0) and (lat 0, lon 90 deg) is (lat 0, lon 45 deg):

    >>> interp_n_E([0.5], [0.0, 1.0], lat_long2n_E(0.0, np.deg2rad([0.0, 90.0])))
    array([[ 0.        ,  0.70710678, -0.70710678]])
    """
    n = interp(t_new, t, n_E)
    return n / np.linalg.norm(n, axis=1, keepdims=True)
