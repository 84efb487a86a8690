"""DVL + depth aided inertial navigation on the A-KIT AUV sections, scored against the reference.

Reads ``../shared/datasets/akit-auv/trajNN/`` (Snapir AUV, iXblue Phins Subsea FOG INS at
100 Hz, RDI Workhorse DVL bottom track at 1 Hz, the maker's post-processed reference at 1 Hz;
Cohen & Klein, Eng. Appl. of AI 146:110221, 2025; no licence upstream, so nothing of it is
copied into the repository: each section becomes a working directory under a scratch folder).

For each section a real working directory (``navlab-new real --vehicle auv``) imports the
data set's own files with ``navlab-preproc --import csv``: the IMU (its y axis negated, the
data set's README: ``-GYRO Y [rad/s]`` in the column map), the DVL, and the reference depth as a
depth sensor; every lever arm and misalignment zero; the IMU time lag from a scan of the DVL's
standardized innovations (no reference used).  The estimation starts at the first reference
epoch inside the IMU record, from the reference's state there; navlab-est runs the filter and
the smoother with DVL + depth aiding only.  Printed per section: distance travelled, the final
and RMS horizontal error of the real-time (KF_u) and smoothed estimate against the reference,
as % of distance, and the std the estimator claimed for the final error.

``--calibrate a,b,...`` first runs ``navlab-calib`` (``navlab.estimator.calib.run_calib``,
blocks ``--blocks``, default DVL_sf (one component), DVL_misalign, DVL_lever) on those
sections, with the reference position as a sparse fix every ``--fix-every`` s (60; the only
sections where the reference is used as aiding), starting from a preproc.ini with zero DVL
lever arm and misalignment; the observable components of the sections are combined
(inverse-variance weighted mean) into one set of preproc.ini lines, which every other section's
preproc.ini then holds (navlab-preproc applies them to the DVL rows on import).  Each other
section is run before and after (DVL + depth only, the same IMU lag).

Every navlab-est run of a section is followed by ``--adaptive-passes`` (1) further passes whose
DVL std per measurement (``DVL_est_quality.txt``) is the one of estimator.ini plus the excess
of the last pass's own innovations over their predicted variance within +- ``--adaptive`` s
(10; 0: one pass, the datasheet model alone): :func:`adaptive_quality`, no reference used.
The DVL's bottom track is noisy in stretches (3-10 times the innovations of the rest, e.g. the
first 200 s of traj04), which no one stationary noise model fits.

``--tune a,b,...`` (with ``--calibrate``): those sections are run DVL + depth only with the
calibration applied (one pass), and the noise parameters ``--tune-keys`` (TUNE_NAMES, from
TUNE_START) are estimated from their innovations jointly (the sum of navlab-tune's -ln L over
the sections, :mod:`navlab.estimator.tune_joint`; L-BFGS-B and the Hessian's 95 % intervals of
:mod:`navlab.estimator.tune_search`; no reference used); every other section is then also run
with that model ("tuned").  ``--model tuned`` runs everything with TUNED_KEYS (the values
``--tune 1,2,3`` found) on top of EST_KEYS.  Each row gives the smoothed final error /
claimed std, the DVL measurements the innovation gate rejected and navlab-est's consistency
verdicts.

Usage::

    python benchmarks/bench_akit_auv.py [--sections 1,2,...] [--lag S] [--keep DIR]
        [--model datasheet|tuned] [--adaptive S [--adaptive-passes N]]
        [--calibrate 1,2,3 [--fix-every 60] [--blocks DVL_sf,DVL_misalign,DVL_lever]
         [--tune 1,2,3 [--tune-keys K1,K2,...] [--max-evals 200]]]
"""

from __future__ import annotations

import argparse
import gzip
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "datasets" / "akit-auv"

