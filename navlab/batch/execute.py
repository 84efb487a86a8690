"""Where the runs of a study execute: in this process, a local process pool
(``concurrent.futures``) or a Dask distributed cluster (docs/batch.md, "Execution").

Each executor is a generator: it takes the tasks and yields ``(task, record)`` as runs finish,
``record`` None when the worker itself died (the run is then not finished and a re-run redoes
it).  Nothing here schedules: the pool and Dask do.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Iterable, Iterator

from navlab.batch.worker import SINGLE_THREAD_ENV, RunTask, init_worker, run_task
from navlab.core.errors import ConfigError

__all__ = ["run_serial", "run_pool", "run_dask", "default_jobs", "probe_scheduler",
           "DEFAULT_CONNECT_TIMEOUT_S", "NO_WORKER_NOTICE_S"]


def default_jobs() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                         # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_serial(tasks: Iterable[RunTask]) -> Iterator[tuple[RunTask, dict | None]]:
    """One run after the other in this process."""
    for task in tasks:
        yield task, run_task(task)


def _pool_task(task: RunTask) -> dict:
    """:func:`run_task` in a pool worker.  A Ctrl-C (the terminal's SIGINT reaches the whole
    process group) ends the worker process once the run has cleaned up after itself: the pool's
    worker would otherwise return the interrupt as the run's result and go on to a run already
    queued for it, so that the batch outlived the Ctrl-C by a whole run."""
    try:
        return run_task(task)
    except KeyboardInterrupt:
        os._exit(130)


@contextlib.contextmanager
def _worker_environment():
    """The single-thread variables in os.environ while the pool starts its processes (they
    inherit it), restored afterwards."""
    old = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_pool(tasks: list[RunTask], jobs: int) -> Iterator[tuple[RunTask, dict | None]]:
    """A ``ProcessPoolExecutor`` of ``jobs`` fresh (spawned) processes with one BLAS/numba
    thread each; every run is submitted at once, results arrive as they finish."""
    ctx = multiprocessing.get_context("spawn")
    with _worker_environment():
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init_worker)
        futures = {pool.submit(_pool_task, t): t for t in tasks}
    try:
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                yield task, fut.result()
            except KeyboardInterrupt:
                raise
            except Exception as exc:            # noqa: BLE001 - a dead worker process
                yield task, {"status": f"error: worker failed: {type(exc).__name__}: {exc}",
                             "dead_worker": True}
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask():
    try:
        import distributed
    except ImportError:
        raise ConfigError("--scheduler and --dask-local need dask.distributed: "
                          "pip install 'navlab[cluster]'") from None
    return distributed


#: Seconds to wait for a Dask scheduler to answer (``--connect-timeout``).
DEFAULT_CONNECT_TIMEOUT_S = 30.0


def probe_scheduler(address: str, timeout: float = DEFAULT_CONNECT_TIMEOUT_S) -> None:
    """Open (and close) a TCP connection to the scheduler at ``address`` (``tcp://host:port``,
    ``tls://host:port`` or ``host:port``) before Dask connects: a refused connection or an
    unknown host fails at once, not after Dask's connect timeout.  Other protocols (``inproc``,
    ``ucx``) are left to Dask.

    Parameters
    ----------
    address : str
        The scheduler's address.
    timeout : float
        Seconds to wait for the connection [s].

    Raises
    ------
    ConfigError
        The host is unknown, the connection is refused or not answered within ``timeout``.
    """
    import socket
    from urllib.parse import urlsplit
    proto, sep, rest = address.partition("://")
    if not sep:
        proto, rest = "tcp", address
    if proto not in ("tcp", "tls"):
        return
    try:
        parts = urlsplit("//" + rest)
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise ConfigError(f"not a scheduler address {address!r}: give tcp://HOST:PORT",
                          key="--scheduler")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except socket.timeout:
        raise ConfigError(f"cannot reach the Dask scheduler at {address}: no answer within "
                          f"{timeout:g} s (--connect-timeout)", key="--scheduler") from None
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ConfigError(f"cannot reach the Dask scheduler at {address}: {why}",
                          key="--scheduler") from None


def run_dask(tasks: list[RunTask], *, scheduler: str | None = None,
             local_workers: int | None = None,
             connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S, warmup: bool = True,
             notice: Callable[[str], None] | None = None
             ) -> Iterator[tuple[RunTask, dict | None]]:
    """Submit every run to a Dask cluster: the one at ``scheduler`` (an address such as
    ``tcp://host:8786``; probed first by :func:`probe_scheduler`, Dask then waits at most
    ``connect_timeout`` s), or a ``LocalCluster`` of ``local_workers`` worker processes (one
    thread and single-threaded BLAS/numba each) started here and closed at the end.

    Before anything is submitted every connected worker's navlab is compared with this one
    (:func:`navlab.batch.cluster.check_workers`); each run checks its worker again and, on
    the worker's first run, warms numba's cache up (``warmup``;
    :func:`navlab.batch.cluster.cluster_task`).  A worker that dies is Dask's to handle: the
    scheduler gives its runs to other workers (up to ``distributed.scheduler.allowed-failures``
    deaths per run).  A run that raises on its worker
    instead of returning its record (a worker of another navlab, a scratch folder missing
    there, a run that killed its workers too often: ``KilledWorker``) stops the study with
    one ConfigError naming the run; the other runs are cancelled.  While no worker is
    connected (jobs still in a queue, every worker dead) the study waits and ``notice`` gets
    a line after :data:`NO_WORKER_NOTICE_S` s, then at ten times that interval."""
    from navlab.batch.cluster import check_workers, cluster_task, navlab_identity
    if scheduler is not None:
        probe_scheduler(scheduler, connect_timeout)
    distributed = _dask()
    cluster = None
    if scheduler is None:
        cluster = distributed.LocalCluster(n_workers=int(local_workers), threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           # the scheduler's HTTP server (health, metrics)
                                           # on a free port: two studies at once do not
                                           # collide on dask's default 8787
                                           scheduler_kwargs={"dashboard_address": ":0"},
                                           env=dict(SINGLE_THREAD_ENV))
        address = cluster
    else:
        address = scheduler
    try:
        client = distributed.Client(address, timeout=f"{float(connect_timeout):g}s")
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError(f"cannot reach the Dask scheduler: {exc}", key="--scheduler") from None
    futures = {}
    try:
        check_workers(client)
        expected = navlab_identity()
        for t in tasks:
            fut = client.submit(cluster_task, t, expected, warmup, pure=False, retries=0,
                                key=f"navlab-batch-{t.case_id}-{t.seed}-{t.fingerprint[:12]}")
            futures[fut] = t
        # one future (one key) per case and seed: the client gets one result per run even
        # when a run is computed twice (its worker died after it finished)
        where = scheduler or "the local cluster"
        for fut in _as_completed(distributed, client, list(futures), where, notice):
            task = futures[fut]
            try:
                rec = fut.result()
            except KeyboardInterrupt:
                raise
            except Exception as exc:            # noqa: BLE001 - KilledWorker, a worker's error
                raise _task_error(task, exc) from None
            yield task, rec
    finally:
        for fut in futures:
            fut.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


#: seconds without any Dask worker before run_dask says that the study waits for workers
NO_WORKER_NOTICE_S = 60.0


def _as_completed(distributed, client, futures: list, where: str,
                  notice: Callable[[str], None] | None) -> Iterator:
    """The futures as they finish (``distributed.as_completed``, polled), and a notice when
    no worker has been connected for NO_WORKER_NOTICE_S s (then 10x, 100x, ... later)."""
    done = distributed.as_completed(futures)
    since = checked = time.monotonic()
    wait = NO_WORKER_NOTICE_S
    while not done.is_empty():
        batch = done.next_batch(block=False)
        if batch:
            yield from batch
            continue
        now = time.monotonic()
        if now - checked >= min(2.0, NO_WORKER_NOTICE_S):
            checked = now
            if client.nthreads():
                since, wait = now, NO_WORKER_NOTICE_S
            elif now - since >= wait:
                if notice is not None:
                    notice(f"no Dask worker connected to {where} for {now - since:.0f} s: the "
                           "study waits for workers (dask worker ADDRESS; Ctrl-C stops it)")
                wait *= 10
        time.sleep(0.05)


def _task_error(task: RunTask, exc: BaseException) -> ConfigError:
    """The one line that stops a study when a run raised on its worker (run_dask)."""
    run = f"run {task.case_id}/{task.seed}"
    if isinstance(exc, ConfigError):            # the worker's version check
        return ConfigError(f"{run}: {exc}")
    if type(exc).__name__ == "KilledWorker":
        n = getattr(exc, "allowed_failures", "?")
        return ConfigError(f"{run}: every Dask worker that ran it died (more than "
                           f"distributed.scheduler.allowed-failures = {n} times): a crash in "
                           "the run or too little memory on the workers (see the workers' "
                           "logs); the runs that finished are kept")
    text = " ".join(f"{type(exc).__name__}: {exc}".split())[:400]
    return ConfigError(f"{run} failed on its Dask worker instead of recording its result "
                       f"({text}); the study stopped, the runs that finished are kept")
