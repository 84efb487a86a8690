"""``navlab-warmup``: compile navlab's numba kernels into numba's on-disk cache ahead of the work.

The kernels are compiled with ``cache=True``: the first run of a command after an installation
(or after the sources changed) compiles them, later runs load them (docs/performance.md, "First
run").  This module does that compilation on its own, so that an install script, a CI job or a
cluster image can pay it once, and does it **in parallel worker processes**: numba's cache holds
one index file per function, so separate processes fill it side by side.

Exactly the specialisations of a real run are compiled, because the work is a real run: a
throwaway copy of navlab-demo's working directory (the ``sim`` template with the demo's sensor
gap, 15 s at 100 Hz) is simulated once
with the JIT switched off (``NUMBA_DISABLE_JIT=1``: pure Python, nothing compiled), and then
each *task* runs navlab's own library functions on its copy of that directory in its own
process, compiling what they call with the argument types they call it with (the measurement
models' and the state blocks' first-class function tuples included):

* ``filter-nav``, ``filter-update`` and ``filter``: navlab-est up to its filter loop (with the
  other tasks' compiled functions run by the interpreter, :func:`_python_mode`), where the
  driver has the loop's arguments; the loop
  (:func:`navlab.estimator.kalman_loop.run_steps`) calls its heavy callees by address
  (:func:`~navlab.estimator.kalman_loop.loop_functions`), each compiled at one signature
  derived from the types of those arguments
  (:func:`~navlab.estimator.kalman_loop.loop_signatures`): ``filter-nav`` compiles the time
  update's (navigation equations, F, Q, discretisation; the blocks' fill functions),
  ``filter-update`` the measurement update's (the models, stacking, gate, selection, Joseph
  update), ``filter`` the loop itself at its argument types (it needs only the callees'
  signatures); the three run side by side;
* ``estimator``: everything of navlab-est after the filter (which runs in the interpreter here):
  the smoother, the output histories, the results store; then every
  navlab-export format and the figures whose data path calls compiled functions with types of
  their own (:data:`FIGURES`);
* ``simulator``: :func:`navlab.simulator.run.run_simulator` (trajectory integration, sensor error
  recursions);
* ``large``: the kernels only large inputs use (above their modules' numpy/Python sizes: a
  simulated hour's IMU files, a long mission's figures; not navlab-demo's): the text formatter
  and parser (:mod:`navlab.core.textcodec`), the figures' geometry (:mod:`navlab.core.geo`).

navlab-preproc's two small kernels (the raw logs' time order, the wild-point pass; well under a
second) are not in a task: they compile on the first navlab-preproc.

``-j N`` runs N tasks at a time (default: the number of cores, at most the number of tasks), the
largest first, each after the tasks it needs.  :func:`cold_tasks` says, without compiling
anything, which tasks' kernels are not in the cache (it reads the cache index files of a few sentinel kernels per task), so that a
command can say once that it is about to compile (:func:`compile_notice`).  navlab-demo on a
cold cache starts a worker for the ``estimator`` task in the background (:func:`start_warm`) and
does the other tasks itself (:data:`DEMO_IN_RUN`): its own simulation compiles the simulator's
kernels meanwhile, then it compiles the three filter tasks on a copy of its simulated
directory, two of them in children forked from its own process (:func:`compile_forked`), and
waits for the worker (:meth:`Warming.finish`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Callable, Sequence

from navlab.core.errors import NavlabError
from navlab.warmup_tasks import (FIGURES, FILTER_MODULES, WARMUP_STEP_S,  # noqa: F401
                                 FORKED_TASKS, WARMUP_STOPTIME_S, _can_fork, _python_mode,
                                 _run_estimator_task, _run_large_task,
                                 _run_estimator_demo_task, compile_forked,
                                 _run_filter_nav_task, _run_filter_task,
                                 _run_filter_update_task, _run_simulator_task)

__all__ = ["Task", "TASKS", "WarmupResult", "run_warmup", "cold_tasks", "compile_notice",
           "ensure_warm", "start_warm", "Warming", "run_in_process", "compile_forked",
           "FORKED_TASKS", "COMMAND_TASKS",
           "DEMO_IN_RUN", "DEMO_AFTER_SIMULATION", "cache_misses", "copy_cache"]


@dataclass(frozen=True)
class Task:
    """One warm-up task: ``name``; ``run(workdir)`` does the work in a worker process;
    ``sentinels`` ("module:function" of kernels it compiles, whose cache index files say whether
    it is needed); ``cold_s`` its CPU time as a warm-up worker on an empty cache (the 2-core
    project machine, docs/performance.md "First run") [s], for the order of the tasks and the
    demo's notice; ``inrun_s`` the compile time of its kernels inside a command's own run (no
    worker start, nothing run by the interpreter) [s], for the other commands' notice;
    ``after`` the tasks that must have finished first (their kernels are this one's callees);
    ``demo_run`` (optional) the work instead of ``run`` in navlab-demo's background worker:
    only the kernels the demo's own run compiles."""

    name: str
    run: Callable[[Path], None]
    sentinels: tuple[str, ...]
    cold_s: float
    inrun_s: float
    after: tuple[str, ...] = ()
    demo_run: Callable[[Path], None] | None = None


TASKS: dict[str, Task] = {t.name: t for t in (
    Task("filter-nav", _run_filter_nav_task,
         ("navlab.estimator.dynamics:time_update", "navlab.estimator.naveq:_nav_kernel"),
         14.0, 11.0),
    Task("filter-update", _run_filter_update_task,
         ("navlab.estimator.update:stack_measurements", "navlab.estimator.update:meas_update"),
         16.0, 12.0),
    Task("estimator", _run_estimator_task, ("navlab.estimator.smoother:_rts_steps",),
         9.0, 5.0, demo_run=_run_estimator_demo_task),
    Task("simulator", _run_simulator_task, ("navlab.simulator.trajectory:_integrate",),
         4.0, 3.0),
    Task("large", _run_large_task,
         ("navlab.core.textcodec:_format_into", "navlab.core.textcodec:_parse_into",
          "navlab.core.geo:_p_AB_N_kernel"), 7.0, 5.5),
    Task("filter", _run_filter_task, ("navlab.estimator.kalman_loop:run_steps",), 11.0, 9.0),
)}

#: navlab-demo runs the parallel warm-up first when at least this many cores are idle (its
#: workers need ~1.4x the CPU time of compiling in the run: they only win on idle cores)
IDLE_CORES_FOR_PARALLEL = 1.5

#: the tasks whose kernels each command calls (the notice and navlab-demo's parallel warm-up);
#: navlab-demo's files and figures are below the sizes of the kernels of ``large``
COMMAND_TASKS: dict[str, tuple[str, ...]] = {
    "navlab-sim": ("simulator", "large"),
    "navlab-est": ("filter-nav", "filter-update", "filter", "estimator", "large"),
    "navlab-demo": tuple(n for n in TASKS if n != "large"), "navlab-batch": tuple(TASKS),
    "navlab-export": ("estimator", "large"), "navlab-plot": ("estimator", "large"),
    "navlab-tune": ("filter-nav", "filter-update", "filter"),
}


@dataclass(frozen=True)
class WarmupResult:
    """What :func:`run_warmup` did: ``tasks`` run (names), ``seconds`` wall per task, ``jobs``
    worker processes at most at a time, ``wall_s`` in all."""

    tasks: tuple[str, ...]
    seconds: dict
    jobs: int
    wall_s: float


def _dispatcher(sentinel: str):
    mod, name = sentinel.split(":")
    return getattr(import_module(mod), name)


def _is_cached(disp) -> bool | None:
    """True when numba's cache index of dispatcher ``disp`` is current (this numba version, the
    source file unchanged) and holds an entry; None when that cannot be told (then nothing is
    said).  Reads one small index file; compiles nothing."""
    try:
        return bool(disp._cache._cache_file._load_index())
    except Exception:                    # numba internals of another version: do not guess
        return None


def cold_tasks(names: Sequence[str] | None = None) -> list[str]:
    """The tasks among ``names`` (default all) of which a sentinel kernel is not in numba's cache
    (the cache directory of ``NUMBA_CACHE_DIR``, or numba's own choice beside the sources)."""
    out = []
    for name in (names or list(TASKS)):
        task = TASKS[name]
        for s in task.sentinels:
            if _is_cached(_dispatcher(s)) is False:
                out.append(name)
                break
    return out


def _schedule(names: Sequence[str], jobs: int) -> float:
    """Wall time [s] of ``names`` on ``jobs`` workers by their ``cold_s`` (list scheduling in
    the order :func:`run_warmup` uses)."""
    free = [0.0] * max(jobs, 1)
    end: dict = {}
    for n in _order(names):
        start = max([min(free)] + [end[a] for a in TASKS[n].after if a in end])
        i = free.index(min(free))
        end[n] = free[i] = start + TASKS[n].cold_s
    return max(end.values(), default=0.0)


def _order(names: Sequence[str]) -> list[str]:
    """``names``, the largest first, each after the tasks it needs."""
    todo = sorted(names, key=lambda n: -TASKS[n].cold_s)
    out: list[str] = []
    while todo:
        n = next(n for n in todo if all(a in out or a not in todo for a in TASKS[n].after))
        todo.remove(n)
        out.append(n)
    return out


def compile_notice(command: str, parallel: bool = False) -> str | None:
    """The one line a command prints to stderr before it compiles (its cache is cold), or None
    when its kernels are in the cache; ``parallel``: the estimate of the parallel warm-up
    (:func:`ensure_warm`) instead of the command's own compile."""
    names = COMMAND_TASKS.get(command)
    cold = cold_tasks(names) if names else []
    if not cold:
        return None
    if parallel:                            # the parallel warm-up first (ensure_warm)
        secs = _schedule(cold, _default_jobs(len(cold)))
    else:
        secs = sum(TASKS[n].inrun_s for n in cold)
    return _notice_line(secs)


def _notice_line(secs: float) -> str:
    return (f"navlab: compiling navigation kernels, once per install: about {secs:.0f} s "
            f"(navlab-warmup does it ahead)")


def _default_jobs(n_tasks: int) -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:                # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, n_tasks))


def _worker_env() -> dict:
    env = dict(os.environ)
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[k] = "1"
    env["MPLBACKEND"] = "Agg"
    # the worker imports this navlab (an uninstalled checkout, a PYTHONPATH) first
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in env.get("PYTHONPATH", "").split(
        os.pathsep) if p])
    return env