#: estimator.ini noise model: iXblue Phins Subsea (datasheet class: FOG, 0.01 deg/h bias,
#: about 0.0025 deg/sqrt(h) random walk; accelerometer 50 ug bias class) and the DVL std the
#: data's authors give (0.02 m/s); depth from the reference, a few cm.
EST_KEYS = {
    "n_of_k_KF_per_reset": 1, "skip_estimation_plot": 1, "make_smoothed_estimates": 1,
    "max_KF_interval_s": 1,
    **{f"pd_mn_gyro_{a}": 0.005 * math.pi / 180 / 60 for a in "xyz"},
    **{f"std_Domg_gyro_bias_{a}": 0.02 * math.pi / 180 / 3600 for a in "xyz"},
    **{f"T_Domg_gyro_bias_{a}": 3600 for a in "xyz"},
    **{f"pd_mn_acc_{a}": 5e-4 for a in "xyz"},
    **{f"std_Df_acc_bias_{a}": 5e-4 for a in "xyz"},
    **{f"T_Df_acc_bias_{a}": 3600 for a in "xyz"},
    **{f"std_w_DVL_{a}": 0.02 for a in "xyz"},
    **{f"std_Dv_DVL_bias_{a}": 0.003 for a in "xyz"},
    **{f"T_Dv_DVL_bias_{a}": 600 for a in "xyz"},
    "std_w_depthm": 0.05, "std_Dz_depthm_bias": 0.05, "T_Dz_depthm_bias": 600,
    "std_w_posm_dp_x": 0.5, "std_w_posm_dp_y": 0.5,
    "std_Dp_posm_bias_x": 0.05, "std_Dp_posm_bias_y": 0.05,
    "innov_gate_DVL_pct": 99.99, "innov_gate_max_in_row": 5,
}
COV_KEYS = {"std_e_LB_L_x_deg": 0.05, "std_e_LB_L_y_deg": 0.05, "std_e_LB_L_z_deg": 0.1,
            "std_dv_EB_B_x": 0.05, "std_dv_EB_B_y": 0.05, "std_dv_EB_B_z": 0.05,
            "std_dp_L_x": 0.5, "std_dp_L_y": 0.5, "std_dp_L_z": 0.1,
            "posm_was_used_for_init": 1, "depthm_was_used_for_init": 1,
            "DVL_was_used_for_init": 0, "cmps_was_used_for_init": 0}


#: estimator.ini values of the tuned noise model (``--model tuned``): ``--calibrate 1,2,3
#: --tune 1,2,3`` (docs/real-data.md "The A-KIT AUV"): the DVL's error is mostly a first-order
#: Markov process of a few seconds, its white part small; the depth's error a Markov process too
TUNED_KEYS: dict = {
    **{f"std_w_DVL_{a}": 8.9e-4 for a in "xyz"},          # 95 %: 4.3e-4 .. 1.9e-3 m/s
    **{f"std_Dv_DVL_bias_{a}": 0.0112 for a in "xyz"},     # 0.0107 .. 0.0119 m/s
    **{f"T_Dv_DVL_bias_{a}": 3.03 for a in "xyz"},         # 2.66 .. 3.46 s
    "std_w_depthm": 0.01,                                  # fixed (TUNE_START)
    "std_Dz_depthm_bias": 0.18, "T_Dz_depthm_bias": 161.0,  # 0.034 .. 0.95 m, 5.8 .. 4458 s
}
#: the noise model in use (``--model``): TUNED_KEYS or {} (EST_KEYS, the datasheet's)
MODEL: dict = {}
#: ``--adaptive S``: the half window [s] of :func:`adaptive_quality` (0: off)
ADAPTIVE = [0.0, 1]          # and the number of further passes (``--adaptive-passes``)


def read_csv_gz(path: Path) -> np.ndarray:
    """The numbers of a gzip CSV file with one header line, (N, k)."""
    with gzip.open(path, "rt") as f:
        return np.loadtxt(f, delimiter=",", skiprows=1)


