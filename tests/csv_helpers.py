"""Sensor CSV logs in the style of real exports, written from a simulation's raw logs.

``navlab-sim --raw-logs`` (navlab.simulator.rawlogs) gives what the sensors log in HUGIN's text
formats, with the lever arms, misalignments and constant errors of preproc.ini applied in
reverse; :func:`write_csv_logs` rewrites them as an INS's and a DVL's CSV exports, each with its
own delimiter, header, units and time system:

* ``phins_imu.csv``: ``;``, a title line and a name line, date and time text (UTC), rates in
  deg/s (at the middle of each increment's interval) and m/s^2;
* ``phins_hrp.csv``: ``;``, UNIX time, heading/roll/pitch in degrees;
* ``rdi_dvl.csv``: ``,``, GPS week + seconds of week (GPST), bottom-track velocity in mm/s,
  the number of good beams and a figure of merit in mm/s, -32768 for no bottom lock;
* ``depth.txt``: tab separated, no header, milliseconds after the run start, depth [m];
* ``gnss.csv``: ``,``, UNIX time, latitude, longitude [deg] (the ship's fixes, wild points
  included).

:data:`CSV_KEYS` is the column map of preproc.ini for these files.
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import numpy as np

GPS_EPOCH_UNIX = 315964800
LEAP = 18

CSV_KEYS = dict(
    csv_IMU_file="logs/phins_imu.csv", csv_IMU_delimiter="';'", csv_IMU_header_lines=2,
    csv_IMU_time_columns="'Date, Time'", csv_IMU_time_format="'%d/%m/%Y %H:%M:%S.%f'",
    csv_IMU_gyro_columns="'Rot X (deg/s), Rot Y (deg/s), Rot Z (deg/s)'",
    csv_IMU_gyro_unit="deg/s", csv_IMU_acc_columns="'Acc X, Acc Y, Acc Z'",
    csv_IMU_acc_unit="m/s^2",
    csv_cmps_file="logs/phins_hrp.csv", csv_cmps_time_columns="Time", csv_cmps_column="Heading",
    csv_cmps_roll_column="Roll", csv_cmps_pitch_column="Pitch",
    csv_DVL_file="logs/rdi_dvl.csv", csv_DVL_time_columns="SOW", csv_DVL_time_system="gps_sow",
    csv_DVL_columns="'BtVel X, BtVel Y, BtVel Z'", csv_DVL_unit="mm/s",
    csv_DVL_status_column="'Good Beams'", csv_DVL_status_min=3, csv_DVL_fom_column="FOM",
    csv_DVL_fom_max_mps=0.05,
    csv_depthm_file="logs/depth.txt", csv_depthm_header_lines=0, csv_depthm_delimiter="tab",
    csv_depthm_time_columns=1, csv_depthm_time_system="relative", csv_depthm_time_unit="ms",
    csv_depthm_column=2,
    csv_posm_file="logs/gnss.csv", csv_posm_time_columns="time_unix",
    csv_posm_columns="'lat_deg, lon_deg'")


def make_csv_run(root: Path, *, stop=120.0, h_imu=0.01, seed=11, sim_keys=None):
    """Simulate (tests/test_preproc_run.py's trajectory and preproc.ini, IMU at ``h_imu``), write
    the raw logs, the HUGIN preproc working directory ``root/real`` and the CSV working directory
    ``root/csv`` (ini files + ``logs/`` + the column map); ``sim_keys``: {sim ini file: {key: value}} changed
    before the simulation.
    Returns (sim, raw, real, csv, info)."""
    import shutil

    from ini_helpers import set_keys
    from test_preproc_run import PREPROC, TRAJRATE

    from navlab.simulator.rawlogs import write_raw_logs
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    sim, raw, real, wd = root / "sim", root / "raw", root / "real", root / "csv"
    new_workdir("sim", sim)
    new_workdir("real", real)
    (sim / "trajrate.py").write_text(TRAJRATE)
    set_keys(sim / "simulator.ini", skip_simulation_plot=1, start_time_unix=1234567890,
             sim_stoptime=stop, random_seed=seed, z=100, raw_posm_wildpoint_fraction=0.05,
             h=h_imu)
    set_keys(sim / "IMU_sim.ini", h_IMU=h_imu)
    for name, kv in (sim_keys or {}).items():
        set_keys(sim / name, **kv)
    set_keys(sim / "posm_sim.ini", h_posm=1, std_w_posm_dp_x=0.5, std_w_posm_dp_y=0.5)
    set_keys(sim / "estimator.ini", z=100, std_w_posm_dp_x=0.5, std_w_posm_dp_y=0.5)
    set_keys(real / "preproc.ini", **PREPROC)
    shutil.copy(real / "preproc.ini", sim / "preproc.ini")
    res = run_simulator(sim, quiet=True, plot=False)
    write_raw_logs(sim, raw, res, file_length_s=60.0)
    for p in raw.iterdir():
        if not p.name.startswith("true_"):
            shutil.copy(p, real / "data" / p.name)
    wd.mkdir()
    for name in ("estimator.ini", "cov_matrix.ini"):
        shutil.copy(sim / name, real / name)
        shutil.copy(sim / name, wd / name)
    shutil.copy(real / "preproc.ini", wd / "preproc.ini")
    info = write_csv_logs(raw, wd / "logs", 1234567890)
    week = int((1234567890 + LEAP - GPS_EPOCH_UNIX) // 604800)
    set_keys(wd / "preproc.ini", **CSV_KEYS, csv_gps_week=week,
             csv_relative_time_origin_unix=1234567890)
    return sim, raw, real, wd, info


def _raw(raw_dir: Path, prefix: str) -> np.ndarray:
    files = sorted(raw_dir.glob(f"{prefix}*.txt"))
    return np.vstack([np.loadtxt(f, comments="%", ndmin=2) for f in files])


def _utc_text(t: float) -> tuple[str, str]:
    d = datetime.fromtimestamp(t, tz=timezone.utc)
    return d.strftime("%d/%m/%Y"), d.strftime("%H:%M:%S.%f")


def write_csv_logs(raw_dir, out_dir, start_unix: float, rng=None) -> dict:
    """Write the CSV logs of the module docstring from the raw logs in ``raw_dir``.  Returns
    {name: number of rows}; ``rdi_dvl.csv`` also gets a few 2-beam and high-FOM rows (``rng``)."""
    raw_dir, out_dir = Path(raw_dir), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(5) if rng is None else rng
    imu = _raw(raw_dir, "IMUInertialData")
    t, dth, dv = imu[:, 0], imu[:, 1:4], imu[:, 4:7]
    dt = np.diff(t, prepend=t[0] - np.median(np.diff(t)))
    mid = t - 0.5 * dt
    rows = ["PHINS export; IMU rates; ixblue-style", "Date;Time;Rot X (deg/s);Rot Y (deg/s);"
            "Rot Z (deg/s);Acc X;Acc Y;Acc Z"]
    for k in range(1, len(t)):          # the first increment's interval start is unknown
        d, h = _utc_text(mid[k])
        w = np.degrees(dth[k] / dt[k])
        f = dv[k] / dt[k]
        rows.append(f"{d};{h};{w[0]:.9f};{w[1]:.9f};{w[2]:.9f};{f[0]:.8f};{f[1]:.8f};"
                    f"{f[2]:.8f}")
    (out_dir / "phins_imu.csv").write_text("\n".join(rows) + "\n")
    counts = {"phins_imu.csv": len(rows) - 2}
    c = _raw(raw_dir, "CompassData")
    rows = ["Time;Heading;Roll;Pitch"] + [f"{r[0]:.6f};{r[1]:.6f};{r[2]:.6f};{r[3]:.6f}"
                                          for r in c]
    (out_dir / "phins_hrp.csv").write_text("\n".join(rows) + "\n")
    counts["phins_hrp.csv"] = len(c)
    v = _raw(raw_dir, "DVLData")
    gpst = v[:, 0] + LEAP - GPS_EPOCH_UNIX
    week = np.floor(gpst / 604800.0)
    sow = gpst - week * 604800.0
    beams = np.where(v[:, 4] == 1, 4, 0)
    fom = np.where(v[:, 4] == 1, 5.0, -32768)
    extra = rng.choice(np.flatnonzero(v[:, 4] == 1), 6, replace=False)
    beams[extra[:3]] = 2
    fom[extra[3:]] = 80.0
    rows = ["GPS Week,SOW,BtVel X,BtVel Y,BtVel Z,Good Beams,FOM"]
    for r, wk, s, b, fm in zip(v, week, sow, beams, fom):
        vel = r[1:4] * 1000 if r[4] == 1 else np.full(3, -32768.0)
        rows.append(f"{int(wk)},{s:.6f},{vel[0]:.3f},{vel[1]:.3f},{vel[2]:.3f},{b},{fm:.1f}")
    (out_dir / "rdi_dvl.csv").write_text("\n".join(rows) + "\n")
    counts["rdi_dvl.csv"] = len(v)
    z = _raw(raw_dir, "DepthData")
    rows = [f"{(r[0] - start_unix) * 1000:.3f}\t{r[1]:.5f}" for r in z]
    (out_dir / "depth.txt").write_text("\n".join(rows) + "\n")
    counts["depth.txt"] = len(z)
    p = np.loadtxt(raw_dir / "raw_posm.txt", comments="%", ndmin=2)
    rows = ["time_unix,lat_deg,lon_deg"] + [f"{r[0]:.6f},{r[1]:.10f},{r[2]:.10f}" for r in p]
    (out_dir / "gnss.csv").write_text("\n".join(rows) + "\n")
    counts["gnss.csv"] = len(p)
    return {"counts": counts, "dropped_DVL_times": v[extra, 0]}
