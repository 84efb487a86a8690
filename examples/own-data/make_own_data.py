"""Remake imu.csv.gz and gnss.csv.gz of this folder from examples/walk/ (the tutorial's data).

The tutorial (docs/tutorial-own-data.md) needs logs in the form most users have: one CSV per
sensor with a header line, GPS seconds of week as time, rates in deg/s and accelerations in g in
the IMU's own axes, and a GNSS CSV with latitude/longitude in degrees, ellipsoidal height, a
horizontal std and the velocity north/east/up. These are the walk's real samples
(rtklibexplorer/GNSS_IMU, data/walk_0827, BSD-3-Clause: LICENSE here) in that form:

* imu.csv: ``gps_sow_s, gyro_x_dps, gyro_y_dps, gyro_z_dps, acc_x_g, acc_y_g, acc_z_g``: the
  raw log's deg/s and g values as recorded, in the sensor's axes, at the time the RTKLIB time
  tags give each sample (GPST seconds of week 2381);
* gnss.csv: ``gps_sow_s, lat_deg, lon_deg, height_m, std_h_m, vel_n_mps, vel_e_mps, vel_u_mps,
  std_vel_n_mps, std_vel_e_mps, std_vel_u_mps, fix``: the RTKLIB solution's epochs with a fix or
  a float solution (Q 1 or 2: ``fix`` 1 or 2), ``std_h_m`` = sqrt((sdn^2 + sde^2) / 2).

Usage: ``python examples/own-data/make_own_data.py`` (from the repository root; writes the two
files here, gzip level 9 with no name and time in the header, so a remake is byte-identical).
"""

from __future__ import annotations

import gzip
import io
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WALK = HERE.parent / "walk"
GPS_EPOCH = 315964800            # 1980-01-06 00:00 as UNIX-style seconds of the GPST calendar
WEEK = 604800


def _sow(sec: np.ndarray, frac: np.ndarray) -> tuple[int, np.ndarray]:
    """(GPS week, seconds of week) of GPST calendar seconds (sec integer + frac)."""
    since = sec.astype(np.int64) - GPS_EPOCH
    week = int(since[0] // WEEK)
    return week, (since - week * WEEK).astype(float) + frac


def _write_gz(path: Path, text: str) -> None:
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", compresslevel=9, fileobj=buf, mtime=0) as f:
        f.write(text.encode("ascii"))
    path.write_bytes(buf.getvalue())


def imu_text() -> tuple[int, str]:
    sys.path.insert(0, str(HERE.parents[1]))
    from navlab.preproc.imu_csv import read_imu_raw_csv
    imu = read_imu_raw_csv(WALK / "imu_1730.csv.gz")
    week, sow = _sow(imu.sec, imu.frac)
    dps = np.degrees(imu.omg_S)
    g = imu.f_S / 9.80665
    rows = ["gps_sow_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,acc_x_g,acc_y_g,acc_z_g"]
    rows += [f"{t:.4f},{w[0]:.5f},{w[1]:.5f},{w[2]:.5f},{a[0]:.6f},{a[1]:.6f},{a[2]:.6f}"
             for t, w, a in zip(sow, dps, g)]
    return week, "\n".join(rows) + "\n"


def gnss_text() -> tuple[int, str]:
    from navlab.preproc.rtklib import read_pos
    pos = read_pos(WALK / "gnss_1730_sf.pos.gz")
    keep = pos.select((pos.Q == 1) | (pos.Q == 2))
    week, sow = _sow(keep.sec, keep.frac)
    std_h = np.sqrt((keep.sd[:, 0] ** 2 + keep.sd[:, 1] ** 2) / 2)
    rows = ["gps_sow_s,lat_deg,lon_deg,height_m,std_h_m,vel_n_mps,vel_e_mps,vel_u_mps,"
            "std_vel_n_mps,std_vel_e_mps,std_vel_u_mps,fix"]
    for i in range(len(keep)):
        v, sv = keep.v_NEU[i], keep.sd_v[i]
        rows.append(f"{sow[i]:.3f},{keep.lat_deg[i]:.9f},{keep.lon_deg[i]:.9f},"
                    f"{keep.height[i]:.4f},{std_h[i]:.4f},{v[0]:.5f},{v[1]:.5f},{v[2]:.5f},"
                    f"{sv[0]:.5f},{sv[1]:.5f},{sv[2]:.5f},{int(keep.Q[i])}")
    return week, "\n".join(rows) + "\n"


def main() -> int:
    week_i, imu = imu_text()
    week_g, gnss = gnss_text()
    assert week_i == week_g, (week_i, week_g)
    _write_gz(HERE / "imu.csv.gz", imu)
    _write_gz(HERE / "gnss.csv.gz", gnss)
    print(f"GPS week {week_i}: imu.csv.gz {imu.count(chr(10)) - 1} rows, gnss.csv.gz "
          f"{gnss.count(chr(10)) - 1} rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