def section_data(n: int) -> dict:
    """IMU (t, f_IB_B, omg_IB_B), DVL (t, v_EB_B) and reference arrays of section ``n``."""
    d = DATA / f"traj{n:02d}"
    imu, dvl, gt = (read_csv_gz(d / f) for f in ("IMU.csv.gz", "DVL.csv.gz", "GT.csv.gz"))
    sign = np.array([1.0, -1.0, 1.0])          # the IMU file's y axis is reversed (README)
    return {"imu_t": imu[:, 0], "f_IB_B": imu[:, 1:4] * sign, "omg_IB_B": imu[:, 4:7] * sign,
            "dvl_t": dvl[:, 0], "v_EB_B": dvl[:, 1:4],
            "gt_t": gt[:, 0], "long": gt[:, 1], "lat": gt[:, 2], "z": -gt[:, 3],
            "v_EB_N": gt[:, 4:7], "roll": gt[:, 7], "pitch": gt[:, 8], "yaw": gt[:, 9]}


def distance_travelled(s: dict) -> float:
    """Horizontal path length of the reference [m]."""
    from navlab.core import nvector as nv
    n_E = nv.lat_long2n_E(s["lat"], s["long"])
    p = nv.n_EA_E_and_n_EB_E2p_AB_N(n_E[:-1], n_E[1:])
    return float(np.hypot(p[:, 0], p[:, 1]).sum())


#: preproc.ini: the data set's files read as they are, through the CSV column map (the IMU's
#: y axis negated), Bref at the IMU, every lever arm and misalignment zero (unknown before a
#: calibration), no interactive steps
PREPROC_KEYS = {
    "use_entire_interval_first_time": 1, "use_entire_interval_second_time": 1,
    "decimate_depthm": 0, "decimate_cmps": 0, "skip_wildpoint_edit": 1,
    **{f"p_Bref_B{s}_B{a}": 0.0 for s in ("IMU", "posm", "depthm", "DVL", "cmps") for a in "xyz"},
    "csv_IMU_time_columns": "Time [s]", "csv_IMU_time_system": "relative",
    "csv_IMU_gyro_columns": "GYRO X [rad/s], -GYRO Y [rad/s], GYRO Z [rad/s]",
    "csv_IMU_acc_columns": "ACC X [m/s^2], -ACC Y [m/s^2], ACC Z [m/s^2]",
    "csv_DVL_time_columns": "Time [s]", "csv_DVL_time_system": "relative",
    "csv_DVL_columns": "DVL X [m/s], DVL Y [m/s], DVL Z [m/s]",
    "csv_depthm_time_columns": "Time [s]", "csv_depthm_time_system": "relative",
    "csv_depthm_column": "Altitude [m]", "csv_depthm_positive_up": 1,
    "csv_posm_time_columns": "Time [s]", "csv_posm_time_system": "relative",
    "csv_posm_columns": "Latitude [rad], Longitude [rad]", "csv_posm_unit": "rad",
    "csv_relative_time_origin_unix": 1654646400,        # 2022-06-08 00:00 UTC (the mission day)
}


def _set(wd: Path, name: str, items: dict) -> None:
    from navlab.cli import main_set
    args = [f"{k}={v!r}" if isinstance(v, str) else f"{k}={float(v)!r}"
            for k, v in items.items()]
    if main_set(["-C", str(wd), name, "-q", *args]) != 0:
        raise SystemExit(f"navlab-set {name} failed")


