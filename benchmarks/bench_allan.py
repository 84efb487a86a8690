"""navlab-allan against the simulator: a static record per IMU model, recovered vs true.

For a MEMS and a tactical FOG model (IMU_sim.ini values from docs/noise-parameters.md), navlab-sim
simulates a vehicle at rest (trajrate zero, zero velocity, only the IMU) for ``--hours`` (default
6) at 100 Hz; navlab-allan (``run_allan``) analyses data/ and this script prints, per axis, the
simulator's white-noise density, Markov std and time constant next to the recovered values, the
fit's claimed relative std, for the Allan-deviation fit and the maximum-likelihood fit
(navlab.preproc.allan_ml), and the 3-axis pooled estimate (geometric mean: the three axes are
independent records of the same model).  Then: with ``--mc K``, the ML fit on K synthetic records
per model and sensor (its spread against the Cramer-Rao bound, the coverage of its claimed std,
the calibration of its spectrum test); records the model does not fit (rate random walk,
flicker, two Markov processes) and what each fit says of them; the information the block
averaging of long records loses.

Run: ``PYTHONPATH=. python benchmarks/bench_allan.py [--hours 6] [--seeds 3] [--mc 100]
[--keep DIR]``.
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
    print(f"{'axis':7} {'param':4} {'true':>10} {'Allan fit':>10} {'error %':>8} {'std %':>6} "
          f"{'ML':>10} {'error %':>8} {'std %':>6}  ML spectrum test")
    rows = []
    for a in res.axes:
        f, ml = a.fit, a.ml
        i = 0 if a.group == "gyro" else 3
        for j, (p, got, rel) in enumerate((("N", f.N_fit, f.rel_std["N"]),
                                           ("q", f.q, f.rel_std["q"]),
                                           ("T", f.T, f.rel_std["T"]))):
            true = model[i + j]
            got_ml, rel_ml = (ml.N, ml.q, ml.T)[j], ml.rel_std[p]
            rows.append((a.group, p, true, got, rel, got_ml, rel_ml, ml.fits))
            test = f"p = {ml.p_fit:.2g}{'' if ml.fits else ' NOT USED'}" if p == "N" else ""
            print(f"{a.name:7} {p:4} {true:10.4g} {got:10.4g} {100 * (got / true - 1):+8.1f} "
                  f"{100 * rel:6.1f} {got_ml:10.4g} {100 * (got_ml / true - 1):+8.1f} "
                  f"{100 * rel_ml:6.1f}  {test}")
    for group in ("gyro", "acc"):          # the three axes as independent records of one model
        sel = [r for r in rows if r[0] == group and r[1] == "T"]
        got = math.exp(np.mean([math.log(r[5]) for r in sel]))
        rel = math.sqrt(sum(r[6] ** 2 for r in sel)) / len(sel)
        print(f"  {group} T pooled over x, y, z (geometric mean of the ML estimates): "
              f"{100 * (got / sel[0][2] - 1):+.1f} % (claimed std {100 * rel:.1f} %)")
    return rows


def _record(rng, n, N, q, T):
    """White noise + the core's exact Markov draws: the simulator's IMU error model."""
    from navlab.core.stochastic import simulate_markov
    return simulate_markov(q, T, H_IMU, rng, n) + rng.standard_normal(n) * N / math.sqrt(H_IMU)


def monte_carlo(k: int, hours: float, seed: int) -> None:
    """The ML fit on k synthetic records per model and sensor against the bound."""
    from navlab.preproc.allan_bound import noise_model_bound
    from navlab.preproc.allan_ml import fit_ml
    n = int(round(hours * 3600.0 / H_IMU))
    print(f"\nMonte Carlo: {k} synthetic {hours:g} h records at {1 / H_IMU:g} Hz per model and "
          "sensor (white + the core's exact Markov draws), ML fit: mean and std of the relative "
          "error, std / bound (its standard error 1/sqrt(2k) = "
          f"{1 / math.sqrt(2 * k):.2f}), share within 1 claimed std (0.68 expected) and within "
          "10 %; spectrum test: share rejected at p < 0.05 (0.05 expected) and at the "
          "misfit level p < 0.001")
    for name, model in MODELS.items():
        for group, i in (("gyro", 0), ("acc", 3)):
            N, q, T = model[i:i + 3]
            b = noise_model_bound(N, q, T, H_IMU, n * H_IMU)
            rng = np.random.default_rng(seed + 7919 * i + (0 if name == "MEMS" else 104729))
            err, rel, p = [], [], []
            t0 = time.process_time()
            for _ in range(k):
                f = fit_ml(_record(rng, n, N, q, T), H_IMU)
                err.append([f.N / N - 1, f.q / q - 1, f.T / T - 1])
                rel.append([f.rel_std[x] for x in "NqT"])
                p.append(f.p_fit)
            err, rel, p = np.array(err), np.array(rel), np.array(p)
            cpu = (time.process_time() - t0) / k
            for j, x in enumerate("NqT"):
                e = err[:, j]
                bj = getattr(b, x)
                print(f"  {name:4} {group:4} {x}: mean {100 * e.mean():+6.2f} %, std "
                      f"{100 * e.std(ddof=1):6.2f} %, bound {100 * bj:6.2f} %, std/bound "
                      f"{e.std(ddof=1) / bj:5.2f}, within claimed std "
                      f"{np.mean(np.abs(e) < rel[:, j]):.2f}, within 10 % "
                      f"{np.mean(np.abs(e) < 0.1):.2f}"
                      f" (bound: {b.within(0.1, x):.2f})")
            print(f"  {name:4} {group:4} spectrum test: p < 0.05 {np.mean(p < 0.05):.2f}, "
                  f"p < 0.001 {np.mean(p < 1e-3):.2f}; {cpu:.2f} s CPU per fit")


def _flicker(rng, n, std):
    """Flicker (1/f power) noise of std ``std``: white Fourier coefficients shaped by f^-1/2."""
    f = np.fft.rfftfreq(n, H_IMU)
    f[0] = f[1]
    x = np.fft.irfft((rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
                     / np.sqrt(f), n)
    return x / x.std() * std


def misfit(hours: float, seed: int, k: int = 5) -> None:
    """Records the model does not describe: what the ML fit and the Allan fit report (k each)."""
    from navlab.preproc.allan import allan_curve, fit_noise
    from navlab.preproc.allan_ml import fit_ml
    n = int(round(hours * 3600.0 / H_IMU))
    N = MODELS["MEMS"][0]
    print(f"\nrecords the white + Markov model does not fit ({k} records each of {hours:g} h at "
          f"{1 / H_IMU:g} Hz, white noise N = {N:.3g} rad/sqrt(s) plus):")
    rng = np.random.default_rng(seed)
    cases = {"rate random walk K = 1e-6 rad/s/sqrt(s)":
             lambda: np.cumsum(rng.standard_normal(n)) * 1e-6 * math.sqrt(H_IMU),
             "flicker of std 3e-5 rad/s": lambda: _flicker(rng, n, 3e-5),
             "two Markov biases (q 2e-5, T 5 s; q 2e-5, T 500 s)":
             lambda: _record(rng, n, 1e-12, 2e-5, 5.0) + _record(rng, n, 1e-12, 2e-5, 500.0)}
    for label, draw in cases.items():
        print(f"  {label}:")
        for _ in range(k):
            y = draw() + rng.standard_normal(n) * N / math.sqrt(H_IMU)
            ml = fit_ml(y, H_IMU)
            a = fit_noise(allan_curve(y, H_IMU)) if _ == 0 else None
            why = "; ".join(x.split(":")[0].split("(")[0].strip() for x in ml.notes)
            print(f"    ML T = {ml.T:.4g} s (+-{100 * ml.rel_std['T']:.3g} %), p = {ml.p_fit:.2g}, "
                  f"LR white {ml.lr_white:.3g}, LR random walk {ml.lr_rw:.3g}: "
                  f"{'fits' if ml.fits else 'NOT USED: ' + why}")
            if a is not None:
                print(f"    (Allan fit of the first: T = {a.T:.4g} s (+-{100 * a.rel_std['T']:.3g}"
                      f" %), K {a.K_fit:.3g}; {'; '.join(a.notes) or 'no note'})")


def block_loss() -> None:
    """The information lost by averaging blocks of m samples for long records (memory)."""
    from navlab.preproc.allan_bound import noise_model_bound
    from navlab.preproc.allan_ml import MAX_SAMPLES, block_fisher, block_length
    print(f"\nlong records are fitted on averages of m samples (at most {MAX_SAMPLES} of them):"
          " relative std of the fit (the block averages' bound) / the full-rate bound")
    for name, model in MODELS.items():
        for group, i in (("gyro", 0), ("acc", 3)):
            for hours, hz in ((24.0, 100.0), (24.0, 400.0)):
                h = 1.0 / hz
                n = int(hours * 3600 * hz)
                m = block_length(n)
                full = noise_model_bound(*model[i:i + 3], h, hours * 3600.0)
                F = block_fisher(*model[i:i + 3], h, m, n // m)
                rel = np.sqrt(np.diag(np.linalg.inv(F)))
                print(f"  {name:4} {group:4} {hours:g} h at {hz:g} Hz (m = {m}): N "
                      f"{rel[0] / full.N:.3f}, q {rel[1] / full.q:.4f}, T {rel[2] / full.T:.4f}")


def print_summary(summary: dict, hours: float, seeds: int) -> None:
    """The navlab-sim runs' summary: Allan fit and ML against the bound."""
    print(f"\nsummary over {seeds} navlab-sim run(s) x 3 axes per model and sensor: RMS "
          "error of the recovered value, mean claimed std, axes within 10 %, for the Allan fit "
          "and the ML estimate; the Cramer-Rao bound of the true model for a record this long "
          "(navlab.preproc.allan_bound) and the share within 10 % an unbiased estimator at the "
          "bound would have")
    from navlab.preproc.allan_bound import noise_model_bound
    for name, rows in summary.items():
        model = MODELS[name]
        for group in ("gyro", "acc"):
            i = 0 if group == "gyro" else 3
            bound = noise_model_bound(*model[i:i + 3], H_IMU, hours * 3600.0)
            for p in "NqT":
                sel = [r for r in rows if r[0] == group and r[1] == p]
                text = []
                for label, k in (("Allan", 3), ("ML", 5)):
                    err = np.array([r[k] / r[2] - 1.0 for r in sel])
                    claimed = np.mean([r[k + 1] for r in sel])
                    text.append(f"{label} RMS {100 * np.sqrt(np.mean(err**2)):5.1f} % claimed "
                                f"{100 * claimed:5.1f} % within 10 % {np.sum(np.abs(err) < 0.1)}"
                                f"/{err.size}")
                print(f"  {name:4} {group:4} {p}: {'; '.join(text)}; bound "
                      f"{100 * getattr(bound, p):5.2f} %, at the bound within 10 %: "
                      f"{bound.within(0.1, p):.2f}")
        n_fit = sum(r[7] for r in rows if r[1] == "N")
        print(f"  {name}: the ML spectrum test accepted {n_fit} of "
              f"{sum(1 for r in rows if r[1] == 'N')} axes (the ini lines took the ML estimate)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=6.0)
    ap.add_argument("--seed", type=int, default=2024, help="first seed")
    ap.add_argument("--seeds", type=int, default=1,
                    help="navlab-sim runs per model (seed, seed+1, ...; 0: none)")
    ap.add_argument("--keep", metavar="DIR", help="keep the working directories in DIR")
    ap.add_argument("--mc", type=int, default=0, metavar="K",
                    help="also K synthetic records per model and sensor (ML fit only): its "
                         "spread against the Cramer-Rao bound")
    args = ap.parse_args()
    if args.seeds > 0:
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(args.keep) if args.keep else Path(tmp)
            root.mkdir(parents=True, exist_ok=True)
            summary = {}
            for name, model in MODELS.items():
                for seed in range(args.seed, args.seed + args.seeds):
                    summary.setdefault(name, []).extend(run_model(name, model, args.hours,
                                                                  root, seed))
        print_summary(summary, args.hours, args.seeds)
    if args.mc:
        monte_carlo(args.mc, args.hours, args.seed)
    misfit(args.hours, args.seed)
    block_loss()


if __name__ == "__main__":
    main()
