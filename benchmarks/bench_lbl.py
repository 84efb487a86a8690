"""Simulated AUV mission with LBL acoustic ranges (navlab/sensors/lbl.py): accuracy, consistency
and the innovation gate against wild ranges.

    python benchmarks/bench_lbl.py [--seeds 10] [--hours 1] [--keep DIR]

The mission (a trajrate.py written here): a lawn-mower survey at 2 m/s and 70 m depth, eight
800 m legs north-south 100 m apart joined by 180 deg turns of 50 m radius (1 h), inside four
transponders on the corners of a 1 km square at the seabed (100 m), at 60 N.  The template's
IMU (navlab-new sim: 1 deg/h gyro bias, 1 mg accelerometer bias, 10 Hz), depth 2 Hz, LBL one
range per second to the transponders in turn (10 % dropouts, 5 % wild ranges off by 20-40 m,
noise 0.1 m + 2e-4 x range, a 0.05 m range bias with 600 s correlation, transducer lever arm
0.5 m down); estimator.ini models the same and gates LBL at 99.99 %.  Cases: DVL + depth + LBL,
depth + LBL without DVL, and DVL + depth + a single beacon (the south-west transponder only)
with the template's compass (0.9 deg bias, 600 s) and without a heading reference; and the
same survey 1000 m deep with USBL fixes from a vessel 200 m off instead of LBL
(:func:`make_usbl_workdir`).

Per case, over the seeds: smoothed (and real-time) horizontal error RMS with the RMS of the
claimed horizontal std, the mean position NEES (3 dof; 3 expected) and the fraction of KF steps
whose seed-averaged NEES lies in the two-sided 95 % chi-square band, the wild ranges simulated,
the wild ones accepted (must be 0) and the good ones rejected.
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LAT0, LON0 = 60.0, 10.0
TRAJ = '''
import math

V, L, R = 2.0, 800.0, 50.0                 # speed [m/s], leg [m], turn radius [m]
W = V / R                                  # turn rate [rad/s]
T_LEG, T_TURN = L / V, math.pi / W


def trajrate(t, h):
    """Lawn-mower: legs of L metres joined by half turns of radius R, right then left."""
    k, s = divmod(t, T_LEG + T_TURN)
    r = 0.0
    if s >= T_LEG:
        r = W if int(k) % 2 == 0 else -W
    return (0.0, 0.0, r), (0.0, 0.0, 0.0)
'''


def _set(path, **kv):
    text = path.read_text()
    for k, v in kv.items():
        text, n = re.subn(rf"^{k}\s*=\s*[^%\n]*", f"{k} = {v} ", text, flags=re.M)
        if n != 1:
            raise KeyError(f"{k} not in {path.name}")
    path.write_text(text)


def _offset(north, east):
    """Latitude and longitude [deg] north/east metres from (LAT0, LON0) (spherical, 1e-3)."""
    dlat = math.degrees(north / 6.3615e6)
    return LAT0 + dlat, LON0 + math.degrees(east / 6.3946e6) / math.cos(math.radians(LAT0))


CORNERS = [(-500, -500), (500, -500), (500, 500), (-500, 500)]


def make_workdir(wd: Path, seed: int, dvl: bool, hours: float, corners=CORNERS,
                 cmps: bool = False) -> None:
    from navlab.templates import new_workdir
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(TRAJ)
    with open(wd / "LBL_transponders.txt", "w") as fh:
        fh.write("% number latitude_deg longitude_deg depth_m: a 1 km square at the seabed\n")
        for i, (n, e) in enumerate(corners, 1):
            la, lo = _offset(n, e)
            fh.write(f"{i} {la:.10f} {lo:.10f} 100\n")
    la, lo = _offset(-400.0, -400.0)
    init = dict(Latitude_deg=f"{la:.10f}", Longitude_deg=f"{lo:.10f}", z=70, yaw_deg=0,
                pitch_deg=0, roll_deg=0, v_EB_B_x=2, v_EB_B_y=0, v_EB_B_z=0)
    _set(wd / "simulator.ini", LBL_available=1, posm_available=0, cmps_available=int(cmps),
         DVL_available=int(dvl), sim_stoptime=3600.0 * hours, random_seed=seed, **init)
    acoustic = dict(std_w_LBL_m=0.1, std_w_LBL_rel=2e-4, std_Drho_LBL_bias=0.05,
                    T_Drho_LBL_bias=600, LBL_lever_arm_z=0.5)
    _set(wd / "LBL_sim.ini", LBL_wild_fraction=0.05, LBL_wild_size_m=20, LBL_dropout_prob=0.1,
         LBL_max_range_m=2000, **acoustic)
    _set(wd / "estimator.ini", innov_gate_LBL_pct=99.99, **acoustic, **init)


def make_usbl_workdir(wd: Path, seed: int, hours: float) -> None:
    """The same survey at 1000 m depth, DVL + depth + USBL fixes every 5 s from a vessel 200 m
    north of the vehicle (0.5 m + 0.3 % of the slant range per axis, 0.3 m bias over 300 s,
    10 % lost), no LBL; estimator.ini with the same model, the USBL gated at 99.99 %."""
    make_workdir(wd, seed, True, hours)
    _set(wd / "simulator.ini", LBL_available=0, USBL_available=1, z=1000)
    _set(wd / "USBL_sim.ini", USBL_vessel_north_m=200, USBL_dropout_prob=0.1, h_USBL=5)
    _set(wd / "estimator.ini", z=1000, std_w_USBL_m=0.5, std_w_USBL_rel=0.003,
         std_Dp_USBL_bias_x=0.3, std_Dp_USBL_bias_y=0.3, innov_gate_USBL_pct=99.99)


def run_case(wd: Path):
    from navlab.core.results import load_results
    from navlab.core.trueerrors import nees, run_errors
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    sim, est = load_results(wd, store="sim"), load_results(wd)
    if "LBL_tv" not in sim:                     # the USBL case
        out = {"n_ranges": len(sim["USBL_tv"]), "wild": 0, "wild_accepted": 0,
               "good_rejected": 0}
        for src in ("smooth", "KF_u"):
            r = run_errors(wd, src)
            out[src] = {"h": r.abs_err["h"], "std": r.std["h"],
                        "nees": nees(r.e[:, 0:3], r.P_pos), "t": r.t}
        return out
    tv = np.asarray(sim["LBL_tv"])
    wild = np.asarray(sim["LBL_wild"]) > 0
    rej = np.asarray(est["LBL_innov_rejected_tv"]) if "LBL_innov_rejected_tv" in est \
        else np.zeros(0)
    hit = lambda t, ts: bool(ts.size) and bool(np.min(np.abs(ts - t)) < 1e-6)  # noqa: E731
    out = {"n_ranges": tv.size, "wild": int(wild.sum()),
           "wild_accepted": int(sum(not hit(t, rej) for t in tv[wild])),
           "good_rejected": int(sum(not hit(t, tv[wild]) for t in rej))}
    for src in ("smooth", "KF_u"):
        r = run_errors(wd, src)
        out[src] = {"h": r.abs_err["h"], "std": r.std["h"],
                    "nees": nees(r.e[:, 0:3], r.P_pos), "t": r.t}
    return out


def summarise(name, runs):
    from scipy.stats import chi2
    S = len(runs)
    print(f"\n{name}: {S} seeds, {runs[0]['n_ranges']} ranges per run (first seed)")
    for src in ("smooth", "KF_u"):
        h = np.concatenate([r[src]["h"] for r in runs])
        s = np.concatenate([r[src]["std"] for r in runs])
        per = [math.sqrt(np.mean(r[src]["h"] ** 2)) for r in runs]
        n = min(len(r[src]["nees"]) for r in runs)
        avg = np.mean([r[src]["nees"][:n] for r in runs], axis=0)
        lo, hi = chi2.ppf([0.025, 0.975], 3 * S) / S
        inside = np.mean((avg >= lo) & (avg <= hi))
        print(f"  {src:6s}: horizontal error RMS {math.sqrt(np.mean(h ** 2)):.3f} m "
              f"(seeds {min(per):.3f}-{max(per):.3f}), claimed std RMS "
              f"{math.sqrt(np.mean(s ** 2)):.3f} m, max |error| {h.max():.2f} m; "
              f"mean NEES {np.mean(avg):.2f} (3), seed-averaged NEES in "
              f"[{lo:.2f}, {hi:.2f}] at {100 * inside:.0f} % of the KF steps")
    print(f"  wild ranges {sum(r['wild'] for r in runs)}, accepted "
          f"{sum(r['wild_accepted'] for r in runs)}, good ranges rejected "
          f"{sum(r['good_rejected'] for r in runs)} of "
          f"{sum(r['n_ranges'] - r['wild'] for r in runs)}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--keep", type=Path, default=None, help="keep the working directories here")
    a = ap.parse_args(argv)
    base = a.keep or Path(tempfile.mkdtemp(prefix="bench_lbl_"))
    try:
        cases = (("DVL + depth + LBL", True, CORNERS, False),
                 ("depth + LBL (no DVL)", False, CORNERS, False),
                 ("DVL + depth + compass + a single beacon (one corner)", True, CORNERS[:1], True),
                 ("DVL + depth + a single beacon, no compass", True, CORNERS[:1], False))
        for c, (name, dvl, corners, cmps) in enumerate(cases):
            runs, t0 = [], time.perf_counter()
            for seed in range(1, a.seeds + 1):
                wd = base / f"case{c}" / str(seed)
                shutil.rmtree(wd, ignore_errors=True)
                make_workdir(wd, seed, dvl, a.hours, corners, cmps)
                runs.append(run_case(wd))
            summarise(name, runs)
            print(f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
        runs = []
        for seed in range(1, a.seeds + 1):
            wd = base / "usbl" / str(seed)
            shutil.rmtree(wd, ignore_errors=True)
            make_usbl_workdir(wd, seed, a.hours)
            runs.append(run_case(wd))
        summarise("DVL + depth + USBL (1000 m deep, vessel 200 m off, a fix every 5 s)", runs)
    finally:
        if a.keep is None:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
