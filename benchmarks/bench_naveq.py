"""Benchmark of the strapdown navigation equations: 1 h of 100 Hz IMU data.

Usage: ``python benchmarks/bench_naveq.py [--hours H] [--repeat R]``

Prints the best of R runs (wall clock and process CPU time) for
1. one ``propagate`` call over the whole record (the numba kernel alone),
2. ``propagate`` in blocks of 25 samples (a Kalman filter at 4 Hz: includes the Python call
   overhead per block),
3. ``propagate_record`` with a record every 100 samples (1 Hz history).
The increments are a manoeuvring, noisy IMU record (rates ~0.05 rad/s, accelerations ~0.1 m/s^2);
the cost per sample does not depend on the values.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from navlab.estimator import naveq as nq


def make_imu(n: int, h: float, seed: int = 1):
    """Synthetic IMU record: tv (n,), dtheta (n, 3) [rad], dv (n, 3) [m/s]."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) * h
    w = 0.05 * np.stack([np.sin(t / 7), np.cos(t / 11), np.sin(t / 30)], -1)
    f = np.stack([0.1 * np.sin(t / 50), 0.1 * np.cos(t / 40), -9.81 + 0 * t], -1)
    dth = w * h + rng.normal(0, 1e-5, (n, 3))
    dv = f * h + rng.normal(0, 1e-4, (n, 3))
    return t, dth, dv


def best_of(fn, repeat: int):
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    h = 0.01
    n = int(round(args.hours * 3600 / h))
    tv, dth, dv = make_imu(n, h)
    z3 = np.zeros(3)

    def fresh():
        return nq.init_nav_state(0.6, 0.2, 0.0, 50.0, 0.0, 0.0, 0.3, [2.0, 0.0, 0.0])

    w0 = time.perf_counter()
    nq.propagate(fresh(), dth, dv, tv, 0, 10, z3, z3)       # compile or load the numba cache
    nq.propagate_record(fresh(), dth, dv, tv, 0, 10, z3, z3, every=5)
    print(f"first call (numba compile/cache load): {time.perf_counter() - w0:.2f} s")

    def one_call():
        nq.propagate(fresh(), dth, dv, tv, 0, n, z3, z3)

    def blocks():
        s = fresh()
        for k in range(0, n, 25):
            nq.propagate(s, dth, dv, tv, k, min(k + 25, n), z3, z3)

    def record():
        nq.propagate_record(fresh(), dth, dv, tv, 0, n, z3, z3, every=100)

    print(f"{n} samples ({args.hours:g} h at {1 / h:g} Hz), best of {args.repeat}:")
    for name, fn in (("one propagate call", one_call), ("blocks of 25 (4 Hz KF)", blocks),
                     ("propagate_record every 100", record)):
        wall, cpu = best_of(fn, args.repeat)
        print(f"  {name:28s} wall {wall:7.3f} s   cpu {cpu:7.3f} s   "
              f"{1e9 * cpu / n:6.0f} ns/sample")


if __name__ == "__main__":
    main()
