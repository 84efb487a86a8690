"""Where navlab-est's memory goes: the resident set per phase of ``run_estimator``.

Usage::

    python benchmarks/est_memory_phases.py WORKDIR [--every-ms 20] [--samples FILE]

A thread reads ``/proc/self/status`` (VmRSS, RssAnon, RssFile: ``tracemalloc`` does not see
memory maps) every ``--every-ms`` and records the phase the main thread is in (the callees of
``navlab.estimator.run.run_estimator`` wrapped: reading, filter, smoother, std histories,
covariance blocks, the store's write and save).  Prints per phase its first and last sample
time [s] and the maximum of each figure [MB]; ``--samples`` writes every sample
(``t phase VmRSS RssAnon RssFile``).  Linux only.  Replaces ``data/results/est`` of WORKDIR as
``navlab-est -q --no-plot`` does (docs/performance.md, "Where the time goes").
"""

from __future__ import annotations

import argparse
import functools
import threading
import time

FIELDS = ("VmRSS", "RssAnon", "RssFile")
PHASES = ("read_inputs", "initial_covariance", "run_filter", "smooth", "physical_stds",
          "std_vars", "cov_block_vars", "nav_vars", "bias_vars", "innovation_vars",
          "models_meta", "write_store", "_save_store")


def status_mb() -> dict:
    """VmRSS, RssAnon, RssFile of this process [MB]."""
    out = {}
    with open("/proc/self/status") as fh:
        for line in fh:
            key, _, value = line.partition(":")
            if key in FIELDS:
                out[key] = int(value.split()[0]) // 1024
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir")
    ap.add_argument("--every-ms", type=float, default=20.0)
    ap.add_argument("--samples")
    args = ap.parse_args()
    phase, samples, stop = ["start"], [], threading.Event()
    t0 = time.perf_counter()

    def sample() -> None:
        while not stop.is_set():
            samples.append((time.perf_counter() - t0, phase[-1], status_mb()))
            stop.wait(args.every_ms / 1000.0)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    import navlab.estimator.run as R

    def wrapped(name, fn):
        @functools.wraps(fn)
        def inner(*a, **k):
            phase.append(name)
            try:
                return fn(*a, **k)
            finally:
                phase.pop()
        return inner

    for name in PHASES:
        if hasattr(R, name):
            setattr(R, name, wrapped(name, getattr(R, name)))
    R.run_estimator(args.workdir, quiet=True, plot=False)
    stop.set()
    th.join()
    table: dict = {}
    for t, name, d in samples:
        row = table.setdefault(name, {"first": t, **d})
        row["last"] = t
        for k, v in d.items():
            row[k] = max(row[k], v)
    print(f"{'phase':20s} {'from s':>7s} {'to s':>7s} " + " ".join(f"{f:>8s}" for f in FIELDS))
    for name, row in table.items():
        print(f"{name:20s} {row['first']:7.2f} {row['last']:7.2f} "
              + " ".join(f"{row.get(f, 0):8d}" for f in FIELDS))
    if args.samples:
        with open(args.samples, "w") as fh:
            for t, name, d in samples:
                fh.write(f"{t:.3f} {name} " + " ".join(str(d.get(f, 0)) for f in FIELDS) + "\n")


if __name__ == "__main__":
    main()
