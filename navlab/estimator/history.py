"""The filter's history for the smoother: P-, P+ and Phi per KF step, in memory or on disk.

Each is an (N, n, n) float64 array.  When the three together exceed the budget (estimator.ini's
``max_memory_MB``) they are memory-mapped temporary files, and :meth:`History.release` hands the
pages of steps already written (forward pass) or already smoothed (backward pass) back to the
operating system, so the process holds about one block of steps of them at a time whatever the
mission's length (the data stay in the file; a page read again comes back from it).  The
arithmetic is the same either way: results are bit for bit those of the in-memory history.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from navlab.core.pages import release_rows

__all__ = ["History"]


#: bytes released beyond both ends of a block of rows: a page fault maps the neighbouring
#: pages already in the page cache too (fault-around, whole large folios: Linux 6.x maps up to
#: a 2 MiB page-table block), i.e. rows of the blocks released before, which would otherwise
#: stay resident and add up over the mission (measured: 12 MB after 9600 steps of 3.9 kB in
#: blocks of 50 without this margin, 5.8 MB with 64 KiB, none with 2 MiB)
RELEASE_MARGIN = 2 << 20


class History:
    """P- (``P_p``), P+ (``P_u``) and Phi (``Phi``) of N KF steps of an n-state filter.

    limit_bytes : the budget for the three; above it they are temporary files in ``folder``
    (the system's temporary folder by default), deleted by :meth:`close`.
    """

    def __init__(self, N: int, n: int, limit_bytes: float, folder=None):
        self.shape = (int(N), int(n), int(n))
        self.temp_files: list[str] = []
        self.on_disk = 3 * 8 * int(np.prod(self.shape)) > limit_bytes
        self.P_u, self.P_p, self.Phi = (self._alloc(folder) for _ in range(3))

    def _alloc(self, folder):
        if not self.on_disk:
            return np.empty(self.shape)
        fd, path = tempfile.mkstemp(prefix="navlab_kf_", suffix=".dat", dir=folder)
        os.close(fd)
        self.temp_files.append(path)
        return np.memmap(path, dtype=np.float64, mode="w+", shape=self.shape)

    def release(self, s0: int, s1: int) -> None:
        """Steps ``s0 .. s1-1`` are not needed in memory now (see the module docstring)."""
        if self.on_disk:
            for a in (self.P_u, self.P_p, self.Phi):
                release_rows(a, s0, s1, RELEASE_MARGIN)

    def close(self) -> None:
        """Delete the temporary files (the arrays go with them)."""
        self.P_u = self.P_p = self.Phi = None
        for p in self.temp_files:
            try:
                os.unlink(p)
            except OSError:
                pass
        self.temp_files = []