def write_workdir(wd: Path, n: int, s: dict, *, lag: float = 0.0,
                  fix_every: float | None = None, extra: dict | None = None,
                  preproc: dict | None = None) -> None:
    """A real working directory of section ``n`` (data ``s``) imported by navlab-preproc
    --import csv from the data set's own files.

    ``lag``: preproc.ini ``IMU_time_lag_s``; ``fix_every``: reference positions as posm fixes
    at this spacing [s] (a calibration run; a scratch CSV of those rows), None: none;
    ``extra``: more estimator.ini values, ``preproc``: more preproc.ini values (a
    calibration's lines)."""
    from navlab.cli import main_new, main_preproc
    from navlab.core.rotation import zyx2R
    if wd.exists():
        shutil.rmtree(wd)
    main_new(["real", str(wd), "--vehicle", "auv", "-q"])
    d = DATA / f"traj{n:02d}"
    files = {"csv_IMU_file": str(d / "IMU.csv.gz"), "csv_DVL_file": str(d / "DVL.csv.gz"),
             "csv_depthm_file": str(d / "GT.csv.gz"), "IMU_time_lag_s": lag}
    if fix_every:
        with gzip.open(d / "GT.csv.gz", "rt") as f:
            lines = f.read().splitlines()
        t = s["gt_t"]
        k = np.unique(np.searchsorted(t, np.arange(t[0], t[-1], fix_every)))
        (wd / "fixes.csv").write_text("\n".join([lines[0]] + [lines[i + 1] for i in k]) + "\n")
        files["csv_posm_file"] = "fixes.csv"
    _set(wd, "preproc.ini", {**PREPROC_KEYS, **files, **(preproc or {})})
    if main_preproc(["-C", str(wd), "--import", "csv", "-q", "--no-plot"]) != 0:
        raise SystemExit(f"navlab-preproc failed in {wd}")
    from navlab.core.datafiles import read_start_time
    t_start = read_start_time(wd / "data")[0] - PREPROC_KEYS["csv_relative_time_origin_unix"]
    # start at the first reference epoch inside the IMU record (after the lag), where the
    # reference gives the initial state
    k0 = int(np.searchsorted(s["gt_t"], t_start + 0.05))
    R_NB = zyx2R(s["yaw"][k0], s["pitch"][k0], s["roll"][k0])
    v_B = R_NB.T @ s["v_EB_N"][k0]
    init = {"use_entire_IMU_interval": 0, "est_starttime_desired": s["gt_t"][k0] - t_start,
            "est_stoptime_desired": 1e6,
            "Latitude_deg": math.degrees(s["lat"][k0]),
            "Longitude_deg": math.degrees(s["long"][k0]), "z": s["z"][k0],
            "roll_deg": math.degrees(s["roll"][k0]), "pitch_deg": math.degrees(s["pitch"][k0]),
            "yaw_deg": math.degrees(s["yaw"][k0]),
            "v_EB_B_x": v_B[0], "v_EB_B_y": v_B[1], "v_EB_B_z": v_B[2]}
    _set(wd, "estimator.ini", {**EST_KEYS, **MODEL, **init, **(extra or {})})
    _set(wd, "cov_matrix.ini", COV_KEYS)


def calibrate(n: int, root: Path, lag: float, fix_every: float, blocks) -> object:
    """navlab-calib on section ``n`` with fixes every ``fix_every`` s (module docstring)."""
    from navlab.estimator.calib import run_calib
    s = section_data(n)
    wd = root / f"traj{n:02d}-cal"
    write_workdir(wd, n, s, lag=lag, fix_every=fix_every, extra={"DVL_sf_components": 1})
    if ADAPTIVE[0] > 0:                 # the DVL's R from a first navlab-est pass
        from navlab.estimator.run import run_estimator
        run_estimator(wd, quiet=True, plot=False)
        adaptive_quality(wd, ADAPTIVE[0])
    return run_calib(wd, blocks, write=True, quiet=True, save=root / f"traj{n:02d}-cal.png")


def combine(results) -> tuple[list, dict]:
    """The inverse-variance weighted mean of each component over the calibration runs
    (observable ones only) and its preproc.ini lines."""
    from dataclasses import replace
    from navlab.estimator.calib import preproc_lines
    out = []
    for i, v in enumerate(results[0].values):
        vs = [r.values[i] for r in results if r.values[i].observable]
        if not vs:
            out.append(v)
            continue
        w = np.array([1.0 / x.std ** 2 for x in vs])
        val = float(np.sum(w * [x.value for x in vs]) / w.sum())
        out.append(replace(v, value=val, std=float(1.0 / math.sqrt(w.sum())), observable=True))
    return out, preproc_lines(out, None)



