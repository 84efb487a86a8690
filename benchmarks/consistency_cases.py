"""The consistency verdict over many seeds (docs/consistency.md "How well it works").

1. The guide's example (tests/data/legacy/workdir-2003: simulator and estimator with the same
   noise models), the initial error drawn from the estimator's P0 (navlab-batch's
   ``initial_error = drawn``), seeds 1..N: the verdict of every measurement and of the NEES.
2. The same with one sensor's white-noise std in estimator.ini only halved (R / 4) or doubled
   (R x 4), for posm, depthm, DVL and cmps: how often the sensor is called too optimistic /
   too pessimistic, and the suggested R factor (right: 4 and 0.25).
3. examples/walk with ``use_NHC`` 0 and 1: the verdict lines.

Prints tables (counts over the seeds, the factors' median and range).

    python benchmarks/consistency_cases.py [--seeds 10] [--dir DIR]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

#: sensor -> (estimator.ini white-noise keys, the simulator's std in those units)
WHITE = {"posm": (("std_w_posm_dp_x", "std_w_posm_dp_y"), 1.5),
         "depthm": (("std_w_depthm",), 0.02),
         "DVL": (("std_w_DVL_x", "std_w_DVL_y", "std_w_DVL_z"), 6e-3),
         "cmps": (("std_w_cmps_deg",), 0.01)}


def _simulated(folder: Path, seed: int) -> Path:
    from kf_helpers import example_workdir, set_key
    from navlab.batch.rundir import draw_initial_error
    from navlab.simulator.run import run_simulator
    wd = example_workdir(folder / f"seed{seed}")
    set_key(wd / "Simulator.ini", "random_seed", seed)
    for s in WHITE:
        set_key(wd / "cov_matrix.ini", f"{s}_was_used_for_init", 0)
    run_simulator(wd, quiet=True, plot=False)
    draw_initial_error(wd, seed)
    return wd


def _estimate(base: Path, dst: Path, keys: dict) -> dict:
    from kf_helpers import set_key
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    shutil.copytree(base, dst)
    shutil.rmtree(dst / "data" / "results" / "est", ignore_errors=True)
    for k, v in keys.items():
        set_key(dst / "Estimator.ini", k, v)
    run_estimator(dst, quiet=True, plot=False)
    meta = load_results(dst).meta["consistency"]
    shutil.rmtree(dst)
    return meta


def guide_example(folder: Path, seeds: int) -> None:
    verdicts = {s: Counter() for s in WHITE}
    nees = {(src, q): Counter() for src in ("KF_u", "smooth") for q in ("pos", "att")}
    wrong = {(s, f): (Counter(), [], []) for s in WHITE for f in (0.5, 2.0)}
    for seed in range(1, seeds + 1):
        base = _simulated(folder, seed)
        meta = _estimate(base, folder / "run", {})
        for s in WHITE:
            verdicts[s][meta["measurements"][s]["verdict"]] += 1
        for src, rec in meta["nees"].items():
            for q in ("pos", "att"):
                nees[(src, q)][rec[q]["verdict"]] += 1
        for (s, f), (count, factors, ratios) in wrong.items():
            keys, std = WHITE[s]
            m = _estimate(base, folder / "run", {k: std * f for k in keys})["measurements"][s]
            count[m["verdict"]] += 1
            factors.append(m["r_factor_mean"])
            ratios.append((m["r_factor_lo"], m["r_factor_hi"]))
        shutil.rmtree(base)
    print(f"\nguide example, true models, {seeds} seeds: verdict counts")
    for s, c in verdicts.items():
        print(f"  {s:7s} {dict(c)}")
    for (src, q), c in nees.items():
        print(f"  NEES {src} {q}: {dict(c)}")
    print("\none sensor's std in estimator.ini x f (R x f^2); the right R factor is 1/f^2")
    for (s, f), (c, factors, ratios) in wrong.items():
        a = np.array([np.nan if x is None else x for x in factors], dtype=float)
        r = np.array(ratios, dtype=float)
        right = 1 / f ** 2
        between = np.mean((r[:, 0] <= right) & (right <= r[:, 1]))
        worst = np.nanmax(np.maximum(a / right, right / a))
        print(f"  {s:7s} std x {f:g}: {dict(c)}; R factor median {np.nanmedian(a):.3g} "
              f"(range {np.nanmin(a):.3g} - {np.nanmax(a):.3g}; right {right:g}; worst x"
              f"{worst:.2f} off); the right factor inside the two bounding estimates in "
              f"{100 * between:.0f} % (bounds' medians {np.median(r[:, 0]):.3g} - "
              f"{np.median(r[:, 1]):.3g})")


def walk(folder: Path) -> None:
    from car_helpers import set_keys
    from navlab.estimator.init import get_sensor_values_for_init
    from navlab.estimator.run import run_estimator
    from navlab.preproc import importer as IM
    ex = ROOT / "examples" / "walk"
    for nhc in (0, 1):
        wd = folder / f"walk{nhc}"
        wd.mkdir()
        for n in ("preproc.ini", "estimator.ini", "cov_matrix.ini"):
            shutil.copy(ex / n, wd / n)
        IM.run_import(wd, ex / "imu_1730.csv.gz", ex / "gnss_1730_sf.pos.gz", quiet=True)
        get_sensor_values_for_init(wd, write=True)
        set_keys(wd / "estimator.ini", use_NHC=nhc)
        run_estimator(wd, quiet=True, plot=False)
        print(f"\nexamples/walk, use_NHC = {nhc}:")
        for line in (wd / "estimator_log.txt").read_text().splitlines():
            if "consistency " in line:
                print("  " + line)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--dir", type=Path, default=None)
    a = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="navlab-consistency-", dir=a.dir))
    try:
        guide_example(folder, a.seeds)
        walk(folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
