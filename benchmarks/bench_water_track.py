"""DVL water track + ocean current vs bottom track only: a lawn-mower survey over many seeds.

The case (docs/marine.md "Water track and current"): a 2 h lawn-mower survey at 3 knots
(1.54 m/s) at 50 m depth, 600 s legs north and south joined by 60 s turns of 180 deg (3 deg/s),
the lanes 59 m apart; a seabed plane sloping down northwards (120 m deep at the start,
0.065 m/m) and a DVL range of 100 m: the DVL has bottom lock on the southern half of every leg
and measures water track (``DVLwt``) on the northern half.  The ocean current is, per horizontal
component, a random constant of std 0.212 m/s (an rms speed of 0.3 m/s) plus a first-order
Markov part of std 0.03 m/s and 1 h correlation time (the estimator's one Markov block:
std 0.214 m/s, T 51 h, the same initial std and diffusion).  No position fix after the start; depth and compass throughout.  The
simulator's error models are the estimator's (IMU scale factors and the DVL scale factor off),
the initial error is drawn from the estimator's P0 (navlab-batch's ``initial_error = drawn``).
The IMU runs at ``--imu-hz`` (default 20 Hz: a 2 h run on 2 shared cores).

Per seed, the same data are estimated twice: with water track and ``estimate_current = 1``,
and with bottom track only (the water-track files removed).  Scored on the smoothed estimate:
the horizontal error's RMS and maximum as % of the distance travelled (and the smoother's
claimed std), the current's RMS error against the simulated truth, and the NEES of the
horizontal position (2 dof, its covariance block) and of the current (2 dof, its std) averaged
over the seeds at every 60 s, against the chi-square 95 % band of the seed average.

    python benchmarks/bench_water_track.py [--seeds 30] [--hours 2] [--imu-hz 20]
        [--imu nav|tactical] [--dir DIR]
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SPEED = 1.54          # m/s, 3 knots
LEG_S, TURN_S = 600.0, 60.0
DEPTH_M = 50.0
RANGE_M = 100.0
SEABED_M, SLOPE_N = 120.0, 0.065
#: the simulated current: a random constant of std CONST per component (0.3 m/s rms speed)
#: plus a first-order Markov part (std VAR, correlation time T_VAR); the estimator's one Markov
#: block has the total std and the correlation time that gives it the varying part's diffusion
#: (2 std^2 / T): its initial std and its growth match the truth's
CURRENT_CONST, CURRENT_VAR, CURRENT_T_VAR = 0.3 / math.sqrt(2.0), 0.03, 3600.0
CURRENT_STD = math.hypot(CURRENT_CONST, CURRENT_VAR)
CURRENT_T = CURRENT_T_VAR * (CURRENT_STD / CURRENT_VAR) ** 2
#: IMU classes (simulator and estimator alike): gyro angle random walk [rad/sqrt(s)], gyro bias
#: [rad/s], accelerometer velocity random walk [m/s^(3/2)], accelerometer bias [m/s^2]; bias
#: time constants 3600 s.  "nav": a navigation-grade survey INS (0.002 deg/sqrt(h), 0.01 deg/h,
#: 20 ug/sqrt(Hz), 50 ug); "tactical": the navlab-new template's IMU (1 deg/h, 1.1 mg)
IMUS = {"nav": (5.8e-7, 4.85e-8, 2.0e-4, 4.9e-4), "tactical": (2.91e-5, 4.85e-6, 9.81e-5, 0.011)}

TRAJRATE = f'''"""Lawn-mower survey (benchmarks/bench_water_track.py): {LEG_S:g} s legs north/south,
{TURN_S:g} s turns of 180 deg, alternately to starboard and to port, at constant speed."""

import math


def trajrate(t, h):
    p = {LEG_S + TURN_S!r}
    n = math.floor(t / p)
    r = t - n * p
    w = 0.0
    if r >= {LEG_S!r}:
        w = math.pi / {TURN_S!r} * (1.0 if n % 2 == 0 else -1.0)
    return (0.0, 0.0, w), (0.0, 0.0, 0.0)
'''


def _set(path: Path, key: str, value) -> None:
    """``key = value`` in the ini file ``path`` (appended when absent)."""
    lines, found = [], False
    for ln in path.read_text().splitlines():
        if ln.split("=")[0].strip() == key:
            ln, found = f"{key} = {value}", True
        lines.append(ln)
    if not found:
        lines.append(f"{key} = {value}")
    path.write_text("\n".join(lines) + "\n")


def make_workdir(wd: Path, seed: int, hours: float, imu_hz: float, imu: str = "nav") -> Path:
    """The case's working directory for ``seed`` (module docstring)."""
    from navlab.templates import new_workdir
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(TRAJRATE)
    h = 1.0 / imu_hz
    sim = {"sim_stoptime": hours * 3600.0, "h": h, "random_seed": seed, "posm_available": 0,
           "DVLwt_available": 1, "simulate_current": 1, "std_current": CURRENT_VAR,
           "T_current_s": CURRENT_T_VAR, "std_current_const": CURRENT_CONST, "h_current": 1,
           "z": DEPTH_M, "yaw_deg": 0, "pitch_deg": 0, "v_EB_B_x": SPEED,
           "skip_simulation_plot": 1}
    for k, v in sim.items():
        _set(wd / "simulator.ini", k, v)
    _set(wd / "IMU_sim.ini", "h_IMU", h)
    arw, bg, vrw, ba = IMUS[imu]
    for a in "xyz":
        for f in ("IMU_sim.ini", "estimator.ini"):
            for k, v in (("pd_mn_gyro", arw), ("std_Domg_gyro_bias", bg), ("pd_mn_acc", vrw),
                         ("std_Df_acc_bias", ba), ("T_Domg_gyro_bias", 3600),
                         ("T_Df_acc_bias", 3600)):
                _set(wd / f, f"{k}_{a}", v)
        _set(wd / "IMU_sim.ini", f"std_Domg_gyro_sf_{a}", 0)
        _set(wd / "IMU_sim.ini", f"std_Df_acc_sf_{a}", 0)
        _set(wd / "DVL_sim.ini", f"std_Dv_DVL_sf_{a}", 0)
    for k, v in {"DVL_max_altitude_m": RANGE_M, "DVL_seabed_depth_m": SEABED_M,
                 "DVL_seabed_slope_north": SLOPE_N}.items():
        _set(wd / "DVL_sim.ini", k, v)
    est = {"estimate_current": 1, "std_current": CURRENT_STD, "T_current_s": CURRENT_T,
           "z": DEPTH_M, "yaw_deg": 0, "pitch_deg": 0, "v_EB_B_x": SPEED,
           "skip_estimation_plot": 1}
    for k, v in est.items():
        _set(wd / "estimator.ini", k, v)
    for s in ("posm", "depthm", "DVL", "cmps"):
        _set(wd / "cov_matrix.ini", f"{s}_was_used_for_init", 0)
    return wd


