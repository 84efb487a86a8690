"""``navlab-batch plot study.ini``: the figures of a study, in the plot menu's style
(navlab/plot/style.py: the real-time filter green, the smoother red, predicted std dashed).

* accuracy against each varied key (one figure per key, and per window): the RMS true error of
  horizontal position, depth, roll, pitch, yaw and velocity, mean over the seeds with +-1 std
  of the spread over the seeds (bars) and every seed (dots), and beside it the estimator's
  predicted std (RMS over the run, mean over the seeds, dashed); one line per combination of the
  other varied keys;
* consistency: ANEES of position and attitude per case with the two-sided 95 % chi-square
  bounds over the seeds (grey bars), and the expected value 3.
"""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from navlab.batch.metrics import QUANTITIES, window_name
from navlab.batch.study import expand_cases, read_study, value_text
from navlab.batch.tables import RESULTS_FILE, SUMMARY_FILE, read_csv
from navlab.core.errors import ConfigError
from navlab.plot.style import FIG_SIZE, style

__all__ = ["plot_study", "accuracy_figure", "anees_figure"]

LABELS = {"h": "horizontal position [m]", "depth": "depth [m]", "roll": "roll [deg]",
          "pitch": "pitch [deg]", "yaw": "yaw [deg]", "vel": "velocity [m/s]"}
#: colours of the series when more than one key is varied
SERIES_COLORS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:olive", "tab:cyan")