def tune_sections(workdirs, names, max_evals: int = 400) -> dict:
    """Maximum-likelihood noise parameters over the DVL + depth runs in ``workdirs``
    (:func:`navlab.estimator.tune_joint.tune_joint`: the sum of their -ln L; innovations only,
    no reference; the gates frozen at the start values as navlab-tune does): {"params",
    "theta", "ci" (p, 2) 95 % intervals of each scale, "before"/"after" [per-section
    Evaluation with verdicts], "nll", "n_evals", "converged", "message"}."""
    from navlab.estimator.tune_joint import tune_joint
    res, parts = tune_joint(workdirs, names, max_evals=max_evals)
    return {"params": res.params, "theta": res.theta, "ci": res.ci,
            "before": [b for b, _ in parts], "after": [a for _, a in parts],
            "nll": (res.before.nll, res.after.nll), "n_evals": res.n_evals,
            "converged": res.converged, "message": res.message}


def tuned_values(t: dict) -> dict:
    """{estimator.ini key: value} of a :func:`tune_sections` result."""
    out = {}
    for p, th in zip(t["params"], t["theta"]):
        out.update(zip(p.keys, p.values(math.exp(float(th)))))
    return out


def print_tune(t: dict, names) -> None:
    """The tuned parameters with their 95 % intervals and the per-section NIS/d and verdicts
    before and after."""
    print(f"{'parameter':20s} {'unit':12s} {'start':>10s} {'estimate':>10s}  95 % interval")
    for p, th, ci in zip(t["params"], t["theta"], t["ci"]):
        iv = ("not determined" if not np.all(np.isfinite(ci)) else
              f"{p.start[0] * ci[0]:.4g} .. {p.start[0] * ci[1]:.4g}")
        print(f"{p.name:20s} {p.unit:12s} {p.start[0]:10.4g} "
              f"{p.start[0] * math.exp(float(th)):10.4g}  {iv}")
    print(f"-ln L {t['nll'][0]:.1f} -> {t['nll'][1]:.1f}; {t['n_evals']} filter passes; "
          + ("converged" if t["converged"] else f"not converged: {t['message']}"))
    for i, (b, a) in enumerate(zip(t["before"], t["after"])):
        for s in sorted(a.nis):
            print(f"  {names[i]} {s:7s} NIS/d {b.nis.get(s, math.nan):6.3f} -> "
                  f"{a.nis[s]:6.3f}   {b.verdicts.get(s, '-')} -> {a.verdicts.get(s, '-')}")


def score(wd: Path, s: dict, dist: float) -> dict:
    """Final and RMS horizontal error [% of distance] of KF_u and smooth, and the claimed std
    of the final error [% of distance]."""
    from navlab.core import nvector as nv
    from navlab.core.results import load_results
    from navlab.preproc.outages import horizontal_errors_at_fixes
    from navlab.core.datafiles import read_start_time
    res = load_results(wd)
    t_gt = s["gt_t"] - (read_start_time(wd / "data")[0]
                        - PREPROC_KEYS["csv_relative_time_origin_unix"])
    tv = np.asarray(res["KF_tv"])
    m = (t_gt >= tv[0]) & (t_gt <= tv[-1])
    n_ref = nv.lat_long2n_E(s["lat"][m], s["long"][m])
    out = {}
    for src in ("KF_u", "smooth"):
        e = np.hypot(*horizontal_errors_at_fixes(res, src, t_gt[m], n_ref).T)
        std = math.hypot(float(np.asarray(res[f"sav_std_north_{src}"])[-1]),
                         float(np.asarray(res[f"sav_std_east_{src}"])[-1]))
        out[src] = (100 * e[-1] / dist, 100 * math.sqrt(np.mean(e ** 2)) / dist,
                    100 * std / dist)
    cons = res.meta.get("consistency", {}).get("measurements", {})
    out["verdicts"] = {m: (c["verdict"], c["nis_ratio"], float(np.nanmax(np.abs(c["lag1"]))))
                       for m, c in cons.items()}
    out["gated"] = dict(res.meta.get("summary", {}).get("n_measurements_rejected") or {})
    return out