def _bottom_only(wd: Path, dst: Path) -> Path:
    shutil.copytree(wd, dst)
    for name in ("DVLwt_tv.txt", "sav_v_WB_B_DVLwt_m.txt"):
        (dst / "data" / name).unlink()
    shutil.rmtree(dst / "data" / ".navlab-cache", ignore_errors=True)
    _set(dst / "estimator.ini", "estimate_current", 0)
    return dst


def _score(wd: Path, current: bool, every_s: float = 60.0) -> dict:
    from navlab.core.results import load_results
    from navlab.core.trueerrors import nees, run_errors
    e = run_errors(wd, "smooth")
    dist = SPEED * (e.t[-1] - e.t[0])
    h, sh = np.asarray(e.abs_err["h"]), np.asarray(e.std["h"])
    grid = np.arange(e.t[0], e.t[-1] + 1e-9, every_s)
    i = np.clip(np.searchsorted(e.t, grid), 0, e.t.size - 1)
    out = {"rms_pct": 100 * math.sqrt(np.mean(h ** 2)) / dist,
           "max_pct": 100 * np.max(h) / dist, "std_rms_pct": 100 * math.sqrt(np.mean(sh ** 2)) / dist,
           "nees_pos": nees(e.e[i, :2], e.P_pos[i][:, :2, :2])}
    if current:
        st, ss = load_results(wd), load_results(wd, store="sim")
        t = np.asarray(st["KF_tv"], float)
        c = np.asarray(st["sav_current_smooth"], float)
        sc = np.asarray(st["sav_std_current_smooth"], float)
        ct = np.asarray(ss["sav_current"], float)
        tv = np.asarray(ss["current_tv"], float)
        truth = np.column_stack([np.interp(t, tv, ct[:, j]) for j in range(2)])
        d = c - truth
        out["cur_rms"] = math.sqrt(np.mean(np.sum(d ** 2, axis=1)))
        out["cur_std_rms"] = math.sqrt(np.mean(np.sum(sc ** 2, axis=1)))
        j = np.clip(np.searchsorted(t, grid), 0, t.size - 1)
        out["nees_cur"] = np.sum((d[j] / sc[j]) ** 2, axis=1)
    return out


