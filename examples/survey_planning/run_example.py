"""The survey-planning example, end to end: python run_example.py [--jobs N] (README.md).

For every surfacing interval (30, 60, 120 min), without and with a seabed transponder, it
writes a base working directory ``work/surface_NNN/`` or ``work/surface_NNN_transponder/``
(base/*.ini, mission.ini with that ``surface_every_min``, for the transponder option
transponder.ini appended to it and ``LBL_available = 1``, study.ini with one ``window`` line
per 5 minutes of the run), runs its navlab-batch study (two DVL grades x 10 seeds, 6 h each),
then reads the studies' ``study_results.csv`` and writes the decision table
(``decision_table.csv``, ``decision_table.md``) and the error-growth figure
(``figures/error_growth.png``: per 5-minute window the RMS over the seeds of the real-time
filter's horizontal error and the mean of its predicted std).  Finished runs are skipped on a
second call (navlab-batch's fingerprints), so the table is rebuilt from the same seeds'
results.
"""

from __future__ import annotations

import argparse
import csv
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
INTERVALS_MIN = (30, 60, 120)
TRANSPONDER = {False: "none", True: "centre"}   # the option's name in the table
GRADES = {"case000": "600 kHz", "case001": "300 kHz"}
WINDOW_S = 300.0            # the error-growth curve: one navlab-batch window per 5 min


def write_base(work: Path, interval: int, transponder: bool, hours: float | None,
               seeds: int | None) -> Path:
    """work/surface_NNN[_transponder]/ with the example's files; returns its study.ini."""
    base = work / (f"surface_{interval:03d}" + ("_transponder" if transponder else ""))
    base.mkdir(parents=True, exist_ok=True)
    for p in sorted((HERE / "base").glob("*.ini")):
        _write_if_changed(base / p.name, p.read_text())
    mission = re.sub(r"^(surface_every_min\s*=\s*)\S+", rf"\g<1>{interval}",
                     (HERE / "mission.ini").read_text(), count=1, flags=re.M)
    if transponder:
        mission += "\n" + (HERE / "transponder.ini").read_text()
        _write_if_changed(base / "simulator.ini", _set_key(
            (base / "simulator.ini").read_text(), "LBL_available", "1"))
    _write_if_changed(base / "mission.ini", mission)
    if hours is not None:
        _write_if_changed(base / "simulator.ini", _set_key(
            (base / "simulator.ini").read_text(), "sim_stoptime", f"{hours * 3600:g}"))
    study = (HERE / "study.ini").read_text()
    stop = (hours * 3600 if hours is not None else
            float(re.search(r"^sim_stoptime\s*=\s*(\S+)", (base / "simulator.ini").read_text(),
                            flags=re.M).group(1)))
    edges = np.arange(0.0, stop + 1e-9, WINDOW_S if stop >= 4 * WINDOW_S else stop / 4)
    study += "\n% the error-growth curve (written by run_example.py)\n" + "".join(
        f"window = {a:g} {b:g}\n" for a, b in zip(edges[:-1], edges[1:]))
    if seeds is not None:
        study = re.sub(r"^(seeds\s*=\s*)\S+", rf"\g<1>{seeds}", study, count=1, flags=re.M)
    _write_if_changed(base / "study.ini", study)
    return base / "study.ini"


def _set_key(text: str, key: str, value: str) -> str:
    """``text`` (an ini file) with the value of its line ``key = ...`` replaced."""
    new, n = re.subn(rf"^({key}\s*=\s*)\S+", rf"\g<1>{value}", text, count=1, flags=re.M)
    if n != 1:
        raise SystemExit(f"run_example.py: no line '{key} = ...' to set")
    return new


def _write_if_changed(path: Path, text: str) -> None:
    """Rewrite only a changed file (navlab-batch fingerprints the inputs' contents anyway)."""
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def option_curves(base: Path):
    """{case: (window mid-times [s], RMS over the seeds of the horizontal error per window [m],
    mean predicted std per window [m], the case's rows of study_results.csv)} of one study."""
    rows = list(csv.DictReader(open(base / "study_results.csv")))
    windows = [k[len("h_rms_m@"):] for k in rows[0] if k.startswith("h_rms_m@")]
    t = np.array([np.mean([float(x) for x in w.split("-")]) for w in windows])
    out = {}
    for case in GRADES:
        mine = [r for r in rows if r["case"] == case and r["status"] == "ok"]
        if not mine:
            raise SystemExit(f"{base}: no finished run of {case} (see study_results.csv)")
        E = np.array([[float(r[f"h_rms_m@{w}"]) for w in windows] for r in mine])
        S = np.array([[float(r[f"h_std_mean_m@{w}"]) for w in windows] for r in mine])
        out[case] = (t, np.sqrt((E ** 2).mean(axis=0)), S.mean(axis=0), mine)
    return out


def overconfident_pct(runs: list[dict]) -> float:
    """Share [%] of the 5-minute windows in which the filter claims too small a horizontal
    std: the mean over the seeds of the squared error RMS, divided by the mean squared
    predicted std, above the upper two-sided 95 % chi-square bound for 2 degrees of freedom per
    seed, chi2(0.975, 2 n) / (2 n).  (The window's mean is less spread than one epoch's, so the
    bound is on the safe side.)  A consistent filter has about 2.5 % of its windows above."""
    from scipy.stats import chi2
    windows = [k[len("h_rms_m@"):] for k in runs[0] if k.startswith("h_rms_m@")]
    E = np.array([[float(r[f"h_rms_m@{w}"]) for w in windows] for r in runs])
    S = np.array([[float(r[f"h_std_mean_m@{w}"]) for w in windows] for r in runs])
    ratio = (E ** 2).mean(axis=0) / (S ** 2).mean(axis=0)
    dof = 2 * len(runs)
    return 100.0 * float(np.mean(ratio > chi2.ppf(0.975, dof) / dof))