def _python(code: str, env: dict, log: Path) -> subprocess.Popen:
    """``python -c code`` with output to ``log``, started in ``log``'s folder (the scratch
    folder): ``-c`` puts the current directory first on sys.path, and a source checkout there
    would shadow the navlab of ``env``'s PYTHONPATH (this process's)."""
    out = open(log, "wb")
    try:
        return subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=subprocess.STDOUT, cwd=log.parent)
    finally:
        out.close()


def _failed(what: str, log: Path, rc: int) -> NavlabError:
    tail = log.read_text(errors="replace").strip().splitlines()[-12:]
    return NavlabError(f"warm-up {what} failed (exit code {rc}):\n  " + "\n  ".join(tail))


def _prepare(scratch: Path, env: dict, deadline: float, stop=None) -> Path:
    """navlab-demo's working directory in ``scratch/base``, simulated with the JIT off."""
    base = scratch / "base"
    code = ("import sys; from pathlib import Path; "
            "from navlab.warmup_tasks import _prepare_workdir; "
            f"_prepare_workdir(Path({str(base)!r}))")
    log = scratch / "prepare.log"
    p = _python(code, dict(env, NUMBA_DISABLE_JIT="1"), log)
    try:
        while p.poll() is None:
            _check_going(stop, deadline, "the preparation")
            time.sleep(0.05)
    except BaseException:
        _stop([p])
        raise
    if p.returncode != 0:
        raise _failed("preparation", log, p.returncode)
    return base


