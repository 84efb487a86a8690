"""Simulated DVL calibration with navlab-calib (docs/marine.md "Calibration (navlab-calib)").

A 1 h lawn-mower mission (2 m/s legs of 300 s, 180 deg turns at 3 deg/s, a sway velocity of
+-0.3 m/s and a heave velocity of +-0.15 m/s so that every misalignment axis is seen) with the
DVL's scale factor 1.005 (``DVL_sf_known_* = 0.005``) and misalignment (0.5, 0.3, 1.0) deg
(``DVL_misalign_known_deg_*``), position fixes every 60 s (1 m std), depth, compass.  For each
seed: navlab-calib's library function (``DVL_sf`` with one common component and
``DVL_misalign``; ``--lever`` adds ``DVL_lever``, whose truth is 0) and the error of each
component against the simulator's truth in units of its smoothed std (navlab-calib's result,
its second pass, and its first pass: the extended filter alone); the NEES of the calibrated
states (their smoothed covariance at the last step).

Then a second mission (another seed, no position fixes: DVL + depth + compass) is estimated
twice: with the DVL data as simulated, and with the DVL data compensated by the preproc.ini lines
of the first seed's calibration (``navlab.preproc.leverarms.compensate_DVL``, the function
navlab-preproc applies when it imports DVL data).  Printed: final and RMS horizontal error of
the real-time and smoothed estimates [m and % of distance], before and after.

An independent reference for the misalignment about y, per seed (:func:`reference_misalign_y`):
the pitch misalignment ``e_y`` shows in the DVL's z row as ``e_y v_x`` (a constant at the
mission's constant 2 m/s), which only the Markov z bias of the DVL can mimic; the exact
generalised least-squares estimate of ``e_y`` from that channel alone (the simulator's own
bias and white-noise series of the seed, the true ``v_x``, the DVL_sim.ini model, the
estimator.ini prior), written without any of navlab's filter code, gives per seed the error
and std that any filter of that model can reach.  ``--reference-seeds N`` draws the same DVL
error series for N seeds (the simulator's DVL stream, checked against the first seed's store)
without running the estimator, and prints the reference's error/std per block of ``--seeds``
seeds: how unusual the benchmark's own block of seeds is.

Usage::

    python benchmarks/bench_calib.py [--seeds 20] [--first-seed 1] [--hours 1] [--lever]
                                     [--reference-seeds N] [--keep DIR]
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

TRAJRATE = '''"""Lawn mower: legs of 300 s, 180 deg turns of 60 s alternating, sway and heave."""
import math


def trajrate(t, h):
    n = int(t // 360.0)
    turn = (t - 360.0 * n) >= 300.0
    r = math.radians(3.0) * (1.0 if n % 2 == 0 else -1.0) if turn else 0.0
    ay = 0.3 * 2 * math.pi / 720.0 * math.cos(2 * math.pi * t / 720.0)
    az = 0.15 * 2 * math.pi / 300.0 * math.cos(2 * math.pi * t / 300.0)
    return (0.0, 0.0, r), (0.0, ay, az)
'''

SF = 0.005
MIS_DEG = (0.5, 0.3, 1.0)


def _set(path: Path, **values) -> None:
    from navlab.core.ini import update_values
    update_values(path, {k: repr(float(v)) if not isinstance(v, int) else str(v)
                         for k, v in values.items()}, backup=False)


def make_mission(wd: Path, seed: int, *, hours: float = 1.0, fix_every: float | None = 60.0,
                 known: bool = True) -> None:
    """Simulate the mission into ``wd`` (module docstring); ``fix_every`` None: no posm."""
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    if wd.exists():
        shutil.rmtree(wd)
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(TRAJRATE)
    _set(wd / "simulator.ini", sim_stoptime=3600.0 * hours, random_seed=seed,
         skip_simulation_plot=1, h=0.1, posm_available=int(fix_every is not None), yaw_deg=0.0)
    _set(wd / "DVL_sim.ini", **{f"std_Dv_DVL_sf_{a}": 0.0 for a in "xyz"},
         **({f"DVL_sf_known_{a}": SF for a in "xyz"} if known else {}),
         **({f"DVL_misalign_known_deg_{a}": m for a, m in zip("xyz", MIS_DEG)} if known else {}))
    if fix_every is not None:
        _set(wd / "posm_sim.ini", h_posm=fix_every, std_w_posm_dp_x=1.0, std_w_posm_dp_y=1.0,
             std_Dp_posm_bias_x=0.0, std_Dp_posm_bias_y=0.0)
    _set(wd / "estimator.ini", skip_estimation_plot=1, make_smoothed_estimates=1, yaw_deg=0.0,
         std_w_posm_dp_x=1.0, std_w_posm_dp_y=1.0, std_Dp_posm_bias_x=0.01,
         std_Dp_posm_bias_y=0.01, DVL_sf_components=1)
    _set(wd / "cov_matrix.ini", posm_was_used_for_init=int(fix_every is not None))
    run_simulator(wd, quiet=True, plot=False)


def truth_values(wd: Path, groups) -> np.ndarray:
    """The simulated truth of the calibrated components (SI), in the order of run_calib's."""
    from navlab.core.results import load_results
    sim = load_results(wd, "sim")
    out = []
    for g in groups:
        if g == "DVL_sf":
            out.append([float(np.asarray(sim["Dv_DVL_sf"]).ravel()[0])])
        elif g == "DVL_misalign":
            out.append(np.asarray(sim["DVL_misalign"], float).ravel())
        else:
            out.append(np.zeros(3))                # the simulated DVL is at the IMU
    return np.concatenate(out)


