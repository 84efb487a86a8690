"""Rows of memory-mapped histories read without keeping their pages: long missions in bounded
memory.

A results-store variable is a memory-mapped ``.npy`` file (navlab.core.results); reading some of
its rows maps their pages into the process, and the pages stay resident until the mapping goes.
For a day-long mission at 100 Hz (8.64 million rows) reading every 100th row of a few histories
would hold hundreds of MB. These helpers read rows into a new array and hand the pages back
(``madvise(MADV_DONTNEED)`` on the read-only mapping: a page read again comes back from the
file); on an in-memory array, or where the platform has no madvise, they only read.
"""

from __future__ import annotations

import mmap

import numpy as np

__all__ = ["release_rows", "read_rows", "take_rows", "take_rows_blocked", "BLOCK_ROWS"]

#: rows per block of :func:`take_rows_blocked`
BLOCK_ROWS = 65536


def _mapping(a):
    """The np.memmap ``a`` is a view of (with its mmap), or None."""
    base = a
    while base is not None:
        if isinstance(base, np.memmap) and getattr(base, "_mmap", None) is not None:
            return base
        base = getattr(base, "base", None)
    return None


def release_rows(a, s0: int, s1: int, margin: int = 0) -> None:
    """Hand the pages of rows ``s0 .. s1-1`` of ``a`` back to the operating system when ``a``
    is (a view of) a memory-mapped file (``madvise(MADV_DONTNEED)`` on its mapping: a page read
    again comes back from the file, and a shared writable mapping's data are in the file
    already); nothing otherwise.

    Parameters
    ----------
    a : ndarray
        The array (e.g. a results-store variable, or a history written through a memmap).
    s0, s1 : int
        The rows, ``0 <= s0 <= s1 <= len(a)``.
    margin : int
        Bytes released beyond both ends as well, within the mapping (default 0). A page fault
        maps neighbouring pages already in the page cache too (fault-around), so a writer that
        walks through a file block by block releases a margin to keep the blocks before it
        from staying resident (:class:`navlab.estimator.history.History`).
    """
    m = _mapping(a)
    if m is None or not hasattr(mmap, "MADV_DONTNEED") or a.ndim == 0 or a.strides[0] <= 0:
        return
    mm = m._mmap
    if not hasattr(mm, "madvise"):
        return
    base = m.ctypes.data - int(m.offset) % mmap.ALLOCATIONGRANULARITY
    page = mmap.PAGESIZE
    lo = a.ctypes.data - base + s0 * a.strides[0] - margin
    hi = a.ctypes.data - base + s1 * a.strides[0] + margin
    start, stop = max(0, lo // page * page), min(len(mm), -(-hi // page) * page)
    if stop > start:
        try:
            mm.madvise(mmap.MADV_DONTNEED, start, stop - start)
        except (OSError, ValueError):
            pass


def read_rows(a, s0: int, s1: int) -> np.ndarray:
    """Rows ``s0 .. s1-1`` of ``a`` as a new float64 array (:func:`release_rows` after).

    Parameters
    ----------
    a : array_like
        A history, time along axis 0 (a results-store variable, memory-mapped, or in memory).
    s0, s1 : int
        The rows.

    Returns
    -------
    ndarray
        ``a[s0:s1]`` copied, float64.
    """
    out = np.array(a[s0:s1], dtype=float)
    release_rows(a, s0, s1)
    return out


def take_rows(a, idx) -> np.ndarray:
    """The rows ``idx`` of ``a`` as a new float64 array; the pages of a memory-mapped ``a`` are
    handed back after (:func:`release_rows`).

    Parameters
    ----------
    a : array_like
        A history, time along axis 0.
    idx : (M,) ndarray of int
        Row indices.

    Returns
    -------
    ndarray
        ``a[idx]``, float64.
    """
    out = np.asarray(a[idx], dtype=float)
    if len(idx):
        release_rows(a, int(np.min(idx)), int(np.max(idx)) + 1)
    return out



def take_rows_blocked(a, idx, block: int = BLOCK_ROWS) -> np.ndarray:
    """The rows ``idx`` of ``a`` as a new float64 array, ``block`` indices at a time, each
    block's pages handed back before the next (:func:`take_rows`): the resident memory of a
    memory-mapped ``a`` stays within one block's pages whatever ``len(idx)``.

    Parameters
    ----------
    a : array_like
        A history, time along axis 0.
    idx : (M,) ndarray of int
        Row indices, increasing (as the KF times' rows of a simulator history are).
    block : int
        Indices per block.

    Returns
    -------
    ndarray
        ``a[idx]``, float64, shape ``(M,) + a.shape[1:]``.
    """
    idx = np.asarray(idx, dtype=np.int64)
    out = np.empty((idx.size,) + tuple(np.shape(a)[1:]), dtype=float)
    for k0 in range(0, idx.size, block):
        out[k0:k0 + block] = take_rows(a, idx[k0:k0 + block])
    return out
