"""Benchmark of navlab-batch on a Dask cluster of separate processes (docs/batch.md, "Running on
a cluster"): the same study on 1 and on 2 ``dask worker`` processes, and what the warm-up
does for a worker whose numba cache is cold.

Method: a ``dask scheduler`` process, ``dask worker`` processes (``--nthreads 1 --no-nanny``,
one BLAS/numba thread, each in a folder of its own with its own ``--local-directory`` and
``NUMBA_CACHE_DIR``), and ``navlab-batch study.ini --scheduler ADDRESS --no-shared-fs -q`` as a
separate client process whose wall time is measured (from its start to its exit: expansion,
submission, the runs, the archives sent back and unpacked, the CSV files).  Workers are
started afresh for every measurement and the clock starts once they are registered.

* ``speedup``: a study of ``--cases`` x ``--seeds`` runs of ``--stop`` s (IMU and simulator
  step ``--h``) on 1 and on 2 workers whose caches are seeded with this installation's warmed
  cache (:func:`navlab.warmup.copy_cache`), ``--rounds`` times alternately; prints each wall
  time, the sum of the runs' own wall times (``batch_result.json``) and the ratio 1 / 2.
* ``warmup``: a short study (4 runs of 60 s) on workers with an *empty* ``NUMBA_CACHE_DIR``,
  with ``--no-warmup`` (the first run of each worker compiles what it calls) and with the
  warm-up (``navlab-warmup --if-cold`` before the first run, under the cache's lock): one
  worker with its own cache, and two workers sharing one cache (one node); prints every run's
  wall time, the warm-up time and the study's wall time.

    python benchmarks/bench_batch_cluster.py [--part speedup|warmup|all] [--cases 8]
        [--seeds 2] [--stop 1800] [--h 0.01] [--rounds 3] [--keep none] [--dir DIR]

Run it on a quiet machine (the load average is printed with every figure).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SINGLE = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
          "NUMBA_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
WAIT_S = 300.0


def make_base(folder: Path, cases: int, seeds: int, stop: float, h: float | None,
              keep: str) -> Path:
    """bench_batch.py's study base (the same working directory and study.ini)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_batch import make_base as base
    return base(folder, cases, stop, h, seeds=seeds, keep=keep)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and ``n`` workers as separate processes (process groups), stopped on exit."""

    def __init__(self, root: Path, n: int, caches: list[Path]):
        import distributed
        root.mkdir(parents=True)
        self.procs = []
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        self._start([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                     "127.0.0.1", "--port", str(port), "--no-dashboard"], root, "scheduler",
                    dict(os.environ))
        for i in range(n):
            home = root / f"worker{i}"
            home.mkdir()
            env = dict(os.environ, **SINGLE, NUMBA_CACHE_DIR=str(caches[i]))
            self._start([sys.executable, "-m", "distributed.cli.dask_worker", self.address,
                         "--nthreads", "1", "--no-nanny", "--no-dashboard",
                         "--local-directory", str(home / "scratch"), "--death-timeout", "60"],
                        home, "worker", env)
        with distributed.Client(self.address, timeout=f"{WAIT_S:g}s") as client:
            client.wait_for_workers(n, timeout=WAIT_S)

    def _start(self, cmd, cwd: Path, name: str, env: dict) -> None:
        with open(cwd / f"{name}.log", "wb") as log:
            self.procs.append(subprocess.Popen(cmd, cwd=cwd, env=env, stdout=log,
                                               stderr=subprocess.STDOUT,
                                               stdin=subprocess.DEVNULL,
                                               start_new_session=True))

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        for p in self.procs:
            p.wait(timeout=60)


def run_batch(study: Path, address: str, *extra: str) -> tuple[float, list[dict], str]:
    """(wall s of the navlab-batch client process, the runs' records, its log)."""
    shutil.rmtree(study.parent / "runs", ignore_errors=True)
    log = study.parent / "batch_log.txt"
    start = log.stat().st_size if log.exists() else 0
    code = "import sys; from navlab.cli import main_batch; sys.exit(main_batch())"
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, str(study), "--scheduler", address,
                        "--no-shared-fs", "-q", *extra], capture_output=True, text=True,
                       timeout=3600, env=dict(os.environ, **SINGLE))
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"navlab-batch failed:\n{p.stderr[-3000:]}")
    recs = [json.loads(f.read_text()) for f in study.parent.glob("runs/*/*/batch_result.json")]
    assert recs and all(r["status"] == "ok" for r in recs)
    with open(log, encoding="utf-8") as fh:
        fh.seek(start)
        return wall, recs, fh.read()


