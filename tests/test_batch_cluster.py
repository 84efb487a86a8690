"""navlab-batch on a real Dask cluster: ``dask scheduler`` and ``dask worker`` as separate
processes (own process groups), each worker with its own scratch folder
(``--local-directory``), its own ``NUMBA_CACHE_DIR`` and its own working directory, the study
run by a separate ``navlab-batch --scheduler ... --no-shared-fs`` process.  A worker is killed
(SIGKILL) while it runs a run: its runs are redone by the other worker, and every case x seed is
in the results exactly once, equal to the same runs done serially.  Also: a worker running
another navlab is refused with one line naming both, and a run that raises on its worker stops
the study with one line.

Compiling is the cost a fresh ``NUMBA_CACHE_DIR`` would bring (about a minute of CPU per
worker): each worker's cache is seeded with a copy of this session's warmed cache
(:func:`navlab.warmup.copy_cache`, the cluster recipe's "ship a warmed cache"), and the test
checks that the workers then compiled nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from batch_helpers import base_workdir, rows_without_wall
from navlab.batch.runner import run_study
from navlab.batch.tables import read_csv
from navlab.batch.worker import SINGLE_THREAD_ENV
from navlab.cli import main_batch

pytestmark = pytest.mark.slow

#: bound of every wait on a process of the cluster [s] (generous: CI runs tests beside it)
WAIT_S = 120.0
SLEEP_ENV = "NAVLAB_TEST_RUN_SLEEP_S"
#: every run sleeps in trajrate.py's import on the workers only (the serial reference does not),
#: so that a worker is surely killed in the middle of a run; the results do not depend on it
TRAJRATE_SLEEP = f"import os, time\ntime.sleep(float(os.environ.get({SLEEP_ENV!r}, '0')))"
STUDY = "vary DVL_sim.ini:std_w_DVL_x = 3e-3 1.2e-2\nseeds = 4\n"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    """SIGKILL the process group of ``proc`` and reap it (bounded)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:       # pragma: no cover - a process that does not die
        pass