def _f(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _roles(estimate: str) -> tuple[str, str]:
    return ("smooth", "std_smooth") if estimate == "smooth" else ("KF", "std_KF")


def _use_log(values) -> bool:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    return v.size > 1 and bool(np.all(v > 0)) and v.max() / v.min() >= 10


def accuracy_figure(fig, study, rows: list[dict], key: str, window=None) -> None:
    """Draw the accuracy against varied key ``key`` into ``fig`` (module docstring)."""
    name = (lambda m: m) if window is None else (lambda m: window_name(m, window))
    role, std_role = _roles(study.config.estimate)
    # zip: every varied key moves with this one, so one series; full grid: one per combination
    others = [] if study.config.grid == "zip" else [k for k in study.varied_names if k != key]
    ok = [r for r in rows if r["status"] == "ok"]
    groups: dict[tuple, dict[float, list]] = defaultdict(lambda: defaultdict(list))
    for r in ok:
        groups[tuple(r[k] for k in others)][_f(r[key])].append(r)
    axs = fig.subplots(2, 3).ravel()
    xs_all = [x for g in groups.values() for x in g]
    for ax, (q, unit) in zip(axs, QUANTITIES.items()):
        for i, (other, by_x) in enumerate(sorted(groups.items())):
            xs = np.array(sorted(by_x))
            err = [np.array([_f(r[name(f"{q}_rms_{unit}")]) for r in by_x[x]]) for x in xs]
            std = [np.array([_f(r[name(f"{q}_std_mean_{unit}")]) for r in by_x[x]]) for x in xs]
            mean = np.array([np.nanmean(e) for e in err])
            spread = np.array([np.nanstd(e, ddof=1) if e.size > 1 else 0.0 for e in err])
            pred = np.array([np.nanmean(s) for s in std])
            st, sd = style(role), style(std_role)
            color = st.color if len(groups) == 1 else SERIES_COLORS[i % len(SERIES_COLORS)]
            tag = "" if not others else " (" + ", ".join(
                f"{k.split(':')[1]} {v}" for k, v in zip(others, other)) + ")"
            ax.errorbar(xs, mean, yerr=spread, color=color, marker="o", linestyle="-",
                        linewidth=st.linewidth, capsize=3,
                        label=f"true error RMS, mean +-1 std over seeds{tag}")
            for x, e in zip(xs, err):
                ax.plot(np.full(e.size, x), e, linestyle="None", marker=".", color=color,
                        alpha=0.35, markersize=4)
            ax.plot(xs, pred, color=color, linestyle=sd.linestyle, linewidth=sd.linewidth,
                    marker="x", label=f"predicted std (RMS){tag}")
        if _use_log(xs_all):
            ax.set_xscale("log")
        ax.set_ylim(bottom=0)
        ax.set_ylabel(LABELS[q])
        ax.set_xlabel(key)
        ax.grid(True, alpha=0.3)
    handles, labels = axs[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize="x-small")
    where = "whole run" if window is None else f"window {window[0]:g}-{window[1]:g} s"
    est = "smoother" if study.config.estimate == "smooth" else "real-time Kalman filter"
    moved = [k for k in study.varied_names if k != key and not others]
    with_ = f"\n(with {', '.join(moved)}: grid = zip)" if moved else ""
    fig.suptitle(f"{study.path.name}: accuracy of the {est} against {key} ({where}, "
                 f"{len(study.seeds)} seeds per case){with_}", fontsize="medium")
    rows_legend = (len(labels) + 1) // 2
    fig.tight_layout(rect=(0, 0.03 + 0.025 * rows_legend, 1, 1))


def anees_figure(fig, study, summary: list[dict], window=None) -> None:
    """ANEES of position and attitude per case with the 95 % bounds (module docstring)."""
    name = (lambda m: m) if window is None else (lambda m: window_name(m, window))
    role = _roles(study.config.estimate)[0]
    axs = fig.subplots(2, 1, sharex=True)
    x = np.arange(len(summary))
    labels = [r["case"] + "\n" + "\n".join(f"{k.split(':')[1]}={r[k]}"
                                            for k in study.varied_names) for r in summary]
    for ax, q, title in zip(axs, ("pos", "att"), ("position dp_L", "attitude eps_L")):
        a = np.array([_f(r.get(name(f"anees_{q}"))) for r in summary])
        lo = np.array([_f(r.get(name(f"anees_{q}_lo"))) for r in summary])
        hi = np.array([_f(r.get(name(f"anees_{q}_hi"))) for r in summary])
        ax.bar(x, hi - lo, bottom=lo, width=0.6, color="0.85", edgecolor="0.6",
               label="95 % chi-square bounds over the seeds")
        ax.axhline(3.0, color="black", linewidth=0.8, linestyle=":", label="expected (3 dof)")
        inside = (a >= lo) & (a <= hi)
        st = style(role)
        ax.plot(x[inside], a[inside], linestyle="None", marker="o", color=st.color,
                label="ANEES inside")
        ax.plot(x[~inside], a[~inside], linestyle="None", marker="X", color="black",
                markersize=8, label="ANEES outside")
        ax.set_ylabel(f"ANEES {title}")
        top = np.nanmax(np.concatenate([a, hi, [3.0]]))
        ax.set_ylim(0, 1.6 * top)                  # room for the legend above the bars
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper right", ncol=2)
    axs[1].set_xticks(x, labels, fontsize="x-small")
    where = "whole run" if window is None else f"window {window[0]:g}-{window[1]:g} s"
    fig.suptitle(f"{study.path.name}: consistency (NEES averaged over steps and seeds, {where})",
                 fontsize="medium")
    fig.tight_layout()


def _file_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def plot_study(study_file, save=None) -> list[Path]:
    """Draw every figure of the study (module docstring) from its CSV files; ``save``: write
    them as PNG into that folder (headless), else show them (needs a display).  Returns the
    files written."""
    from matplotlib.figure import Figure
    study = read_study(study_file)
    res_path, sum_path = study.base / RESULTS_FILE, study.base / SUMMARY_FILE
    if not res_path.is_file() or not sum_path.is_file():
        raise ConfigError(f"no {RESULTS_FILE} / {SUMMARY_FILE} next to the study: run "
                          f"'navlab-batch {study.path.name}' first", file=res_path)
    rows, summary = read_csv(res_path), read_csv(sum_path)
    current = {c.case_id: {k: value_text(v) for k, v in c.values.items()}
               for c in expand_cases(study)}
    if set(current) != {r["case"] for r in summary} or any(
            any(r.get(k) != v for k, v in current[r["case"]].items()) for r in summary):
        raise ConfigError(f"{sum_path.name} is not from the cases of {study.path.name} as it "
                          f"is now: run 'navlab-batch {study.path.name}' first", file=sum_path)
    specs = []
    for window in [None, *study.windows]:
        suffix = "" if window is None else f"@{window[0]:g}-{window[1]:g}"
        for key in study.varied_names:
            specs.append((f"batch_accuracy_{_file_part(key)}{suffix}",
                          lambda fig, k=key, w=window: accuracy_figure(fig, study, rows, k, w)))
        specs.append((f"batch_anees{suffix}",
                      lambda fig, w=window: anees_figure(fig, study, summary, w)))
    if save is not None:
        out = Path(save)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for stem, draw in specs:
            fig = Figure(figsize=FIG_SIZE)
            draw(fig)
            path = out / f"{_file_part(stem.replace('@', '_'))}.png"
            fig.savefig(path, format="png", dpi=100)
            written.append(path)
        return written
    from navlab.plot.menu import can_show_windows
    if not can_show_windows():
        raise ConfigError("no display to show the figures: use --save DIR", key="--save")
    import matplotlib.pyplot as plt
    for stem, draw in specs:
        draw(plt.figure(num=stem, figsize=FIG_SIZE, clear=True))
    plt.show()
    return []
