"""The walk's ZUPT: why its verdict read "too pessimistic" and the accelerometer model that fixes
it (examples/walk/estimator.ini; docs/real-data.md "The walk", docs/consistency.md).

    python benchmarks/walk_zupt.py [--keep DIR] [--max-evals N] [--rounds R]

Everything that chooses a value runs on the imported walk with the GNSS withheld in 24.75-84.75 s
(the span of every window the outage test scores; walk_gnss.py's ``span_of``), so no fix inside a
scored window enters it:

1. the walk's files before this model (ZUPT at every KF step, 10 Hz, one accelerometer density,
   the GNSS speed model of walk_gnss.py):
   the ZUPT verdict, and its NIS/d as ``std_w_ZUPT`` goes to 0 (the process noise walking needs
   dominates S at rest, whatever R);
2. what the data say the ZUPT's error is: the smoothed body velocity at the three stops of the
   run without the ZUPT (std_w_ZUPT 100 m/s), against its own std, and its autocorrelation at
   0.5 / 1 / 2 s (the hand's sway at rest);
3. the ZUPT decimated (estimator.ini ``ZUPT_rate_hz`` 1 and 0.5) with one accelerometer density:
   at 1 Hz still correlated, at 0.5 Hz "consistent" only inside the wide band of 16 events;
4. the accelerometer density that grows with the speed (estimator.ini ``pd_mn_acc_per_speed``)
   and the ZUPT at 0.5 Hz: ``navlab-tune pd_mn_acc pd_mn_acc_per_speed std_Df_acc_bias
   pd_mn_gyro std_w_ZUPT``, then the GNSS speed model (walk_gnss.py step 3: Nelder-Mead of -ln L
   on the six preproc.ini values) with that IMU model, alternated ``--rounds`` times (the two
   models share the innovations: the IMU's walking noise and the GNSS's speed term trade off);
5. the verdict lines of the run without outage with the result.

About 2-3 min CPU with a warm numba cache.  The outage figures: ``bench_walk.py`` with the
result's estimator.ini (and ``--pre`` for the preproc.ini values)."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_walk import WALK, prepare, set_keys  # noqa: E402
from walk_gnss import SPEED_KEYS, fit_speed_model, nll, run, span_of  # noqa: E402

STOPS = ((0.97, 3.75), (5.25, 10.75), (115.7, 133.0))   # s: ZUPT_intervals.txt of the import
NAMES = ("posm", "depthm", "velm", "ZUPT", "ZARU", "NHC")
#: the GNSS speed model before (walk_gnss.py's, fitted with one accelerometer density; preproc.ini)
OLD_GNSS = {"std_w_GPS_fxd_x": 0.00123, "std_w_GPS_fxd_y": 0.00123, "std_w_GNSS_pos_per_speed_s":
            0.00915, "GNSS_vel_qlty2std_fctr": 0.157, "std_w_GNSS_vel_per_speed": 0.0398,
            "std_w_GNSS_height_fxd": 0.00254, "std_w_GNSS_height_per_speed_s": 0.0242}
IMU_KEYS = ["pd_mn_acc", "pd_mn_acc_per_speed", "std_Df_acc_bias", "pd_mn_gyro", "std_w_ZUPT"]


def verdicts(res) -> str:
    """One compact line: each measurement's verdict / NIS/d / largest lag-1 / events."""
    c = res.meta["consistency"]["measurements"]
    return "; ".join(f"{n} {c[n]['verdict']} {c[n]['nis_ratio']:.2f} lag-1 "
                     f"{max(abs(x) for x in c[n]['lag1']):.2f} ({c[n]['n_events']})" for n in NAMES)


def trial(src: Path, dst: Path, est: dict):
    """navlab-est on a copy of ``src`` with the estimator.ini keys ``est``."""
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("results"))
    set_keys(dst / "estimator.ini", est)
    res, _ = run(dst)
    return res


def stop_velocity(res) -> None:
    """Step 2: the smoothed body velocity at the stops."""
    t = np.asarray(res["KF_tv"])
    v = np.asarray(res["sav_v_EB_B_smooth"])
    s = np.asarray(res["sav_std_v_EB_B_smooth"])
    for a, b in STOPS:
        m = (t >= a) & (t <= b)
        x = v[m] - v[m].mean(0)
        dt = float(np.median(np.diff(t[m])))
        ac = [[float(np.dot(x[:-k, c], x[k:, c]) / np.dot(x[:, c], x[:, c])) for c in range(3)]
              for k in (int(round(L / dt)) for L in (0.5, 1.0, 2.0))]
        print(f"  {a:g}-{b:g} s: RMS {np.round(1e3 * np.sqrt((v[m] ** 2).mean(0)), 1).tolist()} "
              f"mm/s (x y z), own std {np.round(1e3 * np.sqrt((s[m] ** 2).mean(0)), 1).tolist()}"
              f" mm/s, autocorrelation at 0.5/1/2 s "
              f"{[round(max(r, key=abs), 2) for r in ac]}")


