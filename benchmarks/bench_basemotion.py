"""Benchmark and validation of the simulator's base motion (docs/alignment.md, "Base motion in the simulator").

1. Consistency: navlab's strapdown (navlab.estimator.naveq) of the true increments against the
   true motion, for the moored vessel (MOORED_VESSEL) at 60 deg and at the equator, and with a
   vibration while moving at 2 m/s, at several IMU steps: the maximum attitude [rad], horizontal
   position [m] and velocity [m/s] errors and their ratios per halving of h_IMU (the truth is
   consistent when the errors fall at the strapdown algorithm's own order).
2. Cost: the trajectory integration (integrate_piece) per simulator step without base motion,
   with the moored vessel, and with vibrations of several bands and sizes (CPU time of the
   process, best of 3: the machine may be shared).

    python benchmarks/bench_basemotion.py [--T 300] [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from navlab.simulator import trajectory as T  # noqa: E402
from navlab.simulator.basemotion import base_motion_from_config  # noqa: E402
from navlab.simulator.moored import MOORED_VESSEL  # noqa: E402
from test_sim_basemotion import at_rest, simulate, strapdown_errors  # noqa: E402

D = math.pi / 180.0
VIB = dict(vib_std_rate_deg_s=0.5, vib_std_acc_horizontal=0.2, vib_std_acc_vertical=0.2,
           vib_freq_low_Hz=1.0, vib_freq_high_Hz=10.0, vib_components=8)


def motion(**keys):
    return base_motion_from_config(SimpleNamespace(sim_starttime=0.0, **keys), 7)


def consistency(T_end: float, steps) -> None:
    cases = [("moored, 60 deg", at_rest(lat=60.0), motion(**MOORED_VESSEL)),
             ("moored, equator", at_rest(lat=0.0), motion(**MOORED_VESSEL)),
             ("at rest, no base motion, 60 deg", at_rest(lat=60.0), None),
             ("moored + 1-10 Hz vibration, 2 m/s", at_rest(v=(2.0, 0.0, 0.0)),
              motion(**MOORED_VESSEL, **VIB))]
    print(f"1. strapdown of the true increments, {T_end:g} s: max errors")
    print(f"{'case':36s} {'h_IMU [ms]':>10s} {'att [rad]':>10s} {'hor [m]':>10s} "
          f"{'vel [m/s]':>10s}")
    for name, init, m in cases:
        prev = None
        for h in steps:
            e = strapdown_errors(simulate(init, m, T_end, h), h)
            ratio = "" if prev is None else "  ratios " + " ".join(
                f"{a / b:.1f}" if b > 0 else "-" for a, b in zip(prev, e))
            print(f"{name:36s} {h * 1e3:10.2f} {e[0]:10.2e} {e[1]:10.2e} {e[2]:10.2e}{ratio}")
            prev = e


def cost(T_end: float) -> None:
    h = 0.01
    t = T.time_grid(0.0, T_end, h)
    n = len(t) - 1
    z = np.zeros((n, 3))
    cases = [("no base motion", None), ("moored vessel", motion(**MOORED_VESSEL)),
             ("vibration 5-30 Hz, K=16", motion(vib_std_rate_deg_s=0.2, vib_std_acc_vertical=0.3,
                                                vib_std_acc_horizontal=0.1)),
             ("vibration 20-60 Hz, K=16", motion(vib_std_rate_deg_s=0.2,
                                                 vib_std_acc_vertical=0.3,
                                                 vib_std_acc_horizontal=0.1,
                                                 vib_freq_low_Hz=20.0, vib_freq_high_Hz=60.0)),
             ("vibration 1-10 Hz, K=8", motion(**VIB))]
    init = at_rest()
    T.simulate_trajectory(init, t[:11], z[:10], z[:10], motion=cases[1][1])   # compiled
    print(f"\n2. cost of integrate_piece, h = {h * 1e3:g} ms, {n} steps")
    base = None
    for name, m in cases:
        best = math.inf
        for _ in range(3):
            t0 = time.process_time()
            T.simulate_trajectory(init, t, z, z, motion=m)
            best = min(best, time.process_time() - t0)
        base = best if base is None else base
        S = 1 if m is None else m.substeps(h)
        k = 0 if m is None else len(m.ang_amp) + len(m.lin_amp)
        print(f"{name:28s} sinusoids {k:3d}  S {S:3d}  {best:7.3f} s  "
              f"{best / n * 1e6:7.2f} us/step  (+{(best - base) / n * 1e6:.2f})")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--T", type=float, default=300.0, help="run length [s]")
    ap.add_argument("--quick", action="store_true", help="two IMU steps only")
    a = ap.parse_args(argv)
    consistency(a.T, (0.01, 0.005) if a.quick else (0.02, 0.01, 0.005, 0.0025))
    cost(a.T)


if __name__ == "__main__":
    main()