def decision_rows(curves: dict) -> list[dict]:
    """One row per option (DVL grade x surfacing interval x transponder)."""
    rows = []
    for (interval, transponder), per_case in curves.items():
        for case, (t, rms, std, runs) in per_case.items():
            h_rms = np.array([float(r["h_rms_m"]) for r in runs])
            anees = np.mean([float(r["nees_pos"]) for r in runs])
            rows.append({
                "DVL": GRADES[case], "surface_every_min": interval,
                "transponder": TRANSPONDER[transponder], "seeds": len(runs),
                "h_rms_m": round(float(np.sqrt((h_rms ** 2).mean())), 2),
                "h_max_rms_m": round(float(rms.max()), 2),
                "h_std_mean_m": round(float(std.mean()), 2),
                "h_std_max_m": round(float(std.max()), 2),
                "h_final_m": round(float(np.sqrt(np.mean([float(r["h_final_m"]) ** 2
                                                           for r in runs]))), 2),
                "anees_pos": round(float(anees), 2),
                "overconfident_pct": round(overconfident_pct(runs))})
    return rows


def write_table(rows: list[dict], folder: Path) -> None:
    keys = list(rows[0])
    with open(folder / "decision_table.csv", "w", newline="") as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    (folder / "decision_table.md").write_text("\n".join(lines) + "\n")


def draw(curves: dict, path: Path) -> None:
    """One row of panels per transponder option (own vertical scale), one column per
    surfacing interval; in each the two DVL grades' RMS error and mean predicted std."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    intervals = sorted({i for i, _ in curves})
    options = sorted({t for _, t in curves})
    fig, axes = plt.subplots(len(options), len(intervals), squeeze=False, sharey="row",
                             figsize=(5 * len(intervals), 4 * len(options)),
                             layout="constrained")
    for (interval, transponder), per_case in curves.items():
        ax = axes[options.index(transponder), intervals.index(interval)]
        for (case, (t, rms, std, runs)), colour in zip(per_case.items(), ("tab:blue",
                                                                          "tab:red")):
            ax.plot(t / 3600, rms, color=colour, label=f"{GRADES[case]}: RMS of "
                    f"{len(runs)} seeds")
            ax.plot(t / 3600, std, color=colour, ls="--", label=f"{GRADES[case]}: predicted std")
        ax.set_title(f"surfacing every {interval} min, "
                     + ("one transponder" if transponder else "no transponder"))
        ax.set_xlabel("time [h]")
        ax.grid(True, alpha=0.3)
    for row in axes:                                # after plotting: the row's shared scale
        row[0].set_ylim(bottom=0)
        row[0].set_ylabel("horizontal error, real-time filter [m]")
    axes[0, 0].legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--jobs", type=int, default=None, help="parallel runs (navlab-batch -j)")
    p.add_argument("--work", default=str(HERE / "work"), help="folder of the studies")
    p.add_argument("--out", default=str(HERE), help="folder of the table and the figure")
    p.add_argument("--hours", type=float, default=None, help="shorter runs (a quick check)")
    p.add_argument("--seeds", type=int, default=None, help="fewer seeds (a quick check)")
    p.add_argument("--intervals", default=None, help="e.g. 30,60 (default 30,60,120)")
    p.add_argument("--transponder", choices=("both", "without", "with"), default="both",
                   help="the transponder options to run (default both)")
    args = p.parse_args(argv)
    from navlab.batch.runner import run_study
    intervals = (INTERVALS_MIN if args.intervals is None else
                 tuple(int(x) for x in args.intervals.split(",")))
    transponders = {"both": (False, True), "without": (False,), "with": (True,)}[
        args.transponder]
    work, out = Path(args.work), Path(args.out)
    curves, walls, own = {}, {}, 0.0
    for interval in intervals:
        for transponder in transponders:
            study = write_base(work, interval, transponder, args.hours, args.seeds)
            t0 = time.perf_counter()
            res = run_study(study, jobs=args.jobs, quiet=True)
            walls[interval, transponder] = time.perf_counter() - t0
            print(f"surface every {interval} min, transponder {TRANSPONDER[transponder]}: "
                  f"{res.n_run} run(s) done, {res.n_skipped} skipped, {res.n_failed} failed, "
                  f"{walls[interval, transponder]:.0f} s", flush=True)
            if res.n_failed:
                return 1
            curves[interval, transponder] = option_curves(study.parent)
            own += sum(float(r["wall_s"]) for c in curves[interval, transponder].values()
                       for r in c[3])
    rows = decision_rows(curves)
    write_table(rows, out)
    draw(curves, out / "figures" / "error_growth.png")
    print((out / "decision_table.md").read_text(), end="")
    print(f"wrote {out / 'decision_table.csv'}, {out / 'figures' / 'error_growth.png'}; "
          f"wall time {sum(walls.values()):.0f} s; sum of the runs' own wall times {own:.0f} s",
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