def _check_going(stop, deadline: float, what: str) -> None:
    """Raise NavlabError when ``stop`` (a threading.Event or None) is set or the deadline
    (time.monotonic) has passed."""
    if stop is not None and stop.is_set():
        raise NavlabError("warm-up cancelled")
    if time.monotonic() > deadline:
        raise NavlabError(f"warm-up stopped: still running after the timeout ({what})")


def _task_main(name: str, wd: str, demo: bool = False) -> None:
    """(In a worker process.) Run task ``name`` on the working directory ``wd`` (``demo``: its
    ``demo_run`` when it has one)."""
    import warnings
    task = TASKS[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the demo vehicle surfaces, the GPS epoch, ...
        (task.demo_run if demo and task.demo_run else task.run)(Path(wd))


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def run_warmup(tasks: Sequence[str] | None = None, jobs: int | None = None, *,
               only_cold: bool = False, timeout: float = 1800.0,
               progress: Callable[[str], None] | None = None, stop=None,
               demo: bool = False) -> WarmupResult:
    """Compile the kernels of ``tasks`` (default all of :data:`TASKS`) into numba's cache.

    Parameters
    ----------
    tasks : sequence of str, optional
        Names of :data:`TASKS`; default all.
    jobs : int, optional
        Worker processes at a time (default: the number of cores, at most the number of tasks).
    only_cold : bool
        Run only the tasks :func:`cold_tasks` names (nothing at all when the cache is warm).
    timeout : float
        Seconds the whole warm-up may take before it is stopped with an error.
    progress : callable, optional
        Called with one line per finished task.
    stop : threading.Event, optional
        When set, the workers are stopped and NavlabError is raised (:meth:`Warming.cancel`).
    demo : bool
        Each task's ``demo_run`` where it has one (navlab-demo's background warm-up: only the
        kernels the demo's run compiles).

    Returns
    -------
    WarmupResult

    Raises
    ------
    NavlabError
        An unknown task, ``jobs < 1``, a task that failed (its output's last lines), the
        timeout, or ``stop`` set.
    """
    t_start = time.perf_counter()
    names = list(tasks) if tasks else list(TASKS)
    unknown = [n for n in names if n not in TASKS]
    if unknown:
        raise NavlabError(f"unknown warm-up task {', '.join(unknown)} (known: "
                          f"{', '.join(TASKS)})", key="--task")
    if jobs is not None and jobs < 1:
        raise NavlabError(f"-j must be at least 1, not {jobs}", key="-j")
    if only_cold:
        names = cold_tasks(names)
    if not names:
        return WarmupResult((), {}, 0, time.perf_counter() - t_start)
    jobs = min(jobs or _default_jobs(len(names)), len(names))
    env = _worker_env()
    seconds: dict = {}
    deadline = time.monotonic() + timeout
    with tempfile.TemporaryDirectory(prefix="navlab-warmup-") as tmp:
        scratch = Path(tmp)
        base = _prepare(scratch, env, deadline, stop)
        seconds["prepare"] = time.perf_counter() - t_start
        _run_tasks(names, jobs, base, scratch, env, deadline, seconds, progress, stop, demo)
    return WarmupResult(tuple(names), seconds, jobs, time.perf_counter() - t_start)


def _run_tasks(names, jobs, base, scratch, env, deadline, seconds, progress, stop=None,
               demo=False) -> None:
    waiting = _order(names)
    running: dict = {}                  # Popen -> (name, log, start)
    done: set = set()
    try:
        while waiting or running:
            ready = [n for n in waiting
                     if all(a in done or a not in names for a in TASKS[n].after)]
            while ready and len(running) < jobs:
                name = ready.pop(0)
                waiting.remove(name)
                wd = scratch / name
                shutil.copytree(base, wd)
                log = scratch / f"{name}.log"
                code = (f"from navlab.warmup import _task_main; "
                        f"_task_main({name!r}, {str(wd)!r}, {bool(demo)!r})")
                running[_python(code, env, log)] = (name, log, time.perf_counter())
            _check_going(stop, deadline, ", ".join(n for n, _, _ in running.values()))
            for p in [p for p in running if p.poll() is not None]:
                name, log, t0 = running.pop(p)
                if p.returncode != 0:
                    raise _failed(f"task {name}", log, p.returncode)
                seconds[name] = time.perf_counter() - t0
                done.add(name)
                if progress is not None:
                    progress(f"navlab-warmup: {name} compiled in {seconds[name]:.1f} s")
            time.sleep(0.05)
    finally:
        _stop(list(running))


def ensure_warm(command: str, *, notice: Callable[[str], None] | None = None) -> WarmupResult | None:
    """Run the parallel warm-up of ``command``'s cold tasks when there are more than one and
    at least :data:`IDLE_CORES_FOR_PARALLEL` idle cores (the work is then shorter in wall time than compiling the kernels
    one after the other in the command); ``notice`` gets :func:`compile_notice`'s line first
    (the estimate of the parallel warm-up or, when it is not run, of the run's own compile).
    None when no warm-up was run."""
    names = COMMAND_TASKS.get(command, ())
    cold = cold_tasks(names)
    if not cold:
        return None
    parallel = len(cold) >= 2 and _idle_cores() >= IDLE_CORES_FOR_PARALLEL
    line = compile_notice(command, parallel=parallel)
    if notice is not None and line:
        notice(line)
    if not parallel:
        return None     # one task, one core, or the cores busy: compiling in the run is faster
    return run_warmup(cold)


#: the tasks navlab-demo's own process does, side by side with the warm-up's worker
#: (:func:`start_warm`): its simulation comes first and compiles the simulator's kernels; then,
#: on a copy of its simulated directory, it compiles the filter tasks, two of them in forked
#: children (:data:`DEMO_AFTER_SIMULATION`, :meth:`Warming.finish`), and waits for the worker
DEMO_IN_RUN = ("simulator", "filter-nav", "filter-update", "filter")
DEMO_AFTER_SIMULATION = ("filter-nav", "filter-update", "filter")


class Warming:
    """A warm-up running in a background thread of this process (:func:`start_warm`): the
    worker processes compile while the caller works; :meth:`wait` before the kernels are
    needed, :meth:`cancel` to stop the workers (Ctrl-C, an error)."""

    def __init__(self, tasks: Sequence[str], jobs: int | None = None,
                 here: Sequence[str] = (), demo: bool = False):
        self.tasks = tuple(tasks)
        self.here = tuple(here)
        self.demo = demo
        self._stop = threading.Event()
        self._result: WarmupResult | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(jobs,), daemon=True,
                                        name="navlab-warmup")
        if self.tasks:
            self._thread.start()
        else:                               # nothing for workers: only the tasks here
            self._result = WarmupResult((), {}, 0, 0.0)

    def _run(self, jobs) -> None:
        try:
            self._result = run_warmup(self.tasks, jobs, stop=self._stop, demo=self.demo)
        except BaseException as err:         # handed to wait()
            self._error = err

    def wait(self) -> WarmupResult:
        """Wait for the warm-up (Ctrl-C still answered); its result, or its NavlabError."""
        while self._thread.is_alive():
            self._thread.join(0.1)
        if self._error is not None:
            raise self._error
        return self._result

    def finish(self, workdir) -> WarmupResult:
        """Do the tasks ``here`` on a copy of ``workdir`` (the filter tasks by
        :func:`compile_forked`, others by :func:`run_in_process`), then :meth:`wait`.
        NavlabError when any of it failed (the command then compiles what is missing in its
        run)."""
        forked = [n for n in self.here if n in FORKED_TASKS]
        try:
            if forked:
                compile_forked(workdir, forked)
            for name in self.here:
                if name not in forked:
                    run_in_process(name, workdir)
        except NavlabError:
            raise
        except Exception as err:            # a warm-up bug must not stop the command
            raise NavlabError(f"warm-up in this process failed: {type(err).__name__}: "
                              f"{err}") from err
        return self.wait()

    def cancel(self) -> None:
        """Stop the workers (nothing when the warm-up has finished) and wait for the thread."""
        self._stop.set()
        if self.tasks:
            self._thread.join(30.0)