def run_section(n: int, root: Path, lag: float, extra: dict | None = None,
                fix_every: float | None = None, tag: str = "",
                preproc: dict | None = None) -> dict:
    from navlab.estimator.run import run_estimator
    s = section_data(n)
    dist = distance_travelled(s)
    wd = root / f"traj{n:02d}{tag}"
    write_workdir(wd, n, s, lag=lag, fix_every=fix_every, extra=extra, preproc=preproc)
    run_estimator(wd, quiet=True, plot=False)
    for _ in range(ADAPTIVE[1] if ADAPTIVE[0] > 0 else 0):
        adaptive_quality(wd, ADAPTIVE[0])   # a further pass with the DVL's R from the last's
        run_estimator(wd, quiet=True, plot=False)
    out = score(wd, s, dist)
    out["distance_m"] = dist
    out["workdir"] = wd
    return out


def adaptive_quality(wd: Path, half_s: float = 10.0) -> np.ndarray:
    """``DVL_est_quality.txt`` from the last run in ``wd``'s own DVL innovations (no reference):
    :func:`navlab.estimator.adaptive.innovation_quality` (per DVL row and axis, the variance R
    the run used plus the excess of the innovations over their predicted variance S in the +-
    ``half_s`` window, never below estimator.ini's white noise), for a DVL whose bottom track is
    noisy in stretches.  Returns the stds written (N, 3) [m/s]."""
    from navlab.estimator.adaptive import innovation_quality
    return innovation_quality(wd, "DVL", half_s)


def dvl_innovation_rms(wd: Path) -> float:
    """RMS of the DVL's standardized innovations of the run in ``wd`` (no reference used)."""
    from navlab.core.results import load_results
    from navlab.preproc.outages import innovation_rms
    return innovation_rms(load_results(wd))["DVL"]


def scan_lag(n: int, root: Path, coarse=(-1.0, 1.0, 0.25), fine_half=0.15,
             fine_step=0.05) -> tuple[float, float]:
    """The IMU time lag of section ``n`` [s] with the smallest RMS of the DVL's standardized
    innovations (a coarse grid, then a fine one around its minimum, refined by the vertex of
    the parabola through the fine minimum; :mod:`navlab.lagscan` does the same with posm),
    and that RMS.  Uses the sensors only, never the reference."""
    from navlab.estimator.run import run_estimator
    from navlab.lagscan import lag_grid, parabola_vertex
    s = section_data(n)
    wd = root / f"traj{n:02d}-lag"

    def rms(lag):
        write_workdir(wd, n, s, lag=lag)
        run_estimator(wd, quiet=True, plot=False)
        return dvl_innovation_rms(wd)

    lags = lag_grid(*coarse)
    r = np.array([rms(x) for x in lags])
    c = float(lags[int(np.argmin(r))])
    fl = lag_grid(c - fine_half, c + fine_half, fine_step)
    fr = np.array([rms(x) for x in fl])
    i = int(np.argmin(fr))
    lo, hi = max(0, i - 2), min(fl.size, i + 3)
    best = parabola_vertex(fl[lo:hi], fr[lo:hi]) if hi - lo >= 3 else float(fl[i])
    if not (fl[lo] <= best <= fl[hi - 1]):
        best = float(fl[i])
    shutil.rmtree(wd, ignore_errors=True)
    return best, float(fr[i])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sections", default="1,2,3,4,5,6,7,8,9,10,11")
    p.add_argument("--lag", default="scan",
                   help="s added to the IMU time stamps, or 'scan' (default): per section, the "
                        "lag with the smallest DVL innovations")
    p.add_argument("--keep", metavar="DIR", help="keep the working directories in DIR")
    p.add_argument("--calibrate", metavar="LIST",
                   help="sections to calibrate the DVL on (navlab-calib with fixes), applied to "
                        "the others (module docstring)")
    p.add_argument("--fix-every", type=float, default=60.0,
                   help="s between the reference fixes of a calibration run (default 60)")
    p.add_argument("--blocks", default="DVL_sf,DVL_misalign,DVL_lever",
                   help="calibration blocks of --calibrate")
    p.add_argument("--tune", metavar="LIST",
                   help="with --calibrate: tune the noise model on these sections' DVL + depth "
                        "runs (module docstring) and run the others with it too ('tuned')")
    p.add_argument("--tune-keys", default=TUNE_NAMES,
                   help=f"estimator.ini keys tuned by --tune (default {TUNE_NAMES})")
    p.add_argument("--max-evals", type=int, default=200,
                   help="joint likelihood evaluations of the --tune search (default 200)")
    p.add_argument("--model", choices=("datasheet", "tuned"), default="datasheet",
                   help="the noise model: EST_KEYS (the datasheet's) or TUNED_KEYS on top")
    p.add_argument("--adaptive", type=float, default=10.0, metavar="S",
                   help="a second navlab-est pass with the DVL's R from the first pass's "
                        "innovations in +- S s (adaptive_quality; default 10; 0: off)")
    p.add_argument("--adaptive-passes", type=int, default=1,
                   help="further navlab-est passes of --adaptive (default 1)")
    args = p.parse_args(argv)
    MODEL.clear()
    MODEL.update(TUNED_KEYS if args.model == "tuned" else {})
    ADAPTIVE[:] = [args.adaptive, args.adaptive_passes]
    if args.tune and not args.calibrate:
        p.error("--tune needs --calibrate")
    if not DATA.is_dir():
        print(f"no data set at {DATA}", file=sys.stderr)
        return 2
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="akit-"))
    root.mkdir(parents=True, exist_ok=True)
    if args.calibrate:
        return main_calibrate(args, root)
    print("section  distance_m  KF_u final/rms %  (claimed final std %)  "
          "smooth final/rms %  (claimed)")
    for n in (int(x) for x in args.sections.split(",")):
        if args.lag == "scan":
            lag, lag_rms = scan_lag(n, root)
            print(f"traj{n:02d}: IMU lag {lag:.3f} s (DVL innovation RMS {lag_rms:.2f})")
        else:
            lag = float(args.lag)
        r = run_section(n, root, lag)
        k, sm = r["KF_u"], r["smooth"]
        print(f"traj{n:02d}   {r['distance_m']:8.1f}   {k[0]:6.3f} / {k[1]:6.3f}  ({k[2]:6.3f})"
              f"      {sm[0]:6.3f} / {sm[1]:6.3f}  ({sm[2]:6.3f})", flush=True)
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0


