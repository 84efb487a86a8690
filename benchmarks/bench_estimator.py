"""Benchmark of navlab-est: 1 h of 100 Hz IMU, DVL 1 Hz, depth 1 Hz, compass 2 Hz, posm every 5 s.

Usage: python benchmarks/bench_estimator.py [--hours 1] [--workdir DIR]

The data are simulated once (the guide's example trajectory, not timed).  The estimator then runs
in a fresh subprocess twice: the first run includes loading the numba cache, the second is warm.
Reported: wall time of filter + smoother (run_estimator's filter_wall_time_s, and the whole
run_estimator including saving the results store), the phases (reading the inputs, KF, smoother,
standard deviations, results store; timed by wrapping navlab.estimator.run's functions) and the
subprocess's peak resident memory (both runs; the first run's results are freed before the second).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

CHILD = r"""
import json, resource, sys, time
import navlab.estimator.run as ER
phase = {}
def timed(name):
    f = getattr(ER, name)
    def g(*a, **k):
        t0 = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            phase[name] = phase.get(name, 0.0) + time.perf_counter() - t0
    setattr(ER, name, g)
for name in ("read_inputs", "run_filter", "smooth", "physical_stds", "_save_store"):
    timed(name)
out = []
for i in range(2):
    phase.clear()
    t0 = time.perf_counter()
    r = ER.run_estimator(sys.argv[1], quiet=True, plot=False)
    out.append({"run_estimator_s": time.perf_counter() - t0,
                "filter_s": r.summary["filter_wall_time_s"],
                "n_KF_steps": r.summary["n_KF_steps"],
                "n_IMU_samples": r.summary["n_IMU_samples"], "phases": dict(phase)})
    del r
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"runs": out, "peak_rss_MB": peak}))
"""


def make_workdir(wd: Path, hours: float) -> None:
    from kf_helpers import example_workdir, set_key
    from navlab.simulator.run import run_simulator
    example_workdir(wd)
    for f, k, v in (("Simulator.ini", "sim_stoptime", 3600 * hours), ("Simulator.ini", "h", 0.01),
                    ("Simulator.ini", "skip_simulation_plot", 1), ("IMU_sim.ini", "h_IMU", 0.01),
                    ("DVL_sim.ini", "h_DVL", 1), ("depthm_sim.ini", "h_depthm", 1),
                    ("cmps_sim.ini", "h_cmps", 0.5), ("posm_sim.ini", "h_posm", 5),
                    ("Estimator.ini", "skip_estimation_plot", 1)):
        set_key(wd / f, k, v)
    t0 = time.perf_counter()
    run_simulator(wd, quiet=True, plot=False)
    print(f"simulated {hours:g} h in {time.perf_counter() - t0:.1f} s (not part of the benchmark)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--workdir", type=Path, default=None)
    a = ap.parse_args()
    tmp = None
    wd = a.workdir
    if wd is None:
        tmp = Path(tempfile.mkdtemp(prefix="navlab_bench_"))
        wd = tmp / "wd"
    if not (wd / "data" / "IMU_tv.txt").exists():
        make_workdir(wd, a.hours)
    res = json.loads(subprocess.run([sys.executable, "-c", CHILD, str(wd)], check=True,
                                    capture_output=True, text=True).stdout.strip().splitlines()[-1])
    for i, r in enumerate(res["runs"]):
        print(f"run {i + 1} ({'cold: numba cache load' if i == 0 else 'warm'}): "
              f"{r['n_IMU_samples']} IMU samples, {r['n_KF_steps']} KF steps, "
              f"filter {r['filter_s']:.2f} s, filter+smoother+save {r['run_estimator_s']:.2f} s")
        p = r["phases"]
        print("    read inputs {read_inputs:.3f} s, KF {run_filter:.3f} s, smoother {smooth:.3f} s, "
              "std devs {physical_stds:.3f} s, results store {_save_store:.3f} s".format(**p)
              + f"; read + KF + smoother {p['read_inputs'] + p['run_filter'] + p['smooth']:.2f} s")
    print(f"peak resident memory of the estimator process: {res['peak_rss_MB']:.0f} MB")
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