def horizontal_errors(wd: Path) -> dict:
    """Horizontal error [m] of KF_u and smooth against the truth: final and RMS, and the
    claimed std of the final one."""
    from navlab.core.trueerrors import run_errors
    out = {}
    for src in ("KF_u", "smooth"):
        e = run_errors(wd, src)
        h = np.asarray(e.abs_err["h"], float)
        out[src] = (float(h[-1]), float(np.sqrt(np.mean(h ** 2))), float(e.std["h"][-1]))
    return out


def distance(wd: Path) -> float:
    from navlab.core.results import load_results
    sim = load_results(wd, "sim")
    v = np.asarray(sim["v_EB_L"], float)
    t = np.asarray(sim["t"], float)
    return float(np.sum(np.hypot(v[1:, 0], v[1:, 1]) * np.diff(t)))


def _dvl_z_model(wd: Path) -> tuple[float, float, float, float]:
    """(bias std [m/s], bias T [s], white std [m/s]) of the DVL's z axis (DVL_sim.ini) and the
    prior std of the misalignment about y [rad] (estimator.ini)."""
    from navlab.sensors.configs import load_estimator_config, load_simulator_configs
    d = load_simulator_configs(wd).DVL
    est = load_estimator_config(wd)
    return (float(d.std_Dv_DVL_bias_z), float(d.T_Dv_DVL_bias_z), float(d.std_w_DVL_z),
            math.radians(float(est.std_DVL_misalign_deg_y)))


def gls_misalign_y(tv, v_x, y, std_b: float, T: float, std_w: float,
                   std_prior: float) -> tuple[float, float]:
    """Exact linear estimate of ``e_y`` [rad] from ``y_k = v_x,k e_y + b_k + w_k`` at the DVL
    epochs ``tv`` (K,) [s]: ``b`` a stationary first-order Markov process (std ``std_b`` [m/s],
    time constant ``T`` [s]), ``w`` white (``std_w``), prior ``e_y ~ N(0, std_prior^2)``.
    Covariance ``C = std_b^2 exp(-|t_i - t_j| / T) + std_w^2 I``; returns (estimate, std) =
    ``(h' C^-1 y / I, I^-1/2)``, ``I = h' C^-1 h + std_prior^-2``.  Fed ``y = b + w`` (the
    errors alone; the estimate of a linear model is linear) it is the estimation error."""
    from scipy.linalg import cho_factor, cho_solve
    tv = np.asarray(tv, float)
    C = std_b ** 2 * np.exp(-np.abs(tv[:, None] - tv[None, :]) / T)
    C[np.diag_indices_from(C)] += std_w ** 2
    c = cho_factor(C, lower=True, overwrite_a=True)
    h = np.asarray(v_x, float)
    info = float(h @ cho_solve(c, h)) + std_prior ** -2
    return float(h @ cho_solve(c, np.asarray(y, float))) / info, info ** -0.5


def _true_v_x(sim) -> np.ndarray:
    t, tv = np.asarray(sim["t"], float), np.asarray(sim["DVL_tv"], float)
    return np.asarray(sim["v_EB_B"], float)[np.searchsorted(t, tv - 1e-9), 0]


def reference_misalign_y(wd: Path) -> tuple[float, float]:
    """(error, std) [rad] of :func:`gls_misalign_y` on the simulated mission ``wd``: its DVL z
    bias and white-noise series (sim store ``sav_Dv_DVL_bias``, ``sav_w_DVL``) and true
    ``v_x``."""
    from navlab.core.results import load_results
    sim = load_results(wd, "sim")
    y = np.asarray(sim["sav_Dv_DVL_bias"], float)[:, 2] + np.asarray(sim["sav_w_DVL"], float)[:, 2]
    return gls_misalign_y(sim["DVL_tv"], _true_v_x(sim), y, *_dvl_z_model(wd))


