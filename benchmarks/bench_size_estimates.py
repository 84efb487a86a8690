"""How close the size estimates of navlab-sim and navlab-est are to what they write
(navlab.simulator.size, navlab.estimator.size; docs/guarantees.md section 3).

Runs the navlab-new sim template at several lengths, steps, IMU rates and estimator settings in
a scratch folder and prints, per run, the estimated and the written bytes and seconds:

    python benchmarks/bench_size_estimates.py [--long] [--dir DIR]

``--long`` adds a 20 000 s run at 100 Hz (about 1.6 GB, half a minute).
"""

from __future__ import annotations

import argparse
import re
import shutil
import tempfile
import time
from pathlib import Path

CASES = [  # (sim_stoptime s, h s, h_IMU s, smoothed, text copy)
    (30, 0.1, 0.1, 1, 0), (300, 0.1, 0.1, 1, 0), (300, 0.1, 0.1, 0, 0), (300, 0.05, 0.1, 1, 1),
    (2000, 0.1, 0.1, 1, 0), (200, 0.01, 0.05, 0, 0),
]
LONG = [(20000, 0.01, 0.01, 0, 0)]


def _set(path: Path, **kv) -> None:
    text = path.read_text()
    for k, v in kv.items():
        text, n = re.subn(rf"(?m)^(\s*{re.escape(k)}\s*=\s*)[^%\n]*", rf"\g<1>{v} ", text)
        assert n == 1, k
    path.write_text(text)


def _bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--long", action="store_true")
    ap.add_argument("--dir", default=None)
    args = ap.parse_args()
    from navlab.estimator import size as es
    from navlab.estimator.run import run_estimator
    from navlab.sensors.configs import load_simulator_configs
    from navlab.simulator.run import run_simulator
    from navlab.simulator.size import estimate_run
    from navlab.simulator.trajectory import grid_steps
    from navlab.templates import new_workdir
    seen = []
    real = es.estimate_est_run
    es.estimate_est_run = lambda *a: seen.append(real(*a)) or seen[-1]
    root = Path(args.dir or tempfile.mkdtemp(prefix="navlab-size-"))
    print("stop_s h_s h_IMU_s smooth text | sim: est_bytes written ratio est_s wall_s | "
          "est: est_bytes written ratio est_s wall_s")
    for stop, h, h_imu, smooth, text in CASES + (LONG if args.long else []):
        wd = root / "wd"
        shutil.rmtree(wd, ignore_errors=True)
        new_workdir("sim", wd)
        _set(wd / "simulator.ini", sim_stoptime=stop, h=h, skip_simulation_plot=1)
        _set(wd / "IMU_sim.ini", h_IMU=h_imu)
        _set(wd / "estimator.ini", make_smoothed_estimates=smooth, save_est_data_to_files=text,
             skip_estimation_plot=1)
        sim = estimate_run(wd, load_simulator_configs(wd), grid_steps(0, stop, h),
                           int(round(h_imu / h)))
        t = time.perf_counter()
        run_simulator(wd, quiet=True, plot=False)
        t_sim = time.perf_counter() - t
        got_sim = _bytes(wd / "data")
        t = time.perf_counter()
        run_estimator(wd, quiet=True, plot=False)
        t_est = time.perf_counter() - t
        got_est = _bytes(wd / "data" / "results" / "est")
        e = seen[-1]
        print(f"{stop} {h} {h_imu} {smooth} {text} | {sim.disk_bytes:.4g} "
              f"{got_sim:.4g} {got_sim / sim.disk_bytes:.3f} "
              f"{sim.seconds:.3g} {t_sim:.3g} | {e.disk_bytes:.4g} {got_est:.4g} "
              f"{got_est / e.disk_bytes:.3f} {e.seconds:.3g} {t_est:.3g}", flush=True)
    if args.dir is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
