"""The work of navlab-warmup's tasks (:mod:`navlab.warmup`), each run in a worker process (or,
:func:`navlab.warmup.run_in_process`, in the command's own): real runs of the library on a copy
of the warm-up's working directory, with the parts other tasks compile run by the interpreter
(:func:`_python_mode`), so that each compiles its own kernels at the argument types of a real
run.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, Sequence

from navlab.core.errors import NavlabError

#: the seconds of navlab-demo's run the warm-up simulates, and its simulator and IMU step [s]:
#: the kernels' argument types do not depend on the length (the ``estimator`` task runs the
#: filter in pure Python: the shorter, the cheaper); its text files are below the compiled text
#: codec's sizes, as navlab-demo's are (the ``large`` task compiles it)
WARMUP_STOPTIME_S = 15.0
WARMUP_STEP_S = 0.01
#: the figures the estimator task makes (not navlab-demo's worker: its figures' data paths are
#: numpy's): those whose data path calls a compiled function with types no other figure passes
#: (geometry on memory-mapped and on computed arrays, the IMU text)
FIGURES = (5, 13, 22, 46, 61)
#: the seconds of the warm-up directory the ``estimator`` task's interpreted filter runs over
#: for navlab-demo (the types of the smoother's and the outputs' arrays do not depend on it)
DEMO_FILTER_S = 4.0
#: the modules of the filter loop's compiled callees: pure Python in the ``estimator`` task
FILTER_MODULES = ("navlab.estimator.kalman_loop", "navlab.estimator.update",
                  "navlab.estimator.dynamics", "navlab.estimator.naveq",
                  "navlab.estimator.blocks", "navlab.core.errorstate", "navlab.core.kernels",
                  "navlab.core.linalg_jit")


class _FilterDone(Exception):
    """Raised after the filter's forward pass where a task needs nothing after it."""


def _wrap_run_filter(before=None, after=None, stop=False) -> Callable[[], None]:
    """Wrap the estimator's ``run_filter`` (as navlab.estimator.run calls it): ``before()`` and
    ``after(undo)`` around it; ``stop``: raise :class:`_FilterDone` after it.  Returns the
    function that puts the original back."""
    import navlab.estimator.run as R
    orig = R.run_filter

    def wrapped(*args, **kw):
        undo = before() if before else None
        try:
            result = orig(*args, **kw)
        finally:
            if undo:
                undo()
        if stop:
            raise _FilterDone
        return result
    R.run_filter = wrapped

    def undo_wrap():
        R.run_filter = orig
    return undo_wrap


def _python_mode(modules, models: bool = True, couplings: bool = True,
                 everywhere: bool = False) -> Callable[[], None]:
    """Replace, in the modules ``modules`` (imported; with ``everywhere`` in every navlab
    module), the compiled functions defined in any of ``modules`` by their Python functions
    (they are then run by the interpreter: nothing of them is compiled), and with ``models`` /
    ``couplings`` the measurement models' and the state blocks' fill functions by the plain
    functions.  Returns the function that puts everything back.  (A compiled function of a
    patched module cannot be compiled while patched: only the loop's callees are.)"""
    from numba.core.dispatcher import Dispatcher

    import navlab.estimator.blocks as B
    import navlab.sensors.context as C
    saved = []
    where = [n for n in sys.modules if n.startswith("navlab")] if everywhere else modules
    for name in where:                   # elsewhere compiled code keeps its compiled callees
        mod = sys.modules[name]
        if mod is None:
            continue
        for key, val in list(vars(mod).items()):
            if isinstance(val, Dispatcher) and val.py_func.__module__ in modules:
                saved.append((mod, key, val))
                setattr(mod, key, val.py_func)
    if models:
        saved.append((C, "compile_model", C.compile_model))
        C.compile_model = lambda func: func
    loop = sys.modules.get("navlab.estimator.kalman_loop")
    if loop is not None and "navlab.estimator.kalman_loop" in modules:
        # the loop's callees called by address: their plain functions
        saved.append((loop, "loop_functions", loop.loop_functions))
        loop.loop_functions = lambda sigs, names=None: tuple(
            (loop._CALLEE[n].py_func,) for n in loop.LOOP_CALLEES)
    kal = sys.modules.get("navlab.estimator.kalman")
    if couplings and kal is not None:
        saved.append((kal, "coupling_functions", kal.coupling_functions))
        kal.coupling_functions = lambda used=None: tuple(B.COUPLINGS.values())

    def undo():
        for mod, key, val in reversed(saved):
            setattr(mod, key, val)
    return undo


