"""navlab-warmup (navlab/warmup.py): telling a cold numba cache from a warm one without compiling,
the compile notice, the order of the tasks, the interpreter-run filter callees, the command.

The warm-up itself (every task on an empty cache, then navlab-demo compiling nothing) is what
the xdist controller runs before the workers start (tests/conftest.py) and what
tests/test_demo.py checks after it; its figures are in docs/performance.md
(benchmarks/bench_first_run.py).
"""

from __future__ import annotations

import importlib.util
import sys
import time

import numba
import pytest

from navlab import cli, warmup
from navlab.core.errors import NavlabError

TOY = '''
import numba

@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
'''


def _toy(tmp_path, monkeypatch, name="toy_kernels"):
    """A module with one cached kernel, in tmp_path, with numba's cache in tmp_path/cache."""
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / f"{name}.py"
    if not path.exists():
        path.write_text(TOY)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setitem(sys.modules, name, mod)
    return mod


def test_a_kernel_is_cold_until_compiled_once_and_warm_in_a_new_process_view(tmp_path,
                                                                            monkeypatch):
    mod = _toy(tmp_path, monkeypatch)
    assert warmup._is_cached(mod.twice) is False           # no index file yet
    assert mod.twice(1.5) == 3.0                            # compiles and saves
    assert sum(mod.twice.stats.cache_misses.values()) == 1
    again = _toy(tmp_path, monkeypatch)                     # a fresh dispatcher, same file
    assert warmup._is_cached(again.twice) is True
    assert again.twice(2.0) == 4.0 and sum(again.twice.stats.cache_hits.values()) == 1
    # the source changes (its stamp): the index is stale, the kernel cold again
    (tmp_path / "toy_kernels.py").write_text(TOY + "\n# changed\n")
    assert warmup._is_cached(_toy(tmp_path, monkeypatch).twice) is False


def test_cold_tasks_and_the_notice_follow_the_sentinels(tmp_path, monkeypatch):
    mod = _toy(tmp_path, monkeypatch)
    task = warmup.Task("toy", lambda wd: None, ("toy_kernels:twice",), 9.0, 7.0)
    monkeypatch.setattr(warmup, "TASKS", {"toy": task})
    monkeypatch.setitem(warmup.COMMAND_TASKS, "navlab-toy", ("toy",))
    assert warmup.cold_tasks() == ["toy"]
    line = warmup.compile_notice("navlab-toy")
    assert line == ("navlab: compiling navigation kernels, once per install: about 7 s "
                    "(navlab-warmup does it ahead)")
    mod.twice(1.0)
    _toy(tmp_path, monkeypatch)
    assert warmup.cold_tasks() == [] and warmup.compile_notice("navlab-toy") is None
    assert warmup.compile_notice("navlab-new") is None      # compiles nothing
    # nothing to do: no worker process is started
    res = warmup.run_warmup(only_cold=True)
    assert res.tasks == () and res.jobs == 0


