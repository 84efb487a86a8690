"""Plot benchmark: time to draw and save every figure of a long synthetic run (issue: a 5 h run
draws any figure in under 2 s).

    python benchmarks/bench_plot.py [--hours 5] [--h 0.01] [--kf-dt 0.25] [--dir /tmp/bench_plot]

Prints the load time and, per figure, the time to draw it into an off-screen figure and render
it to PNG (Agg).  The run is synthetic (navlab.plot.synthetic): truth at ``h``, IMU at ``h``,
aiding sensors and KF every ``kf_dt`` s (defaults: the guide's 100 Hz IMU and about 4 Hz KF).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")


def bench(hours: float = 5.0, h: float = 0.01, directory: str | None = None,
          kf_dt: float = 0.25) -> dict[int, float]:
    """Build the run, then time load + every figure; returns figure number -> seconds."""
    from navlab.plot.data import load_plot_data
    from navlab.plot.menu import render
    from navlab.plot.catalog import all_figures, available_numbers
    from navlab.plot.synthetic import make_synthetic_workdir
    base = Path(directory or tempfile.mkdtemp(prefix="bench_plot_"))
    t0 = time.perf_counter()
    syn = make_synthetic_workdir(base / "run", "sim+est", duration=hours * 3600.0, h=h,
                                 kf_dt=kf_dt)
    print(f"synthetic {hours} h run written in {time.perf_counter() - t0:.1f} s: {syn.workdir}")
    t0 = time.perf_counter()
    data = load_plot_data(syn.workdir)
    print(f"load_plot_data: {time.perf_counter() - t0:.2f} s")
    times = {}
    for n in available_numbers(data):
        spec = all_figures()[n]
        t0 = time.perf_counter()
        fig = render(spec, data)
        fig.savefig(base / spec.file_name("png"), dpi=100)
        times[n] = time.perf_counter() - t0
        print(f"  fig {n:2d} {spec.short:<22} {times[n]:6.2f} s")
    worst = max(times, key=times.get)
    print(f"slowest: fig {worst} {times[worst]:.2f} s")
    return times


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=5.0)
    p.add_argument("--h", type=float, default=0.01)
    p.add_argument("--kf-dt", type=float, default=0.25)
    p.add_argument("--dir", default=None)
    a = p.parse_args()
    bench(a.hours, a.h, a.dir, a.kf_dt)
