"""Validation of navlab-tune: coverage of its 95 % intervals over many seeds (docs/tuning.md).

Usage: python benchmarks/bench_tune.py [--seeds 20] [--hours 1] [--imu-hz 100] [--max-evals 100]
       [--workdir DIR] [--keep]

For each seed the guide's example trajectory (compiled Trajrate.m) is simulated for ``--hours``
with the sensor set of docs/performance.md (IMU 100 Hz, DVL 1 Hz, depth 1 Hz, compass 2 Hz,
position fix every 5 s; seed 1000 + i), estimator.ini's gyro white noise (``pd_mn_gyro``),
position-fix std (``std_w_posm_dp``) and DVL std (``std_w_DVL``) are set off the simulator's
values (IMU_sim.ini, posm_sim.ini, DVL_sim.ini) by the factors OFF, and navlab-tune estimates
them.  Printed: per seed the estimates, their intervals and whether each contains the
simulated value; then per parameter the coverage (how many intervals contain the truth; 95 %
nominal, 85-100 % expected for 20 seeds), the median error of ln(estimate) and the median
half-width of the interval in ln; the filter passes and the wall time per seed.
``--exact-model`` simulates without the IMU and DVL scale-factor errors that the estimator does
not model (UNMODELLED), so that the filter's model is exactly the simulator's.
"""

from __future__ import annotations

import argparse
import math
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

TRUE = {"pd_mn_gyro": 2.91e-5, "std_w_posm_dp": 1.5, "std_w_DVL": 6e-3}
OFF = {"pd_mn_gyro": 2.5, "std_w_posm_dp": 0.5, "std_w_DVL": 3.0}
AXES = {"pd_mn_gyro": "xyz", "std_w_posm_dp": "xy", "std_w_DVL": "xyz"}


#: the simulator's errors the estimator does not model in the guide's example (scale factors;
#: ``--exact-model`` sets them to zero so the filter's model is the simulator's)
UNMODELLED = (("IMU_sim.ini", "std_Domg_gyro_sf"), ("IMU_sim.ini", "std_Df_acc_sf"),
              ("DVL_sim.ini", "std_Dv_DVL_sf"))


def make_workdir(wd: Path, hours: float, imu_hz: float, seed: int,
                 exact: bool = False) -> float:
    """Simulate one run into ``wd`` (``exact``: without the unmodelled errors); returns the
    simulator's wall time [s]."""
    from kf_helpers import example_workdir, set_key
    from navlab.simulator.run import run_simulator
    example_workdir(wd)
    h = 1.0 / imu_hz
    for f, k, v in (("Simulator.ini", "sim_stoptime", 3600 * hours), ("Simulator.ini", "h", h),
                    ("Simulator.ini", "random_seed", seed),
                    ("Simulator.ini", "skip_simulation_plot", 1), ("IMU_sim.ini", "h_IMU", h),
                    ("DVL_sim.ini", "h_DVL", 1), ("depthm_sim.ini", "h_depthm", 1),
                    ("cmps_sim.ini", "h_cmps", 0.5), ("posm_sim.ini", "h_posm", 5),
                    ("Estimator.ini", "skip_estimation_plot", 1)):
        set_key(wd / f, k, v)
    for name, fac in OFF.items():
        for a in AXES[name]:
            set_key(wd / "Estimator.ini", f"{name}_{a}", TRUE[name] * fac)
    if exact:
        for f, k in UNMODELLED:
            for a in "xyz":
                set_key(wd / f, f"{k}_{a}", 0)
    t0 = time.perf_counter()
    run_simulator(wd, quiet=True, plot=False)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--imu-hz", type=float, default=100.0)
    ap.add_argument("--max-evals", type=int, default=100)
    ap.add_argument("--workdir", type=Path, default=None, help="folder for the runs (temporary)")
    ap.add_argument("--keep", action="store_true", help="keep the runs' working directories")
    ap.add_argument("--exact-model", action="store_true",
                    help="simulate without the IMU and DVL scale-factor errors the estimator "
                         "does not model")
    a = ap.parse_args()
    from navlab.estimator.tune import tune
    root = a.workdir or Path(tempfile.mkdtemp(prefix="navlab_bench_tune_"))
    root.mkdir(parents=True, exist_ok=True)
    names = list(TRUE)
    rows = []
    print(f"{a.seeds} seeds, {a.hours:g} h, IMU {a.imu_hz:g} Hz"
          + (", no scale-factor errors in the simulation" if a.exact_model else "")
          + "; start factors "
          + ", ".join(f"{k} x{v:g}" for k, v in OFF.items()))
    print("seed  " + "  ".join(f"{n:>34}" for n in names) + "  passes  tune s")
    for i in range(a.seeds):
        seed = 1000 + i + 1
        wd = root / f"seed{seed}"
        if wd.exists():
            shutil.rmtree(wd)
        make_workdir(wd, a.hours, a.imu_hz, seed, a.exact_model)
        t0 = time.perf_counter()
        res = tune(wd, names, max_evals=a.max_evals)
        wall = time.perf_counter() - t0
        row = {"seed": seed, "passes": res.n_evals, "wall": wall, "converged": res.converged}
        cells = []
        for p, s, ci in zip(res.params, res.scale, res.ci):
            truth, start = TRUE[p.name], p.start[0]
            lo, hi = start * ci[0], start * ci[1]
            inside = bool(lo <= truth <= hi)
            row[p.name] = (start * s, lo, hi, inside)
            cells.append(f"{start * s:9.4g} [{lo:9.4g}, {hi:9.4g}] {'in ' if inside else 'OUT'}")
        rows.append(row)
        print(f"{seed}  " + "  ".join(f"{c:>34}" for c in cells)
              + f"  {res.n_evals:6d}  {wall:6.1f}" + ("" if res.converged else "  (not converged)"),
              flush=True)
        if not a.keep:
            shutil.rmtree(wd)
    print()
    print(f"{'parameter':<15} {'true':>9} {'start':>9} {'coverage':>9} {'median |ln err|':>16} "
          f"{'median ci half-width (ln)':>26}")
    for n in names:
        cov = sum(r[n][3] for r in rows)
        err = statistics.median(abs(math.log(r[n][0] / TRUE[n])) for r in rows)
        hw = statistics.median(0.5 * math.log(r[n][2] / r[n][1]) for r in rows)
        print(f"{n:<15} {TRUE[n]:>9.4g} {TRUE[n] * OFF[n]:>9.4g} {cov:>4d}/{len(rows):<4d} "
              f"{err:>16.4f} {hw:>26.4f}")
    print(f"all three inside: {sum(all(r[n][3] for n in names) for r in rows)}/{len(rows)}; "
          f"converged {sum(r['converged'] for r in rows)}/{len(rows)}; filter passes median "
          f"{statistics.median(r['passes'] for r in rows):g}; tune wall time median "
          f"{statistics.median(r['wall'] for r in rows):.1f} s")
    if a.workdir is None and not a.keep:
        shutil.rmtree(root)


if __name__ == "__main__":
    main()