def _estimate(wd: Path) -> None:
    from navlab.estimator.run import run_estimator
    try:
        run_estimator(wd, quiet=True, plot=False)
    except _FilterDone:
        pass


def _loop_types(wd: Path, modules, models: bool, couplings: bool, everywhere: bool = False):
    """navlab-est on ``wd`` up to its filter loop, with the compiled functions of ``modules``
    (and with ``models`` / ``couplings`` the measurement models / the state blocks' fill
    functions) run by the interpreter (:func:`_python_mode`); stopped where the driver has
    the loop's arguments (the text files read by numpy's parser: the compiled one is the
    ``estimator`` task's).  Returns their numba types and the loop callees' signatures
    (:func:`navlab.estimator.kalman_loop.loop_signatures`), for the tasks to compile at."""
    import navlab.core.textcodec as T
    import navlab.estimator.kalman_loop as K
    orig, small = K.loop_signatures, T._SMALL_BYTES
    got = {}

    def hooked(*targs):
        got["targs"], got["sigs"] = targs, orig(*targs)
        raise _FilterDone
    K.loop_signatures = hooked
    T._SMALL_BYTES = 1 << 62
    unwrap = _wrap_run_filter(lambda: _python_mode(modules, models, couplings, everywhere))
    try:
        _estimate(wd)
    finally:                              # all put back (run_in_process: the command's own)
        unwrap()
        K.loop_signatures, T._SMALL_BYTES = orig, small
    if "sigs" not in got:
        raise NavlabError("warm-up: the estimator did not reach its filter loop")
    return got["targs"], got["sigs"]


def loop_inputs(wd: Path) -> dict:
    """What the three filter tasks compile at, from one run of navlab-est on ``wd`` up to its
    filter loop with nothing compiled (:func:`_loop_types`, everything of the filter run by the
    interpreter): ``targs``, ``sigs``, the plain model functions the run calls (``models``)
    and the codes of its state blocks (``kinds``); for :func:`compile_part`."""
    import navlab.estimator.kalman_loop as K
    orig = K.loop_arg_types
    got = {}

    def hooked(models, fns, imu, nav, steps, ev, mdl, blk, st, opt, rec):
        got["models"] = tuple(dict.fromkeys(models))
        got["kinds"] = tuple(int(k) for k in blk.kinds)
        return orig(models, fns, imu, nav, steps, ev, mdl, blk, st, opt, rec)
    K.loop_arg_types = hooked
    try:
        got["targs"], got["sigs"] = _loop_types(wd, FILTER_MODULES, models=True, couplings=True,
                                                everywhere=True)
    finally:
        K.loop_arg_types = orig
    return got


#: the halves of ``filter-update`` that :func:`compile_forked` compiles in two children (the
#: measurement models and their helpers; the stacking, gate, selection and update, which call
#: the models by address), so that no forked child is much longer than the others
FORKED_PARTS = {"filter-update": ("filter-models", "filter-stack")}


def compile_part(name: str, got: dict) -> None:
    """Compile the kernels of the filter task ``name`` (or of a half of it, :data:`FORKED_PARTS`)
    at :func:`loop_inputs`' ``got``."""
    from numba import types

    import navlab.estimator.kalman_loop as K
    if name == "filter-nav":
        from navlab.estimator.blocks import coupling_functions
        coupling_functions(got["kinds"])
        K.loop_functions(got["sigs"], ("nav", "time"))
    elif name in ("filter-update", "filter-models", "filter-stack"):
        if name != "filter-stack":
            from navlab.sensors.context import compile_model
            for fn in got["models"]:
                compile_model(fn)
        if name != "filter-models":
            K.loop_functions(got["sigs"], ("stack", "gate", "select", "update"))
    elif name == "filter":
        targs = got["targs"]
        K.run_steps.compile((types.int64, types.int64, targs[0], targs[1],
                             K.loop_type(got["sigs"]), *targs[2:]))
    else:
        raise ValueError(f"not a filter task: {name}")


def _run_filter_nav_task(wd: Path) -> None:
    """The filter's time update: the navigation equations, F, Q and their discretisation (the
    loop's ``nav`` and ``time`` callees at their signatures) and the blocks' fill functions."""
    import navlab.estimator.kalman_loop as K
    _, sigs = _loop_types(wd, ("navlab.estimator.kalman_loop", "navlab.estimator.update"),
                          models=True, couplings=False)
    K.loop_functions(sigs, ("nav", "time"))