def test_the_commands_print_the_notice_once_on_stderr_only(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(warmup, "compile_notice", lambda command: f"notice for {command}")
    (tmp_path / "wd").mkdir()                   # no ini files: the command's error follows
    assert cli.main_est(["-C", str(tmp_path / "wd")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "notice for navlab-est" and err[1].startswith("navlab-est: error:")
    assert len(err) == 2
    # quiet, not a terminal: nothing but the error; a missing directory: the error only
    for args in (["-q", "-C", str(tmp_path / "wd")], ["-C", str(tmp_path / "missing")]):
        assert cli.main_est(args) == 2
        out, err = capsys.readouterr()
        assert out == "" and "notice" not in err and err.startswith("navlab-est: error:")


def test_the_tasks_run_after_the_tasks_they_need_largest_first(monkeypatch):
    # the filter loop calls its callees by address: it compiles side by side with them
    assert all(not t.after for t in warmup.TASKS.values())
    order = warmup._order(list(warmup.TASKS))
    assert order == sorted(warmup.TASKS, key=lambda n: -warmup.TASKS[n].cold_s)
    total = sum(t.cold_s for t in warmup.TASKS.values())
    assert max(total / 2, max(t.cold_s for t in warmup.TASKS.values())) <= \
        warmup._schedule(list(warmup.TASKS), 2) < total
    assert warmup._schedule(list(warmup.TASKS), 1) == pytest.approx(total)
    # a task that needs another runs after it, even when larger
    toy = {"a": warmup.Task("a", None, (), 3.0, 1.0), "b": warmup.Task("b", None, (), 5.0, 1.0),
           "c": warmup.Task("c", None, (), 9.0, 1.0, after=("a", "b"))}
    monkeypatch.setattr(warmup, "TASKS", toy)
    assert warmup._order(["a", "b", "c"]) == ["b", "a", "c"]
    assert warmup._schedule(["a", "b", "c"], 2) == pytest.approx(5.0 + 9.0)


def test_python_mode_swaps_the_callees_and_puts_them_back():
    import navlab.estimator.dynamics as D
    import navlab.estimator.kalman_loop as KL
    import navlab.sensors.context as C
    from numba.core.dispatcher import Dispatcher
    before = (KL.run_steps, KL.time_update, D.time_update, C.compile_model)
    undo = warmup._python_mode(("navlab.estimator.kalman_loop", "navlab.estimator.dynamics"),
                               models=True, couplings=False)
    try:
        assert KL.run_steps is before[0].py_func and KL.time_update is before[1].py_func
        assert D.time_update is before[2].py_func
        assert C.compile_model(len) is len                  # models: the plain functions
        import navlab.estimator.update as U
        assert isinstance(U.meas_update, Dispatcher)        # not a module of the set
    finally:
        undo()
    assert (KL.run_steps, KL.time_update, D.time_update, C.compile_model) == before


def test_bad_arguments_are_one_line_user_errors(capsys):
    with pytest.raises(NavlabError, match="unknown warm-up task nope"):
        warmup.run_warmup(["nope"])
    with pytest.raises(NavlabError, match="-j must be at least 1"):
        warmup.run_warmup(jobs=0)
    assert cli.main_warmup(["--task", "nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navlab-warmup: error: --task: unknown warm-up")


def test_list_names_every_task(capsys, monkeypatch):
    monkeypatch.setattr(warmup, "cold_tasks", lambda names=None: ["simulator"])
    assert cli.main_warmup(["--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in out] == list(warmup.TASKS)
    assert "simulator       not in the cache" in "\n".join(out)


def test_a_failing_task_names_itself_with_its_output(tmp_path, monkeypatch):
    """A worker that fails: the error says which task and shows its last output lines; no
    worker is left running."""
    monkeypatch.setattr(warmup, "_prepare", lambda scratch, env, deadline, stop: tmp_path)
    monkeypatch.setitem(warmup.TASKS, "simulator", warmup.Task(
        "simulator", None, (), 1.0, 1.0))
    monkeypatch.setattr(warmup, "_python", lambda code, env, log: _fail(log))
    with pytest.raises(NavlabError, match=r"warm-up task simulator failed \(exit code 3\)"
                                          r":\n  boom"):
        warmup.run_warmup(["simulator"])


def _fail(log):
    import subprocess
    return subprocess.Popen([sys.executable, "-c", "import sys; print('boom'); sys.exit(3)"],
                            stdout=log.open("wb"), stderr=subprocess.STDOUT)


def test_a_background_warm_up_is_cancelled_with_its_workers(tmp_path, monkeypatch):
    """navlab-demo's background warm-up (start_warm): the tasks its own process does are not
    given to a worker; cancel() stops the workers, and wait() then says it was cancelled."""
    import subprocess
    monkeypatch.setattr(warmup, "cold_tasks", lambda n=None: ["estimator", "filter",
                                                              "simulator"])
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 2.0)
    monkeypatch.setattr(warmup, "_prepare", lambda scratch, env, deadline, stop: tmp_path)
    procs = []

    def slow(code, env, log):
        procs.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]))
        return procs[-1]
    monkeypatch.setattr(warmup, "_python", slow)
    said = []
    w = warmup.start_warm("navlab-demo", notice=said.append, in_run=warmup.DEMO_IN_RUN)
    assert w.tasks == ("estimator",) and w.here == ("filter",)
    assert said and said[0].startswith("navlab: compiling navigation kernels")
    for _ in range(200):                    # the worker starts (bounded wait)
        if procs:
            break
        time.sleep(0.05)
    w.cancel()
    assert procs and all(p.poll() is not None for p in procs)
    with pytest.raises(NavlabError, match="warm-up cancelled"):
        w.wait()
    # a warm cache or busy cores: nothing in the background
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 0.5)
    assert warmup.start_warm("navlab-demo", in_run=warmup.DEMO_IN_RUN) is None


def test_the_demo_warms_up_in_parallel_only_on_idle_cores(monkeypatch):
    """navlab-demo on a cold cache: the parallel warm-up when two cores are idle, else the run
    compiles itself; the notice says which estimate it is."""
    names = ["filter-nav", "simulator"]
    monkeypatch.setattr(warmup, "cold_tasks", lambda n=None: list(names))
    ran, said = [], []
    monkeypatch.setattr(warmup, "run_warmup", lambda tasks: ran.append(tuple(tasks)) or "ran")
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 0.6)
    assert warmup.ensure_warm("navlab-demo", notice=said.append) is None and ran == []
    inrun = sum(warmup.TASKS[n].inrun_s for n in names)
    assert said[-1].endswith(f"about {inrun:.0f} s (navlab-warmup does it ahead)")
    monkeypatch.setattr(warmup, "_idle_cores", lambda: 2.0)
    assert warmup.ensure_warm("navlab-demo", notice=said.append) == "ran"
    assert ran == [tuple(names)]
    par = warmup._schedule(names, warmup._default_jobs(2))
    assert said[-1].endswith(f"about {par:.0f} s (navlab-warmup does it ahead)")


