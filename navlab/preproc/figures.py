"""Preproc figures (guide C.1 step 10): each sensor against time, the position track with the
wild-point marks (C.1.1), and for lever-arm compensated sensors the measurement before
compensation dotted.  Always saved as PNG under ``<workdir>/preproc_figures/``; shown as well
when a display exists and the run is interactive.  Figures are redrawn (and re-saved) when the
interval or the wild points change.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["FIG_DIR", "SensorPanels", "plot_sensor", "draw_positions",
           "plot_positions", "plot_all"]

FIG_DIR = "preproc_figures"


@dataclass
class SensorPanels:
    """What one sensor figure shows: times ``t`` (K,) [s after start_time]; ``panels`` title ->
    (K, n) array in display units; ``raw`` title -> (K, n) before compensation (dotted), same
    titles; ``labels`` per panel column names; ``unit`` per panel."""
    name: str
    t: np.ndarray
    panels: dict
    unit: dict
    labels: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)


def plot_sensor(fig_dir: Path, s: SensorPanels, show: bool = False) -> Path:
    """One figure per sensor, a panel per quantity, saved as ``<fig_dir>/<name>.png``."""
    n = len(s.panels)
    size = (10, 2.6 * n + 0.8)
    # constrained layout keeps the x-axis label and the title inside the saved figure (a
    # one-panel figure such as DVL.png or depthm.png clipped its label with the default layout)
    if show:
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(n, 1, figsize=size, sharex=True, squeeze=False,
                                 num=f"preproc: {s.name}", clear=True, layout="constrained")
    else:                               # off-screen: no pyplot figure, the backend untouched
        from matplotlib.figure import Figure
        fig = Figure(figsize=size, layout="constrained")
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    for ax, (title, y) in zip(axes[:, 0], s.panels.items()):
        y = np.asarray(y).reshape(len(s.t), -1)
        labels = s.labels.get(title) or [None] * y.shape[1]
        raw = s.raw.get(title)
        for j in range(y.shape[1]):
            line, = ax.plot(s.t, y[:, j], lw=0.8, label=labels[j])
            if raw is not None:
                ax.plot(s.t, np.asarray(raw).reshape(len(s.t), -1)[:, j], ":", lw=1.2,
                        color=line.get_color())
        ax.set_ylabel(f"{title} [{s.unit.get(title, '-')}]")
        ax.grid(True, alpha=0.3)
        if any(labels):
            ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s after start_time]")
    note = " (dotted: before lever-arm/misalignment compensation)" if s.raw else ""
    fig.suptitle(f"{s.name}{note}")
    return _finish(fig, fig_dir / f"{s.name}.png", show)


def _finish(fig, path: Path, show: bool) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    if show:
        import matplotlib.pyplot as plt
        plt.show(block=False)
        plt.pause(0.05)
    return path


def draw_positions(ax, editor, raw_ne=None) -> None:
    """Position track (east right, north up, metres) with the marks of guide C.1.1: forward
    pass circles, backward squares, red = wild point, green = accepted because too many in a row;
    removed points grey crosses; ``raw_ne`` (K, 2) before lever-arm compensation, dotted."""
    from matplotlib.colors import to_rgba_array
    ne = editor.ne
    kept = editor.kept
    if raw_ne is not None:
        ax.plot(raw_ne[:, 1], raw_ne[:, 0], ":", color="0.5", lw=0.8, label="before lever arm")
    ax.plot(ne[kept, 1], ne[kept, 0], "-", color="tab:blue", lw=0.6)
    colours = np.where(kept[:, None], to_rgba_array("tab:blue"), to_rgba_array("0.6"))
    pts = ax.scatter(ne[:, 1], ne[:, 0], s=9, c=colours, picker=5, zorder=3,
                     label="positions (click: remove/restore)")
    pts.navlab_index = np.arange(len(ne))
    gone = ~kept
    if gone.any():
        ax.plot(ne[gone, 1], ne[gone, 0], "x", color="0.4", ms=6, label="removed")
    r = editor.result
    if r is not None:
        marks = ((r.forward == 2.0, "o", "red", "forward: wild point"),
                 (r.forward == 0.3, "o", "green", "forward: accepted, too many in a row"),
                 (r.backward == 1.8, "s", "red", "backward: wild point"),
                 (r.backward == 0.2, "s", "green", "backward: accepted, too many in a row"))
        for m, mk, col, lab in marks:
            if m.any():
                ax.plot(ne[m, 1], ne[m, 0], mk, mfc="none", mec=col, ms=12 if mk == "o" else 9,
                        mew=1.3, label=lab)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"positions: {int(kept.sum())} of {len(ne)} kept")


def plot_positions(fig_dir: Path, editor, raw_ne=None, show: bool = False) -> Path:
    """The position track figure, saved as ``<fig_dir>/posm_track.png``; without ``show`` drawn
    off-screen (no pyplot figure, so no window flashes up while the edit window is open)."""
    path = fig_dir / "posm_track.png"
    if not show:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(9, 8))
        draw_positions(fig.add_subplot(), editor, raw_ne)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=90)
        return path
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 8), num="preproc: posm track", clear=True)
    draw_positions(ax, editor, raw_ne)
    return _finish(fig, path, show)


def plot_all(workdir, series: list, editor=None, raw_ne=None, show: bool = False) -> list:
    """All figures; returns the paths saved."""
    fig_dir = Path(workdir) / FIG_DIR
    paths = [plot_sensor(fig_dir, s, show) for s in series]
    if editor is not None and len(editor.t):
        paths.append(plot_positions(fig_dir, editor, raw_ne, show))
    return paths
