"""Benchmark navlab-sim: 1 h at h = 0.01 s (100 Hz IMU) with all sensors, the guide's example
trajectory (Trajrate.m compiled by navlab, and the same as trajrate.py).

Run: ``python benchmarks/bench_simulator.py [--hours 1] [--python]``.  Prints the wall time of
each phase (best of ``--repeat`` runs after one warm-up that fills the numba cache).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))

from test_sim_run import TRAJRATE_M, make_workdir  # noqa: E402

TRAJRATE_GUIDE_PY = """import math
def trajrate(t, h):
    omg = [0.0, math.radians(7 * math.sin(0.17 * 2 * math.pi * t)), 0.0]
    vd = [0.21, 0.0, 0.0] if 100 <= t < 110 else [0.0, 0.0, 0.0]
    return omg, vd
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--python", action="store_true", help="use trajrate.py instead of Trajrate.m")
    args = ap.parse_args(argv)
    from navlab.simulator.run import run_simulator
    root = Path(tempfile.mkdtemp(prefix="navlab-bench-sim-"))
    try:
        wd = make_workdir(root / "wd", stop=int(args.hours * 3600), h=0.01, h_IMU=0.01,
                          trajrate=TRAJRATE_GUIDE_PY)
        if not args.python:
            (wd / "trajrate.py").unlink()
            (wd / "Trajrate.m").write_text(TRAJRATE_M)
        run_simulator(wd, quiet=True, plot=False)          # warm-up (numba cache)
        best = None
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            r = run_simulator(wd, quiet=True, plot=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if best is None or wall < best[0]:
                best = (wall, cpu, dict(r.timing), dict(r.counts))
        wall, cpu, timing, counts = best
        n_numbers = 12 * (counts["IMU"] + 1) + 7 * counts["IMU"]
        print(f"navlab-sim {args.hours:g} h, h = 0.01 s, IMU 100 Hz, all sensors, "
              f"{'trajrate.py' if args.python else 'Trajrate.m'}")
        print(f"  measurements: {counts}")
        print(f"  wall total (best of {args.repeat}): {wall:.3f} s, process CPU {cpu:.3f} s "
              f"(load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
        for k, v in timing.items():
            print(f"    {k:12s} {v:.3f} s")
        print(f"    {'other':12s} {wall - sum(timing.values()):.3f} s (config, log, plot check)")
        print(f"  text output: about {n_numbers / 1e6:.1f} M numbers (IMU + truth files), "
              f"{timing['write'] / n_numbers * 1e9:.0f} ns per number incl. the results store")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
