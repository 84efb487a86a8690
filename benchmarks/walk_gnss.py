"""The walk's GNSS model from its own innovations (examples/walk/preproc.ini and estimator.ini;
docs/real-data.md "The walk", docs/consistency.md).

    python benchmarks/walk_gnss.py [--keep DIR] [--max-evals N]

Everything on the imported walk with the GNSS withheld in 24.75-84.75 s (the span of every
window the outage test scores), so no fix inside a scored window enters it; -ln L is navlab-tune's
likelihood of that working directory (navlab.estimator.tune.Tuner, one filter pass):

1. rtk-drive's GNSS models (white RTK errors at 4 Hz): the verdicts and the autocorrelation of
   the standardized innovations at lags of 1, 2, 4 and 8 epochs (0.25-2 s);
2. the same at 1 Hz (``<sensor>_rate_hz``): white, but the NIS/d standing (the stops) and walking
   differ by 5-50x: errors that grow with the motion, which one white std cannot describe;
3. the speed model: white stds ``sqrt(a^2 + (b |v|)^2)`` with the epoch's GNSS speed |v| (posm:
   ``std_w_GPS_fxd`` and ``std_w_GNSS_pos_per_speed_s``, RTKLIB's sdn/sde left out:
   ``wht_part_GPS = 0``; the height: ``std_w_GNSS_height_fxd`` and ``_per_speed_s``; velm:
   ``GNSS_vel_qlty2std_fctr`` on RTKLIB's sdv and ``std_w_GNSS_vel_per_speed``), the six by
   Nelder-Mead on ln(value) of -ln L (quality files written as the import writes them);
4. the IMU's position from the antenna (preproc.ini ``p_Bref_BIMU_B``): Nelder-Mead of -ln L
   over the three components (one import per evaluation), against walk_config.py's 5 cm right;
   then step 3 again with that lever arm;
5. the rates: the lag-1 autocorrelation of posm, depthm and velm at 4, 2 and 1 Hz with that
   model (the highest rate with white innovations is shipped);
6. the verdict lines with the shipped files, and their suggestions (velm and ZARU take them).

The alternated searches have more than one optimum: this order (speed model first, at
walk_config.py's lever arm) ends with the IMU at [+0.021, -0.030, +0.027] m and -ln L 24 below
the shipped model's, but with posm not white at 2 Hz (lag-1 0.30); the shipped values (the IMU
at [-0.02, -0.02, 0.02] m, posm white at 2 Hz: 0.05) came from the same two searches started
from a 1 Hz speed model (docs/real-data.md "The walk").

About 85 s CPU with a warm numba cache."""

from __future__ import annotations

import argparse
import json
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
RATES = ("posm_rate_hz", "depthm_rate_hz", "velm_rate_hz")
#: preproc.ini keys of the GNSS quality taken from rtk-drive in steps 1-2
PRE_GNSS = ("GPS_qlty2std_fctr", "wht_part_GPS", "GNSS_vel_qlty2std_fctr",
            "std_w_GNSS_vel_per_speed", "std_w_GNSS_pos_per_speed_s", "std_w_GNSS_height_fxd",
            "std_w_GNSS_height_per_speed_s") + tuple(f"std_w_GPS_fxd_{a}" for a in "xy")
#: step 3's parameters (preproc.ini keys), in the order of the search vector
SPEED_KEYS = ("std_w_GPS_fxd_x", "std_w_GNSS_pos_per_speed_s", "GNSS_vel_qlty2std_fctr",
              "std_w_GNSS_vel_per_speed", "std_w_GNSS_height_fxd",
              "std_w_GNSS_height_per_speed_s")
SPEED_START = (0.005, 0.01, 0.2, 0.04, 0.005, 0.015)
LEVER = tuple(f"p_Bref_BIMU_B{a}" for a in "xyz")
#: walk_config.py's: the IMU 5 cm right of the antenna (steps 1-3)
PEER_LEVER = dict(zip(LEVER, (0.0, 0.05, 0.0)))
LAGS = (1, 2, 4, 8)
STOPS = ((0.0, 11.0), (115.5, 1e9))      # s: the walker stands (the ZUPT intervals' stops)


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


