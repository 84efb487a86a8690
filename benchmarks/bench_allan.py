"""navlab-allan against the simulator: a static record per IMU model, recovered vs true.

For a MEMS and a tactical FOG model (IMU_sim.ini values from docs/noise-parameters.md), navlab-sim
simulates a vehicle at rest (trajrate zero, zero velocity, only the IMU) for ``--hours`` (default
6) at 100 Hz; navlab-allan (``run_allan``) analyses data/ and this script prints, per axis, the
simulator's white-noise density, Markov std and time constant next to the recovered values, the
fit's claimed relative std, and the 3-axis pooled estimate (geometric mean: the three axes are
independent records of the same model).

Run: ``PYTHONPATH=. python benchmarks/bench_allan.py [--hours 6] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
import time
from pathlib import Path

import numpy as np

H_IMU = 0.01
# name: (pd_mn_gyro rad/sqrt(s), gyro q rad/s, gyro T s, pd_mn_acc m/s^(3/2), acc q m/s^2, acc T s)
_DEG_H = math.pi / 180.0 / 3600.0
MODELS = {
    # ARW 0.2 deg/sqrt(h), B 5 deg/h (q = 1.0755 B), VRW 0.05 m/s/sqrt(h), B 0.05 mg
    "MEMS": (0.2 * math.pi / 180.0 / 60.0, 1.0755 * 5.0 * _DEG_H, 20.0,
             0.05 / 60.0, 1.0755 * 0.05 * 9.80665e-3, 20.0),
    # ARW 0.05 deg/sqrt(h), B 1 deg/h, VRW 0.01 m/s/sqrt(h), B 0.02 mg
    "FOG": (0.05 * math.pi / 180.0 / 60.0, 1.0755 * 1.0 * _DEG_H, 60.0,
            0.01 / 60.0, 1.0755 * 0.02 * 9.80665e-3, 60.0),
}


def _set(path: Path, values: dict) -> None:
    text = path.read_text()
    for k, v in values.items():
        text, n = re.subn(rf"(?m)^({k}\s*=\s*)(\S+)", lambda m: m.group(1) + repr(v), text)
        assert n == 1, (path, k)
    path.write_text(text)


def make_static_workdir(wd: Path, model: tuple, hours: float, seed: int) -> None:
    """A navlab-new sim directory turned into a static IMU-only run of ``hours``."""
    from navlab.cli import main_new
    assert main_new(["sim", str(wd)]) == 0
    pg, qg, Tg, pa, qa, Ta = model
    _set(wd / "simulator.ini", {"sim_stoptime": hours * 3600.0, "h": H_IMU,
                                "posm_available": 0, "depthm_available": 0,
                                "DVL_available": 0, "cmps_available": 0, "random_seed": seed,
                                "v_EB_B_x": 0.0, "skip_simulation_plot": 1,
                                "max_memory_MB": 400})
    imu = {"h_IMU": H_IMU}
    for a in "xyz":
        imu.update({f"pd_mn_gyro_{a}": pg, f"std_Domg_gyro_bias_{a}": qg,
                    f"T_Domg_gyro_bias_{a}": Tg, f"pd_mn_acc_{a}": pa,
                    f"std_Df_acc_bias_{a}": qa, f"T_Df_acc_bias_{a}": Ta,
                    f"std_Domg_gyro_sf_{a}": 0.0, f"std_Df_acc_sf_{a}": 0.0})
    _set(wd / "IMU_sim.ini", imu)
    (wd / "trajrate.py").write_text("def trajrate(t, h):\n"
                                    "    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)\n")


def run_model(name: str, model: tuple, hours: float, root: Path, seed: int) -> list:
    from navlab.preproc.allan_run import run_allan
    from navlab.simulator.run import run_simulator
    wd = root / f"{name}_{seed}"
    make_static_workdir(wd, model, hours, seed)
    t0 = time.perf_counter()
    run_simulator(wd, quiet=True, plot=False)
    t1 = time.perf_counter()
    res = run_allan(wd, save=wd / "allan_figures", show=False)
    t2 = time.perf_counter()
    print(f"\n{name} (seed {seed}): {hours:g} h at {1 / H_IMU:g} Hz; navlab-sim {t1 - t0:.0f} s, "
          f"navlab-allan {t2 - t1:.1f} s; figures in {wd / 'allan_figures'}")
    print(f"{'axis':7} {'param':4} {'true':>10} {'recovered':>10} {'error %':>8} "
          f"{'claimed std %':>13}")
    rows = []
    for a in res.axes:
        f = a.fit
        i = 0 if a.group == "gyro" else 3
        for p, true, got, rel in (("N", model[i], f.N, f.rel_std["N"]),
                                  ("q", model[i + 1], f.q, f.rel_std["q"]),
                                  ("T", model[i + 2], f.T, f.rel_std["T"])):
            err = 100.0 * (got / true - 1.0)
            rows.append((a.group, p, true, got, rel))
            print(f"{a.name:7} {p:4} {true:10.4g} {got:10.4g} {err:+8.1f} {100 * rel:13.1f}")
    print("pooled over x, y, z (geometric mean):")
    for group in ("gyro", "acc"):
        for p in "NqT":
            sel = [r for r in rows if r[0] == group and r[1] == p]
            got = math.exp(np.mean([math.log(r[3]) for r in sel]))
            rel = math.sqrt(sum(r[4] ** 2 for r in sel)) / len(sel)
            print(f"  {group:4} {p}: true {sel[0][2]:.4g} recovered {got:.4g} "
                  f"({100 * (got / sel[0][2] - 1):+.1f} %, claimed std {100 * rel:.1f} %)")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=6.0)
    ap.add_argument("--seed", type=int, default=2024, help="first seed")
    ap.add_argument("--seeds", type=int, default=1, help="runs per model (seed, seed+1, ...)")
    ap.add_argument("--keep", metavar="DIR", help="keep the working directories in DIR")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        summary = {}
        for name, model in MODELS.items():
            for seed in range(args.seed, args.seed + args.seeds):
                summary.setdefault(name, []).extend(run_model(name, model, args.hours, root,
                                                              seed))
    print(f"\nsummary over {args.seeds} run(s) x 3 axes per model and sensor: RMS error of the "
          "recovered value, mean claimed std, share of axes within 10 %; the Cramer-Rao bound "
          "of the true model for a record this long (navlab.preproc.allan_bound: no unbiased "
          "estimator has a smaller std) and the share within 10 % an estimator at that bound "
          "would have")
    from navlab.preproc.allan_bound import noise_model_bound
    for name, rows in summary.items():
        model = MODELS[name]
        for group in ("gyro", "acc"):
            i = 0 if group == "gyro" else 3
            bound = noise_model_bound(*model[i:i + 3], H_IMU, args.hours * 3600.0)
            for p in "NqT":
                sel = [r for r in rows if r[0] == group and r[1] == p]
                err = np.array([r[3] / r[2] - 1.0 for r in sel])
                claimed = np.mean([r[4] for r in sel])
                print(f"  {name:4} {group:4} {p}: RMS {100 * np.sqrt(np.mean(err**2)):5.1f} %, "
                      f"claimed {100 * claimed:5.1f} %, within 10 %: "
                      f"{np.sum(np.abs(err) < 0.1)}/{err.size}; bound "
                      f"{100 * getattr(bound, p):5.2f} %, at the bound within 10 %: "
                      f"{bound.within(0.1, p):.2f}")


if __name__ == "__main__":
    main()