def _lag(n: int, root: Path, arg: str) -> float:
    if arg != "scan":
        return float(arg)
    lag, lag_rms = scan_lag(n, root)
    print(f"traj{n:02d}: IMU lag {lag:.3f} s (DVL innovation RMS {lag_rms:.2f})", flush=True)
    return lag



def _row(tag: str, r: dict) -> str:
    k, sm = r["KF_u"], r["smooth"]
    v = "; ".join(f"{m} {w[0]} (NIS/d {w[1]:.2f}, lag-1 {w[2]:.2f})"
                  for m, w in sorted(r.get("verdicts", {}).items()))
    return (f"  {tag:6s} {k[0]:6.3f} / {k[1]:6.3f} ({k[2]:6.3f})      "
            f"{sm[0]:6.3f} / {sm[1]:6.3f} ({sm[2]:6.3f})  final/claimed {sm[0] / sm[2]:4.2f}"
            f"  gated DVL {r.get('gated', {}).get('DVL', 0)}\n           {v}")



#: --tune: the noise parameters estimated (navlab-tune's likelihood, joint over the sections),
#: and the start values that differ from EST_KEYS: the DVL bias time constant from 10 s (the
#: innovations' lag-1 correlation of 0.5-0.85 at 1 Hz is a few seconds, not 600 s), and the
#: depth's white std fixed at 1 cm (the depth is the reference's smooth altitude: tuned, its
#: white std falls to the bound of the search)
TUNE_NAMES = "std_w_DVL,std_Dv_DVL_bias,T_Dv_DVL_bias,std_Dz_depthm_bias,T_Dz_depthm_bias"
TUNE_START = {**{f"T_Dv_DVL_bias_{a}": 10.0 for a in "xyz"}, "std_w_depthm": 0.01}


