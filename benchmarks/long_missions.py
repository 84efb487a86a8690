"""The issue-15 benchmark: whole processes for missions of 0.25 h to 24 h (docs/performance.md).

Usage::

    python benchmarks/long_missions.py [--hours 0.25 1 4 24] [--threads default 1]
        [--root DIR] [--steps sim est plot export] [--keep] [--repeat N] [--baseline SRC]

For each length it makes a working directory with the guide's example (tests/data/legacy
workdir-2003: Trajrate.m, Appendix E values) and the guide's sensor set (IMU 100 Hz, DVL 1 Hz,
depth 1 Hz, compass 2 Hz, posm every 5 s; the initial pitch set to -6.5534 deg, the mean of the
guide's 7 deg/s pitch oscillation with the opposite sign, so that the vehicle oscillates about a
level path instead of climbing 0.5 m/s: a day of the guide's trajectory would end 40 km above
the sea, beyond the depth file's physical range), then runs each step as its own process under
``/usr/bin/time -v`` and prints its wall time and peak resident memory (whole process, start-up
included): ``navlab-sim``, ``navlab-est`` (filter + smoother), ``navlab-plot --save DIR --all``
(each figure's time from the figures' file times, printed) and ``navlab-export --format txt sbet csv
geojson kml mat``.  ``--threads 1`` runs them with one BLAS/numba thread
(OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1).  The numba
cache is warm when a step is run a second time: ``--warmup 1`` runs each step once before it is
measured; ``--repeat N`` measures it N times and prints the median (and each run).

``--baseline SRC`` runs every step also with the navlab source tree SRC (e.g. ``git archive
3f695df | tar -x -C SRC``; run once before to fill its numba cache), alternating new and
baseline, and prints both medians and the median of the pairwise ratios new / baseline.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
KEYS = (("Simulator.ini", "h", 0.01), ("Simulator.ini", "skip_simulation_plot", 1),
        ("IMU_sim.ini", "h_IMU", 0.01), ("DVL_sim.ini", "h_DVL", 1),
        ("depthm_sim.ini", "h_depthm", 1), ("cmps_sim.ini", "h_cmps", 0.5),
        ("posm_sim.ini", "h_posm", 5), ("Estimator.ini", "skip_estimation_plot", 1),
        ("Simulator.ini", "pitch_deg", -7.0 / (0.17 * 2 * 3.141592653589793)))
#: run a command of a navlab source tree given as the first argument (the --baseline)
BASELINE = ("import sys; sys.path.insert(0, sys.argv.pop(1)); import navlab.cli as c; "
            "name = sys.argv.pop(1); sys.argv[0] = 'navlab-' + name; "
            "sys.exit(getattr(c, 'main_' + name)())")


def make_workdir(wd: Path, hours: float) -> Path:
    """The guide's example working directory for ``hours`` of the guide's sensor set."""
    from kf_helpers import example_workdir, set_key
    if wd.exists():
        shutil.rmtree(wd)
    example_workdir(wd)
    set_key(wd / "Simulator.ini", "sim_stoptime", 3600 * hours)
    for f, k, v in KEYS:
        set_key(wd / f, k, v)
    return wd


def timed(cmd: list[str], env: dict) -> dict:
    """Run ``cmd`` under /usr/bin/time -v: wall [s], peak RSS [MB], exit code, start time."""
    started = time.time()
    t0 = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-v"] + cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    w = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", p.stderr)
    if w:
        parts = [float(x) for x in w.group(1).split(":")]
        wall = sum(v * 60 ** i for i, v in enumerate(reversed(parts)))
    if p.returncode != 0:
        print(p.stdout[-2000:], p.stderr[-4000:], file=sys.stderr)
    cpu = sum(float(x) for x in re.findall(r"(?:User|System) time \(seconds\): ([\d.]+)", p.stderr))
    return {"wall": wall, "rss_MB": int(m.group(1)) / 1024 if m else float("nan"),
            "rc": p.returncode, "started": started, "cpu": cpu}


def command(step: str, wd: Path, bindir: Path, baseline: Path | None) -> list[str]:
    """The process of one step (``navlab-<step> ...``, or the baseline tree's)."""
    args = {"sim": ["-q", "--no-plot"], "est": ["-q", "--no-plot"],
            "plot": ["--save", str(wd / "figs"), "--all"],
            "export": ["-q", "--format", "txt", "sbet", "csv", "geojson", "kml", "mat"]}[step]
    head = [str(bindir / f"navlab-{step}")] if baseline is None else \
        [str(bindir / "python"), "-c", BASELINE, str(baseline), step]
    return head + ["-C", str(wd)] + args


def figure_times(folder: Path, started: float) -> dict[str, float]:
    """Each figure's time [s] from the figure files' modification times: a figure's file is
    written when it is done, so its time is the gap to the file before it; the first figure's
    gap also holds the process start-up (``started``: its wall-clock start) and loading."""
    files = sorted(folder.glob("fig*"), key=lambda p: p.stat().st_mtime_ns)
    t = [started] + [p.stat().st_mtime_ns / 1e9 for p in files]
    return {p.name.split("_")[0][3:]: b - a for p, a, b in zip(files, t, t[1:])}


def du(path: Path) -> float:
    """Size of the files under ``path`` [GB]."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 1e9


def notes(step: str, wd: Path, r: dict) -> str:
    """What a step's row says besides time and memory."""
    note = ""
    if step == "sim":
        note = f"data/ {du(wd / 'data'):.2f} GB"
    elif step == "est":
        note = f"store est {du(wd / 'data' / 'results' / 'est'):.2f} GB"
    elif step == "plot":
        ft = figure_times(wd / "figs", r["started"])
        first = next(iter(ft), None)
        rest = {k: v for k, v in ft.items() if k != first}
        worst = max(rest, key=rest.get) if rest else None
        note = (f"{len(ft)} figures; start-up + fig {first} {ft.get(first, float('nan')):.2f} s; "
                f"slowest other: fig {worst} {rest.get(worst, float('nan')):.2f} s\n"
                "        per figure [s]: " + " ".join(f"{k}:{v:.2f}" for k, v in ft.items()))
    if r["rc"]:
        note += f" EXIT {r['rc']}"
    return note


def report(hours, threads, step, runs: dict, ab: bool) -> None:
    """One row: the last run (one repetition) or the medians; with a baseline its medians and
    the median of the pairwise wall ratios.  Load averages at the end of the row."""
    new = runs["new"]
    wall = statistics.median([r["wall"] for r in new])
    rss = statistics.median([r["rss_MB"] for r in new])
    cpu = statistics.median([r["cpu"] for r in new])
    line = f"{hours:6g} {threads:>7} {step:>7} {wall:8.2f} {cpu:7.2f} {rss:8.0f}  {new[-1]['note']}"
    if ab:
        base = runs["base"]
        ratio = statistics.median([n["wall"] / b["wall"] for n, b in zip(new, base)])
        line += (f"  | {statistics.median([r['wall'] for r in base]):.2f} s, "
                 f"{statistics.median([r['rss_MB'] for r in base]):.0f} MB, ratio {ratio:.2f}")
    if len(new) > 1:
        line += f"  (median of {len(new)}: " + ", ".join(f"{r['wall']:.2f}" for r in new) + ")"
    print(line + f"  load {os.getloadavg()[0]:.1f}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, nargs="+", default=[0.25, 1, 4, 24])
    ap.add_argument("--threads", nargs="+", default=["default", "1"])
    ap.add_argument("--steps", nargs="+", default=["sim", "est", "plot", "export"])
    ap.add_argument("--root", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=1, help="measured runs per step (median)")
    ap.add_argument("--warmup", type=int, default=0, help="unmeasured runs per step before")
    ap.add_argument("--keep", action="store_true", help="keep the working directories")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="a navlab source tree to compare with (A/B, alternating)")
    a = ap.parse_args(argv)
    root = a.root or Path(tempfile.mkdtemp(prefix="navlab-long-"))
    root.mkdir(parents=True, exist_ok=True)
    bindir = Path(sys.executable).parent
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; "
          f"{time.strftime('%Y-%m-%d %H:%M %Z')}")
    print(f"{'hours':>6} {'threads':>7} {'step':>7} {'wall s':>8} {'CPU s':>7} {'peak MB':>8}  notes"
          + ("  | baseline wall s, peak MB, median ratio of pairs new/base" if a.baseline else ""))
    try:
        for hours in a.hours:
            wd = make_workdir(root / f"wd-{hours:g}h", hours)
            for threads in a.threads:
                env = dict(os.environ)
                if threads == "1":
                    env.update(ONE_THREAD)
                for step in a.steps:
                    runs = {"new": [], "base": []}
                    for k in range(a.warmup + a.repeat):
                        for who in (("new", "base") if a.baseline else ("new",)):
                            if step == "plot":
                                shutil.rmtree(wd / "figs", ignore_errors=True)
                            r = timed(command(step, wd, bindir, a.baseline if who == "base"
                                              else None), env)
                            r["note"] = notes(step, wd, r)
                            if k >= a.warmup:
                                runs[who].append(r)
                    report(hours, threads, step, runs, a.baseline is not None)
    finally:
        if not a.keep and a.root is None:
            shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
