"""``navlab-preproc --import csv`` on 1 h of a 100 Hz IMU CSV (360,000 rows, rates) and 1 Hz GNSS.

Writes the logs and a preproc.ini into a temporary working directory (or DIR), then times the IMU
file read alone (numeric UNIX times, and date/time text parsed with strptime) and the whole
run_preproc.  No assertions.  Run:  python benchmarks/bench_csv_import.py [DIR]
For the whole process:  /usr/bin/time -v navlab-preproc -C DIR --import csv --batch -q
"""

from __future__ import annotations

import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

T0 = 1752003258.0
KEYS = {"csv_IMU_file": "'imu.csv'", "csv_IMU_time_columns": "t",
        "csv_IMU_gyro_columns": "'gx gy gz'", "csv_IMU_acc_columns": "'ax ay az'",
        "csv_posm_file": "'gnss.csv'", "csv_posm_time_columns": "t",
        "csv_posm_columns": "'lat lon'", "csv_posm_height_column": "h",
        "use_entire_interval_first_time": 1, "use_entire_interval_second_time": 1,
        "decimate_depthm": 0, "decimate_cmps": 0, "skip_wildpoint_edit": 1,
        "wp_posm_velocity_limit": 100}


def write_logs(wd: Path, n: int = 360_000, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    t = T0 + 0.01 * np.arange(n)
    w = 1e-3 * rng.standard_normal((n, 3))
    f = np.array([0.0, 0.0, -9.81]) + 0.05 * rng.standard_normal((n, 3))
    with open(wd / "imu.csv", "w") as fh:
        fh.write("t,gx,gy,gz,ax,ay,az\n")
        np.savetxt(fh, np.column_stack([t, w, f]), fmt=["%.4f"] + ["%.7f"] * 6, delimiter=",")
    with open(wd / "imu_text.csv", "w") as fh:
        fh.write("time,gx,gy,gz,ax,ay,az\n")
        for k in range(n):
            s = datetime.fromtimestamp(t[k], tz=timezone.utc).strftime("%Y-%m-%d %H:%M:%S.%f")
            fh.write(s + "," + ",".join(f"{x:.7f}" for x in (*w[k], *f[k])) + "\n")
    tg = T0 + np.arange(0, n // 100)
    lat = 60.0 + 1e-7 * rng.standard_normal(tg.size)
    lon = 10.0 + 1e-7 * rng.standard_normal(tg.size)
    with open(wd / "gnss.csv", "w") as fh:
        fh.write("t,lat,lon,h\n")
        np.savetxt(fh, np.column_stack([tg, lat, lon, np.full(tg.size, 50.0)]),
                   fmt=["%.3f", "%.10f", "%.10f", "%.3f"], delimiter=",")


def main(wd: Path) -> None:
    from navlab.core.config import PreprocConfig, load_config
    from navlab.preproc.csv_table import read_csv_log
    from navlab.preproc.run import run_preproc
    from navlab.templates import new_workdir
    if not (wd / "preproc.ini").exists():
        new_workdir("real", wd)
    text = (wd / "preproc.ini").read_text()
    import re
    for k, v in KEYS.items():
        text, _ = re.subn(rf"(?m)^(\s*{k}\s*=\s*)[^%\n]*", rf"\g<1>{v} ", text)
    (wd / "preproc.ini").write_text(text)
    t = time.perf_counter()
    write_logs(wd)
    print(f"wrote the logs: {time.perf_counter() - t:.1f} s")
    cfg = load_config(PreprocConfig, wd)
    cols = {"g": ("csv_IMU_gyro_columns", 3, True), "a": ("csv_IMU_acc_columns", 3, True)}
    t = time.perf_counter()
    lg = read_csv_log(cfg, wd, "IMU", cols)
    print(f"read_csv_log IMU, numeric times: {len(lg)} rows in {time.perf_counter() - t:.2f} s")
    import dataclasses
    cfg2 = dataclasses.replace(cfg, csv_IMU_file="imu_text.csv", csv_IMU_time_columns="time",
                               csv_IMU_time_format="%Y-%m-%d %H:%M:%S.%f")
    t = time.perf_counter()
    lg = read_csv_log(cfg2, wd, "IMU", cols)
    print(f"read_csv_log IMU, strptime times: {len(lg)} rows in {time.perf_counter() - t:.2f} s")
    t = time.perf_counter()
    run_preproc(wd, import_format="csv", batch=True, quiet=True)
    print(f"run_preproc(import_format='csv'): {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        d = Path(sys.argv[1])
        d.mkdir(parents=True, exist_ok=True)
        main(d)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
