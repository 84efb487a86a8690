"""The walk's NHC model from its own data (examples/walk/estimator.ini; docs/real-data.md).

    python benchmarks/walk_nhc.py [--keep DIR]

1. The NHC point: least squares of the smoothed body velocity against the body rates above
   1 m/s (``-v_y = omg_z l_x - omg_x l_z + c``; ``v_z = omg_y d + c'``, d = l_x + NHC_vertical_dx_m)
   on the run without NHC, once without outage and once with the GNSS withheld in the span of
   every scored outage window (24.75-84.75 s), fitted outside that span.
2. The NHC rate and std: with the GNSS withheld in that span, for each rate navlab-tune
   ``std_w_NHC_y std_w_NHC_z`` (from 0.26 m/s, the fit's residual), then the run at the estimates
   and its NHC verdict line (the lag-1 autocorrelation says whether the rate's innovations are
   white), and the profile of -ln L in each std (the likelihood is rugged at the 1-unit level as
   NHC epochs cross NHC_min_speed_mps, so the Hessian's interval may be undetermined: the range
   where -ln L is within 1.92 of its minimum is the 95 % profile interval).

No fix inside the scored windows enters any of it.  About 1 min CPU with a warm numba cache."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_walk import WALK, estimate, prepare, set_keys  # noqa: E402

SPAN = np.array([[24.75, 84.75]])        # every window of the peer's walk test lies inside
RATES = (1.0, 0.5)
START_STD = 0.26


def _mean_rates(wd: Path, t) -> np.ndarray:
    """The mean gyro rate [rad/s] (K, 3) over +-0.05 s around each time t (K,) [s]."""
    from navlab.sensors import files as SF
    imu = SF.read_sensor(wd / "data", "IMU")
    T = np.r_[2 * imu.tv[0] - imu.tv[1], imu.tv]
    cs = np.vstack([np.zeros(3), np.cumsum(imu.values["sav_delta_theta_gyro_m"], axis=0)])

    def at(x):
        return np.column_stack([np.interp(x, T, cs[:, i]) for i in range(3)])
    return (at(t + 0.05) - at(t - 0.05)) / 0.1


def fit_nhc_point(wd: Path, exclude=None) -> str:
    """The least-squares NHC point of a run's smoothed body velocity (module docstring)."""
    from navlab.core.results import load_results
    res = load_results(wd)
    t = np.asarray(res["KF_tv"])
    v = np.asarray(res["sav_v_EB_B_smooth"])
    w = _mean_rates(wd, t)
    m = np.linalg.norm(v, axis=1) > 1.0
    if exclude is not None:
        m &= ~((t >= exclude[0]) & (t <= exclude[1]))
    A = np.column_stack([w[m, 2], -w[m, 0], np.ones(m.sum())])
    (lx, lz, c), *_ = np.linalg.lstsq(A, -v[m, 1], rcond=None)
    r_y = -v[m, 1] - A @ np.array([lx, lz, c])
    B = np.column_stack([w[m, 1], np.ones(m.sum())])
    (d, c2), *_ = np.linalg.lstsq(B, v[m, 2], rcond=None)
    r_z = v[m, 2] - B @ np.array([d, c2])
    return (f"{m.sum()} KF steps: lateral point l_x {lx:.3f} m, l_z {lz:.3f} m (mean lateral "
            f"velocity {c:.3f} m/s), residual {math.sqrt(np.mean(r_y ** 2)):.3f} m/s RMS; vertical "
            f"zero at x {d:.3f} m from the IMU (NHC_vertical_dx_m {d - lx:.2f}), residual "
            f"{math.sqrt(np.mean(r_z ** 2)):.3f} m/s RMS")


def profile(wd: Path, est: tuple) -> str:
    """-ln L + 1.92 range of each NHC std around the estimate (the other at its estimate)."""
    from navlab.estimator.tune import Tuner
    tuner = Tuner(wd, ["std_w_NHC_y", "std_w_NHC_z"])
    base = np.log(np.asarray(est) / START_STD)
    grid = np.linspace(-0.5, 0.5, 41)
    out = []
    for i, name in enumerate(("std_w_NHC_y", "std_w_NHC_z")):
        nll = []
        for dx in grid:
            th = base.copy()
            th[i] += dx
            nll.append(tuner.evaluate(th).nll)
        nll = np.asarray(nll)
        inside = grid[nll <= nll.min() + 1.92]
        lo, hi = est[i] * math.exp(inside.min()), est[i] * math.exp(inside.max())
        out.append(f"{name} {lo:.3g}..{hi:.3g}")
    return ", ".join(out)


def main(argv=None) -> int:
    from navlab.estimator.tune import run_tune
    from navlab.preproc import outages as OU
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=Path, help="keep the working directories here")
    a = p.parse_args(argv)
    base = a.keep or Path(tempfile.mkdtemp(prefix="walk_nhc_"))
    for d in ("wd", "span"):
        if (base / d).exists():
            shutil.rmtree(base / d)
    wd = base / "wd"
    prepare(wd, WALK, {"use_NHC": 0})
    estimate(wd)
    print("NHC point, no outage:", fit_nhc_point(wd))
    OU.make_outage_workdir(wd, base / "span", SPAN)
    estimate(base / "span")
    print("NHC point, GNSS withheld in 24.75-84.75 s, fitted outside:",
          fit_nhc_point(base / "span", SPAN[0]))
    for rate in RATES:
        t = base / f"tune{rate:g}"
        if t.exists():
            shutil.rmtree(t)
        OU.make_outage_workdir(wd, t, SPAN)
        set_keys(t / "estimator.ini", {"use_NHC": 1, "NHC_rate_hz": rate,
                                       "std_w_NHC_y": START_STD, "std_w_NHC_z": START_STD})
        res, _ = run_tune(t, ["std_w_NHC_y", "std_w_NHC_z"], max_evals=100, quiet=True)
        est = tuple(float(q.values(s)[0]) for q, s in zip(res.params, res.scale))
        prof = profile(t, est)
        set_keys(t / "estimator.ini", {"std_w_NHC_y": f"{est[0]:.4g}",
                                       "std_w_NHC_z": f"{est[1]:.4g}"})
        _, lines = estimate(t)
        nhc = [ln for ln in lines if "consistency NHC" in ln]
        print(f"NHC_rate_hz {rate:g}: navlab-tune std_w_NHC_y {est[0]:.4g}, std_w_NHC_z "
              f"{est[1]:.4g} m/s (profile 95 %: {prof})")
        print("     ", *(nhc or ["no NHC verdict line"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
