"""First run of navlab-demo: an empty numba cache, after navlab-warmup, and warm.

Every case is a whole process (``python -c "from navlab.cli import main_X; main_X([...])"``,
the console scripts' code) timed by GNU time (``/usr/bin/time -v``: wall, user + system CPU of
the process and its children, maximum resident set size), with its own empty numba cache
(``NUMBA_CACHE_DIR=<new empty directory>``, which compiles exactly as a fresh installation
does) and a new demo directory:

* ``cold``: navlab-demo on an empty cache with ``--no-warmup`` (every kernel compiled in the run
  itself, one after the other);
* ``cold-auto``: navlab-demo on an empty cache as a user runs it (the warm-up's parallel worker
  processes first, then the run);
* ``warmup``: navlab-warmup on an empty cache, then ``after-warmup``: navlab-demo on that cache;
  the files of the cache directory are compared before and after the demo (a compilation writes
  an index and a data file): ``compiled after warm-up`` must be 0;
* ``warm``: navlab-demo again on the warm cache (a new directory).

Usage: ``python benchmarks/bench_first_run.py [--rounds 1] [--cases cold cold-auto warmup warm]
[-j N]``.  Prints one line per case with the load average before it.  Run with the numba,
OpenMP and BLAS thread counts you want to measure (the figures in docs/performance.md: one
thread each, ``NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1``).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed(code: str, env: dict) -> dict:
    """Run ``python -c code`` under GNU time; wall [s], cpu [s] (user + sys), rss [MB]."""
    cmd = [sys.executable, "-c", code]
    if shutil.which("time") or Path("/usr/bin/time").exists():
        out = subprocess.run(["/usr/bin/time", "-v", *cmd], env=env, capture_output=True,
                             text=True, timeout=3600)
        err = out.stderr

        def field(name):
            m = re.search(rf"{re.escape(name)}: (.+)", err)
            return m.group(1).strip() if m else "nan"
        wall = field("Elapsed (wall clock) time (h:mm:ss or m:ss)")
        parts = [float(x) for x in wall.split(":")]
        wall_s = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
        res = {"wall": wall_s, "cpu": float(field("User time (seconds)"))
               + float(field("System time (seconds)")),
               "rss": float(field("Maximum resident set size (kbytes)")) / 1024}
    else:                                           # pragma: no cover - no GNU time
        import resource
        import time
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=3600)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        res = {"wall": time.perf_counter() - t0,
               "cpu": r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime,
               "rss": r1.ru_maxrss / 1024}
    if out.returncode != 0:
        raise SystemExit(f"failed ({out.returncode}): {code}\n{out.stdout[-2000:]}"
                         f"\n{out.stderr[-3000:]}")
    res["stderr"] = out.stderr
    return res


def cache_files(folder: Path) -> dict:
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def demo(scratch: Path, cache: Path, name: str, extra=()) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get(
        "PYTHONPATH", "").split(os.pathsep) if p])
    args = [*extra, "-q", str(scratch / name)]
    return timed(f"from navlab.cli import main_demo; raise SystemExit(main_demo({args!r}))",
                 env)


def warmup(cache: Path, jobs) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get(
        "PYTHONPATH", "").split(os.pathsep) if p])
    args = ["-q"] + ([f"-j{jobs}"] if jobs else [])
    return timed(f"from navlab.cli import main_warmup; raise SystemExit(main_warmup({args!r}))",
                 env)


def show(case: str, r: dict, note: str = "") -> None:
    print(f"{case:<14} wall {r['wall']:7.2f} s  cpu {r['cpu']:7.2f} s  peak {r['rss']:6.0f} MB"
          f"  (load before {r['load']:.2f}){note}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--cases", nargs="+", default=["cold", "cold-auto", "warmup", "warm"],
                    choices=["cold", "cold-auto", "warmup", "warm"])
    ap.add_argument("-j", "--jobs", type=int, help="navlab-warmup -j (default: its own)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-first-run-") as tmp:
        scratch = Path(tmp)
        for rnd in range(a.rounds):
            for case in a.cases:
                cache = scratch / f"cache-{case}-{rnd}"
                cache.mkdir()
                load = os.getloadavg()[0]
                if case == "cold":
                    r = demo(scratch, cache, f"d-{case}-{rnd}", ["--no-warmup"])
                    r["load"] = load
                    show(case, r)
                elif case == "cold-auto":
                    r = demo(scratch, cache, f"d-{case}-{rnd}")
                    r["load"] = load
                    show(case, r)
                elif case == "warmup":
                    r = warmup(cache, a.jobs)
                    r["load"] = load
                    show("warmup", r)
                    before = cache_files(cache)
                    load = os.getloadavg()[0]
                    r = demo(scratch, cache, f"d-after-{rnd}")
                    r["load"] = load
                    after = cache_files(cache)
                    changed = sum(1 for p, t in after.items() if before.get(p) != t)
                    show("after-warmup", r, f"  compiled after warm-up: {changed} cache files")
                else:
                    demo(scratch, cache, f"d-prime-{rnd}")          # fill the cache
                    load = os.getloadavg()[0]
                    r = demo(scratch, cache, f"d-{case}-{rnd}")
                    r["load"] = load
                    show(case, r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
