"""Saving figures in worker processes (issue 15): ``navlab-plot --save DIR --all -j N``.

The figures of a working directory are independent of each other, and matplotlib draws one
figure on one core, so ``jobs`` forked worker processes draw and save ``jobs`` figures at a time.
The workers are made with the ``fork`` start method after the parent has loaded the
:class:`~navlab.plot.data.PlotData` and decided which figures have data, so they inherit it (no
re-import of matplotlib or navlab, no re-reading of files); where there is no ``fork`` (Windows,
or another thread runs in the parent at that moment, which would make ``fork`` unsafe) the
figures are drawn one after the other in the parent, as with ``jobs=1``.

Every file is written under a temporary name in the target folder and renamed when complete
(:func:`write_figure`), so an interrupted run leaves only whole figures.  A worker's warnings
are sent back and issued once in the parent, in figure order; a worker's exception is raised in
the parent naming the figure; Ctrl-C (in the parent or in the whole process group) ends every
worker and then the parent, removing the temporaries of the figures in flight.

The automatic number of workers (:func:`auto_jobs`, :func:`worker_bytes_estimate`) keeps the
memory of all workers within a budget: a worker's peak grows with the rows of the largest sensor
file (the IMU: figures 61-62 read one of its two files whole), measured per run length in
docs/figures.md "Saving in parallel".
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from navlab.core.errors import NavlabError

__all__ = ["auto_jobs", "worker_bytes_estimate", "fork_is_safe", "write_figure",
           "save_parallel", "MEMORY_BUDGET_BYTES", "PNG_COMPRESS_LEVEL"]

#: memory all workers together may use [bytes] (issue 15: the plot's peak <= 1.5 GB)
MEMORY_BUDGET_BYTES = 1.5e9
#: a worker's peak without the big sensor file [bytes] (Python + numpy + matplotlib + navlab
#: and the figures' reduced histories; measured on the template run, docs/figures.md)
WORKER_BASE_BYTES = 250e6
#: a worker's peak per row of the largest sensor time vector [bytes]: the IMU figures hold its
#: times (8 B), one increments file (24 B) and their text/cache buffers while reading
#: (measured: 24 h run, 8.64 million rows, 0.97 GB)
WORKER_BYTES_PER_ROW = 85.0
#: zlib level of the PNG files (PIL's ``compress_level``; None: PIL's default, 6), docs/figures.md
PNG_COMPRESS_LEVEL = 1
#: longest wait for one worker's result before looking again (Ctrl-C is seen at once anyway) [s]
_POLL_S = 1.0
#: longest wait for a terminated worker to end before it is killed [s]
_JOIN_S = 5.0
#: longest time without any figure finishing before the workers are ended as stuck [s] (the
#: slowest figure of a 24 h run takes 3 s)
_STALL_S = 600.0


# ---- the automatic number of workers --------------------------------------------------------
def cpu_count() -> int:
    """The cores this process may run on (its affinity where the OS tells it), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def auto_jobs(n_figures: int, worker_bytes: float, *, cpus: int,
              budget_bytes: float = MEMORY_BUDGET_BYTES) -> int:
    """The number of worker processes for ``n_figures`` figures: one per core, no more than
    figures, and no more than fit into the memory budget (at least 1, the serial path).

    Parameters
    ----------
    n_figures : int
        Figures to draw.
    worker_bytes : float
        Expected peak memory of one worker [bytes] (:func:`worker_bytes_estimate`).
    cpus : int
        Cores available (:func:`cpu_count`).
    budget_bytes : float
        Memory all workers together may use [bytes].

    Returns
    -------
    int
        ``max(1, min(cpus, n_figures, floor(budget_bytes / worker_bytes)))``.
    """
    fit = int(budget_bytes // worker_bytes) if worker_bytes > 0 else cpus
    return max(1, min(int(cpus), int(n_figures), fit))


def _rows_estimate(path: Path, sample: int = 1 << 15) -> int:
    """Rows of text file ``path`` from its size and the mean line length of three ``sample``
    byte pieces (its start, middle and end: times grow longer as they grow), 0 for an empty or
    unreadable file."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            pieces = []
            for at in (0, max(0, size // 2 - sample // 2), max(0, size - sample)):
                fh.seek(at)
                pieces.append(fh.read(sample))
    except OSError:
        return 0
    lines = sum(p.count(b"\n") for p in pieces)
    if size == 0 or lines == 0:
        return 1 if size else 0
    return int(round(size * lines / sum(len(p) for p in pieces)))


def worker_bytes_estimate(data_dir) -> float:
    """Expected peak memory of one figure worker for the working directory whose data folder is
    ``data_dir`` [bytes]: :data:`WORKER_BASE_BYTES` + :data:`WORKER_BYTES_PER_ROW` x the rows of
    the longest ``*_tv.txt`` time vector there (estimated from its size, not read).

    Parameters
    ----------
    data_dir : str or os.PathLike
        ``<workdir>/data`` (missing: the base only).

    Returns
    -------
    float
        Bytes.
    """
    folder = Path(data_dir)
    rows = 0
    if folder.is_dir():
        for p in folder.iterdir():
            if p.name.lower().endswith("_tv.txt") and p.is_file():
                rows = max(rows, _rows_estimate(p))
    return WORKER_BASE_BYTES + WORKER_BYTES_PER_ROW * rows


def _harmless(thread: threading.Thread) -> bool:
    """tqdm's monitor thread (a progress bar's, left running by a bar not closed): it sleeps or
    takes only tqdm's own lock, which the workers never use (the bar is the parent's)."""
    mon = sys.modules.get("tqdm._monitor")
    return mon is not None and isinstance(thread, mon.TMonitor)


def fork_is_safe() -> tuple[bool, str]:
    """Whether this process may fork figure workers now, and why not: the ``fork`` start method
    must exist and no other Python thread may run (a thread holding a lock at the fork would
    leave that lock held forever in the child), tqdm's monitor excepted (:func:`_harmless`).  Native BLAS thread pools register their own
    fork handlers and are not counted."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return False, "no fork start method on this system"
    others = [t.name for t in threading.enumerate()
              if t is not threading.main_thread() and t.is_alive() and not _harmless(t)]
    if others:
        return False, f"other threads run in this process ({', '.join(others)})"
    return True, ""