def _children_cpu() -> float:
    """CPU seconds of this process's finished children (and their waited-for children)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine()


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def speedup(root: Path, args, warm: Path) -> None:
    base = make_base(root / "speed", args.cases, args.seeds, args.stop, args.h, args.keep)
    n_runs = args.cases * args.seeds
    print(f"speedup: {n_runs} runs of {args.stop:g} s (h {args.h or 'template'}), keep = "
          f"{args.keep}, --no-shared-fs", flush=True)
    walls: dict = {1: [], 2: []}
    for rnd in range(1, args.rounds + 1):
        for n in (1, 2):
            caches = []
            for i in range(n):
                c = root / f"cache-{rnd}-{n}-{i}"
                shutil.copytree(warm, c)
                caches.append(c)
            cpu0 = _children_cpu()
            cluster = Cluster(root / f"cluster-{rnd}-{n}", n, caches)
            try:
                wall, recs, _ = run_batch(base / "study.ini", cluster.address)
            finally:
                cluster.close()
            cpu = _children_cpu() - cpu0
            walls[n].append(wall)
            print(f"  round {rnd}, {n} worker(s): {wall:.2f} s wall, {cpu:.1f} s CPU (every "
                  f"process of the cluster, start-up included); runs' own wall times sum "
                  f"{sum(r['wall_s'] for r in recs):.2f} s (mean {sum(r['wall_s'] for r in recs) / len(recs):.3f} s); "
                  f"load {_load()}", flush=True)
    best1, best2 = min(walls[1]), min(walls[2])
    med = lambda xs: sorted(xs)[len(xs) // 2]          # noqa: E731
    print(f"  1 worker: min {best1:.2f} s, median {med(walls[1]):.2f} s; 2 workers: min "
          f"{best2:.2f} s, median {med(walls[2]):.2f} s; ratio (1 / 2) of the minima "
          f"{best1 / best2:.2f}, of the medians {med(walls[1]) / med(walls[2]):.2f}",
          flush=True)


def warmup(root: Path, args) -> None:
    base = make_base(root / "cold", 2, 2, 60.0, None, "none")
    print("warmup: 4 runs of 60 s on workers with an empty NUMBA_CACHE_DIR", flush=True)
    for n, shared in ((1, False), (2, True)):
        for label, extra in (("without warm-up", ("--no-warmup",)), ("with warm-up", ())):
            tag = f"{n}{'s' if shared else ''}-{'off' if extra else 'on'}"
            first = root / f"coldcache-{tag}-0"
            caches = [first] * n if shared else [root / f"coldcache-{tag}-{i}" for i in range(n)]
            cpu0 = _children_cpu()
            cluster = Cluster(root / f"coldcluster-{tag}", n, caches)
            try:
                wall, recs, log = run_batch(base / "study.ini", cluster.address, *extra)
            finally:
                cluster.close()
            cpu = _children_cpu() - cpu0
            runs = ", ".join(f"{r['wall_s']:.2f}" for r in sorted(recs, key=lambda r: (
                r["worker"], -r["wall_s"])))
            setup = "; ".join(line.split(": ", 1)[1] for line in log.splitlines()
                              if line.startswith(("worker ", "WARNING: worker ")))
            print(f"  {n} worker(s){' sharing one cache' if shared else ''}, {label}: study "
                  f"{wall:.2f} s wall, {cpu:.1f} s CPU; runs [s] {runs}; {setup}; load {_load()}",
                  flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", choices=("speedup", "warmup", "all"), default="all")
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--stop", type=float, default=1800.0, help="run length, s")
    ap.add_argument("--h", type=float, default=0.01, help="simulator and IMU step, s")
    ap.add_argument("--keep", default="none", help="the study's keep key")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dir", help="work folder (default: a temporary one, removed)")
    args = ap.parse_args()
    from navlab.warmup import copy_cache, run_warmup
    root = Path(args.dir or tempfile.mkdtemp(prefix="bench-cluster-"))
    try:
        print(f"{_cpu()}, {os.cpu_count()} cores, Python "
              f"{platform.python_version()}, load {_load()}", flush=True)
        if args.part in ("speedup", "all"):
            run_warmup(only_cold=True)
            warm = root / "warm-cache"
            copy_cache(warm)
            speedup(root, args, warm)
        if args.part in ("warmup", "all"):
            warmup(root, args)
    finally:
        if args.dir is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