def start_warm(command: str, *, notice: Callable[[str], None] | None = None,
               in_run: Sequence[str] = (), demo: bool = False) -> Warming | None:
    """As :func:`ensure_warm`, but the warm-up runs in the background (:class:`Warming`) and
    leaves the tasks ``in_run`` to the command's own process, which compiles them in its run
    side by side with the workers (navlab-demo: :data:`DEMO_IN_RUN`; those of them in
    :data:`DEMO_AFTER_SIMULATION` by :meth:`Warming.finish`).  None when nothing is
    run in the background (a warm cache; one cold task; the cores busy: the command then
    compiles in its run, as the notice says).  ``demo``: the workers run the tasks'
    ``demo_run`` (:func:`run_warmup`)."""
    names = COMMAND_TASKS.get(command, ())
    cold = cold_tasks(names)
    if not cold:
        return None
    workers = [n for n in cold if n not in in_run]
    parallel = len(cold) >= 2 and _idle_cores() >= IDLE_CORES_FOR_PARALLEL
    if parallel:
        secs = max(_schedule(workers, _default_jobs(len(workers))),
                   sum(TASKS[n].inrun_s for n in cold if n in in_run))
        line = _notice_line(secs)
    else:
        line = compile_notice(command)
    if notice is not None and line:
        notice(line)
    return Warming(workers, here=[n for n in cold if n in DEMO_AFTER_SIMULATION and
                                  n in in_run], demo=demo) if parallel else None