def main_tune(args, root: Path, cal, lines: dict) -> dict:
    """--tune: the DVL + depth runs (no fixes, the calibration ``lines`` applied) of the
    sections ``args.tune`` tuned jointly (:func:`tune_sections`, innovations only); returns
    the estimator.ini values of the tuned model for the test sections."""
    names = args.tune_keys.split(",")
    secs = [int(x) for x in args.tune.split(",")]
    wds = []
    adaptive, ADAPTIVE[0] = ADAPTIVE[0], 0.0       # tuned on one-pass runs (std_w_DVL is an
    for n in secs:                                 # ini key, not a quality file's column)
        lag = args.lags_seen.get(n) if n in cal else None
        lag = _lag(n, root, args.lag) if lag is None else lag
        wds.append(run_section(n, root, lag, preproc=lines, tag="-tune",
                               extra=TUNE_START)["workdir"])
    ADAPTIVE[0] = adaptive
    t = tune_sections(wds, names, max_evals=args.max_evals)
    print(f"noise model tuned on sections {args.tune} (DVL + depth, calibration applied; "
          "joint maximum likelihood of the innovations, no reference):")
    print_tune(t, [f"traj{n:02d}" for n in secs])
    return {**TUNE_START, **tuned_values(t)}


def main_calibrate(args, root: Path) -> int:
    """--calibrate: navlab-calib on those sections, its lines applied to the others."""
    from navlab.estimator.calib import parse_blocks
    blocks = parse_blocks(args.blocks)
    cal = [int(x) for x in args.calibrate.split(",")]
    args.lags_seen = {}
    results = []
    for n in cal:
        args.lags_seen[n] = _lag(n, root, args.lag)
        r = calibrate(n, root, args.lags_seen[n], args.fix_every, blocks)
        print(f"traj{n:02d} calibration (fixes every {args.fix_every:g} s):")
        print("\n".join("  " + line for line in r.report.splitlines()[1:]), flush=True)
        results.append(r)
    values, lines = combine(results)
    print(f"combined over sections {args.calibrate} (inverse-variance mean):")
    for v in values:
        k = v.display_scale
        print(f"  {v.group:13s} {v.axis:6s} {v.value * k:10.5g} +- {v.std * k:8.3g} "
              f"{v.display_unit}" + ("" if v.observable else "  (not observable)"))
    print("preproc.ini lines applied to the other sections:")
    print("\n".join(f"  {k} = {val:.6g}" for k, val in lines.items()))
    tuned = main_tune(args, root, cal, lines) if args.tune else None
    print("section  distance_m        KF_u final / RMS % (claimed final std %)   "
          "smooth final / RMS % (claimed)")
    after_all, before_all, tuned_all = [], [], []
    for n in (int(x) for x in args.sections.split(",")):
        if n in cal:
            continue
        lag = _lag(n, root, args.lag)
        b = run_section(n, root, lag)
        a = run_section(n, root, lag, preproc=lines, tag="-comp")
        print(f"traj{n:02d}   {b['distance_m']:8.1f}")
        print(_row("before", b))
        print(_row("after", a), flush=True)
        before_all.append(b)
        after_all.append(a)
        if tuned is not None:
            t = run_section(n, root, lag, preproc=lines, tag="-tuned", extra=tuned)
            print(_row("tuned", t), flush=True)
            tuned_all.append(t)
    for tag, rs in (("before", before_all), ("after", after_all), ("tuned", tuned_all)):
        if rs:
            f = np.array([[r["KF_u"][0], r["KF_u"][1], r["smooth"][0], r["smooth"][1]]
                          for r in rs])
            q = np.array([r["smooth"][0] / r["smooth"][2] for r in rs])
            print(f"mean {tag:6s} KF_u final {f[:, 0].mean():.3f} %, RMS {f[:, 1].mean():.3f} %;"
                  f" smooth final {f[:, 2].mean():.3f} %, RMS {f[:, 3].mean():.3f} % "
                  f"({len(rs)} sections); smooth final / claimed std: RMS "
                  f"{math.sqrt(np.mean(q ** 2)):.2f}")
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0



if __name__ == "__main__":
    sys.exit(main())