def reference_population(wd: Path, seeds, block: int) -> None:
    """:func:`gls_misalign_y`'s error/std over ``seeds`` without running the estimator: the
    simulator's DVL error stream of each seed (``sensor_generators``, ``simulate_aiding_errors``
    with mission ``wd``'s DVL_sim.ini; its trajectory, the same for every seed), checked against
    ``wd``'s own store; printed per block of ``block`` seeds."""
    from navlab.core.results import load_results
    from navlab.sensors.configs import load_simulator_configs
    from navlab.sensors.dvl import DVL
    from navlab.simulator import sensors as S
    from navlab.simulator.run import sensor_generators
    cfg = load_simulator_configs(wd).DVL
    sim = load_results(wd, "sim")
    tv, v_x = np.asarray(sim["DVL_tv"], float), _true_v_x(sim)
    model = _dvl_z_model(wd)
    p = DVL.sim_errors(cfg)
    q = S.ErrorModel.constant(len(tv), *DVL.sim_model(cfg, None))

    def draw(seed):
        return S.simulate_aiding_errors(tv, q, p["std_const"], sensor_generators(seed)["DVL"],
                                        std_sf=p["std_sf"], std_misalign=p["std_misalign"],
                                        known_sf=p["known_sf"], known_misalign=p["known_misalign"])
    own = int(load_simulator_configs(wd).simulator.random_seed)
    if not np.array_equal(draw(own).bias, np.asarray(sim["sav_Dv_DVL_bias"], float)):
        raise RuntimeError("the DVL error stream drawn here is not the simulator's")
    z = []
    for seed in seeds:
        e = draw(seed)
        x, s = gls_misalign_y(tv, v_x, e.bias[:, 2] + e.white[:, 2], *model)
        z.append(x / s)
    z = np.array(z)
    blocks = [z[i:i + block] for i in range(0, len(z) - block + 1, block)]
    print(f"reference (GLS of the DVL z channel) over seeds {seeds[0]}-{seeds[-1]}: RMS error/std "
          f"{np.sqrt(np.mean(z ** 2)):.2f}, within 2 std {np.mean(np.abs(z) <= 2):.3f}; per block of "
          f"{block} seeds RMS " + " ".join(f"{np.sqrt(np.mean(b ** 2)):.2f}" for b in blocks))