def _run_filter_update_task(wd: Path) -> None:
    """The filter's measurement update: the models, stacking, gate, selection and Joseph
    update (the loop's ``stack``, ``gate``, ``select`` and ``update`` callees at their
    signatures)."""
    import navlab.estimator.kalman_loop as K
    _, sigs = _loop_types(wd, ("navlab.estimator.kalman_loop", "navlab.estimator.dynamics",
                               "navlab.estimator.naveq", "navlab.estimator.blocks"),
                          models=False, couplings=True)
    K.loop_functions(sigs, ("stack", "gate", "select", "update"))


def _run_filter_task(wd: Path) -> None:
    """The compiled filter loop itself, at the types of its arguments: it calls its callees by
    address (:func:`navlab.estimator.kalman_loop.loop_functions`), so it compiles without
    them, side by side with ``filter-nav`` and ``filter-update``."""
    from numba import types

    import navlab.estimator.kalman_loop as K
    targs, sigs = _loop_types(wd, FILTER_MODULES, models=True, couplings=True,
                              everywhere=True)
    K.run_steps.compile((types.int64, types.int64, targs[0], targs[1], K.loop_type(sigs),
                         *targs[2:]))


def _run_estimator_task(wd: Path, demo: bool = False) -> None:
    """Everything of navlab-est, navlab-export and the figures but the filter, which runs in
    pure Python here (the smoother, the output histories, the store, every export format),
    and navlab-batch's true errors of a run (the types of its stores).  ``demo``: only what
    navlab-demo's own run compiles after its filter (measured with numba's compile events in
    the demo's process and its figure workers: the smoother, the output histories, the store,
    the text export; not the other export formats, navlab-batch's true errors nor the figures,
    whose geometry is numpy's at the demo's sizes), with the interpreted filter over the first
    :data:`DEMO_FILTER_S` seconds only."""
    from navlab.core.trueerrors import run_errors
    from navlab.export.run import WRITERS, run_export

    def before():
        # the models' compiled helpers too: compiled here while the kernels they call are
        # plain functions, they would not type (they are the filter-update task's)
        sensors = tuple(n for n in sys.modules if n.startswith("navlab.sensors."))
        return _python_mode(FILTER_MODULES + sensors, everywhere=True)
    _wrap_run_filter(before)
    if demo:
        from navlab.core.ini import update_values
        update_values(wd / "estimator.ini", {"use_entire_IMU_interval": "0",
                                             "est_starttime_desired": "0",
                                             "est_stoptime_desired": repr(DEMO_FILTER_S)},
                      backup=False)
    _estimate(wd)
    if not demo:
        run_errors(wd, "KF_u")
    run_export(wd, formats=("txt",) if demo else tuple(WRITERS))
    if not demo:
        from navlab.plot.data import load_plot_data
        _render_figures(load_plot_data(wd), FIGURES)


def _render_figures(data, numbers) -> None:
    """Figures ``numbers`` of ``data`` made (their data paths run, their artists made) but not
    drawn to a file: drawing (matplotlib's Agg renderer, about 0.3 s a figure) calls nothing
    compiled."""
    from navlab.plot import catalog
    from navlab.plot.menu import render
    figs = catalog.all_figures()
    for n in numbers:
        if figs[n].available(data):
            render(figs[n], data)


def _run_estimator_demo_task(wd: Path) -> None:
    """The ``estimator`` task as navlab-demo's background worker runs it
    (:func:`_run_estimator_task` with ``demo``)."""
    _run_estimator_task(wd, demo=True)


#: rows x columns of the table the ``large`` task writes and reads: above the compiled text
#: codec's sizes (``core.textcodec._SMALL_VALUES``, ``_SMALL_BYTES``): 120 000 values, about
#: 2.6 MB of text, below the text cache's ``core.textcache.MIN_BYTES`` (nothing cached)
CODEC_SHAPE = (40000, 3)


def _run_large_task(wd: Path) -> None:
    """The kernels only inputs above their modules' numpy/Python sizes use (navlab-demo's stay
    below): the text codec's formatter, token counter and parser (a table of random numbers,
    :data:`CODEC_SHAPE`, written and read back by navlab's own file functions) and the figures'
    geometry (:mod:`navlab.core.geo`: relative positions and interpolation of a history of
    ``geo._SMALL_ROWS`` epochs; each kernel has one signature, its arguments read-only views)."""
    import numpy as np

    from navlab.core import geo
    from navlab.core.datafiles import read_matrix, write_matrix
    rng = np.random.default_rng(0)
    a = rng.standard_normal(CODEC_SHAPE)
    path = write_matrix(wd / "codec_warmup.txt", a)
    back = read_matrix(path, CODEC_SHAPE[1])
    if not np.array_equal(back, a):
        raise NavlabError("warm-up: the text codec's round trip is not exact")
    path.unlink()
    n = geo._SMALL_ROWS
    n_E = geo.lat_long2n_E(np.full(n, 1.0), np.linspace(0.0, 1e-3, n))
    geo.n_E2M(n_E, np.zeros(n), n_E[0])
    t = np.arange(n, dtype=float)
    geo.interp(t[:-1] + 0.5, t, n_E)


