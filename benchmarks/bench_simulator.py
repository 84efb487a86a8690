"""Benchmark navlab-sim: 1 h at h = 0.01 s (100 Hz IMU) with all sensors, the guide's example
trajectory (Trajrate.m compiled by navlab, and the same as trajrate.py).

Run: ``python benchmarks/bench_simulator.py [--hours 1] [--python]``.  Prints the wall time of
each phase (best of ``--repeat`` runs after one warm-up that fills the numba cache).
``--trajrate`` times only the trajectory function on the run's steps: called once per step and
evaluated for many steps at once (docs/trajrate.md, "Speed"), CPU time, median of ``--repeat``,
and checks that both give the same bits.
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

from test_sim_run import make_workdir  # noqa: E402

TRAJRATE_M = (Path(__file__).parents[1] / "tests" / "data" / "legacy" / "workdir-2003"
              / "Trajrate.m").read_bytes().decode("latin-1")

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
    ap.add_argument("--trajrate", action="store_true", help="time the trajectory function only")
    args = ap.parse_args(argv)
    if args.trajrate:
        return bench_trajrate(args)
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


def bench_trajrate(args) -> int:
    """The trajectory function over the run's steps in chunks of 20,000: per step and at once."""
    import numpy as np
    from navlab.simulator import trajrate as TR
    from navlab.simulator.stream import TRAJRATE_CALL_STEPS
    root = Path(tempfile.mkdtemp(prefix="navlab-bench-trajrate-"))
    try:
        for name, text in (("Trajrate.m", TRAJRATE_M), ("trajrate.py", (
                Path(__file__).parents[1] / "navlab" / "templates" / "trajrate.py").read_text())):
            wd = root / name
            wd.mkdir()
            (wd / name).write_text(text)
            tf = TR.load_trajrate(wd)
            t = 0.01 * np.arange(int(args.hours * 360000))
            chunks = [t[i:i + TRAJRATE_CALL_STEPS] for i in range(0, len(t), TRAJRATE_CALL_STEPS)]
            times = {"per step": [], "at once": []}
            for _ in range(args.repeat):
                for key, f in (("per step", lambda c: TR._step_by_step(tf, c.tolist(),
                                                                       [0.01] * len(c))),
                               ("at once", lambda c: TR.evaluate_trajrate(tf, c, 0.01))):
                    c0 = time.process_time()
                    out = [f(c) for c in chunks]
                    times[key].append(time.process_time() - c0)
                    times.setdefault(key + " out", out)
            same = all(np.array_equal(a[k].view(np.uint64), b[k].view(np.uint64))
                       for a, b in zip(times["per step out"], times["at once out"]) for k in (0, 1))
            med = {k: sorted(v)[len(v) // 2] for k, v in times.items() if not k.endswith("out")}
            print(f"{name}: {len(t)} steps, CPU median of {args.repeat}: per step "
                  f"{med['per step']:.3f} s, at once {med['at once']:.3f} s "
                  f"({med['per step'] / med['at once']:.1f}x); bit-identical: {same}; "
                  f"load {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
