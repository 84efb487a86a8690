"""Write and read the IMU files (IMU_tv, sav_delta_theta_gyro_m, sav_delta_v_acc_m) with
navlab.core.datafiles, and print the timings.  No assertions.

    python benchmarks/bench_datafiles.py [--rows 360000]
    python benchmarks/bench_datafiles.py --workdir DIR [--repeat 3]

Without ``--workdir``: 1 h of 100 Hz IMU data (360,000 rows; ``--rows``) written and read in a
temporary folder, best of 3 in this process: the text read (read cache off), the first read
with the cache (parses the text and writes the cache entry) and a read from the cache; numpy's
savetxt/loadtxt for comparison.

With ``--workdir DIR`` (e.g. a 24 h run of ``benchmarks/long_missions.py --keep``): reading
DIR's IMU files, ``read_sensor(data, "IMU")`` (validated, as navlab-est reads them), each as its
own process under ``/usr/bin/time -v`` (wall, peak RSS; Python start-up included, the time
inside the process printed too), alternating ``--repeat`` times: *text* (``NAVLAB_TEXT_CACHE=0``),
*cold* (no cache entry: parse the text and write the entry) and *warm* (from the entry).  The
text files are in the page cache in every case (they were just read); medians are printed.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from navlab.core import datafiles, textcache
from navlab.sensors import files as sensor_files


def imu_data(n=360_000, dt=0.01, seed=0):
    """Realistic-looking IMU increments: gyro ~1e-4 rad, accelerometer ~0.1 m/s per step."""
    rng = np.random.default_rng(seed)
    tv = dt * np.arange(1, n + 1)
    dth = 1e-4 * rng.standard_normal((n, 3))
    dv = np.array([0.0, 0.0, -9.81 * dt]) + 1e-3 * rng.standard_normal((n, 3))
    return tv, dth, dv


def best_of(fn, repeat=3, before=None):
    """(text 'best wall-clock s, best CPU s of this process', result); ``before()`` runs untimed
    before each repetition."""
    walls, cpus = [], []
    for _ in range(repeat):
        if before is not None:
            before()
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return f"{min(walls):.3f} s wall, {min(cpus):.3f} s CPU", out


def synthetic(rows: int) -> None:
    tv, dth, dv = imu_data(rows)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "data"
        k = 5000  # warm-up: load the compiled kernels (numba start-up) on files above the small size
        sensor_files.write_sensor(d, "IMU", tv[:k], sav_delta_theta_gyro_m=dth[:k], sav_delta_v_acc_m=dv[:k])
        sensor_files.read_sensor(d, "IMU")

        t_w, _ = best_of(lambda: sensor_files.write_sensor(
            d, "IMU", tv, sav_delta_theta_gyro_m=dth, sav_delta_v_acc_m=dv))
        size = sum(p.stat().st_size for p in d.iterdir() if p.is_file()) / 1e6
        os.environ["NAVLAB_TEXT_CACHE"] = "0"
        t_r, s = best_of(lambda: sensor_files.read_sensor(d, "IMU"))
        os.environ["NAVLAB_TEXT_CACHE"] = "1"
        t_c, _ = best_of(lambda: sensor_files.read_sensor(d, "IMU"),
                         before=lambda: textcache.remove(d))
        t_h, s2 = best_of(lambda: sensor_files.read_sensor(d, "IMU"))
        exact = all(np.array_equal(x.tv, tv) and np.array_equal(x.values["sav_delta_theta_gyro_m"], dth)
                    and np.array_equal(x.values["sav_delta_v_acc_m"], dv) for x in (s, s2))
        print(f"navlab write_sensor IMU (3 files, {tv.size} rows, {size:.1f} MB): {t_w}")
        print(f"navlab read_sensor  IMU, text (cache off)               : {t_r}")
        print(f"navlab read_sensor  IMU, first read (text + cache entry): {t_c}")
        print(f"navlab read_sensor  IMU, from the cache                 : {t_h}"
              f"   bit-exact round trip: {exact}")

        p = Path(tmp) / "np.txt"
        t_sw, _ = best_of(lambda: [np.savetxt(p, a, fmt="%.17g") for a in (tv, dth, dv)], 1)
        t_lr, _ = best_of(lambda: [np.loadtxt(p) for _ in range(3)], 1)
        print(f"numpy savetxt x3 (%.17g)                                 : {t_sw}")
        print(f"numpy loadtxt x3 (no validation)                         : {t_lr}")


_CHILD = ("import time; from navlab.sensors.files import read_sensor; t = time.perf_counter(); "
          "s = read_sensor({data!r}, 'IMU'); print('inside', time.perf_counter() - t, len(s))")


def _timed(data: Path, env: dict) -> tuple[float, float, float]:
    p = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-c", _CHILD.format(data=str(data))],
                       env=env, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(p.stderr[-2000:])
    w = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", p.stderr).group(1)
    wall = sum(float(x) * 60 ** i for i, x in enumerate(reversed(w.split(":"))))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr).group(1)) / 1024
    inside = float(re.search(r"inside ([\d.]+)", p.stdout).group(1))
    return wall, inside, rss


def workdir(wd: Path, repeat: int) -> None:
    data = wd / "data"
    files = sensor_files.sensor_file_names("IMU")
    size = sum((data / f).stat().st_size for f in files) / 1e9
    rows = sum(1 for _ in open(data / files[0], "rb"))
    print(f"{data}: IMU files {size:.2f} GB, {rows} rows; load average {os.getloadavg()[0]:.1f}")
    res: dict[str, list] = {"text": [], "cold": [], "warm": []}
    for _ in range(repeat):
        for case in res:
            env = dict(os.environ, NAVLAB_TEXT_CACHE="0" if case == "text" else "1")
            if case == "cold":
                textcache.remove(data)
            res[case].append(_timed(data, env))
    print(f"{'case':>5} {'wall s':>8} {'inside s':>9} {'peak MB':>8}   (medians of {repeat})")
    for case, runs in res.items():
        w, i, r = (statistics.median(x) for x in zip(*runs))
        print(f"{case:>5} {w:8.2f} {i:9.2f} {r:8.0f}")
    print(f"load average {os.getloadavg()[0]:.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=360_000)
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    if a.workdir is not None:
        workdir(a.workdir, a.repeat)
    else:
        synthetic(a.rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