class Cluster:
    """A scheduler process and worker processes started by the test, and a client of its own
    to watch them."""

    def __init__(self, root: Path, warm_cache: Path):
        import distributed
        self.root, self.warm_cache = root, warm_cache
        self.procs: list[subprocess.Popen] = []
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        (root / "scheduler").mkdir(parents=True)
        self._start([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                     "127.0.0.1", "--port", str(port), "--no-dashboard", "--idle-timeout",
                     "600"], root / "scheduler", dict(os.environ))
        self.client = distributed.Client(self.address, timeout=f"{WAIT_S:g}s")

    def _start(self, cmd, cwd: Path, env: dict) -> subprocess.Popen:
        log = open(cwd / "log.txt", "wb")
        try:
            proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                    stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
        finally:
            log.close()
        self.procs.append(proc)
        return proc

    def start_worker(self, name: str, *, pythonpath: Path | None = None,
                     sleep_s: float = 0.0, delay_s: float = 0.0,
                     wait: bool = True) -> tuple[subprocess.Popen, str | None]:
        """A ``dask worker`` process (no nanny: a kill is a lost worker) in a folder of its own
        with its own scratch folder and numba cache (seeded from the warmed one), started
        after ``delay_s``; returns the process and (``wait``) the worker's address once the
        scheduler knows it."""
        home = self.root / name
        home.mkdir()
        shutil.copytree(self.warm_cache, home / "numba-cache")
        env = dict(os.environ, **SINGLE_THREAD_ENV, NUMBA_CACHE_DIR=str(home / "numba-cache"),
                   MPLBACKEND="Agg")
        env[SLEEP_ENV] = str(sleep_s)
        if pythonpath is not None:
            env["PYTHONPATH"] = os.pathsep.join([str(pythonpath)] + [
                p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
        cmd = [sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--name",
               name, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--local-directory",
               str(home / "scratch"), "--death-timeout", "60"]
        if delay_s:
            cmd = ["sh", "-c", f'sleep {delay_s:g} && exec "$0" "$@"', *cmd]
        proc = self._start(cmd, home, env)
        if not wait:
            return proc, None
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline:
            for addr, info in self.client.scheduler_info(n_workers=-1)["workers"].items():
                if info.get("name") == name:
                    return proc, addr
            assert proc.poll() is None, (home / "log.txt").read_text()[-3000:]
            time.sleep(0.1)
        raise AssertionError(f"worker {name} did not register within {WAIT_S} s")

    def kill(self, proc: subprocess.Popen, address: str) -> None:
        """SIGKILL a worker and wait until the scheduler has removed it."""
        _stop(proc)
        deadline = time.monotonic() + WAIT_S
        while address in self.client.scheduler_info(n_workers=-1)["workers"]:
            assert time.monotonic() < deadline, "the scheduler still lists a killed worker"
            time.sleep(0.1)

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        finally:
            for proc in reversed(self.procs):
                _stop(proc)


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """This installation's kernels, compiled once (a no-op on a warm cache), copied as a
    NUMBA_CACHE_DIR for the workers."""
    from navlab.warmup import copy_cache, run_warmup
    run_warmup(only_cold=True)
    folder = tmp_path_factory.mktemp("numba-warm")
    assert copy_cache(folder) > 50
    return folder


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, warm_cache):
    """A scheduler and one worker ("a") for the whole module; tests add their own."""
    c = Cluster(tmp_path_factory.mktemp("cluster"), warm_cache)
    try:
        c.worker_a = c.start_worker("a", sleep_s=1.0)
        yield c
    finally:
        c.close()


def _batch(study: Path, *args: str) -> subprocess.Popen:
    code = "import sys; from navlab.cli import main_batch; sys.exit(main_batch())"
    return subprocess.Popen([sys.executable, "-c", code, str(study), *args], cwd=study.parent,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def _misses(client, address: str) -> dict:
    """What the worker compiled so far (navlab.warmup.cache_misses run on it)."""
    return client.run(lambda: __import__("navlab.warmup", fromlist=["cache_misses"])
                      .cache_misses(), workers=[address])[address]


def test_a_killed_worker_loses_and_doubles_nothing(tmp_path, cluster):
    base = base_workdir(tmp_path / "client" / "study", stop=20, study=STUDY,
                        trajrate_extra=TRAJRATE_SLEEP)
    serial_dir = tmp_path / "serial"
    shutil.copytree(base, serial_dir)
    serial = rows_without_wall(run_study(serial_dir / "study.ini", jobs=1, quiet=True,
                                         scratch=None).results_csv)
    assert [r["status"] for r in serial] == ["ok"] * 8
    proc_b, addr_b = cluster.start_worker("b", sleep_s=1.0)
    batch = _batch(base / "study.ini", "--scheduler", cluster.address, "--no-shared-fs")
    try:
        # kill b once one of its runs has started (the scheduler's and b's own view)
        deadline = time.monotonic() + WAIT_S
        running: list = []
        while not running and time.monotonic() < deadline and batch.poll() is None:
            running = cluster.client.run(
                lambda dask_worker: [str(ts.key) for ts in dask_worker.state.executing],
                workers=[addr_b])[addr_b]
            time.sleep(0.05)
        assert running, "worker b never ran a run"
        assigned = set(cluster.client.processing(workers=[addr_b])[addr_b]) | set(running)
        cluster.kill(proc_b, addr_b)
        out, err = batch.communicate(timeout=WAIT_S)
    finally:
        _stop(batch)
    assert batch.returncode == 0, err.decode()[-3000:]
    rows = rows_without_wall(base / "study_results.csv")
    assert rows == serial                     # every case x seed once, bitwise the same
    assert len({(r["case"], r["seed"]) for r in rows}) == 8
    records = {(p.parent.parent.name, p.parent.name): json.loads(p.read_text())
               for p in (base / "runs").glob("*/*/batch_result.json")}
    assert len(records) == 8 and not list((base / "runs").glob("*/.*"))
    pid_a = cluster.worker_a[0].pid
    redone = {tuple(k.split("-")[2:4]) for k in assigned}
    assert redone and all(records[r]["worker"].endswith(f":{pid_a}") for r in redone)
    assert all(r["worker"].endswith((f":{pid_a}", f":{proc_b.pid}"))
               for r in records.values())
    # the runs came back to the client: the workers' folders are their own
    assert not list((cluster.root / "a").rglob("batch_result.json"))
    # each worker checked its seeded cache before its first run (navlab-warmup --if-cold:
    # warm) and then compiled nothing
    log = (base / "batch_log.txt").read_text()
    assert f"worker {socket.gethostname()}:{pid_a}: kernels in its cache" in log
    state = cluster.client.run(lambda: dict(__import__("navlab.batch.cluster", fromlist=["x"])
                                            ._STATE), workers=[cluster.worker_a[1]])
    assert state[cluster.worker_a[1]]["warmup"] == "warm"
    assert _misses(cluster.client, cluster.worker_a[1]) == {}


def test_a_run_that_raises_on_its_worker_stops_the_study(tmp_path, cluster, capsys):
    base = base_workdir(tmp_path / "f", stop=5, study="seeds = 2\n")
    missing = tmp_path / "no-such-scratch"           # --scratch is not checked on the client
    code = main_batch([str(base / "study.ini"), "--scheduler", cluster.address,
                       "--no-shared-fs", "--scratch", str(missing), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "failed on its Dask worker instead of recording its result (FileNotFoundError" in err
    assert str(missing) in err and "the study stopped" in err
    assert [r["status"] for r in read_csv(base / "study_results.csv")] == ["not finished"] * 2


def test_a_worker_of_another_navlab_is_refused(tmp_path, cluster, capsys):
    import navlab
    from navlab.batch.cluster import identity_text, navlab_identity
    other = tmp_path / "other"
    shutil.copytree(Path(navlab.__file__).parent, other / "navlab",
                    ignore=shutil.ignore_patterns("__pycache__"))
    init = other / "navlab" / "__init__.py"
    init.write_text(init.read_text().replace(f'__version__ = "{navlab.__version__}"',
                                             '__version__ = "0.0.0+other"'))
    proc_c, addr_c = cluster.start_worker("c", pythonpath=other)
    try:
        base = base_workdir(tmp_path / "v", stop=5, study="seeds = 1\n")
        code = main_batch([str(base / "study.ini"), "--scheduler", cluster.address,
                           "--no-shared-fs", "-q"])
        err = capsys.readouterr().err.strip()
    finally:
        cluster.kill(proc_c, addr_c)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert f"the Dask worker {addr_c} runs navlab 0.0.0+other (sources " in err
    assert f"but this client runs {identity_text(navlab_identity())}" in err
    assert not list(base.glob("runs/*/*"))               # nothing ran
    # a navlab too old to have the check at all
    (other / "navlab" / "batch" / "cluster.py").unlink()
    proc_d, addr_d = cluster.start_worker("d", pythonpath=other)
    try:
        code = main_batch([str(base / "study.ini"), "--scheduler", cluster.address,
                           "--no-shared-fs", "-q"])
        err = capsys.readouterr().err.strip()
    finally:
        cluster.kill(proc_d, addr_d)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "a Dask worker could not run navlab's version check (" in err
    assert "navlab.batch.cluster" in err and identity_text(navlab_identity()) in err
    assert not list(base.glob("runs/*/*"))


def test_a_run_that_kills_its_workers_stops_the_study(tmp_path, monkeypatch):
    """A run that crashes its worker process every time: Dask's allowed-failures (0 here, on
    the LocalCluster's scheduler in this process) ends it as KilledWorker, and the study stops
    with one line naming the run instead of waiting for workers."""
    import dask
    monkeypatch.setenv("NAVLAB_TEST_CRASH", "1")        # the LocalCluster's workers inherit it
    base = base_workdir(tmp_path / "k", stop=5, study="seeds = 1\n", trajrate_extra=(
        "import os\nif os.environ.get('NAVLAB_TEST_CRASH'):\n    os._exit(3)"))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with pytest.raises(Exception) as info:
            run_study(base / "study.ini", dask_local=1, shared_fs=False, quiet=True)
    from navlab.core.errors import ConfigError
    assert isinstance(info.value, ConfigError), repr(info.value)
    text = str(info.value)
    assert text.startswith("run case000/1: every Dask worker that ran it died") and \
        "allowed-failures = 0" in text and "\n" not in text


def test_the_identity_is_the_version_and_the_sources(tmp_path, monkeypatch):
    """The same files elsewhere are the same navlab; one changed line is another (same
    version, other sources), and the check's line names both."""
    from navlab.batch import cluster
    from navlab.core.errors import ConfigError
    ours = cluster.navlab_identity()
    copy = tmp_path / "navlab"
    shutil.copytree(cluster._ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(cluster, "_ROOT", copy)
    cluster.navlab_identity.cache_clear()
    try:
        assert cluster.navlab_identity() == ours
        worker_py = copy / "batch" / "worker.py"
        worker_py.write_text(worker_py.read_text() + "# another checkout\n")
        cluster.navlab_identity.cache_clear()
        other = cluster.navlab_identity()
    finally:
        cluster.navlab_identity.cache_clear()
    assert other["version"] == ours["version"] and other["sources"] != ours["sources"]
    with pytest.raises(ConfigError) as info:
        cluster.check_identity("tcp://10.0.0.7:40123", other, ours)
    assert str(info.value) == (
        f"the Dask worker tcp://10.0.0.7:40123 runs navlab {ours['version']} (sources "
        f"{other['sources']}) but this client runs navlab {ours['version']} (sources "
        f"{ours['sources']}): install the same navlab on the client and every worker")


def test_a_study_waits_for_workers_and_says_so(tmp_path, warm_cache, monkeypatch, capsys):
    """A scheduler without workers (jobs still queued): the study waits, says so, and runs on
    the worker that connects later."""
    from navlab.batch import execute
    monkeypatch.setattr(execute, "NO_WORKER_NOTICE_S", 0.5)
    c = Cluster(tmp_path / "cluster", warm_cache)
    try:
        c.start_worker("late", delay_s=1.0, wait=False)
        base = base_workdir(tmp_path / "w", stop=5, study="seeds = 2\n")
        code = main_batch([str(base / "study.ini"), "--scheduler", c.address,
                           "--no-shared-fs"])
    finally:
        c.close()
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"no Dask worker connected to {c.address} for " in err and \
        "the study waits for workers" in err
    assert [r["status"] for r in read_csv(base / "study_results.csv")] == ["ok"] * 2
