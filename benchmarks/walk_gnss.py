"""The walk's GNSS error models from its own innovations (examples/walk; docs/consistency.md, the
walk as shipped: measured, not shipped).

    python benchmarks/walk_gnss.py [--keep DIR] [--max-evals N]

Everything on the imported walk with the GNSS withheld in 24.75-84.75 s (the span of every
window the outage test scores), so no fix inside a scored window enters it.  The start is the
walk's ini files with the GNSS models of examples/rtk-drive (white RTK errors at 4 Hz):

1. the autocorrelation of the standardized innovations of posm, depthm and velm at lags of 1,
   2, 4 and 8 epochs (0.25-2 s) and their verdicts: the RTK errors last about a second;
2. the correlated part as the sensors' Markov bias: ``navlab-tune`` of posm's and depthm's
   white std, bias std and bias time constant (posm's quality file set aside: RTKLIB gives
   every epoch of this walk 0.99-1.13 cm, so the file's rows are the same within 3 % and
   estimator.ini's posm keys stand for it; the estimates go back into preproc.ini's GPS
   quality keys);
3. velm (whose innovations are not first-order Markov: lag 2 as large as lag 1) at 4, 2 and
   1 Hz (``velm_rate_hz``) with those models: the highest rate whose verdict is white;
4. ``navlab-tune`` of the IMU / ZUPT / ZARU noise model again with the GNSS models of 2-3 (a
   parameter whose 95 % interval spans more than a factor 100 keeps its value), and the
   verdict lines there.

About 2 min CPU with a warm numba cache."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_walk import ROOT, WALK, estimate, prepare, set_keys  # noqa: E402

SPAN = np.array([[24.75, 84.75]])        # every window of the peer's walk test lies inside
GNSS = ("posm", "depthm", "velm")
#: estimator.ini and preproc.ini keys of the GNSS models (taken from rtk-drive at the start)
EST_GNSS = ("std_w_depthm", "std_Dz_depthm_bias", "T_Dz_depthm_bias", "posm_rate_hz",
            "depthm_rate_hz", "velm_rate_hz")
PRE_GNSS = ("GPS_qlty2std_fctr", "wht_part_GPS", "col_part_GPS") + tuple(
    f"{k}_{a}" for k in ("std_w_GPS_fxd", "std_GPS_bias_fxd", "T_Dp_GPS_bias") for a in "xy")
#: step 2: the Markov models tuned, from a start of the size the autocorrelation shows
MARKOV = ("std_w_posm_dp", "std_Dp_posm_bias", "T_Dp_posm_bias", "std_w_depthm",
          "std_Dz_depthm_bias", "T_Dz_depthm_bias")
MARKOV_START = {"std_w_posm_dp_x": 0.01, "std_w_posm_dp_y": 0.01, "std_Dp_posm_bias_x": 0.015,
                "std_Dp_posm_bias_y": 0.015, "T_Dp_posm_bias_x": 1, "T_Dp_posm_bias_y": 1,
                "std_w_depthm": 0.01, "std_Dz_depthm_bias": 0.015, "T_Dz_depthm_bias": 0.5}
VELM_RATES = (0, 2, 1)                   # Hz; 0: every epoch (4 Hz)
#: step 4
IMU = ("pd_mn_acc", "std_Df_acc_bias", "pd_mn_gyro", "std_w_ZUPT", "pd_w_ZARU")
LAGS = (1, 2, 4, 8)
UNDETERMINED = 100.0                     # a 95 % interval wider than this factor
RTK_SD = 0.0106                          # m: RTKLIB's sdn = sde of the walk (0.0099-0.0113)


def autocorrelation(res, name: str) -> str:
    """The largest autocorrelation over the rows of ``name``'s standardized innovations at each
    lag of LAGS epochs."""
    w = np.asarray(res[f"sav_innov_std_{name}"], dtype=float)
    w = w.reshape(len(w), -1) - w.reshape(len(w), -1).mean(0)
    dt = float(np.median(np.diff(np.asarray(res[f"{name}_innov_tv"]))))
    out = [f"{L * dt:.2f} s {max(float(np.dot(w[:-L, c], w[L:, c]) / np.dot(w[:, c], w[:, c])) for c in range(w.shape[1])):+.2f}"
           for L in LAGS]
    return f"{name}: " + ", ".join(out)


def white_at(res, name: str) -> str:
    """``name``'s verdict, largest lag-1 autocorrelation and its bound, NIS/d, events."""
    c = res.meta["consistency"]["measurements"][name]
    lag = max(abs(x) for x in c["lag1"])
    return (f"{name} {c['verdict']}: lag-1 {lag:.2f} (bound {max(c['lag1_bound'], 0.3):.2f}), "
            f"NIS/d {c['nis_ratio']:.2f}, {c['n_events']} events")


