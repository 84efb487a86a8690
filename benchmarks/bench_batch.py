"""Benchmark of navlab-batch (docs/performance.md, section 4): a study of N cases of 10 min each
with 2 workers against the single runs it replaces.

Method (whole processes, start-up included, each timed with ``/usr/bin/time -v``):

1. makes a base working directory from the templates (the guide's sensors and rates, 10 min)
   and a study of ``--cases`` cases (the DVL white noise varied, one seed each);
2. times every case as a user would run it alone: ``navlab-sim -q --no-plot`` then
   ``navlab-est -q --no-plot`` in a copy of the case's working directory (two processes);
3. times the same runs warm inside one process (``run_simulator`` + ``run_estimator``, no
   start-up: the pure work a batch worker does);
4. times ``navlab-batch study.ini -j JOBS -q`` as one process.

Prints the sums, the ratio of the batch wall time to (sum of the single runs / JOBS), and the
per-case overhead ``(JOBS * batch wall - sum of the warm runs) / cases`` (expansion, worker
start, collection, scoring, tidying), plus the overhead measured inside the workers
(``batch_result.json`` timing).  The workers run with one BLAS/numba thread each.

    python benchmarks/bench_batch.py [--cases 40] [--stop 600] [--jobs 2] [--dir DIR]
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


def timed(cmd, cwd=None, env=None) -> tuple[float, float]:
    """(wall s, max RSS MB) of one process run under /usr/bin/time -v."""
    p = subprocess.run([TIME, "-v", *cmd], cwd=cwd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stderr[-2000:]}")
    m = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", p.stderr)
    h, mi, s = (float(x) if x else 0.0 for x in m.groups())
    rss = float(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1))
    return h * 3600 + mi * 60 + s, rss / 1024


def make_base(folder: Path, cases: int, stop: float) -> Path:
    from navlab.templates import new_workdir
    new_workdir("sim", folder)
    sim = folder / "simulator.ini"
    sim.write_text(re.sub(r"(?m)^(sim_stoptime\s*=\s*)\S+", rf"\g<1>{stop:g}", sim.read_text()))
    values = " ".join(f"{3e-3 * (1 + i / cases):.6g}" for i in range(cases))
    (folder / "study.ini").write_text(
        f"% navlab-batch benchmark: {cases} cases of {stop:g} s\n"
        f"vary DVL_sim.ini:std_w_DVL_x = {values}\nseeds = 1\nkeep = results\n")
    return folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--stop", type=float, default=600.0, help="run length, s")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dir", help="work folder (default: a temporary one, removed)")
    args = ap.parse_args()
    root = Path(args.dir or tempfile.mkdtemp(prefix="bench-batch-"))
    bindir = Path(sys.executable).parent
    try:
        base = make_base(root / "study", args.cases, args.stop)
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
        proc, rss = [], []
        for wd in singles:
            a, ra = timed([str(bindir / "navlab-sim"), "-C", str(wd), "-q", "--no-plot"])
            b, rb = timed([str(bindir / "navlab-est"), "-C", str(wd), "-q", "--no-plot"])
            proc.append(a + b)
            rss.append(max(ra, rb))
        print(f"single runs as processes: sum {sum(proc):.2f} s, mean {sum(proc) / len(proc):.3f}"
              f" s per case (sim + est), max RSS {max(rss):.0f} MB", flush=True)
        from navlab.estimator.run import run_estimator
        from navlab.simulator.run import run_simulator
        run_simulator(singles[0], quiet=True, plot=False)        # imports, numba load
        run_estimator(singles[0], quiet=True, plot=False)
        warm = []
        for wd in singles:
            t0 = time.perf_counter()
            run_simulator(wd, quiet=True, plot=False)
            run_estimator(wd, quiet=True, plot=False)
            warm.append(time.perf_counter() - t0)
        print(f"single runs warm in one process: sum {sum(warm):.2f} s, mean "
              f"{sum(warm) / len(warm):.3f} s per case", flush=True)
        wall, brss = timed([str(bindir / "navlab-batch"), str(base / "study.ini"), "-j",
                            str(args.jobs), "-q"])
        recs = [json.loads(p.read_text()) for p in base.glob("runs/*/*/batch_result.json")]
        assert len(recs) == len(singles) and all(r["status"] == "ok" for r in recs)
        inside = [r["wall_s"] - r["timing"]["sim_s"] - r["timing"]["est_s"] for r in recs]
        work = [r["timing"]["sim_s"] + r["timing"]["est_s"] for r in recs]
        j, n = args.jobs, len(singles)
        print(f"navlab-batch -j {j}: {wall:.2f} s wall, max RSS {brss:.0f} MB (client)")
        print(f"  ratio to (sum of single process runs / {j}): {wall / (sum(proc) / j):.3f}")
        print(f"  ratio to (sum of warm single runs / {j}):    {wall / (sum(warm) / j):.3f}")
        print(f"  per-case overhead (j * wall - sum warm) / cases: "
              f"{(j * wall - sum(warm)) / n:.3f} s")
        print(f"  inside the workers: sim + est {sum(work) / n:.3f} s per case, the rest "
              f"(setup, scoring, tidying, record) {sum(inside) / n:.3f} s per case "
              f"(max {max(inside):.3f} s)")
        print(f"  cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    finally:
        if args.dir is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
