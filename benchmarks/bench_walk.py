"""The walk example (examples/walk) end to end: import, navlab-init, the no-outage run with its
consistency verdict lines, and the peer's outage test (GNSS withheld in its windows of 15 / 30 /
60 s, scored against the withheld RTK fixes), real-time and smoothed, with the filter's own std.

    python benchmarks/bench_walk.py [--ini DIR] [--set key=value ...] [--keep DIR]
                                    [--lowpass HZ [HZ_VERTICAL]]

``--ini DIR`` takes the three ini files from DIR instead of examples/walk (to score a tuned
estimator.ini before shipping it); ``--set`` changes estimator.ini keys of the copy (to try one
change at a time); ``--lowpass`` imports the IMU samples low-passed first, as the peer program
reads them (its ``imu_1730_sf.csv``: a 4th-order Butterworth run forwards and backwards,
scipy.signal.filtfilt, so zero phase and no time lag; cut-off HZ for the gyros and the
horizontal accelerometers, HZ_VERTICAL for the sensor's z accelerometer; the peer's 10 / 5 Hz
are computed for 100 Hz, on this 152 Hz log they act at 15.2 / 7.6 Hz), written as an SI CSV.  Prints one line per window length and the verdict lines of every run.
docs/real-data.md "The walk" quotes its output."""

from __future__ import annotations

import argparse
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WALK = ROOT / "examples" / "walk"
INI = ("preproc.ini", "estimator.ini", "cov_matrix.ini")


def set_keys(path: Path, values: dict) -> None:
    """Replace the value text of estimator.ini keys (at most once each; a missing key is appended)."""
    s = path.read_text()
    for k, v in values.items():
        s, n = re.subn(rf"(?m)^({re.escape(k)}\s*=\s*)(\S+)", lambda m, v=v: m.group(1) + str(v), s)
        if n == 0:                                   # a key the file lacks (a default)
            s += f"\n{k} = {v}\n"
        elif n != 1:
            raise SystemExit(f"{path}: key {k} found {n} times")
    path.write_text(s)


def lowpassed_imu(dst: Path, cutoff: float, cutoff_vertical: float | None = None) -> Path:
    """The walk's IMU samples low-passed with zero phase (module docstring), as an SI CSV
    (navlab.preproc.imu_csv) at ``dst``; cut-offs [Hz] at the log's median sample rate."""
    from scipy.signal import butter, filtfilt
    from navlab.preproc import importer as IM
    imu = IM.read_imu(WALK / "imu_1730.csv.gz")
    t = (imu.sec - imu.sec[0]).astype(float) + imu.frac
    fs = 1.0 / float(np.median(np.diff(t)))

    def lp(x, fc):
        b, a = butter(4, fc / (0.5 * fs))
        return filtfilt(b, a, x, axis=0)
    omg, f = lp(imu.omg_S, cutoff), lp(imu.f_S, cutoff)
    f[:, 2] = lp(imu.f_S[:, 2], cutoff_vertical or cutoff)
    head = "t_gpst_unix_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,gyro_y_radps,gyro_z_radps"
    rows = np.column_stack([imu.sec.astype(float) + imu.frac, f, omg])
    np.savetxt(dst, rows, fmt=["%.6f"] + ["%.9g"] * 6, delimiter=",", header=head, comments="")
    return dst


def prepare(wd: Path, ini: Path, values: dict, pre: dict | None = None, imu: Path | None = None):
    """The example as a user runs it: the ini files, the import (of ``imu`` instead of the walk's
    IMU log when given), navlab-init --write."""
    from navlab.estimator.init import get_sensor_values_for_init
    from navlab.preproc import importer as IM
    wd.mkdir(parents=True)
    for n in INI:
        shutil.copy(ini / n, wd / n)
    if values:
        set_keys(wd / "estimator.ini", values)
    if pre:
        set_keys(wd / "preproc.ini", pre)
    r = IM.run_import(wd, imu or WALK / "imu_1730.csv.gz", WALK / "gnss_1730_sf.pos.gz",
                      quiet=True)
    get_sensor_values_for_init(wd, write=True)
    return r


def estimate(wd: Path):
    """navlab-est; the results and the run's consistency verdict lines."""
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    run_estimator(wd, quiet=True)
    log = (wd / "estimator_log.txt").read_text() if (wd / "estimator_log.txt").exists() else ""
    lines = [ln.strip() for ln in log.splitlines() if "consistency " in ln and ":" in ln]
    return load_results(wd), lines


def own_std(res, windows) -> float:
    """The filter's horizontal std [m], RMS over its KF steps inside the windows."""
    from navlab.preproc import outages as OU
    m = OU._in_windows(np.asarray(res["KF_tv"]), windows)
    return math.sqrt(np.mean(np.asarray(res["sav_std_north_KF_u"])[m] ** 2
                             + np.asarray(res["sav_std_east_KF_u"])[m] ** 2))


def own_std_smooth(res, windows) -> float:
    from navlab.preproc import outages as OU
    m = OU._in_windows(np.asarray(res["KF_tv"]), windows)
    return math.sqrt(np.mean(np.asarray(res["sav_std_north_smooth"])[m] ** 2
                             + np.asarray(res["sav_std_east_smooth"])[m] ** 2))


def main(argv=None) -> int:
    from navlab.preproc import outages as OU
    from navlab.preproc.rtklib import read_pos
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ini", type=Path, default=WALK)
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--pre", nargs="*", default=[], metavar="KEY=VALUE",
                   help="preproc.ini keys to change")
    p.add_argument("--keep", type=Path, help="keep the working directories here")
    p.add_argument("--lengths", type=int, nargs="*", default=[15, 30, 60])
    p.add_argument("--lowpass", type=float, nargs="+", metavar="HZ",
                   help="low-pass the IMU samples first (cut-off, and one for the vertical)")
    a = p.parse_args(argv)
    values = dict(kv.split("=", 1) for kv in a.set)
    base = a.keep or Path(tempfile.mkdtemp(prefix="bench_walk_"))
    wd = base / "wd"
    if wd.exists():
        shutil.rmtree(wd)
    imu = None
    if a.lowpass:
        base.mkdir(parents=True, exist_ok=True)
        imu = lowpassed_imu(base / "imu_lowpass.csv", *a.lowpass[:2])
    r = prepare(wd, a.ini, values, dict(kv.split("=", 1) for kv in a.pre), imu)
    res, lines = estimate(wd)
    print("no outage:", *lines, sep="\n  ")
    tg = read_pos(WALK / "gnss_1730_sf.pos.gz").t_after(int(r.start_time))
    print("L   real-time RMS  own std  ratio | smoothed RMS  own std  ratio | fixes")
    for L in a.lengths:
        windows = OU.peer_windows(tg[0], tg[-1], L, **OU.PEER_WALK)
        out = base / f"out{L}"
        if out.exists():
            shutil.rmtree(out)
        OU.make_outage_workdir(wd, out, windows)
        res, lines = estimate(out)
        k = OU.score_outages(res, wd, windows, "KF_u")
        s = OU.score_outages(res, wd, windows, "smooth")
        sk, ss = own_std(res, windows), own_std_smooth(res, windows)
        print(f"{L:<3d} {k.rms:10.3f} {sk:10.3f} {k.rms / sk:6.2f} | {s.rms:10.3f} {ss:8.3f} "
              f"{s.rms / ss:6.2f} | {s.n}")
        for ln in lines:
            print("     ", ln)
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