def run(wd: Path):
    """navlab-est on ``wd`` afresh (its log emptied first, so the lines are this run's)."""
    (wd / "estimator_log.txt").unlink(missing_ok=True)
    return estimate(wd)


def tune_and_set(wd: Path, names, max_evals: int) -> dict:
    """navlab-tune ``names`` in ``wd``, the table printed, the estimates set (a parameter the
    likelihood does not determine, 95 % interval wider than a factor UNDETERMINED or not
    given, keeps its start value); returns the values set."""
    from navlab.estimator.tune import run_tune
    tres, table = run_tune(wd, list(names), max_evals=max_evals, quiet=True)
    print(f"navlab-tune {' '.join(names)}", table, sep="\n")
    est, kept = {}, []
    for prm, scale, (lo, hi) in zip(tres.params, tres.scale, tres.ci):
        ok = not math.isfinite(lo) or hi / lo < UNDETERMINED   # no Hessian: the estimate
        if not ok:
            kept.append(prm.name)
        est.update({k: float(f"{v:.4g}") for k, v in zip(prm.keys,
                                                           prm.values(scale if ok else 1.0))})
    if kept:
        print(f"  kept at the start (not determined): {', '.join(kept)}")
    set_keys(wd / "estimator.ini", est)
    return est


def main(argv=None) -> int:
    from navlab.core import datafiles as D
    from navlab.core.ini import read_ini
    from navlab.preproc import outages as OU
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=Path, help="keep the working directories here")
    p.add_argument("--max-evals", type=int, default=400)
    a = p.parse_args(argv)
    base = a.keep or Path(tempfile.mkdtemp(prefix="walk_gnss_"))
    for d in ("wd", "span"):
        if (base / d).exists():
            shutil.rmtree(base / d)
    drive = ROOT / "examples" / "rtk-drive"
    est = {k: e.value for k, e in read_ini(drive / "estimator.ini").entries.items()}
    pre = {k: e.value for k, e in read_ini(drive / "preproc.ini").entries.items()}
    prepare(base / "wd", WALK, {k: est[k] for k in EST_GNSS}, {k: pre[k] for k in PRE_GNSS})
    span = base / "span"
    OU.make_outage_workdir(base / "wd", span, SPAN)
    res, _ = run(span)
    print("1. GNSS withheld in 24.75-84.75 s, rtk-drive's GNSS models (white, 4 Hz):")
    print("  " + "; ".join(white_at(res, s) for s in GNSS))
    print("  autocorrelation: " + "; ".join(autocorrelation(res, s) for s in GNSS))
    q = D.read_matrix(span / D.est_quality_name("posm"))
    spread = float((np.ptp(q, axis=0) / q.mean(axis=0)).max())
    assert spread < 0.05, f"posm's quality rows differ by {100 * spread:.0f} %: keep the file"
    (span / D.est_quality_name("posm")).unlink()
    set_keys(span / "estimator.ini", MARKOV_START)
    print(f"2. posm's quality file set aside (its rows within {100 * spread:.0f} %), the Markov "
          "models:")
    m = tune_and_set(span, MARKOV, a.max_evals)
    b = m["std_Dp_posm_bias_x"]
    print(f"  in preproc.ini: wht_part_GPS = 0, std_w_GPS_fxd_x/y = {m['std_w_posm_dp_x']:.2g}, "
          f"col_part_GPS = 1 with std_GPS_bias_fxd_x/y = "
          f"{math.sqrt(max(b ** 2 - RTK_SD ** 2, 0.0)):.3g} (with RTKLIB's {RTK_SD:g} m: "
          f"{b:.3g} m), T_Dp_GPS_bias_x/y = {m['T_Dp_posm_bias_x']:.3g} s")
    print("3. velm's rate with those models:")
    white = None
    for rate in VELM_RATES:
        set_keys(span / "estimator.ini", {"velm_rate_hz": rate})
        res, _ = run(span)
        print(f"  at {rate or 4:g} Hz: " + "; ".join(white_at(res, s) for s in GNSS))
        if white is None and res.meta["consistency"]["measurements"]["velm"]["white"]:
            white = rate
    print(f"4. the IMU / ZUPT / ZARU model again (velm_rate_hz {white:g}, the highest white):")
    set_keys(span / "estimator.ini", {"velm_rate_hz": white})
    tune_and_set(span, IMU, a.max_evals)
    res, lines = run(span)
    print("the verdict lines at the estimates (GNSS withheld in the span):", *lines,
          sep="\n  ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
