"""What navlab-batch does on a Dask worker besides the runs (docs/batch.md, "Running on a
cluster"): the version check between the client and its workers, and the worker's preparation
before its first run (numba's cache warmed up once, by ``navlab-warmup``).

* :func:`navlab_identity` is what must agree: navlab's version and a hash of its sources (every
  ``*.py`` file of the package, by relative path and content), so that a worker with another
  release *or* another checkout of the same release is refused.  The client asks every
  connected worker before it submits anything (:func:`check_workers`), and every run checks
  its own worker again (:func:`cluster_task`), which covers workers that join later.
* :func:`prepare_worker` runs once per worker process, in its first task: the check, then,
  under a file lock next to numba's cache (so that the workers of one node that share a
  ``NUMBA_CACHE_DIR`` compile once between them: the others wait, then load),
  ``python -m navlab.warmup --list`` (the command: this layer does not import the warm-up).
  A warm cache costs only that check (about 1 s).  A cold one is filled by ``navlab-warmup
  --if-cold -j CORES`` when the worker's cores are idle (it is then shorter in wall time than
  compiling in a run, for more CPU time); on busy cores the worker's first run compiles what
  it calls, holding the lock until it ends.
"""

from __future__ import annotations

import functools
import hashlib
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

from navlab.batch.worker import RunTask, run_task
from navlab.core.errors import ConfigError

__all__ = ["navlab_identity", "identity_text", "worker_identity", "check_identity",
           "check_workers", "prepare_worker", "release_cache_lock", "cluster_task",
           "WARMUP_TIMEOUT_S", "IDLE_CORES_FOR_WARMUP"]

#: seconds a worker's warm-up (and its wait for another worker's warm-up) may take
WARMUP_TIMEOUT_S = 1800.0
_ROOT = Path(__file__).resolve().parent.parent          # the navlab package


