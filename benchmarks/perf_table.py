"""The current-figures table of docs/performance.md, measured and written by this script.

Usage::

    python benchmarks/perf_table.py [--repeat 3] [--hours 1 24] [--write docs/performance.md]

Every figure is a whole process (start-up, imports and numba's cache loads included) under
``/usr/bin/time -v``: wall time, CPU (user + system) and peak resident memory, the median of
``--repeat`` runs with the range in brackets, once with the default threads and once with one
BLAS/OpenMP/numba thread. The cases:

* ``navlab-demo`` with an empty numba cache (``NUMBA_CACHE_DIR`` a new folder: it compiles
  exactly as a fresh installation does) and then warm (the same cache);
* ``navlab-sim``, ``navlab-est``, ``navlab-plot --save --all`` and ``navlab-export`` (every
  format) of the guide's example for each of ``--hours`` (benchmarks/long_missions.py makes the
  working directories; each step is run once untimed first so that its kernels are cached).

``--write FILE`` replaces the part of FILE between the lines ``<!-- perf-table:begin -->`` and
``<!-- perf-table:end -->`` with the table (machine, date, commit and load in its first lines), so
the figures in the docs are this script's output, never typed in by hand.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from long_missions import ONE_THREAD, command, make_workdir, timed  # noqa: E402

BEGIN, END = "<!-- perf-table:begin -->", "<!-- perf-table:end -->"
THREADS = {"default": {}, "1": ONE_THREAD}


def _bindir() -> Path:
    return Path(sys.executable).parent


def _median(runs: list[dict], key: str) -> str:
    vals = [r[key] for r in runs]
    med = statistics.median(vals)
    if len(vals) == 1:
        return f"{med:.3g}"
    return f"{med:.3g} ({min(vals):.3g}-{max(vals):.3g})"


def _row(case: str, threads: str, runs: list[dict]) -> str:
    bad = [r["rc"] for r in runs if r["rc"] != 0]
    flag = f" **exit {bad[0]}**" if bad else ""
    return (f"| {case}{flag} | {threads} | {_median(runs, 'wall')} | {_median(runs, 'cpu')} | "
            f"{_median(runs, 'rss_MB')} |")


#: a navlab-demo run starts when the 1-minute load average is at most this (the demo's cold
#: path compiles in parallel only with 1.5 cores idle: warmup.IDLE_CORES_FOR_PARALLEL), waiting
#: at most IDLE_WAIT_S; the loads at the starts are printed in the table's first line
IDLE_LOAD = 0.4
IDLE_WAIT_S = 240.0
_START_LOADS: list[float] = []


def wait_idle(max_load: float = IDLE_LOAD, timeout: float = IDLE_WAIT_S) -> float:
    """Sleep until the 1-minute load average is at most ``max_load`` (or ``timeout`` s have
    passed); returns the load then."""
    deadline = time.monotonic() + timeout
    while os.getloadavg()[0] > max_load and time.monotonic() < deadline:
        time.sleep(5.0)
    load = os.getloadavg()[0]
    _START_LOADS.append(load)
    return load


def demo_rows(root: Path, repeat: int) -> list[str]:
    """First navlab-demo with an empty compile cache, then warm, per thread setting; each run
    starts on an idle machine (:func:`wait_idle`), as a user's first command does."""
    rows = []
    for threads, extra in THREADS.items():
        cold, warm = [], []
        for i in range(repeat):
            cache = root / f"numba-cache-{threads}-{i}"
            env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **extra)
            demo = [str(_bindir() / "navlab-demo")]
            wait_idle()
            cold.append(timed(demo + [str(root / f"demo-cold-{threads}-{i}")], env))
            wait_idle()
            warm.append(timed(demo + [str(root / f"demo-warm-{threads}-{i}")], env))
            shutil.rmtree(cache, ignore_errors=True)
        rows.append(_row("`navlab-demo`, empty compile cache", threads, cold))
        rows.append(_row("`navlab-demo`, warm", threads, warm))
    return rows


def mission_rows(root: Path, hours: float, repeat: int) -> list[str]:
    """navlab-sim, -est, -plot, -export of the guide's example for ``hours``."""
    wd = make_workdir(root / f"mission-{hours:g}h", hours)
    rows = []
    for threads, extra in THREADS.items():
        env = dict(os.environ, **extra)
        for step in ("sim", "est", "plot", "export"):
            cmd = command(step, wd, _bindir(), None)
            timed(cmd, env)                                  # compile / warm the caches once
            runs = [timed(cmd, env) for _ in range(repeat)]
            rows.append(_row(f"`navlab-{step}` {hours:g} h", threads, runs))
            if step == "plot":
                shutil.rmtree(wd / "figs", ignore_errors=True)
    return rows


def _machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    commit = subprocess.run(["git", "-C", str(HERE.parent), "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip() or "?"
    load = " ".join(f"{v:.1f}" for v in os.getloadavg())
    return (f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} by "
            f"`python benchmarks/perf_table.py` at commit {commit}: {model}, {os.cpu_count()} "
            f"cores, load average {load} at the end" + (
                f" (1-minute load at the demo runs' starts {min(_START_LOADS):.2f}-"
                f"{max(_START_LOADS):.2f})" if _START_LOADS else "") +
            f"; Python {sys.version.split()[0]}.")


def table(rows: list[str]) -> str:
    head = ["| case | threads | wall [s] | CPU [s] | peak memory [MB] |",
            "|---|---|---|---|---|"]
    return "\n".join([_machine(), "", *head, *rows])


def write_into(path: Path, text: str) -> None:
    """Replace the lines between the markers of ``path`` with ``text``."""
    doc = path.read_text(encoding="utf-8")
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{path}: no {BEGIN} ... {END} lines to write the table between")
    pre, rest = doc.split(BEGIN, 1)
    _, post = rest.split(END, 1)
    path.write_text(f"{pre}{BEGIN}\n{text}\n{END}{post}", encoding="utf-8")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--hours", type=float, nargs="*", default=[1.0])
    ap.add_argument("--no-demo", action="store_true", help="leave out the navlab-demo rows")
    ap.add_argument("--write", type=Path, metavar="FILE")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="navlab-perf-") as tmp:
        root = Path(tmp)
        rows = [] if args.no_demo else demo_rows(root, args.repeat)
        for hours in args.hours:
            rows += mission_rows(root, hours, args.repeat)
    text = table(rows)
    print(text)
    if args.write:
        write_into(args.write, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
