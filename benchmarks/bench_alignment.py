"""Monte Carlo of the inertial-frame coarse alignment (navlab.estimator.coarse_align).

    python benchmarks/bench_alignment.py [--seeds 100] [--sim-seeds 30] [--no-sim | --no-gen]

Per case prints, over the seeds: the RMS and the largest |error / claimed std| of the heading,
the mean |error| and the mean claimed std [deg], and the same RMS for today's body-frame
averaging (navlab.estimator.gyrocompass) on the same data, and (simulator cases) navlab-init's
default choice (the Hausman test on a static interval: how many seeds kept the body-frame
heading).  Cases: the moored vessel (roll
+-5 deg / 8 s, pitch +-2 deg / 6 s, yaw +-1 deg / 20 s, heave +-0.5 m / 7 s), 300 s at 100 Hz,
at 60 deg and at the equator, a navigation-grade IMU (0.003 deg/h, 0.001 deg/sqrt(h); 25 ug,
10 ug/sqrt(Hz), random constants) and a tactical one (1 deg/h, 0.1 deg/sqrt(h); 1 mg,
100 ug/sqrt(Hz)); the same at rest; "gen": tests/sway_imu.py's exact generator, "sim": navlab-sim
with simulator.ini's base motion then the alignment on its data/ files (tactical: 600-s Markov
biases), and a parked car with engine vibration (0.2 deg/s, 0.3 / 0.1 m/s^2 at 20-60 Hz);
the moored vessel with the IMU 3 m and 5.5 m from the sway centre (generator).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

CAR = {"vib_std_rate_deg_s": 0.2, "vib_std_acc_vertical": 0.3, "vib_std_acc_horizontal": 0.1,
       "vib_freq_low_Hz": 20.0, "vib_freq_high_Hz": 60.0}


def _row(name, res, secs):
    z = res[:, 0] / res[:, 1]
    zb = res[:, 2] / res[:, 3]
    init = "-"
    if res.shape[1] > 6:                  # navlab-init's default: RMS err/std, body-frame kept
        zi = res[:, 4] / res[:, 5]
        init = f"{math.sqrt(np.mean(zi ** 2)):.2f} ({int(res[:, 6].sum())} body)"
    print(f"| {name} | {len(res)} | {math.sqrt(np.mean(z ** 2)):.2f} | {np.abs(z).max():.2f} | "
          f"{np.degrees(np.abs(res[:, 0])).mean():.4g} | {np.degrees(res[:, 1]).mean():.4g} | "
          f"{math.sqrt(np.mean(zb ** 2)):.3g} | {init} | {secs / len(res):.2f} |", flush=True)


def generator_cases(seeds):
    from sway_imu import STATIC, Sway
    from test_coarse_align import NAV, TAC, monte_carlo
    for sway, sname in ((Sway(), "moored"), (STATIC, "at rest")):
        for gname, g in (("nav", NAV), ("tactical", TAC)):
            for lat in (60.0, 0.0):
                t = time.perf_counter()
                res = monte_carlo(lat, g, seeds=range(seeds), sway=sway)
                _row(f"gen {sname}, {gname}, {lat:g} deg", res, time.perf_counter() - t)
    lever_cases(seeds)


def lever_cases(seeds):
    """The IMU away from the sway centre (its sway velocity in the specific force)."""
    from test_coarse_align import NAV, monte_carlo
    for lever in ((0.0, 0.0, -3.0), (2.0, 1.0, -5.0)):
        t = time.perf_counter()
        res = monte_carlo(60.0, NAV, seeds=range(seeds), lever=lever)
        _row(f"gen moored, nav, 60 deg, IMU at {lever} m", res, time.perf_counter() - t)


def _sim_case(root, lat, grade, seeds, motion):
    from test_coarse_align_sim import _workdir, set_keys
    from navlab.core.results import load_results
    from navlab.estimator import coarse_align as CA
    from navlab.estimator import gyrocompass as GC
    from navlab.estimator.init import sensor_values_for_init
    from navlab.sensors import configs, files, registry
    from navlab.simulator.moored import moored_workdir
    from navlab.simulator.run import run_simulator
    wd = _workdir(root, lat, grade)
    if motion is not None:
        moored_workdir(wd, lat_deg=lat, duration_s=300.0, h=0.01, imu=grade[0], motion=motion)
    out = []
    for seed in range(1, seeds + 1):
        set_keys(wd / "simulator.ini", random_seed=seed,
                 yaw_deg=(37.0 + 47.0 * seed) % 360.0 - 180.0)
        run_simulator(wd, quiet=True, plot=False)
        sim = load_results(wd, "sim")
        cfg = configs.load_estimator_config(wd)
        imu = files.read_sensor(wd / "data", registry.imu().name)
        dth = imu.values[registry.imu().gyro_stem]
        dv = imu.values[registry.imu().acc_stem]
        la = math.radians(lat)
        r = CA.inertial_align(cfg, imu.tv, dth, dv, 0.0, 300.0, la)
        b = GC.gyrocompass(cfg, imu.tv, dth, dv, 0.0, 300.0, la)
        y = float(np.asarray(sim["yaw_north"])[0])
        vals, notes, _ = sensor_values_for_init(wd)
        yi = math.radians(vals.get("yaw_deg", math.nan))
        si = float(notes.get("yaw_deg", "expected std nan ").split("expected std ")[1].split()[0])
        out.append((math.remainder(r.yaw - y, 2 * math.pi), r.std,
                    math.remainder(b.yaw - y, 2 * math.pi), b.std,
                    math.remainder(yi - y, 2 * math.pi), math.radians(si),
                    "body-frame" in notes.get("yaw_deg", "")))
    shutil.rmtree(root)
    return np.array(out)


def sim_cases(seeds):
    from test_coarse_align_sim import NAV, TAC
    tmp = Path(tempfile.mkdtemp())
    for mname, motion in (("moored", None), ("parked car, engine", CAR), ("at rest", {})):
        for gname, g in (("nav", NAV), ("tactical", TAC)):
            for lat in (60.0, 0.0):
                if mname != "moored" and lat == 0.0:
                    continue
                t = time.perf_counter()
                res = _sim_case(tmp / "wd", lat, g, seeds, motion)
                _row(f"sim {mname}, {gname}, {lat:g} deg", res, time.perf_counter() - t)
    shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds per generator case")
    ap.add_argument("--sim-seeds", type=int, default=30, help="seeds per simulator case")
    ap.add_argument("--no-sim", action="store_true", help="generator cases only")
    ap.add_argument("--no-gen", action="store_true", help="simulator cases only")
    a = ap.parse_args()
    print("| case | seeds | RMS err/std | max abs err/std | mean abs err [deg] | mean std [deg] "
          "| body-frame RMS err/std | navlab-init RMS err/std | s per seed |")
    print("|---|---|---|---|---|---|---|---|---|")
    if not a.no_gen:
        generator_cases(a.seeds)
    if not a.no_sim:
        sim_cases(a.sim_seeds)


if __name__ == "__main__":
    main()