def _run_simulator_task(wd: Path) -> None:
    from navlab.simulator.run import run_simulator
    run_simulator(wd, quiet=True, plot=False)


def _prepare_workdir(base: Path) -> None:
    """(In a process with NUMBA_DISABLE_JIT=1.) navlab-demo's working directory, simulated."""
    import warnings

    import dataclasses

    from navlab.core.config import load_config, write_config
    from navlab.demo import _make_demo_workdir
    from navlab.sensors import configs, registry
    from navlab.simulator.run import run_simulator
    _make_demo_workdir(base)
    cls = configs.simulator_config()
    sim = load_config(cls, base)
    write_config(dataclasses.replace(sim, sim_stoptime=sim.sim_starttime + WARMUP_STOPTIME_S,
                                     h=WARMUP_STEP_S), base / cls.FILENAME)
    imu = registry.imu().sim_config
    write_config(dataclasses.replace(load_config(imu, base), h_IMU=WARMUP_STEP_S),
                 base / imu.FILENAME)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_simulator(base, quiet=True, plot=False)


#: the filter tasks :func:`compile_forked` can do in forked children of the command's process
FORKED_TASKS = ("filter-nav", "filter-update", "filter")


def _can_fork() -> bool:
    """The ``fork`` start method exists (not on Windows; macOS forks, but numba there is not
    known to be safe after a fork: only Linux)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def compile_forked(workdir, names: Sequence[str], timeout: float = 1800.0) -> None:
    """Compile the filter tasks ``names`` (of :data:`FORKED_TASKS`) from this process: one run
    of navlab-est on a copy of ``workdir`` up to its filter loop, with nothing compiled, gives
    the types (:func:`navlab.warmup_tasks.loop_inputs`); then ``filter-nav`` and the two
    halves of ``filter-update`` (:data:`FORKED_PARTS`) compile in children forked from this
    process (no Python start, no numba import, no inputs read again) while this process
    compiles the loop itself (``filter``, loaded for its own run).  Linux only (:func:`_can_fork`; elsewhere the tasks run here one
    after the other).  NavlabError when a child fails or the timeout passes."""
    import warnings
    with tempfile.TemporaryDirectory(prefix="navlab-warmup-") as tmp:
        wd = Path(tmp) / "wd"
        shutil.copytree(workdir, wd, ignore=shutil.ignore_patterns("figures"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = loop_inputs(wd)
    kids = {}
    try:
        for task, name in [(n, p) for n in names for p in FORKED_PARTS.get(n, (n,))]:
            if name == "filter" or not _can_fork():
                continue
            sys.stdout.flush()
            sys.stderr.flush()
            with warnings.catch_warnings():      # Python 3.12+: fork with threads running
                warnings.simplefilter("ignore", DeprecationWarning)
                pid = os.fork()
            if pid == 0:                         # the child: compile, and nothing else
                code = 1
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        compile_part(name, got)
                    code = 0
                except BaseException:
                    import traceback
                    traceback.print_exc()
                finally:
                    os._exit(code)
            kids[pid] = task if name == task else f"{task} ({name})"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name in names:
                if name == "filter" or not _can_fork():
                    compile_part(name, got)
        _wait_children(kids, time.monotonic() + timeout)
    finally:
        for pid in kids:                         # an error or Ctrl-C: no child left running
            try:
                os.kill(pid, 15)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass


def _wait_children(kids: dict, deadline: float) -> None:
    """Wait for the forked children ``kids`` (pid -> task name); NavlabError naming a task
    that failed, or at the deadline."""
    while kids:
        for pid in list(kids):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                name = kids.pop(pid)
                if os.waitstatus_to_exitcode(status) != 0:
                    raise NavlabError(f"warm-up task {name} failed in a forked process "
                                      f"(exit code {os.waitstatus_to_exitcode(status)})")
        if kids and time.monotonic() > deadline:
            raise NavlabError(f"warm-up stopped: still running after the timeout "
                              f"({', '.join(kids.values())})")
        time.sleep(0.02)