def run_in_process(name: str, workdir) -> None:
    """Run the warm-up task ``name`` in this process, on a copy of the working directory
    ``workdir`` (a command's own, e.g. navlab-demo's after its simulation; the copy leaves it
    untouched): the kernels it compiles stay loaded for the command's run."""
    import warnings
    with tempfile.TemporaryDirectory(prefix="navlab-warmup-") as tmp:
        wd = Path(tmp) / "wd"
        shutil.copytree(workdir, wd, ignore=shutil.ignore_patterns("figures"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            TASKS[name].run(wd)


def _idle_cores() -> float:
    """Cores of this process not taken by other work: its cores minus the 1-minute load
    average (parallel workers only win wall time on idle cores; on a machine already loaded
    their extra CPU time costs more than they save, docs/performance.md "First run")."""
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):     # no load average on this system
        load = 0.0
    return _default_jobs(1 << 16) - load


def cache_misses() -> dict:
    """Compilations in this process so far: {"module.function": count} for every navlab kernel
    that compiled (numba's dispatcher statistics: a signature not found in the cache)."""
    import gc

    from numba.core.dispatcher import Dispatcher
    out = {}
    for obj in gc.get_objects():
        # type(), not isinstance(): a dead weak proxy among the objects raises on isinstance
        if issubclass(type(obj), Dispatcher) and obj.py_func.__module__.startswith("navlab"):
            n = sum(obj.stats.cache_misses.values())
            if n:
                key = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
                out[key] = out.get(key, 0) + n
    return out


def copy_cache(dest) -> int:
    """Copy navlab's compiled kernels from this process's numba cache (``NUMBA_CACHE_DIR``, or
    the ``__pycache__`` folders beside the sources) into the folder ``dest`` laid out as a
    ``NUMBA_CACHE_DIR`` (numba's sub-folder per source folder), so that a process started with
    ``NUMBA_CACHE_DIR=dest`` and this same installation loads them instead of compiling (a
    cluster worker's cache seeded from a warmed one; docs/batch.md).  Numba checks each entry
    against the source file's time stamp and the CPU, so the copy serves this installation on
    machines of the same kind.  Returns the number of files copied (0: the cache is not in
    one of those two places, e.g. numba fell back to a user-wide folder)."""
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator
    root = Path(__file__).resolve().parent
    dest = Path(dest)
    n = 0
    for folder in sorted({p.parent for p in root.rglob("*.py")}):
        sub = UserProvidedCacheLocator.get_suitable_cache_subpath(str(folder / "x.py"))
        src = Path(config.CACHE_DIR) / sub if config.CACHE_DIR else folder / "__pycache__"
        files = sorted(src.glob("*.nb[ic]")) if src.is_dir() else []
        for f in files:
            (dest / sub).mkdir(parents=True, exist_ok=True)
            shutil.copy2(f, dest / sub / f.name)
            n += 1
    return n


if __name__ == "__main__":            # ``python -m navlab.warmup``: the command's own parser
    sys.exit(import_module("navlab.cli").main_warmup(sys.argv[1:]))
