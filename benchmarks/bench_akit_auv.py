"""DVL + depth aided inertial navigation on the A-KIT AUV sections, scored against the reference.

Reads ``../shared/datasets/akit-auv/trajNN/`` (Snapir AUV, iXblue Phins Subsea FOG INS at
100 Hz, RDI Workhorse DVL bottom track at 1 Hz, the maker's post-processed reference at 1 Hz;
Cohen & Klein, Eng. Appl. of AI 146:110221, 2025; no licence upstream, so nothing of it is
copied into the repository: each section becomes a working directory under a scratch folder).

For each section: the IMU (its y axis negated, the data set's README), the DVL and a depth
sensor made of the reference depth are written as D.2 files; the initial state is the
reference's at the first IMU sample; navlab-est runs the filter and the smoother with DVL +
depth aiding only.  Printed per section: distance travelled, the final and RMS horizontal
error of the real-time (KF_u) and smoothed estimate against the reference, as % of distance,
and the std the estimator claimed for the final error.

``--calibrate a,b,...`` first runs ``navlab-calib`` on those sections, with the reference
position as a sparse fix every ``--fix-every`` s (the only sections where the reference is
used as aiding), and applies the calibration it writes to every other section.

Usage::

    python benchmarks/bench_akit_auv.py [--sections 1,2,...] [--lag S] [--keep DIR]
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


def write_workdir(wd: Path, s: dict, *, lag: float = 0.0, fix_every: float | None = None,
                  extra: dict | None = None) -> None:
    """A real working directory of section ``s``: D.2 files, estimator.ini, cov_matrix.ini.

    ``lag``: seconds added to the IMU time stamps; ``fix_every``: reference positions as posm
    fixes at this spacing [s] (a calibration run), None: none; ``extra``: more estimator.ini
    values (a calibration's)."""
    from navlab.cli import main_new, main_set
    from navlab.core import nvector as nv
    from navlab.sensors.files import write_sensor
    if wd.exists():
        shutil.rmtree(wd)
    main_new(["real", str(wd), "--vehicle", "auv", "-q"])
    dd = wd / "data"
    t = s["imu_t"] + lag
    dt = np.diff(t)[:, None]
    d_theta = 0.5 * (s["omg_IB_B"][1:] + s["omg_IB_B"][:-1]) * dt
    d_v = 0.5 * (s["f_IB_B"][1:] + s["f_IB_B"][:-1]) * dt
    write_sensor(dd, "IMU", t[1:], sav_delta_theta_gyro_m=d_theta, sav_delta_v_acc_m=d_v)
    write_sensor(dd, "DVL", s["dvl_t"], sav_v_EB_B_DVL_m=s["v_EB_B"])
    write_sensor(dd, "depthm", s["gt_t"], sav_z_depthm_m=s["z"])
    if fix_every:
        k = np.unique(np.searchsorted(s["gt_t"], np.arange(s["gt_t"][0], s["gt_t"][-1],
                                                             fix_every)))
        write_sensor(dd, "posm", s["gt_t"][k],
                     sav_n_E_posm_m=nv.lat_long2n_E(s["lat"][k], s["long"][k]))
    t0 = t[1]
    k0 = int(np.argmin(np.abs(s["gt_t"] - t0)))
    from navlab.core.rotation import zyx2R
    R_NB = zyx2R(s["yaw"][k0], s["pitch"][k0], s["roll"][k0])
    v_B = R_NB.T @ s["v_EB_N"][k0]
    init = {"Latitude_deg": math.degrees(s["lat"][k0]),
            "Longitude_deg": math.degrees(s["long"][k0]), "z": s["z"][k0],
            "roll_deg": math.degrees(s["roll"][k0]), "pitch_deg": math.degrees(s["pitch"][k0]),
            "yaw_deg": math.degrees(s["yaw"][k0]),
            "v_EB_B_x": v_B[0], "v_EB_B_y": v_B[1], "v_EB_B_z": v_B[2]}
    values = {**EST_KEYS, **init, **(extra or {})}
    for name, items in (("estimator.ini", values), ("cov_matrix.ini", COV_KEYS)):
        args = [f"{k}={float(v)!r}" for k, v in items.items()]
        if main_set(["-C", str(wd), name, "-q", *args]) != 0:
            raise SystemExit(f"navlab-set {name} failed")


def score(wd: Path, s: dict, dist: float) -> dict:
    """Final and RMS horizontal error [% of distance] of KF_u and smooth, and the claimed std
    of the final error [% of distance]."""
    from navlab.core import nvector as nv
    from navlab.core.results import load_results
    from navlab.preproc.outages import horizontal_errors_at_fixes
    res = load_results(wd)
    tv = np.asarray(res["KF_tv"])
    m = (s["gt_t"] >= tv[0]) & (s["gt_t"] <= tv[-1])
    n_ref = nv.lat_long2n_E(s["lat"][m], s["long"][m])
    out = {}
    for src in ("KF_u", "smooth"):
        e = np.hypot(*horizontal_errors_at_fixes(res, src, s["gt_t"][m], n_ref).T)
        std = math.hypot(float(np.asarray(res[f"sav_std_north_{src}"])[-1]),
                         float(np.asarray(res[f"sav_std_east_{src}"])[-1]))
        out[src] = (100 * e[-1] / dist, 100 * math.sqrt(np.mean(e ** 2)) / dist,
                    100 * std / dist)
    return out


def run_section(n: int, root: Path, lag: float, extra: dict | None = None,
                fix_every: float | None = None, tag: str = "") -> dict:
    from navlab.estimator.run import run_estimator
    s = section_data(n)
    dist = distance_travelled(s)
    wd = root / f"traj{n:02d}{tag}"
    write_workdir(wd, s, lag=lag, fix_every=fix_every, extra=extra)
    run_estimator(wd, quiet=True, plot=False)
    out = score(wd, s, dist)
    out["distance_m"] = dist
    out["workdir"] = wd
    return out


def dvl_innovation_rms(wd: Path) -> float:
    """RMS of the DVL's standardized innovations of the run in ``wd`` (no reference used)."""
    from navlab.core.results import load_results
    from navlab.preproc.outages import innovation_rms
    return innovation_rms(load_results(wd))["DVL"]


def scan_lag(n: int, root: Path, coarse=(-0.6, 1.6, 0.2), fine_half=0.2,
             fine_step=0.04) -> tuple[float, float]:
    """The IMU time lag of section ``n`` [s] with the smallest RMS of the DVL's standardized
    innovations (a coarse grid, then a fine one around its minimum, refined by the vertex of
    the parabola through the fine minimum; :mod:`navlab.lagscan` does the same with posm),
    and that RMS.  Uses the sensors only, never the reference."""
    from navlab.estimator.run import run_estimator
    from navlab.lagscan import lag_grid, parabola_vertex
    s = section_data(n)
    wd = root / f"traj{n:02d}-lag"

    def rms(lag):
        write_workdir(wd, s, lag=lag)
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
    args = p.parse_args(argv)
    if not DATA.is_dir():
        print(f"no data set at {DATA}", file=sys.stderr)
        return 2
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="akit-"))
    root.mkdir(parents=True, exist_ok=True)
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


if __name__ == "__main__":
    sys.exit(main())