def standing_walking(res, name: str) -> str:
    """Mean NIS/d of ``name`` at the stops and while walking."""
    t = np.asarray(res[f"{name}_innov_tv"])
    w = np.asarray(res[f"sav_innov_std_{name}"]).reshape(len(t), -1)
    nis = (w ** 2).mean(axis=1)
    st = np.zeros(t.size, bool)
    for a, b in STOPS:
        st |= (t >= a) & (t < b)
    return f"{name} standing {nis[st].mean():.2f}, walking {nis[~st].mean():.2f}"


def run(wd: Path):
    """navlab-est on ``wd`` afresh (its log emptied first, so the lines are this run's)."""
    (wd / "estimator_log.txt").unlink(missing_ok=True)
    return estimate(wd)


def nll(wd: Path) -> float:
    """-ln L of ``wd``'s data at its estimator.ini (navlab-tune's, the gate frozen)."""
    from navlab.estimator.tune import Tuner
    return float(Tuner(wd, ["std_w_NHC_y"]).evaluate(np.zeros(1)).nll)


def span_of(wd: Path, dst: Path, est: dict | None = None) -> Path:
    """The outage working directory of ``wd`` with the GNSS withheld in SPAN."""
    from navlab.preproc import outages as OU
    if dst.exists():
        shutil.rmtree(dst)
    OU.make_outage_workdir(wd, dst, SPAN)
    if est:
        set_keys(dst / "estimator.ini", est)
    return dst


class SpeedModel:
    """Writes the quality files of an imported working directory as the import does for the
    preproc.ini values of SPEED_KEYS (step 3; the speed |v_NEU| of each epoch)."""

    def __init__(self, wd: Path):
        from navlab.core import datafiles as D
        from navlab.preproc.rtklib import read_pos
        from navlab.sensors import files as SF
        self.wd = wd
        sol = read_pos(WALK / "gnss_1730_sf.pos.gz")
        tg = sol.t_after(int(D.read_start_time(wd / "data")[0]))
        speed = np.linalg.norm(sol.v_NEU, axis=1)
        lag = float(self._pre("GNSS_vel_lag_s"))
        self.sp = {s: np.interp(SF.read_sensor(wd / "data", s).tv + (lag if s == "velm" else 0),
                                tg, speed) for s in GNSS}
        self.qp = D.read_matrix(wd / D.est_quality_name("posm"))
        sdv = np.interp(SF.read_sensor(wd / "data", "velm").tv + lag, tg, sol.sd_v[:, 0])
        self.sdv = sdv[:, None] * np.ones(3)
        self.names = {s: D.est_quality_name(s) for s in GNSS}

    def _pre(self, key):
        from navlab.core.config import PreprocConfig, load_config
        return getattr(load_config(PreprocConfig, self.wd), key)

    def write(self, v) -> None:
        a, b, c, d, e, f = v
        q = self.qp.copy()
        q[:, :2] = np.maximum(np.hypot(a, b * self.sp["posm"]), 1e-3)[:, None]
        np.savetxt(self.wd / self.names["posm"], q)
        np.savetxt(self.wd / self.names["velm"],
                   np.maximum(np.hypot(c * self.sdv, d * self.sp["velm"][:, None]), 1e-3))
        np.savetxt(self.wd / self.names["depthm"],
                   np.maximum(np.hypot(e, f * self.sp["depthm"]), 1e-3)[:, None])


def fit_speed_model(span: Path, max_evals: int, start=SPEED_START) -> dict:
    """Step 3: Nelder-Mead on the ln of the six values from ``start``; returns them as
    preproc.ini keys."""
    from scipy.optimize import minimize
    m = SpeedModel(span)

    def f(th):
        m.write(np.exp(th))
        return nll(span)
    th0 = np.log(start)
    r = minimize(f, th0, method="Nelder-Mead",
                 options={"maxfev": max_evals, "xatol": 0.02, "fatol": 0.05})
    m.write(np.exp(r.x))
    print(f"  -ln L {f(th0):.1f} at the start, {r.fun:.1f} at the estimates ({r.nfev} passes)")
    return {k: float(f"{v:.3g}") for k, v in zip(SPEED_KEYS, np.exp(r.x))}