# ---- one figure file ----------------------------------------------------------------------
def write_figure(fig, path: Path, fmt: str) -> Path:
    """Save matplotlib Figure ``fig`` as ``path`` (format ``fmt``, 100 dpi, PNG at zlib level
    :data:`PNG_COMPRESS_LEVEL`) through a temporary file beside it renamed when complete;
    an exception or Ctrl-C while saving removes the temporary and leaves ``path`` as it was."""
    from navlab.core.staging import open_temp
    kw = ({"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}}
          if fmt == "png" and PNG_COMPRESS_LEVEL is not None else {})
    fh, tmp = open_temp(path)
    try:
        with fh:
            fig.savefig(fh, format=fmt, dpi=100, **kw)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _temporaries(directory: Path, names) -> list[Path]:
    """Temporaries of :func:`write_figure` for files ``names`` left in ``directory``."""
    pres = tuple(f".{n}." for n in names)
    try:
        return [p for p in directory.iterdir()
                if p.name.startswith(pres) and p.name.endswith(".tmp")]
    except OSError:
        return []


def figure_error(spec, exc: BaseException, worker_traceback: str | None = None) -> Exception:
    """The exception to raise for ``exc`` escaping from drawing figure ``spec``: a
    :class:`NavlabError` as the same class with the figure named first; anything else (a bug) a
    RuntimeError naming the figure, with the worker's traceback when it came from a worker."""
    what = f"figure {spec.number} ({spec.title})"
    if isinstance(exc, NavlabError):
        try:
            return type(exc)(f"{what}: {exc.message}", file=exc.file, line=exc.line, key=exc.key)
        except TypeError:                # a subclass with another signature
            pass
    text = f"{what} failed: {type(exc).__name__}: {exc}"
    if worker_traceback:
        text += "\nin the worker process:\n" + worker_traceback.rstrip()
    return RuntimeError(text)


# ---- the workers ----------------------------------------------------------------------------
#: what the forked workers inherit: (PlotData, {number: FigureSpec})
_SHARED: tuple | None = None
#: in a worker: True while it draws a figure
_BUSY = False
#: in a worker: the file of the figure it draws (its temporary is removed on Ctrl-C)
_CURRENT: Path | None = None


def _on_sigint(signum, frame):
    """A worker's Ctrl-C: while drawing, a KeyboardInterrupt (the figure's temporary file is
    removed, then :func:`_draw_one` ends the process); between figures the process ends at once
    (no traceback from the pool's wait for the next task)."""
    if _BUSY:
        raise KeyboardInterrupt
    os._exit(130)


def _unraisable(info) -> None:
    """A worker's ``sys.unraisablehook``: a Ctrl-C that arrives while Python runs a callback
    whose exceptions cannot propagate (a weakref or ``__del__`` during garbage collection inside
    the drawing) would be printed as "Exception ignored" with a traceback and then lost; here it
    removes the figure's temporary and ends the worker as :func:`_draw_one` does."""
    if issubclass(info.exc_type, KeyboardInterrupt):
        if _CURRENT is not None:
            for tmp in _temporaries(_CURRENT.parent, (_CURRENT.name,)):
                tmp.unlink(missing_ok=True)
        os._exit(130)
    sys.__unraisablehook__(info)


def _init_worker() -> None:
    signal.signal(signal.SIGINT, _on_sigint)
    sys.unraisablehook = _unraisable


def _draw_one(number: int, path: str, fmt: str):
    """A worker's task: draw and save figure ``number``.  Returns (number, warnings, error):
    warnings as (text, category, filename, lineno); error None or (exception or None if it
    does not pickle, its text, the traceback).  Ctrl-C ends the worker at once (os._exit(130),
    as the batch pool's tasks do) after its temporary file is gone."""
    import pickle
    global _BUSY, _CURRENT
    data, figs = _SHARED
    spec = figs[number]
    caught: list = []

    def show(message, category, filename, lineno, file=None, line=None):
        caught.append((str(message), category, filename, lineno))
    old = warnings.showwarning
    warnings.showwarning = show
    _CURRENT = Path(path)
    _BUSY = True
    try:
        write_figure(spec.render(data), Path(path), fmt)
        return number, caught, None
    except KeyboardInterrupt:
        os._exit(130)
    except Exception as exc:                       # noqa: BLE001 - sent to the parent
        try:
            pickle.loads(pickle.dumps(exc))
            sent = exc
        except Exception:                          # noqa: BLE001
            sent = None
        return number, caught, (sent, f"{type(exc).__name__}: {exc}", traceback.format_exc())
    finally:
        _BUSY = False
        warnings.showwarning = old


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's processes (SIGTERM, then SIGKILL after :data:`_JOIN_S`) and join
    them; the pool is shut down without waiting for queued figures."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(_JOIN_S)
        if p.is_alive():
            p.kill()
            p.join(_JOIN_S)
    pool.shutdown(wait=False, cancel_futures=True)


_REISSUED: dict = {}


def _reissue(caught) -> None:
    """Issue a worker's warnings in this process, through this process's filters, each text and
    place once (the ``default`` action), as drawing in this process would."""
    for text, category, filename, lineno in caught:
        warnings.warn_explicit(text, category, filename, lineno, registry=_REISSUED)


def _prepare_parent() -> None:
    """Import matplotlib's figure, Agg and PNG modules and draw a small figure with text and a
    legend off screen, so that the workers inherit them with the fonts loaded instead of each
    importing them again (about 1 s of CPU a worker)."""
    import matplotlib.backends.backend_agg as agg
    import matplotlib.figure
    import PIL.PngImagePlugin  # noqa: F401
    fig = matplotlib.figure.Figure(figsize=(1, 1))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([0, 1], [0, 1], label="x")
    ax.legend(loc="best")
    ax.set_title("x")
    agg.FigureCanvasAgg(fig).draw()


def save_parallel(data, specs, directory: Path, fmt: str, jobs: int, bar=None) -> list[Path]:
    """Draw and save figures ``specs`` (FigureSpecs that have data, in order) of ``data`` into
    ``directory`` with ``jobs`` forked workers (:func:`fork_is_safe` checked by the caller).

    Parameters
    ----------
    data : PlotData
        The loaded working directory (inherited by the workers).
    specs : list of FigureSpec
        The figures, in the order of the returned paths.
    directory : Path
        Existing target folder.
    fmt : str
        ``png``, ``pdf`` or ``svg``.
    jobs : int
        Worker processes (>= 1).
    bar : tqdm or None
        Progress bar, advanced once per finished figure.

    Returns
    -------
    list of Path
        The files, in the order of ``specs``.

    Raises
    ------
    NavlabError, RuntimeError
        The first figure (in order of finishing) that failed, named (:func:`figure_error`);
        the other workers are ended first.
    """
    global _SHARED
    paths = {s.number: directory / s.file_name(fmt) for s in specs}
    order = [s.number for s in specs]
    _SHARED = (data, {s.number: s for s in specs})
    _prepare_parent()
    ctx = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init_worker)
    done_ok = False
    try:
        pending = {pool.submit(_draw_one, n, str(paths[n]), fmt): n for n in order}
        procs = list((getattr(pool, "_processes", None) or {}).values())
        finished: dict = {}
        emitted = 0
        progress_at = time.monotonic()
        while pending:
            done, _ = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            if done:
                progress_at = time.monotonic()
            elif time.monotonic() - progress_at > _STALL_S:
                flight = sorted(pending[f] for f in pending if f.running())
                raise RuntimeError(f"no figure finished in {_STALL_S:.0f} s (figures being "
                                   f"drawn: {flight}): the workers were ended")
            for fut in done:
                n = pending.pop(fut)
                try:
                    number, caught, error = fut.result()
                except BrokenProcessPool as exc:       # a worker killed (out of memory, signal)
                    if any(p.exitcode in (130, -signal.SIGINT) for p in procs):
                        raise KeyboardInterrupt from None  # Ctrl-C seen by a worker first
                    raise RuntimeError(f"figure {n} ({_SHARED[1][n].title}): a worker process "
                                       f"ended without a result ({exc})") from None
                if error is not None:
                    _reissue(caught)
                    sent, text, tb = error
                    spec = _SHARED[1][n]
                    raise figure_error(spec, sent if sent is not None else RuntimeError(text),
                                       None if isinstance(sent, NavlabError) else tb)
                finished[n] = caught
                if bar is not None:
                    bar.update(1)
            while emitted < len(order) and order[emitted] in finished:
                _reissue(finished.pop(order[emitted]))
                emitted += 1
        done_ok = True
    finally:
        if done_ok:
            pool.shutdown(wait=True)
        else:
            _end_workers(pool)
            for tmp in _temporaries(directory, [p.name for p in paths.values()]):
                tmp.unlink(missing_ok=True)
        _SHARED = None
    return [paths[n] for n in order]

