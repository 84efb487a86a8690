"""Benchmark of navlab-batch (docs/performance.md, section 4): a study of N cases of 10 min each
with 2 workers against the single runs it replaces.

Method (whole processes, start-up included, each timed with ``/usr/bin/time -v``):

1. makes a base working directory from the templates (the guide's sensors and rates, 10 min)
   and a study of ``--cases`` cases (the DVL white noise varied, one seed each);
2. times every case as a user would run it alone: ``navlab-sim -q --no-plot`` then
   ``navlab-est -q --no-plot`` in a copy of the case's working directory (two processes);
3. times the same runs warm inside one process (``run_simulator`` + ``run_estimator``, no
   start-up: the pure work a batch worker does);
4. times ``navlab-batch study.ini -j JOBS -q`` as one process;

and repeats 3 and 4 ``--rounds`` times alternately (the machine is shared: a ratio is only
meaningful between measurements made minutes apart).

Prints the sums, the ratio of the batch wall time to (sum of the single runs / JOBS) for both
kinds of single run, and the per-case overhead: inside the workers the part of each run that is
not the simulator or the estimator (setup, scoring, tidying, placing; ``batch_result.json``
timing), plus outside the runs ``(JOBS * batch wall - sum of the runs' walls) / cases`` (worker
process start, expansion, collection), and in CPU time ``(batch CPU - warm CPU) / cases``.
Step 4 runs twice: as navlab-batch does by default (the runs built on /dev/shm when it has
room, only what they keep written to disk) and with ``--no-scratch`` (built in place under
runs/, every file fsynced on the disk).  The workers run with one BLAS/numba thread each.

    python benchmarks/bench_batch.py [--cases 40] [--stop 600] [--jobs 2] [--h 0.01] [--dir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TIME = "/usr/bin/time"


def timed(cmd, cwd=None, env=None) -> tuple[float, float, float]:
    """(wall s, max RSS MB, CPU s = user + system, children included) of one process run
    under /usr/bin/time -v."""
    p = subprocess.run([TIME, "-v", *cmd], cwd=cwd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stderr[-2000:]}")
    m = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", p.stderr)
    h, mi, s = (float(x) if x else 0.0 for x in m.groups())
    rss = float(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([\d.]+)", p.stderr).group(1))
              for k in ("User", "System"))
    return h * 3600 + mi * 60 + s, rss / 1024, cpu


def _set(path: Path, key: str, value: float) -> None:
    path.write_text(re.sub(rf"(?m)^({key}\s*=\s*)\S+", rf"\g<1>{value:g}", path.read_text()))


def make_base(folder: Path, cases: int, stop: float, h: float | None, seeds: int = 1,
              keep: str = "results") -> Path:
    """A simulation working directory (navlab-new sim) of ``stop`` s at step ``h`` with a
    study.ini of ``cases`` DVL white-noise levels, ``seeds`` seeds, ``keep`` (shared with
    bench_batch_cluster.py)."""
    from navlab.templates import new_workdir
    new_workdir("sim", folder)
    _set(folder / "simulator.ini", "sim_stoptime", stop)
    if h is not None:
        _set(folder / "simulator.ini", "h", h)
        _set(folder / "IMU_sim.ini", "h_IMU", h)
    values = " ".join(f"{3e-3 * (1 + i / cases):.6g}" for i in range(cases))
    (folder / "study.ini").write_text(
        f"% navlab-batch benchmark: {cases} cases of {stop:g} s\n"
        f"vary DVL_sim.ini:std_w_DVL_x = {values}\nseeds = {seeds}\nkeep = {keep}\n")
    return folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--stop", type=float, default=600.0, help="run length, s")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--h", type=float, help="simulator and IMU step, s (default: the "
                    "template's 0.1 s)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="repetitions of the warm single runs and the batch, alternated")
    ap.add_argument("--dir", help="work folder (default: a temporary one, removed)")
    args = ap.parse_args()
    root = Path(args.dir or tempfile.mkdtemp(prefix="bench-batch-"))
    bindir = Path(sys.executable).parent
    try:
        base = make_base(root / "study", args.cases, args.stop, args.h)
        # the cases' working directories, expanded by the batch code itself (no run)
        from navlab.batch.rundir import apply_settings, write_inputs
        from navlab.batch.runner import plan_study
        from navlab.batch.study import read_study
        plan = plan_study(read_study(base / "study.ini"))
        singles = []
        for task in plan.tasks:
            wd = root / "single" / task.case_id
            write_inputs(wd, task.inputs)
            apply_settings(wd, {**task.settings, ("simulator.ini", "random_seed"): task.seed})
            singles.append(wd)
        print(f"{len(singles)} cases of {args.stop:g} s; numba cache warm-up ...", flush=True)
        timed([str(bindir / "navlab-sim"), "-C", str(singles[0]), "-q", "--no-plot"])
        timed([str(bindir / "navlab-est"), "-C", str(singles[0]), "-q", "--no-plot"])
        proc, rss, proc_cpu = [], [], []
        for wd in singles:
            a, ra, ca = timed([str(bindir / "navlab-sim"), "-C", str(wd), "-q", "--no-plot"])
            b, rb, cb = timed([str(bindir / "navlab-est"), "-C", str(wd), "-q", "--no-plot"])
            proc.append(a + b)
            rss.append(max(ra, rb))
            proc_cpu.append(ca + cb)
        print(f"single runs as processes: sum {sum(proc):.2f} s wall, {sum(proc_cpu):.2f} s CPU;"
              f" mean {sum(proc) / len(proc):.3f} s per case (sim + est), max RSS "
              f"{max(rss):.0f} MB, load {os.getloadavg()[0]:.2f}", flush=True)
        from navlab.estimator.run import run_estimator
        from navlab.simulator.run import run_simulator
        run_simulator(singles[0], quiet=True, plot=False)        # imports, numba load
        run_estimator(singles[0], quiet=True, plot=False)
        j, n = args.jobs, len(singles)
        variants = [("", []), (" --no-scratch", ["--no-scratch"])]
        for rnd in range(1, args.rounds + 1):
            w0, c0 = time.perf_counter(), time.process_time()
            for wd in singles:
                run_simulator(wd, quiet=True, plot=False)
                run_estimator(wd, quiet=True, plot=False)
            warm, warm_cpu = time.perf_counter() - w0, time.process_time() - c0
            print(f"round {rnd}: single runs warm in one process: sum {warm:.2f} s wall, "
                  f"{warm_cpu:.2f} s CPU, {warm / n:.3f} s per case, load "
                  f"{os.getloadavg()[0]:.2f}", flush=True)
            for label, extra in variants:
                shutil.rmtree(base / "runs", ignore_errors=True)
                wall, brss, bcpu = timed([str(bindir / "navlab-batch"), str(base / "study.ini"),
                                          "-j", str(j), "-q", *extra])
                recs = [json.loads(p.read_text())
                        for p in base.glob("runs/*/*/batch_result.json")]
                assert len(recs) == n and all(r["status"] == "ok" for r in recs)
                work = sum(r["timing"]["sim_s"] + r["timing"]["est_s"] for r in recs)
                rest = [r["wall_s"] - r["timing"]["sim_s"] - r["timing"]["est_s"] for r in recs]
                outside = (j * wall - sum(r["wall_s"] for r in recs)) / n
                print(f"  navlab-batch -j {j}{label}: {wall:.2f} s wall, {bcpu:.2f} s CPU, max "
                      f"RSS {brss:.0f} MB (client), load {os.getloadavg()[0]:.2f}")
                print(f"    ratio to (sum of single process runs / {j}) {wall / (sum(proc) / j):.3f};"
                      f" to (sum of warm single runs / {j}) {wall / (warm / j):.3f}; CPU ratio "
                      f"to the warm runs {bcpu / warm_cpu:.3f}")
                print(f"    per case: sim + est {work / n:.3f} s in the workers; the rest of a "
                      f"run (setup, scoring, tidying, placing) {sum(rest) / n:.3f} s (max "
                      f"{max(rest):.3f}); outside the runs (worker start, expansion, collection)"
                      f" {outside:.3f} s; overhead {sum(rest) / n + outside:.3f} s wall, "
                      f"{(bcpu - warm_cpu) / n:.3f} s CPU ((batch CPU - warm CPU) / cases)",
                      flush=True)
        print(f"cpu count {os.cpu_count()}")
    finally:
        if args.dir is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
