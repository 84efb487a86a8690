"""Plot benchmark: the time to draw and save every figure, and the memory it takes.

    python benchmarks/bench_plot.py [--hours 5] [--h 0.01] [--kf-dt 0.25] [--dir /tmp/bench_plot]
    python benchmarks/bench_plot.py --workdir DIR [--select 1 61]

Without ``--workdir`` the run is synthetic (navlab.plot.synthetic): truth at ``h``, IMU at ``h``,
aiding sensors and KF every ``kf_dt`` s (defaults: the guide's 100 Hz IMU and about 4 Hz KF).
With ``--workdir`` it is that working directory (e.g. a 24 h run of
``benchmarks/long_missions.py --keep``).  Prints the load time, the time to find the figures that
have data, and per figure the time to draw it into an off-screen figure and to render it to PNG
(Agg, dpi 100, as ``navlab-plot --save``), with the process's resident memory after the figure
and its peak so far.  Whole-process figures of ``navlab-plot --save DIR --all``:
``benchmarks/long_missions.py --steps plot``.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")


def _rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def bench_workdir(workdir, out_dir, select=()) -> dict[int, float]:
    """Load ``workdir`` and draw + save its figures (all that have data, or ``select``) into
    ``out_dir``; returns figure number -> seconds (draw + save)."""
    from navlab.plot.catalog import all_figures, available_numbers
    from navlab.plot.data import load_plot_data
    from navlab.plot.menu import render
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = load_plot_data(workdir)
    print(f"load_plot_data: {time.perf_counter() - t0:.2f} s")
    t0 = time.perf_counter()
    numbers = list(select) or available_numbers(data)
    print(f"figures with data: {time.perf_counter() - t0:.2f} s ({len(numbers)})")
    times, t_all = {}, time.perf_counter()
    for n in numbers:
        spec = all_figures()[n]
        t0 = time.perf_counter()
        fig = render(spec, data)
        t1 = time.perf_counter()
        fig.savefig(out_dir / spec.file_name("png"), dpi=100)
        t2 = time.perf_counter()
        times[n] = t2 - t0
        print(f"  fig {n:2d} {spec.short:<22} draw {t1 - t0:5.2f} s  png {t2 - t1:5.2f} s  "
              f"rss {_rss_mb():5.0f} MB  peak {_peak_mb():5.0f} MB", flush=True)
    worst = max(times, key=times.get)
    print(f"all figures: {time.perf_counter() - t_all:.1f} s; slowest: fig {worst} "
          f"{times[worst]:.2f} s; peak {_peak_mb():.0f} MB; load average {os.getloadavg()[0]:.1f}")
    return times


def bench(hours: float = 5.0, h: float = 0.01, directory: str | None = None,
          kf_dt: float = 0.25) -> dict[int, float]:
    """Build the synthetic run, then time every figure; returns figure number -> seconds."""
    from navlab.plot.synthetic import make_synthetic_workdir
    base = Path(directory or tempfile.mkdtemp(prefix="bench_plot_"))
    t0 = time.perf_counter()
    syn = make_synthetic_workdir(base / "run", "sim+est", duration=hours * 3600.0, h=h,
                                 kf_dt=kf_dt)
    print(f"synthetic {hours} h run written in {time.perf_counter() - t0:.1f} s: {syn.workdir}")
    return bench_workdir(syn.workdir, base)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=5.0)
    p.add_argument("--h", type=float, default=0.01)
    p.add_argument("--kf-dt", type=float, default=0.25)
    p.add_argument("--dir", default=None)
    p.add_argument("--workdir", default=None)
    p.add_argument("--select", type=int, nargs="*", default=())
    a = p.parse_args()
    if a.workdir:
        bench_workdir(a.workdir, a.dir or tempfile.mkdtemp(prefix="bench_plot_"), a.select)
    else:
        bench(a.hours, a.h, a.dir, a.kf_dt)
