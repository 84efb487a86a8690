"""Benchmark: export a 24 h run (KF at 4 Hz = 345,601 epochs) in every format.

    python benchmarks/bench_export.py [--hours 24] [--rate 4] [--every 1]

Builds a synthetic results store (navlab.export.synthetic) in a temporary directory, then times
run_export per format (track formats decimated to --every s) and prints seconds and file sizes.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from navlab.export.run import run_export
from navlab.export.synthetic import make_synthetic_est_store


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--rate", type=float, default=4.0, help="KF rate [Hz]")
    ap.add_argument("--every", type=float, default=1.0, help="geojson/kml decimation [s]")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        wd = Path(d)
        t = time.perf_counter()
        make_synthetic_est_store(wd, duration=args.hours * 3600.0, rate_hz=args.rate)
        print(f"synthetic store: {time.perf_counter() - t:.2f} s")
        run_export(wd, formats=["txt"])                       # warm the numba formatter cache
        total = 0.0
        for fmt in ("txt", "sbet", "csv", "geojson", "kml", "mat"):
            t = time.perf_counter()
            files = run_export(wd, formats=[fmt], every=args.every)
            dt = time.perf_counter() - t
            total += dt
            size = sum(p.stat().st_size for p in files) / 1e6
            print(f"{fmt:8s} {dt:6.2f} s  {size:8.1f} MB  {', '.join(p.name for p in files)}")
        print(f"total    {total:6.2f} s for {args.hours:g} h at {args.rate:g} Hz")


if __name__ == "__main__":
    main()