def compensate_mission(wd: Path, lines: dict) -> None:
    """Apply preproc.ini ``lines`` to the DVL data of ``wd`` as navlab-preproc does."""
    from navlab.core.rotation import zyx2R
    from navlab.preproc import leverarms as LA
    from navlab.sensors.files import read_sensor, write_sensor
    dd = wd / "data"
    dvl = read_sensor(dd, "DVL")
    imu = read_sensor(dd, "IMU")
    tv = np.asarray(dvl.tv, float)
    v_S = np.asarray(dvl.values["sav_v_EB_B_DVL_m"], float)
    R_BS = zyx2R(*(math.radians(lines.get(f"DVL_{a}_deg", 0.0)) for a in ("yaw", "pitch", "roll")))
    sf = np.array([lines.get(f"DVL_sf_{a}", 0.0) for a in "xyz"])
    l = np.array([lines.get(f"p_Bref_BDVL_B{a}", 0.0) for a in "xyz"])
    omg = LA.gyro_rate_at(np.asarray(imu.tv, float),
                          np.asarray(imu.values["sav_delta_theta_gyro_m"], float), tv)
    write_sensor(dd, "DVL", tv, sav_v_EB_B_DVL_m=LA.compensate_DVL(v_S, R_BS, omg, l, sf))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=1, help="seeds 1000 + first-seed ...")
    p.add_argument("--reference-seeds", type=int, default=0, metavar="N",
                   help="also the misalignment-y reference alone over N seeds from 1001")
    p.add_argument("--hours", type=float, default=1.0)
    p.add_argument("--lever", action="store_true", help="also calibrate DVL_lever")
    p.add_argument("--keep", metavar="DIR")
    args = p.parse_args(argv)
    from navlab.estimator.calib import run_calib
    from navlab.estimator.run import run_estimator
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="calib-"))
    root.mkdir(parents=True, exist_ok=True)
    groups = ("DVL_sf", "DVL_misalign") + (("DVL_lever",) if args.lever else ())
    z_all, z_first, nees, z_ref, first_lines = [], [], [], [], None
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for seed in seeds:
        wd = root / f"cal{seed:02d}"
        make_mission(wd, 1000 + seed, hours=args.hours)
        r = run_calib(wd, groups, quiet=True, plot=seed == 1)
        x = np.array([v.value for v in r.values])
        s = np.array([v.std for v in r.values])
        e = x - truth_values(wd, groups)
        z_all.append(e / s)
        if r.first_pass:
            z_first.append((np.array([v.value for v in r.first_pass]) - (x - e)) / s)
        nees.append(float(e @ np.linalg.solve(r.cov, e)))
        ref_e, ref_s = reference_misalign_y(wd)
        iy = [f"{v.group}.{v.axis}" for v in r.values].index("DVL_misalign.y")
        z_ref.append((ref_e / ref_s, e[iy] / s[iy], (e[iy] - ref_e) / ref_s, s[iy] / ref_s))
        if first_lines is None:
            first_lines = r.preproc
            print(r.report)
        print(f"seed {seed:2d}: " + "  ".join(
            f"{v.group}.{v.axis} {v.value * v.display_scale:.4g}+-{v.std * v.display_scale:.2g}"
            f" (err/std {z:+.2f})" for v, z in zip(r.values, e / s))
            + f"  NEES {nees[-1]:.2f}  reference misalign y err/std {z_ref[-1][0]:+.2f} (navlab "
            f"- reference {z_ref[-1][2]:+.2f} std)", flush=True)
        if not args.keep and seed > seeds[0]:
            shutil.rmtree(wd, ignore_errors=True)
    names = [f"{v.group}.{v.axis}" for v in r.values]
    for label, z in (("", z_all), (" (first pass: the extended filter alone)", z_first)):
        if z:
            _z_summary(np.array(z), names, label)
    zr = np.array(z_ref)
    print(f"misalignment y: independent reference (GLS of the DVL z channel, module docstring) "
          f"RMS error/std {np.sqrt(np.mean(zr[:, 0] ** 2)):.2f}, within 2 std "
          f"{np.mean(np.abs(zr[:, 0]) <= 2):.2f}; navlab {np.sqrt(np.mean(zr[:, 1] ** 2)):.2f}, "
          f"{np.mean(np.abs(zr[:, 1]) <= 2):.2f}; navlab - reference RMS "
          f"{np.sqrt(np.mean(zr[:, 2] ** 2)):.2f} reference std; navlab std / reference std "
          f"{zr[:, 3].mean():.3f}")
    if args.reference_seeds:
        reference_population(root / f"cal{seeds[0]:02d}",       # the first seed's, kept
                             list(range(1001, 1001 + args.reference_seeds)), args.seeds)
    m = len(names)
    print(f"mean NEES {np.mean(nees):.2f} (dimension {m}; 99 % band of the mean over "
          f"{len(nees)} seeds: chi2 {_band(m, len(nees))})")
    mission = root / "mission2"
    make_mission(mission, 5000, hours=args.hours, fix_every=None)
    run_estimator(mission, quiet=True, plot=False)
    before = horizontal_errors(mission)
    dist = distance(mission)
    compensate_mission(mission, first_lines)
    run_estimator(mission, quiet=True, plot=False)
    after = horizontal_errors(mission)
    print(f"second mission, no fixes, {dist:.0f} m travelled: horizontal error final / RMS [m] "
          "(% of distance)")
    for src in ("KF_u", "smooth"):
        b, a = before[src], after[src]
        print(f"  {src:6s} before {b[0]:7.2f} / {b[1]:7.2f} ({100 * b[0] / dist:.3f} / "
              f"{100 * b[1] / dist:.3f} %)   after {a[0]:7.2f} / {a[1]:7.2f} "
              f"({100 * a[0] / dist:.3f} / {100 * a[1] / dist:.3f} %)   factor "
              f"{b[0] / a[0]:.1f} / {b[1] / a[1]:.1f}   claimed final std before {b[2]:.2f}, "
              f"after {a[2]:.2f} m")
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0


def _z_summary(z: np.ndarray, names, label: str) -> None:
    """Per component: the share of seeds within 2 std, the mean and range of error/std."""
    print(f"{len(z)} seeds{label}: per component share within 2 std, mean [min, max] of "
          "error/std: " + ", ".join(
              f"{n} {np.mean(np.abs(z[:, i]) <= 2):.2f} {np.mean(z[:, i]):+.2f} "
              f"[{z[:, i].min():+.2f}, {z[:, i].max():+.2f}]" for i, n in enumerate(names)))


def _band(m: int, n: int) -> str:
    from scipy.stats import chi2
    lo, hi = chi2.ppf([0.005, 0.995], m * n) / n
    return f"[{lo:.2f}, {hi:.2f}]"


if __name__ == "__main__":
    sys.exit(main())