@functools.lru_cache(maxsize=1)
def navlab_identity() -> dict:
    """This process's navlab: ``{"version": navlab.__version__, "sources": 12 hex digits of
    the SHA-256 over every *.py file of the package (relative path and bytes)}``."""
    import navlab
    h = hashlib.sha256()
    for path in sorted(_ROOT.rglob("*.py")):
        h.update(path.relative_to(_ROOT).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return {"version": str(navlab.__version__), "sources": h.hexdigest()[:12]}


def identity_text(identity: dict) -> str:
    """``navlab 0.1.0 (sources 3f2a9c1b04de)``."""
    return f"navlab {identity.get('version', '?')} (sources {identity.get('sources', '?')})"


def worker_identity(dask_worker=None) -> dict:
    """:func:`navlab_identity` of the worker it runs on (``Client.run`` passes the worker)."""
    return navlab_identity()


def check_identity(worker: str, theirs: dict, ours: dict) -> None:
    """Raise ConfigError (one line naming both) unless ``theirs`` (the worker ``worker``'s
    identity) equals ``ours`` (the client's)."""
    if theirs != ours:
        raise ConfigError(f"the Dask worker {worker} runs {identity_text(theirs)} but this "
                          f"client runs {identity_text(ours)}: install the same navlab on the "
                          "client and every worker")


def check_workers(client) -> int:
    """Compare the identity of every worker connected to ``client``'s scheduler with this
    process's (:func:`check_identity`); returns the number of workers asked.  A worker that
    cannot even run the check (its navlab lacks this module) is a ConfigError too."""
    ours = navlab_identity()
    try:
        theirs = client.run(worker_identity)
    except Exception as exc:            # noqa: BLE001 - unpickling on a worker of another navlab
        text = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        raise ConfigError(f"a Dask worker could not run navlab's version check ({text}): it "
                          f"does not run this client's {identity_text(ours)}; install the same "
                          "navlab on the client and every worker") from None
    for address in sorted(theirs):
        check_identity(address, theirs[address], ours)
    return len(theirs)


_STATE: dict = {}
_HELD: dict = {}                        # the cache's lock file while the first run compiles
_LOCK = threading.Lock()
#: the warm-up's parallel path runs only when at least this many of the worker's cores are idle
#: (the cores minus the load average): it compiles in less wall time than a run does, with
#: about 1.4-2x its CPU time (docs/batch.md, "Running on a cluster"), so it pays only on
#: idle cores; otherwise the first run compiles what it calls
IDLE_CORES_FOR_WARMUP = 1.5


def prepare_worker(expected: dict, warmup: bool = True,
                   timeout: float = WARMUP_TIMEOUT_S) -> dict:
    """Once per worker process (later calls return at once): check this worker's navlab
    against the client's ``expected`` identity (ConfigError on a mismatch, every time), then
    with ``warmup`` make sure numba's cache is warm (module docstring).  Returns ``{"warmup":
    "ran" | "warm" | "in-run" | "off" | "failed: ...", "warmup_s": s, "first": True on the
    first call only}``.  ``in-run``: the cache is cold and the cores are busy, so the first run
    compiles, holding the cache's lock (:func:`release_cache_lock` after it) so that the other
    workers sharing the cache wait for it and then load.  A failed warm-up does not stop the
    runs (they then compile what they need)."""
    check_identity(_worker_name(), navlab_identity(), expected)
    with _LOCK:
        if _STATE:
            return dict(_STATE, first=False)
        t0 = time.perf_counter()
        state = _warm_cache(timeout) if warmup else "off"
        _STATE.update(warmup=state, warmup_s=time.perf_counter() - t0)
        return dict(_STATE, first=True)


def release_cache_lock() -> None:
    """Release the cache's lock an ``in-run`` warm-up holds (after the worker's first run)."""
    fh = _HELD.pop("lock", None)
    if fh is not None:
        fh.close()                      # closing the file releases its flock


def _worker_name() -> str:
    try:
        from distributed import get_worker
        return get_worker().address
    except (ImportError, ValueError):
        return f"process {os.getpid()}"


def _lock_path() -> Path:
    """A lock file per numba cache: inside NUMBA_CACHE_DIR, else in the temporary folder named
    after this navlab's package folder (whose __pycache__ folders hold the cache)."""
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if cache:
        Path(cache).mkdir(parents=True, exist_ok=True)
        return Path(cache) / ".navlab-warmup.lock"
    tag = hashlib.sha1(str(_ROOT).encode()).hexdigest()[:12]
    return Path(tempfile.gettempdir()) / f"navlab-warmup-{tag}.lock"


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:              # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _warm_cache(timeout: float) -> str:
    """Under the cache's lock (bounded wait: another worker may be warming the same cache):
    nothing when ``navlab-warmup --list`` says every kernel is in the cache; else
    ``navlab-warmup --if-cold`` in a child process on idle cores, or (busy cores) keep the lock
    for the first run to compile in (``in-run``)."""
    import fcntl
    deadline = time.monotonic() + timeout
    fh = open(_lock_path(), "a+")
    try:
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > deadline:
                    return "failed: another worker's warm-up of the same cache did not end"
                time.sleep(0.2)
        listing = _warmup_command(["--list"], 300.0)
        if listing.startswith("failed"):
            return listing
        if "not in the cache" not in listing:
            return "warm"
        if _cores() - os.getloadavg()[0] >= IDLE_CORES_FOR_WARMUP:
            out = _warmup_command(["--if-cold", "-j", str(_cores())],
                                  max(1.0, deadline - time.monotonic()))
            return out if out.startswith("failed") else "ran"
        _HELD["lock"], fh = fh, None    # released after the first run (release_cache_lock)
        return "in-run"
    finally:
        if fh is not None:
            fh.close()


def _warmup_command(args: list, timeout: float) -> str:
    """The output of ``python -m navlab.warmup ARGS`` (this navlab), or ``failed: ...``."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(_ROOT.parent)] + [
        p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    cmd = [sys.executable, "-m", "navlab.warmup", *args]
    try:
        out = subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"failed: navlab-warmup still running after {timeout:.0f} s"
    text = (out.stdout + out.stderr).strip()
    if out.returncode != 0:
        lines = text.splitlines()
        return "failed: " + (lines[-1] if lines else f"exit code {out.returncode}")[:300]
    return text


def _worker_directory() -> str | None:
    """The Dask worker's own folder (``--local-directory``), or None outside a worker."""
    try:
        from distributed import get_worker
        return get_worker().local_directory
    except (ImportError, ValueError):
        return None


def cluster_task(task: RunTask, expected: dict, warmup: bool = True) -> dict:
    """One run on a Dask worker: :func:`prepare_worker`, then :func:`run_task`.  Without a
    shared file system and without ``--scratch`` the run is built in the worker's own folder
    (``dask worker --local-directory``), which Dask removes with the worker.  The record gets
    ``worker_setup`` (what :func:`prepare_worker` returned) on the worker's first run."""
    info = prepare_worker(expected, warmup)
    if task.run_dir is None and task.scratch is None:
        task = replace(task, scratch=_worker_directory())
    try:
        record = run_task(task)
    finally:
        if info["first"]:
            release_cache_lock()
    if info["first"]:
        record["worker_setup"] = {k: v for k, v in info.items() if k != "first"}
    return record
