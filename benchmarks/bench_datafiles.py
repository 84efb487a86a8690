"""Write and read 1 h of 100 Hz IMU files (IMU_tv, sav_delta_theta_gyro_m, sav_delta_v_acc_m:
3 files, 360,000 rows) in a temporary folder with navlab.core.datafiles, and print the timings.

Also times numpy's np.savetxt/np.loadtxt on the same data for comparison.  No assertions.
Run:  python benchmarks/bench_datafiles.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from navlab.sensors import files as sensor_files
from navlab.core import datafiles


def imu_data(n=360_000, dt=0.01, seed=0):
    """Realistic-looking IMU increments: gyro ~1e-4 rad, accelerometer ~0.1 m/s per step."""
    rng = np.random.default_rng(seed)
    tv = dt * np.arange(1, n + 1)
    dth = 1e-4 * rng.standard_normal((n, 3))
    dv = np.array([0.0, 0.0, -9.81 * dt]) + 1e-3 * rng.standard_normal((n, 3))
    return tv, dth, dv


def best_of(fn, repeat=3):
    """(best wall-clock s, best CPU s of this process, result): CPU time is the fairer figure on a
    machine shared with other jobs."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return f"{min(walls):.3f} s wall, {min(cpus):.3f} s CPU", out


def main():
    tv, dth, dv = imu_data()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "data"
        k = 5000  # warm-up: load the compiled kernels (numba start-up) on files above the small size
        sensor_files.write_sensor(d, "IMU", tv[:k], sav_delta_theta_gyro_m=dth[:k], sav_delta_v_acc_m=dv[:k])
        sensor_files.read_sensor(d, "IMU")

        t_w, _ = best_of(lambda: sensor_files.write_sensor(
            d, "IMU", tv, sav_delta_theta_gyro_m=dth, sav_delta_v_acc_m=dv))
        size = sum(p.stat().st_size for p in d.iterdir()) / 1e6
        t_r, s = best_of(lambda: sensor_files.read_sensor(d, "IMU"))
        exact = (np.array_equal(s.tv, tv) and np.array_equal(s.values["sav_delta_theta_gyro_m"], dth)
                 and np.array_equal(s.values["sav_delta_v_acc_m"], dv))
        print(f"navlab write_sensor IMU (3 files, {tv.size} rows, {size:.1f} MB): {t_w}")
        print(f"navlab read_sensor  IMU (validated)                      : {t_r}"
              f"   bit-exact round trip: {exact}")

        p = Path(tmp) / "np.txt"
        t_sw, _ = best_of(lambda: [np.savetxt(p, a, fmt="%.17g") for a in (tv, dth, dv)], 1)
        t_lr, _ = best_of(lambda: [np.loadtxt(p) for _ in range(3)], 1)
        print(f"numpy savetxt x3 (%.17g)                                 : {t_sw}")
        print(f"numpy loadtxt x3 (no validation)                         : {t_lr}")


if __name__ == "__main__":
    main()
