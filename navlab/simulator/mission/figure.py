"""navlab-plan's figure: map of the track, depth profile over the seabed, availability timeline.

One figure, three panels: the planned track (thin, grey) and the steered one (coloured by leg)
in the local map with the transponders and the USBL ship; the depth and the seabed against
time, with the deepest depth at which the DVL still has bottom lock; one row per sensor
(and per transponder) coloured by the reason it measures or not (:data:`.availability.REASONS`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.simulator.mission import availability as AV
from navlab.simulator.mission.path import sample_path

__all__ = ["draw_plan", "timeline_rows", "REASON_COLOURS"]

#: reason code -> colour of the timeline
REASON_COLOURS = {AV.OK: "tab:green", AV.TOO_HIGH: "tab:orange", AV.TOO_LOW: "tab:brown",
                  AV.SUBMERGED: "lightgrey", AV.FIX_DELAY: "gold", AV.OUT_OF_RANGE: "tab:red",
                  AV.OUTSIDE_CONE: "tab:purple"}


def timeline_rows(plan, sensors: list, every_s: float = 1.0):
    """(times (M,) [s], [(label, reason (M,) int8)]) of the availability timeline: each
    ``(name, rule)`` of ``sensors``, then each transponder, then the USBL, about every
    ``every_s`` seconds."""
    r = plan.run
    step = max(1, int(round(every_s / plan.h)))
    k = np.arange(0, len(r.t), step)
    rows = [(name, plan.available(rule, k)[1]) for name, rule in sensors]
    if len(plan.transponders):
        ok = plan.range_mask(k)[0]
        for j, num in enumerate(plan.numbers):
            rows.append((f"LBL {num}", np.where(ok[:, j], AV.OK, AV.OUT_OF_RANGE)
                         .astype(np.int8)))
    if plan.usbl is not None:
        rows.append(("USBL", plan.available("usbl", k)[1]))
    return r.t[k], rows


def draw_plan(plan, sensors: list, path=None, show: bool = False):
    """Draw the plan's figure (module docstring).

    Parameters
    ----------
    plan : navlab.simulator.mission.run.MissionPlan
    sensors : list of (name, availability rule) of the simulated aiding sensors.
    path : str or os.PathLike, optional
        Save the figure there (PNG).
    show : bool, optional
        A pyplot figure (for a window) instead of an off-screen one (Agg).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if show:
        import matplotlib.pyplot as plt
        fig = plt.figure(num="navlab-plan", figsize=(11, 9), clear=True, layout="constrained")
    else:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(11, 9), layout="constrained")
    gs = fig.add_gridspec(3, 1, height_ratios=(3, 1.5, 1.2))
    _draw_map(fig.add_subplot(gs[0]), plan)
    _draw_depth(fig.add_subplot(gs[1]), plan)
    _draw_timeline(fig.add_subplot(gs[2]), plan, sensors)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=90)
    return fig


def _draw_map(ax, plan) -> None:
    r, tr = plan.run, plan.track
    n, e = sample_path(tr.segments)
    ax.plot(e, n, color="0.6", lw=3, alpha=0.5, label="planned track")
    step = max(1, len(r.t) // 20000)
    legs = np.repeat(r.leg, max(1, int(round(plan.spec.options.control_period_s / plan.h))))
    legs = np.concatenate((legs, np.full(max(0, len(r.t) - len(legs)), legs[-1])))[:len(r.t)]
    for i, leg in enumerate(tr.legs):
        sel = np.flatnonzero(legs == i)[::step]
        if len(sel):
            ax.plot(r.east[sel], r.north[sel], lw=1, label=f"leg {leg.name} ({leg.type})")
    ax.plot([0], [0], "k^", ms=8, label="start")
    if len(plan.transponders):
        ax.plot(plan.transponders[:, 1], plan.transponders[:, 0], "rv", ms=8,
                label="transponders")
        for (tn, te, _), num in zip(plan.transponders, plan.numbers):
            ax.annotate(str(num), (te, tn), textcoords="offset points", xytext=(4, 4))
    if plan.usbl is not None:
        ax.plot([plan.usbl[1]], [plan.usbl[0]], "ms", ms=8, label="USBL ship")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{plan.path.name}: {tr.length / 1000:.3f} km planned, "
                 f"{len(r.surfacings)} surfacing(s)", fontsize=10)


def _draw_depth(ax, plan) -> None:
    r = plan.run
    step = max(1, len(r.t) // 20000)
    t = r.t[::step] / 3600.0
    av = plan.spec.availability
    ax.plot(t, r.seabed[::step], color="saddlebrown", label="seabed")
    ax.plot(t, np.maximum(r.seabed[::step] - av.DVL_max_altitude_m, 0.0), color="tab:orange",
            ls=":",
            label=f"DVL range limit ({av.DVL_max_altitude_m:g} m altitude)")
    ax.plot(t, r.z[::step], color="tab:blue", label="vehicle depth")
    ax.invert_yaxis()
    ax.set_xlabel("time [h]")
    ax.set_ylabel("depth [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def _draw_timeline(ax, plan, sensors) -> None:
    t, rows = timeline_rows(plan, sensors)
    th = t / 3600.0
    seen = set()
    for y, (label, reason) in enumerate(rows):
        edges = np.flatnonzero(np.diff(reason)) + 1
        starts = np.concatenate(([0], edges))
        ends = np.concatenate((edges, [len(reason)]))
        for a, b in zip(starts, ends):
            code = int(reason[a])
            t1 = th[b] if b < len(th) else th[-1]
            ax.barh(y, t1 - th[a], left=th[a], height=0.7, color=REASON_COLOURS[code],
                    label=None if code in seen else AV.REASONS[code])
            seen.add(code)
    ax.set_yticks(range(len(rows)), [lab for lab, _ in rows])
    ax.set_xlabel("time [h]")
    ax.set_xlim(th[0], th[-1])
    ax.invert_yaxis()
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("availability from the geometry", fontsize=10)