def fit_lever_arm(base: Path, pre: dict, est: dict, max_evals: int) -> dict:
    """Step 4: Nelder-Mead of -ln L over p_Bref_BIMU_B (one import per evaluation)."""
    from scipy.optimize import minimize

    def f(x):
        wd = base / "lever"
        if wd.exists():
            shutil.rmtree(wd)
        prepare(wd, WALK, est, {**pre, **dict(zip(LEVER, np.round(x, 4)))})
        return nll(span_of(wd, base / "lever_span"))
    x0 = np.zeros(3)
    simplex = [x0] + [x0 + 0.04 * np.eye(3)[i] for i in range(3)]
    r = minimize(f, x0, method="Nelder-Mead", options={
        "initial_simplex": simplex, "xatol": 0.003, "fatol": 0.3, "maxfev": max_evals})
    print(f"  -ln L {f(np.array([0.0, 0.05, 0.0])):.1f} at walk_config.py's [0, 0.05, 0] m, "
          f"{f(x0):.1f} at 0, {r.fun:.1f} at {np.round(r.x, 3).tolist()} m ({r.nfev} passes)")
    return dict(zip(LEVER, np.round(r.x, 3).tolist()))


def main(argv=None) -> int:
    from navlab.core.ini import read_ini
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=Path, help="keep the working directories here")
    p.add_argument("--max-evals", type=int, default=250)
    a = p.parse_args(argv)
    base = a.keep or Path(tempfile.mkdtemp(prefix="walk_gnss_"))
    base.mkdir(parents=True, exist_ok=True)
    drive = {k: e.value for k, e in read_ini(ROOT / "examples" / "rtk-drive" / "preproc.ini")
             .entries.items()}
    pre0 = {**{k: drive[k] for k in PRE_GNSS}, **PEER_LEVER}
    rates0 = dict.fromkeys(RATES, 0)
    wd = base / "wd"
    if wd.exists():
        shutil.rmtree(wd)
    prepare(wd, WALK, rates0, pre0)
    span = span_of(wd, base / "span")
    res, _ = run(span)
    print("1. GNSS withheld in 24.75-84.75 s, rtk-drive's GNSS models (white, 4 Hz):")
    print("  " + "; ".join(white_at(res, s) for s in GNSS))
    print("  autocorrelation: " + "; ".join(autocorrelation(res, s) for s in GNSS))
    set_keys(span / "estimator.ini", dict.fromkeys(RATES, 1))
    res, _ = run(span)
    print("2. the same at 1 Hz: " + "; ".join(white_at(res, s) for s in GNSS))
    print("  NIS/d " + "; ".join(standing_walking(res, s) for s in GNSS))
    rates = dict.fromkeys(RATES, 2)
    set_keys(span / "estimator.ini", rates)
    print("3. the speed model at 2 Hz (preproc.ini keys):")
    speed = fit_speed_model(span, a.max_evals)
    speed["std_w_GPS_fxd_y"] = speed["std_w_GPS_fxd_x"]
    print("  " + json.dumps(speed))
    print("4. the IMU's position from the antenna, with that model:")
    pre = {**pre0, **speed, "wht_part_GPS": 0}
    lever = fit_lever_arm(base, pre, rates, 45)
    pre.update(lever)
    print("  the speed model again, with that lever arm:")
    wd2 = base / "wd2"
    if wd2.exists():
        shutil.rmtree(wd2)
    prepare(wd2, WALK, rates, pre)
    span = span_of(wd2, base / "span2")
    speed = fit_speed_model(span, a.max_evals, start=[speed[k] for k in SPEED_KEYS])
    speed["std_w_GPS_fxd_y"] = speed["std_w_GPS_fxd_x"]
    print("  " + json.dumps(speed))
    print("5. the rates, with the model and the lever arm:")
    for r in (0, 2, 1):
        set_keys(span / "estimator.ini", dict.fromkeys(RATES, r))
        res, _ = run(span)
        print(f"  at {r or 4:g} Hz: " + "; ".join(white_at(res, s) for s in GNSS))
    print("6. the verdict lines of the shipped files (GNSS withheld in the span):")
    shipped = base / "shipped"
    if shipped.exists():
        shutil.rmtree(shipped)
    prepare(shipped, WALK, {})
    s = span_of(shipped, base / "shipped_span")
    print(f"  -ln L {nll(s):.1f}")
    _, lines = run(s)
    print(*lines, sep="\n  ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