def tune_imu(span: Path, max_evals: int) -> dict:
    """navlab-tune IMU_KEYS on ``span`` (written into its estimator.ini); the estimates."""
    from navlab.estimator.tune import run_tune
    r, text = run_tune(span, IMU_KEYS, max_evals=max_evals, write=True, quiet=True)
    print("  " + "\n  ".join(ln for ln in text.splitlines()[:len(IMU_KEYS) + 4] if ln.strip()))
    from navlab.core.ini import read_ini
    ent = read_ini(span / "estimator.ini").entries
    keys = [k for k in ent if any(k == n or k.startswith(n + "_") and k[-2:] in ("_x", "_y", "_z")
                                  for n in IMU_KEYS)]
    return {k: ent[k].value for k in keys}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=Path, help="keep the working directories here")
    p.add_argument("--max-evals", type=int, default=250)
    p.add_argument("--rounds", type=int, default=2)
    a = p.parse_args(argv)
    base = a.keep or Path(tempfile.mkdtemp(prefix="walk_zupt_"))
    base.mkdir(parents=True, exist_ok=True)
    wd = base / "wd"
    if wd.exists():
        shutil.rmtree(wd)
    old = {"ZUPT_rate_hz": 0, "pd_mn_acc_per_speed": 0, "std_w_ZUPT": 0.001245, "std_Df_acc_bias_x":
           0.06346, "std_Df_acc_bias_y": 0.06346, "std_Df_acc_bias_z": 0.06346,
           **{f"pd_mn_acc_{c}": 0.004928 for c in "xyz"},
           **{f"pd_mn_gyro_{c}": 0.001011 for c in "xyz"}}
    prepare(wd, WALK, old, OLD_GNSS)
    span = span_of(wd, base / "span")
    print("1. one accelerometer density (4.93e-3 m/s^(3/2)), the ZUPT at every KF step:")
    for sz in (0.001245, 3e-4, 1e-5):
        res = trial(span, base / "t", {"std_w_ZUPT": sz})
        c = res.meta["consistency"]["measurements"]["ZUPT"]
        print(f"  std_w_ZUPT {sz:g} m/s: ZUPT {c['verdict']}, NIS/d {c['nis_ratio']:.2f}")
    print("2. the run without the ZUPT (std_w_ZUPT 100 m/s), no outage: smoothed v_EB_B at the "
          "stops")
    stop_velocity(trial(wd, base / "t", {"std_w_ZUPT": 100.0}))
    print("3. the ZUPT decimated, one accelerometer density:")
    for r in (1.0, 0.5):
        print(f"  ZUPT_rate_hz {r:g}: " + verdicts(trial(span, base / "t", {"ZUPT_rate_hz": r})))
    print("4. the speed-dependent density, the ZUPT at 0.5 Hz, alternated with the GNSS model:")
    set_keys(span / "estimator.ini", {"ZUPT_rate_hz": 0.5, "pd_mn_acc_per_speed": 3.8e-3,
                                      **{f"pd_mn_acc_{c}": 7e-4 for c in "xyz"}})
    speed = {}
    for k in range(a.rounds):
        print(f"  round {k + 1}: navlab-tune {' '.join(IMU_KEYS)}")
        est = tune_imu(span, a.max_evals)
        print(f"  round {k + 1}: the GNSS speed model (preproc.ini)")
        from navlab.core.config import PreprocConfig, load_config
        pc = load_config(PreprocConfig, span)
        speed = fit_speed_model(span, a.max_evals, start=[getattr(pc, k) for k in SPEED_KEYS]
                                if not speed else [speed[k] for k in SPEED_KEYS])
        speed["std_w_GPS_fxd_y"] = speed["std_w_GPS_fxd_x"]
        set_keys(span / "preproc.ini", speed)
        print("  " + json.dumps(speed))
    print(f"  -ln L {nll(span):.1f}")
    print("  estimator.ini: " + json.dumps(est))
    print("5. the verdict lines without outage with these models:")
    full = base / "full"
    if full.exists():
        shutil.rmtree(full)
    prepare(full, WALK, {**est, "ZUPT_rate_hz": 0.5}, speed)
    _, lines = run(full)
    print("  " + "\n  ".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
