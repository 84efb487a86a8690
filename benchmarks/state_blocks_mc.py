"""The DVL calibration blocks over many seeds: are the smoothed estimates consistent?

navlab-new's simulation example (240 s, posm, depthm, DVL, cmps) with a DVL scale-factor error
and a mounting misalignment drawn per seed (DVL_sim.ini ``std_Dv_DVL_sf_* = --sf``,
``std_DVL_misalign_deg_* = --mis``), estimated with ``estimate_DVL_sf = 1`` and
``estimate_DVL_misalignment = 1`` and the same priors in estimator.ini.  Per state: the mean over
the seeds of the squared normalised error of the smoothed estimate, ``((est - true) / std)^2``
(1 for a consistent filter; the two-sided 95 % band of a mean of N chi-square(1) draws is
printed), the share of seeds inside 2 std, and the mean smoothed std against the prior (how
observable the state is on this trajectory).

    python benchmarks/state_blocks_mc.py [--seeds 20] [--sf 0.005] [--mis 0.5] [--dir DIR]
"""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
from scipy.stats import chi2


def _set(path: Path, **kv) -> None:
    lines = path.read_text().splitlines()
    keys = [ln.split("=")[0].strip() for ln in lines]
    out = [f"{k} = {kv[k]}" if k in kv else ln for k, ln in zip(keys, lines)]
    path.write_text("\n".join(out) + "\n")


def one_seed(folder: Path, seed: int, sf: float, mis_deg: float) -> tuple[np.ndarray, ...]:
    """(error (6,), smoothed std (6,)) of [sf x, y, z, misalignment x, y, z] of one seed."""
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    wd = folder / f"seed{seed}"
    new_workdir("sim", wd)
    sfk = {f"std_Dv_DVL_sf_{a}": sf for a in "xyz"}
    misk = {f"std_DVL_misalign_deg_{a}": mis_deg for a in "xyz"}
    _set(wd / "simulator.ini", random_seed=seed)
    _set(wd / "DVL_sim.ini", **sfk, **misk)
    _set(wd / "estimator.ini", estimate_DVL_sf=1, estimate_DVL_misalignment=1, **sfk, **misk)
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    est, sim = load_results(wd), load_results(wd, store="sim")
    err, std = [], []
    for state in ("Dv_DVL_sf", "DVL_misalign"):
        err.append(np.asarray(est[f"sav_{state}_smooth"])[0] - np.asarray(sim[state]))
        std.append(np.asarray(est[f"sav_std_{state}_smooth"])[0])
    shutil.rmtree(wd)
    return np.concatenate(err), np.concatenate(std)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--sf", type=float, default=0.005, help="scale-factor std [-]")
    ap.add_argument("--mis", type=float, default=0.5, help="misalignment std [deg]")
    ap.add_argument("--dir", type=Path, default=None)
    a = ap.parse_args(argv)
    folder = Path(a.dir or tempfile.mkdtemp(prefix="navlab_blocks_mc_"))
    folder.mkdir(parents=True, exist_ok=True)
    errs, stds = zip(*(one_seed(folder, s, a.sf, a.mis) for s in range(1, a.seeds + 1)))
    E, S = np.array(errs), np.array(stds)
    z2 = np.mean((E / S) ** 2, axis=0)
    inside = np.mean(np.abs(E) <= 2 * S, axis=0)
    N = a.seeds
    lo, hi = chi2.ppf(0.025, N) / N, chi2.ppf(0.975, N) / N
    prior = np.array([a.sf] * 3 + [math.radians(a.mis)] * 3)
    names = [f"DVL_sf {c}" for c in "xyz"] + [f"DVL_misalign {c}" for c in "xyz"]
    print(f"{N} seeds; mean squared normalised error, 95 % band [{lo:.2f}, {hi:.2f}]")
    print(f"{'state':16s} {'mean z^2':>9s} {'in 2 std':>9s} {'std/prior':>10s}")
    for j, n in enumerate(names):
        print(f"{n:16s} {z2[j]:9.2f} {100 * inside[j]:8.0f}% {np.mean(S[:, j]) / prior[j]:10.3f}")
    print(f"all six: mean z^2 {np.mean(z2):.2f} (band of 6 N draws "
          f"[{chi2.ppf(0.025, 6 * N) / (6 * N):.2f}, {chi2.ppf(0.975, 6 * N) / (6 * N):.2f}])")


if __name__ == "__main__":
    main()
