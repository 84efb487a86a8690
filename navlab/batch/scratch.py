"""Scratch folders: where a worker builds a run before what it keeps goes under runs/.

A run writes its measurement and truth files (with fsync) only for the estimator to read them
and the study to delete them; on a tmpfs such as /dev/shm that costs no disk I/O, which is what
limits two workers on one disk (docs/performance.md, section 4).  Local executions use /dev/shm
when it has room (:func:`auto_scratch`); a run's temporary root is named after its worker's
process id, so the roots of killed workers are found and removed later
(:func:`remove_orphans`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["AUTO", "SHM", "PREFIX", "AUTO_FREE_BYTES_PER_WORKER", "auto_scratch",
           "make_root", "remove_orphans"]

AUTO = "auto"
SHM = Path("/dev/shm")
PREFIX = "navlab-batch-"
#: free space a tmpfs needs per worker to be used without being asked (a 1 h, 100 Hz run
#: needs about 0.3 GB while it is built)
AUTO_FREE_BYTES_PER_WORKER = 2 * 1024 ** 3


def auto_scratch(n_workers: int, folder: Path = SHM) -> str | None:
    """``folder`` (a tmpfs) when it is a writable folder with AUTO_FREE_BYTES_PER_WORKER free
    per worker, else None (build the runs next to their final place)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        return None
    free = st.f_bavail * st.f_frsize
    return str(folder) if free >= AUTO_FREE_BYTES_PER_WORKER * max(1, n_workers) else None


def make_root(scratch: str | None) -> Path:
    """A new temporary root for one run in ``scratch`` (None: the system's temporary folder),
    named ``navlab-batch-<pid>-*``."""
    return Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-", dir=scratch))


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (a killed worker whose parent died too may stay
    a zombie where nothing reaps orphans, e.g. in a container)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rsplit(")", 1)[-1].split()[:1] != ["Z"]


def remove_orphans(scratch: str | None) -> int:
    """Remove the run roots in ``scratch`` whose worker process no longer exists (left by a
    killed batch); returns how many."""
    folder = Path(scratch if scratch is not None else tempfile.gettempdir())
    n = 0
    for p in folder.glob(f"{PREFIX}*-*"):
        pid = p.name[len(PREFIX):].split("-", 1)[0]
        if p.is_dir() and pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)
            n += 1
    return n
