"""Long series reduced to what a figure draws, computed block by block in bounded memory.

A 24 h run at 100 Hz has 8.64 million samples per quantity; a figure draws at most
``MAX_DRAWN_POINTS`` per line (min/max decimation, :func:`navlab.plot.draw.decimate_indices`).
:func:`reduce_rows` computes a derived quantity (measured minus true IMU increment, latitude,
position in the M frame, ...) block by block of ``CHUNK_ROWS`` samples and keeps of each block
only what the decimation keeps, plus the sums for the guide's "std" of the full series: the
result (:class:`Envelope`) draws exactly the points decimating the full-rate series would draw,
every full-rate value lies inside its min/max envelope, and its std is that of every sample.
:class:`Bracket` interpolates long histories to other times reading only the samples that
bracket the queries.  Blocks come from :func:`read_rows`, which copies rows of a memory-mapped
results store and hands the mapped pages back to the operating system, so a figure holds about
one block of a long history at a time.  Series of at most ``CHUNK_ROWS`` samples are computed in one piece, exactly as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from navlab.core import geo
from navlab.core.pages import read_rows, release_rows, take_rows  # noqa: F401 (re-exported)
from navlab.plot.style import MAX_DRAWN_POINTS

#: samples per block of a long series
CHUNK_ROWS = 1 << 18


@dataclass(frozen=True)
class Envelope:
    """A series reduced for drawing.

    ``x``, ``y`` (m,): the samples :func:`navlab.plot.draw.decimate_indices` keeps of the full
    series (its ``idx``, sorted), in drawing units; ``n``: samples of the full series;
    ``sum_sq``, ``count``: sum of the squares and number of the non-NaN samples (the full
    series' RMS, :attr:`rms`).
    """

    x: np.ndarray
    y: np.ndarray
    idx: np.ndarray
    n: int
    sum_sq: float
    count: int

    @property
    def rms(self) -> float:
        """The guide's "std" (RMS about zero, NaN left out) of the full series, NaN if empty."""
        return float(np.sqrt(self.sum_sq / self.count)) if self.count > 0 else float("nan")


def _stats(y: np.ndarray) -> tuple[float, int]:
    """Sum of the squares and number of the non-NaN values, as navlab.core.stochastic.rms sums
    them (the same bits: numpy's nansum is the sum with NaN replaced by 0)."""
    sq = y * y
    tot = np.sum(sq)
    if not np.isnan(tot):
        return float(tot), int(sq.size)
    nan = np.isnan(sq)
    return float(np.sum(np.where(nan, 0.0, sq))), int(sq.size - np.count_nonzero(nan))


class _Reducer:
    """decimate_indices of one column, fed block by block (blocks start at multiples of the
    bucket length)."""

    def __init__(self, n: int, max_points: int):
        self.n, self.max_points = n, max_points
        self.b = 1 if n <= max_points else int(np.ceil(2 * n / max_points))
        self.body_end = n if n <= max_points else (n // self.b) * self.b
        self.keep: list[np.ndarray] = []
        self.gaps: list[np.ndarray] = []
        self.n_gaps = 0
        self.sum_sq, self.count = 0.0, 0
        self.xs: list[np.ndarray] = []
        self.ys: list[np.ndarray] = []
        self.gx: list[np.ndarray] = []
        self.gy: list[np.ndarray] = []

    def add(self, s0: int, x: np.ndarray, y: np.ndarray) -> None:
        m = y.shape[0]
        s, c = _stats(y)
        self.sum_sq += s
        self.count += c
        if self.n <= self.max_points:
            local = np.arange(m)
        else:
            b = self.b
            k = max(0, (min(s0 + m, self.body_end) - s0) // b)
            body = y[: k * b].reshape(k, b)
            all_finite = c == m and np.isfinite(s)
            if all_finite:
                lo, hi = np.argmin(body, axis=1), np.argmax(body, axis=1)
            else:
                finite = np.isfinite(body)
                lo = np.argmin(np.where(finite, body, np.inf), axis=1)
                hi = np.argmax(np.where(finite, body, -np.inf), axis=1)
            start = np.arange(k) * b
            parts = [start + lo, start + hi, np.arange(max(self.body_end - s0, k * b), m)]
            if s0 == 0:
                parts.append(np.array([0]))
            if s0 + m == self.n:
                parts.append(np.array([m - 1]))
            local = np.unique(np.concatenate(parts).astype(np.int64))
            gaps = np.empty(0, np.int64) if all_finite else np.flatnonzero(~np.isfinite(y))
            self.n_gaps += gaps.size
            if gaps.size and self.n_gaps < self.max_points:
                self.gaps.append(gaps + s0)
                self.gx.append(x[gaps])
                self.gy.append(y[gaps])
        self.keep.append(local + s0)
        self.xs.append(x[local])
        self.ys.append(y[local])

    def result(self) -> Envelope:
        idx, xs, ys = list(self.keep), list(self.xs), list(self.ys)
        if 0 < self.n_gaps < self.max_points:
            idx += self.gaps
            xs += self.gx
            ys += self.gy
        if not idx:
            e = np.empty(0)
            return Envelope(e, e, np.empty(0, np.int64), self.n, self.sum_sq, self.count)
        idx_all = np.concatenate(idx)
        uniq, first = np.unique(idx_all, return_index=True)
        return Envelope(np.concatenate(xs)[first], np.concatenate(ys)[first], uniq, self.n,
                        self.sum_sq, self.count)


def envelope(x, y, max_points: int = MAX_DRAWN_POINTS) -> Envelope:
    """The :class:`Envelope` of a series held in memory (one block).

    Parameters
    ----------
    x : (N,) array_like
        Abscissae (time [s], or longitude for a track).
    y : (N,) array_like
        Values, drawing units.
    max_points : int
        At most about this many drawn points.

    Returns
    -------
    Envelope
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    r = _Reducer(y.shape[0], max_points)
    r.add(0, x, y)
    return r.result()


def reduce_rows(n: int, rows: Callable, ncols: int, *, max_points: int = MAX_DRAWN_POINTS,
                chunk_rows: int | None = None) -> list[Envelope]:
    """The envelopes of the ``ncols`` columns of a long series, computed block by block.

    Parameters
    ----------
    n : int
        Samples of the series.
    rows : callable
        ``rows(s0, s1) -> (x, Y (s1-s0, ncols))``: abscissae (``(s1-s0,)``, or a list of one
        such array per column of ``Y``) and values of samples ``s0 .. s1-1`` (called once per block, in order;
        once with ``(0, n)`` for a short series).
    ncols : int
        Columns of ``Y``.
    max_points : int
        At most about this many drawn points per column.
    chunk_rows : int, optional
        Block length (default ``CHUNK_ROWS``), rounded up to whole decimation buckets.

    Returns
    -------
    list of Envelope
        One per column: the points ``decimate_indices`` keeps of that column of the full series
        and the column's RMS.
    """
    reducers = [_Reducer(n, max_points) for _ in range(ncols)]
    b = reducers[0].b if reducers else 1
    step = chunk_rows or CHUNK_ROWS
    step = max(b, -(-step // b) * b)
    for s0 in range(0, n, step) if n else ():
        s1 = min(n, s0 + step)
        x, Y = rows(s0, s1)
        x = [np.asarray(v, dtype=float) for v in x] if isinstance(x, (list, tuple)) else \
            np.asarray(x, dtype=float)
        Y = np.asarray(Y, dtype=float).reshape(s1 - s0, ncols)
        for j, r in enumerate(reducers):
            r.add(s0, x[j] if isinstance(x, (list, tuple)) else x, Y[:, j])
    return [r.result() for r in reducers]


# ------------------------------------------------------------------------------ blocks of rows ----
def row_blocks(n: int, chunk_rows: int | None = None):
    """``(s0, s1)`` of the blocks of ``n`` rows (``chunk_rows``, default ``CHUNK_ROWS``)."""
    step = chunk_rows or CHUNK_ROWS
    return [(s0, min(n, s0 + step)) for s0 in range(0, n, step)]


def _unwrap_pair(y0: np.ndarray, y1: np.ndarray) -> np.ndarray:
    """``y1`` moved by whole turns to within pi of ``y0`` (numpy.unwrap of each pair)."""
    dd = y1 - y0
    ddmod = np.mod(dd + np.pi, 2 * np.pi) - np.pi
    ddmod[(ddmod == -np.pi) & (dd > 0)] = np.pi
    corr = ddmod - dd
    corr[np.abs(dd) < np.pi] = 0.0
    return y1 + corr


class Bracket:
    """Linear interpolation of long histories sampled at ``tv`` to the times ``t_new``, reading
    only the samples that bracket the queries, block by block.

    The result of :meth:`__call__` is exactly :class:`navlab.core.geo.Interpolator`'s (a query at
    a sample time gives that sample, NaN outside ``[tv[0], tv[-1]]``) without reading the rest of
    the history: the figures interpolate the 100 Hz truth to the KF's or a sensor's times.  The
    brackets are found once (one binary search per query) for every history on ``tv``.

    Parameters
    ----------
    t_new : (M,) array_like
        Query times [s].
    tv : (N,) array_like
        Sample times [s], strictly increasing (may be memory-mapped).
    chunk_rows : int, optional
        At most this many queries and samples per block (default ``CHUNK_ROWS``).
    """

    def __init__(self, t_new, tv, chunk_rows: int | None = None):
        t_new = np.asarray(t_new, dtype=float).reshape(-1)
        n = self.n = len(tv)
        self.size = t_new.size
        self.blocks = []
        if n == 0:
            return
        step = chunk_rows or CHUNK_ROWS
        j_all = np.searchsorted(tv, t_new, side="right") - 1
        last = float(tv[n - 1])
        release_rows(tv, 0, n)
        ordered = j_all.size < 2 or bool(np.all(j_all[1:] >= j_all[:-1]))
        q0 = 0
        while q0 < t_new.size:                # blocks of at most `step` queries and samples
            q1 = min(t_new.size, q0 + step)
            if ordered:
                q1 = min(q1, max(q0 + 1, int(np.searchsorted(j_all, j_all[q0] + step, "left"))))
            x, j = t_new[q0:q1], j_all[q0:q1]
            q0 = q1
            inside = (j >= 0) & (x <= last)
            j = np.clip(j, 0, n - 1)
            i1 = np.minimum(j + 1, n - 1)
            both = take_rows(tv, np.concatenate([j, i1]))
            tj, t1 = both[:j.size], both[j.size:]
            exact = (tj == x) | (j + 1 >= n)
            i1 = np.where(exact, j, i1)
            with np.errstate(invalid="ignore", divide="ignore"):
                w = np.where(exact, 0.0, (x - tj) / np.where(exact, 1.0, t1 - tj))
            self.blocks.append((np.concatenate([j, i1]), w, inside))

    def __call__(self, take: Callable, angle: bool = False) -> np.ndarray:
        """The history ``take`` at the query times.

        Parameters
        ----------
        take : callable
            ``take(idx) -> (len(idx), ...)`` the samples at the indices ``idx`` (e.g.
            ``lambda idx: take_rows(a, idx)``).
        angle : bool
            The samples are angles [rad]: the second sample of each pair is first moved by whole
            turns to within pi of the first (the history unwrapped locally); wrap the result.

        Returns
        -------
        ndarray
            ``(M,) + samples.shape[1:]``.
        """
        parts = []
        for idx, w, inside in self.blocks:
            both = np.asarray(take(idx), dtype=float)
            y0, y1 = both[:w.size], both[w.size:]
            if angle:
                y1 = _unwrap_pair(y0, y1)
            wb = w.reshape((-1,) + (1,) * (y0.ndim - 1))
            out = np.where(wb == 0.0, y0, y0 + (y1 - y0) * wb)
            out[~inside] = np.nan
            parts.append(out)
        if not parts:
            tail = np.asarray(take(np.zeros(min(self.n, 1), np.int64)), dtype=float).shape[1:]
            return np.full((self.size,) + tail, np.nan)
        return np.concatenate(parts)