def _band(M: int, n: int) -> tuple[float, float]:
    from scipy.stats import chi2
    return chi2.ppf(0.025, M * n) / M, chi2.ppf(0.975, M * n) / M


def _nees_line(name: str, rows: list, n: int) -> str:
    a = np.array(rows)                       # seeds x times
    M = a.shape[0]
    lo, hi = _band(M, n)
    avg = a.mean(axis=0)
    inside = np.mean((avg >= lo) & (avg <= hi))
    return (f"{name}: seed-average NEES mean {avg.mean():.2f} (dof {n}; 95 % band of a "
            f"{M}-seed average {lo:.2f}..{hi:.2f}), {100 * inside:.0f} % of the 60 s samples "
            "inside")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--imu-hz", type=float, default=20.0)
    ap.add_argument("--imu", choices=sorted(IMUS), default="nav")
    ap.add_argument("--dir", type=Path, default=None)
    args = ap.parse_args(argv)
    from navlab.batch.rundir import draw_initial_error
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    top = args.dir or Path(tempfile.mkdtemp(prefix="bench_wt_"))
    wt, bt = [], []
    t0 = time.perf_counter()
    for seed in range(1, args.seeds + 1):
        wd = make_workdir(top / f"seed{seed}", seed, args.hours, args.imu_hz,
                          args.imu)
        run_simulator(wd, quiet=True, plot=False)
        draw_initial_error(wd, seed)
        bo = _bottom_only(wd, top / f"seed{seed}_bt")
        run_estimator(wd, quiet=True, plot=False)
        run_estimator(bo, quiet=True, plot=False)
        s = load_results(wd, store="sim")
        n_bt, n_wt = len(s["DVL_tv"]), len(s["DVLwt_tv"])
        wt.append(_score(wd, True))
        bt.append(_score(bo, False))
        print(f"seed {seed}: water track {n_wt / (n_bt + n_wt):.0%} of the DVL epochs; "
              f"horizontal RMS {wt[-1]['rms_pct']:.3f} % (max {wt[-1]['max_pct']:.3f} %, "
              f"claimed {wt[-1]['std_rms_pct']:.3f} %) vs bottom track only "
              f"{bt[-1]['rms_pct']:.3f} % (max {bt[-1]['max_pct']:.3f} %, claimed "
              f"{bt[-1]['std_rms_pct']:.3f} %); current RMS error {wt[-1]['cur_rms']:.4f} m/s "
              f"(claimed {wt[-1]['cur_std_rms']:.4f}) [{time.perf_counter() - t0:.0f} s]",
              flush=True)
        shutil.rmtree(bo)
        if args.dir is None:
            shutil.rmtree(wd)

    def stats(rows, key):
        a = np.array([r[key] for r in rows])
        return f"median {np.median(a):.3f}, max {np.max(a):.3f}"

    print(f"\n{args.seeds} seeds, {args.hours:g} h, {args.imu} IMU at {args.imu_hz:g} Hz, distance "
          f"{SPEED * args.hours * 3600 / 1000:.1f} km")
    for name, rows in (("water track + current", wt), ("bottom track only", bt)):
        print(f"{name}: horizontal RMS error % of distance {stats(rows, 'rms_pct')}; "
              f"max {stats(rows, 'max_pct')}; claimed std (RMS) {stats(rows, 'std_rms_pct')}")
    a = np.array([r["cur_rms"] for r in wt])
    print(f"current RMS error [m/s]: median {np.median(a):.4f}, max {np.max(a):.4f}, RMS over "
          f"seeds {math.sqrt(np.mean(a ** 2)):.4f}; claimed std (RMS) "
          f"{stats(wt, 'cur_std_rms')}")
    print(_nees_line("horizontal position NEES, water track", [r["nees_pos"] for r in wt], 2))
    print(_nees_line("horizontal position NEES, bottom only", [r["nees_pos"] for r in bt], 2))
    print(_nees_line("current NEES", [r["nees_cur"] for r in wt], 2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
