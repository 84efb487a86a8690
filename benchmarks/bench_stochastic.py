"""Speed of the compiled first-order Markov simulation (navlab.core.stochastic.simulate_markov).

    python benchmarks/bench_stochastic.py [--steps 360000] [--repeat 5]

Prints the best and median wall time of one hour at 100 Hz (three components), after a first
call that loads or compiles the kernel (reported separately).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=360_000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    from navlab.core import stochastic as sto
    args = ([1.0, 2.0, 3.0], [10.0, 100.0, 1e3], 0.01)
    t0 = time.perf_counter()
    sto.simulate_markov(*args, np.random.default_rng(1), 10)
    first = time.perf_counter() - t0
    times = []
    for k in range(a.repeat):
        t0 = time.perf_counter()
        sto.simulate_markov(*args, np.random.default_rng(k), a.steps)
        times.append(time.perf_counter() - t0)
    print(f"first call (load/compile) {first:.3f} s; {a.steps} steps: best {min(times):.4f} s, "
          f"median {statistics.median(times):.4f} s")


if __name__ == "__main__":
    main()