def test_a_worker_imports_this_navlab_whatever_the_current_directory(tmp_path, monkeypatch):
    """The workers run ``python -c`` in the scratch folder: a navlab source tree in the
    command's current directory (another checkout) does not shadow this process's navlab."""
    fake = tmp_path / "cwd" / "navlab"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('the wrong navlab')\n")
    monkeypatch.chdir(tmp_path / "cwd")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    log = scratch / "probe.log"
    p = warmup._python("import navlab; print(navlab.__file__)", warmup._worker_env(), log)
    assert p.wait(timeout=60) == 0
    import navlab
    assert log.read_text().strip() == navlab.__file__


def test_a_failing_forked_child_names_its_task(tmp_path, monkeypatch):
    """compile_forked: a child that fails is a NavlabError naming its task; no child is left."""
    import navlab.warmup_tasks as WT
    (tmp_path / "wd").mkdir()
    monkeypatch.setattr(WT, "loop_inputs", lambda wd: {})
    done = []

    def part(name, got):
        if name in ("filter-update", "filter-stack"):      # all of it, or its forked half
            raise RuntimeError("boom")
        done.append(name)
    monkeypatch.setattr(WT, "compile_part", part)
    if warmup._can_fork():
        with pytest.raises(NavlabError, match=r"warm-up task filter-update \(filter-stack\) "
                                              r"failed in a forked"):
            warmup.compile_forked(tmp_path / "wd", warmup.FORKED_TASKS)
        assert done == ["filter"]               # the loop itself: in this process
    else:                                       # no fork: all here, the error as it is
        with pytest.raises(RuntimeError, match="boom"):
            warmup.compile_forked(tmp_path / "wd", warmup.FORKED_TASKS)


def test_a_demo_worker_runs_the_tasks_demo_work_where_they_have_one(tmp_path, monkeypatch):
    """navlab-demo's background workers (start_warm(..., demo=True)) run a task's ``demo_run``
    (the estimator task: only what the demo's run compiles) and the others' ``run``; so does
    every process of a Warming made for the demo."""
    from navlab.warmup_tasks import _run_estimator_demo_task
    assert warmup.TASKS["estimator"].demo_run is _run_estimator_demo_task
    assert [n for n, t in warmup.TASKS.items() if t.demo_run] == ["estimator"]
    ran = []
    tasks = {"a": warmup.Task("a", lambda wd: ran.append(("a run", wd.name)), (), 1.0, 1.0,
                              demo_run=lambda wd: ran.append(("a demo", wd.name))),
             "b": warmup.Task("b", lambda wd: ran.append(("b run", wd.name)), (), 1.0, 1.0)}
    monkeypatch.setattr(warmup, "TASKS", tasks)
    for name in tasks:
        warmup._task_main(name, str(tmp_path / "x"))
        warmup._task_main(name, str(tmp_path / "y"), True)
    assert ran == [("a run", "x"), ("a demo", "y"), ("b run", "x"), ("b run", "y")]
    assert warmup.Warming((), demo=True).demo and not warmup.Warming(()).demo


def test_the_filter_normalises_its_state_without_the_navigation_kernel():
    """The filter's start makes the state's arrays C-contiguous float64 (naveq.normalize_state)
    without a call of the compiled navigation equations (whose plain dispatcher would compile
    a second copy of the loop's: docs/performance.md)."""
    import numpy as np

    from navlab.estimator import naveq
    s = naveq.init_nav_state(0.5, 0.1, 0.0, 10.0, 0.01, 0.02, 0.3, [1.0, 0.0, 0.0])
    s.R_LB = np.asfortranarray(s.R_LB)
    s.z = 10.0
    want = {k: np.array(v, dtype=float) for k, v in vars(s).items()}
    naveq.normalize_state(s)
    for name, shape in naveq._STATE_SHAPES:
        a = getattr(s, name)
        assert a.shape == shape and a.flags.c_contiguous and a.dtype == np.float64
        assert np.array_equal(a.ravel(), want[name].ravel())
    src = importlib.util.find_spec("navlab.estimator.kalman").origin
    assert "propagate(" not in open(src).read().split("def run_filter")[1].split("\ndef ")[0]
