"""plot_exported_results (guide D.1, C.2 step 6): plot the exported files found in a directory.

``plot_exported(workdir)`` reads every export there (:func:`navlab.export.readers.find_exports`: D.1
text, SBET/smrmsg, CSV, GeoJSON, KML, matlab.mat; smooth and realtime) and draws, all exports
overlaid: the track on a map in metres (north/east of the first point of the first export, the
guide's M frame), position (north, east, depth) vs time, attitude vs time and velocity (north, east,
down) vs time, each with +-1 sigma bands where the export has std devs.  With ``compare=OTHER_DIR`` it
also draws the difference of each export to the export of the same file name in OTHER_DIR
(interpolated onto this one's epochs): position in metres north/east/down, attitude in degrees
(wrapped), velocity in m/s, with the +-1 sigma band of the two combined (root sum of squares).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError
from navlab.export.readers import Exported, find_exports
from navlab.core.nvector import lat_long2n_E
from navlab.core.geo import interp, interp_angle, interp_n_E, n_E2M
from navlab.plot.menu import NO_DISPLAY_NOTE, can_show_windows
from navlab.core.rotation import wrap_pi

DEG = 180.0 / np.pi
FORMATS = ("png", "pdf", "svg")


def _new_figure(show: bool, title: str):
    if show:
        import matplotlib.pyplot as plt
        fig = plt.figure(figsize=(9, 7))
    else:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(9, 7))
    fig.suptitle(title)
    return fig


def _time_axis(exports: list[Exported]):
    """(t0, x-label) shared by every figure: seconds after the earliest first epoch."""
    labels = {e.time_label for e in exports}
    t0 = min(float(e.t[0]) for e in exports)
    unit = "UNIX" if labels == {"unix"} else "mixed: UNIX / GPS seconds of week"
    return t0, f"time [s] after {t0:.3f} ({unit})"


def _band(ax, t, y, s, color):
    if s is not None:
        ax.fill_between(t, y - s, y + s, color=color, alpha=0.2, linewidth=0)


def _draw_series(fig, exports, t0, xlabel, rows, ylabels, group):
    """One subplot per row; rows(e) -> list of (y, std or None) per subplot, or None to skip e;
    the legend names each export's file of ``group`` ('position', 'attitude', 'velocity')."""
    axs = fig.subplots(len(ylabels), 1, sharex=True)
    for i, e in enumerate(exports):
        vals = rows(e)
        if vals is None:
            continue
        color = f"C{i % 10}"
        for ax, (y, s) in zip(axs, vals):
            _band(ax, e.t - t0, y, s, color)
            ax.plot(e.t - t0, y, color=color, label=e.label_for(group), linewidth=1)
    for ax, lab in zip(axs, ylabels):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axs[-1].set_xlabel(xlabel)
    if any(ax.lines for ax in axs):
        axs[0].legend(fontsize="x-small", ncol=2, loc="upper right", framealpha=0.6)
    return fig


def _M(e: Exported, n_M0):
    return n_E2M(lat_long2n_E(e.lat, e.long), e.z, n_M0)


def exported_figures(exports: list[Exported], show: bool = False) -> dict:
    """name -> matplotlib Figure: map, position, attitude, velocity (module docstring)."""
    if not exports:
        return {}
    n_M0 = lat_long2n_E(exports[0].lat[0], exports[0].long[0])
    t0, xlabel = _time_axis(exports)
    figs = {}
    fig = _new_figure(show, "Exported track (M frame: north/east of the first point)")
    ax = fig.subplots()
    for i, e in enumerate(exports):
        p = _M(e, n_M0)
        ax.plot(p[:, 1], p[:, 0], color=f"C{i % 10}", label=e.label, linewidth=1)
        ax.plot(p[:1, 1], p[:1, 0], "o", color=f"C{i % 10}")
    ax.set_xlabel("east [m]"), ax.set_ylabel("north [m]"), ax.set_aspect("equal", "datalim")
    ax.grid(True, alpha=0.3), ax.legend(fontsize="small")
    figs["map"] = fig

    def pos(e):
        p, s = _M(e, n_M0), e.std.get("position")
        return [(p[:, k], None if s is None else s[:, k]) for k in range(3)]
    figs["position"] = _draw_series(_new_figure(show, "Exported position (band: +-1 sigma)"), exports, t0,
                                    xlabel, pos, ("north [m]", "east [m]", "depth [m]"),
                                    "position")

    def att(e):
        if e.roll is None:
            return None
        s = e.std.get("attitude")
        ys = (e.roll * DEG, e.pitch * DEG, np.mod(e.yaw * DEG, 360.0))
        return [(y, None if s is None else s[:, k] * DEG) for k, y in enumerate(ys)]
    if any(e.roll is not None for e in exports):
        figs["attitude"] = _draw_series(_new_figure(show, "Exported attitude (band: +-1 sigma)"), exports,
                                        t0, xlabel, att,
                                        ("roll [deg]", "pitch [deg]", "yaw rel. north [deg]"),
                                        "attitude")

    def vel(e):
        return None if e.v_EB_N is None else [(e.v_EB_N[:, k], None) for k in range(3)]
    if any(e.v_EB_N is not None for e in exports):
        figs["velocity"] = _draw_series(_new_figure(show, "Exported velocity v_EB in N"), exports,
                                        t0, xlabel, vel, ("north [m/s]", "east [m/s]",
                                                          "down [m/s]"), "velocity")
    return figs


def _rss(a, b):
    return None if a is None or b is None else np.sqrt(a ** 2 + b ** 2)


def difference(a: Exported, b: Exported) -> dict:
    """a - b at a's epochs inside b's time span: 'pos' (N,3) m north/east/down in a's N frame,
    'att' (N,3) rad wrapped (or None), 'vel' (N,3) m/s (or None), 'std_pos'/'std_att' (RSS of the
    two, or None), and 't'."""
    if a.time_label != b.time_label:
        raise ConfigError(f"cannot compare {a.label} ({a.time_label} time) with {b.label} "
                          f"({b.time_label} time)", key="--compare")
    t = a.t[(a.t >= b.t[0]) & (a.t <= b.t[-1])]
    if t.size == 0:
        raise ConfigError(f"{a.label} and {b.label} do not overlap in time", key="--compare")
    ka = np.searchsorted(a.t, t)
    n_a = lat_long2n_E(a.lat[ka], a.long[ka])
    n_b = interp_n_E(t, b.t, lat_long2n_E(b.lat, b.long))
    from navlab.core.nvector import n_EA_E_and_n_EB_E2p_AB_N
    out = {"t": t, "pos": -n_EA_E_and_n_EB_E2p_AB_N(n_a, n_b, a.z[ka], interp(t, b.t, b.z)),
           "att": None, "vel": None, "std_pos": None, "std_att": None}
    if a.roll is not None and b.roll is not None:
        out["att"] = np.column_stack([wrap_pi(getattr(a, k)[ka] - interp_angle(t, b.t, getattr(b, k)))
                                      for k in ("roll", "pitch", "yaw")])
    if a.v_EB_N is not None and b.v_EB_N is not None:
        out["vel"] = a.v_EB_N[ka] - interp(t, b.t, b.v_EB_N)
    for g in ("position", "attitude"):
        sa, sb = a.std.get(g), b.std.get(g)
        if sa is not None and sb is not None:
            out["std_" + g[:3]] = _rss(sa[ka], interp(t, b.t, sb))
    return out


def compare_figures(mine: list[Exported], other: list[Exported], show: bool = False) -> dict:
    """name -> Figure of the differences of each export to the same-named one in ``other`` (the
    first of each list when no names match)."""
    pairs = [(a, b) for a in mine for b in other if a.label == b.label]
    if not pairs and mine and other:
        pairs = [(mine[0], other[0])]
    figs = {}
    for a, b in pairs:
        d = difference(a, b)
        fig = _new_figure(show, f"Difference {a.label}: this - other (band: +-1 sigma of both)")
        axs = fig.subplots(3, 3, sharex=True)
        groups = (("pos", "std_pos", 1.0, ("north [m]", "east [m]", "down [m]")),
                  ("att", "std_att", DEG, ("roll [deg]", "pitch [deg]", "yaw [deg]")),
                  ("vel", None, 1.0, ("v north [m/s]", "v east [m/s]", "v down [m/s]")))
        t = d["t"] - d["t"][0]
        for col, (key, skey, scale, labels) in enumerate(groups):
            for row in range(3):
                ax = axs[row, col]
                ax.set_ylabel(labels[row])
                ax.grid(True, alpha=0.3)
                if d[key] is None:
                    continue
                s = None if skey is None or d[skey] is None else d[skey][:, row] * scale
                _band(ax, t, np.zeros_like(t), s, "C1")
                ax.plot(t, d[key][:, row] * scale, color="C0", linewidth=1)
        for ax in axs[-1]:
            ax.set_xlabel("time [s]")
        figs[f"diff_{a.label.replace(' ', '_').replace('.', '_')}"] = fig
    return figs


def plot_exported(workdir: str | Path, compare: str | Path | None = None, save: str | Path | None = None,
                  fmt: str = "png", show: bool | None = None) -> list[Path]:
    """Plot the exports in ``workdir`` (module docstring); returns the files saved.

    ``compare``: another directory of exports, plotted as differences.  ``save``: a folder to save
    every figure into as ``exported_<name>.<fmt>`` (headless).  ``show``: None = show the figures
    when there is a display and nothing is saved; without a display and without ``save`` a one-line
    note is printed and nothing drawn (``navlab-plot --exported``).  ConfigError when no export is
    found.
    """
    workdir = Path(workdir)
    if save is None and show is None and not can_show_windows():
        print(NO_DISPLAY_NOTE.format(what="the exported results"))
        return []
    if fmt not in FORMATS:
        raise ConfigError(f"figure format {fmt!r} is not one of {', '.join(FORMATS)}", key="--format")
    exports = find_exports(workdir)
    if not exports:
        raise ConfigError(f"no exported files in {workdir} (run navlab-export first)",
                          key="--exported")
    if show is None:
        show = save is None
    figs = exported_figures(exports, show)
    if compare is not None:
        other = find_exports(compare)
        if not other:
            raise ConfigError(f"no exported files in {compare}", key="--compare")
        figs.update(compare_figures(exports, other, show))
    written = []
    if save is not None:
        folder = Path(save)
        folder.mkdir(parents=True, exist_ok=True)
        for name, fig in figs.items():
            path = folder / f"exported_{name}.{fmt}"
            fig.savefig(path, dpi=100)
            written.append(path)
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    elif any(hasattr(f, "number") for f in figs.values()):
        import matplotlib.pyplot as plt
        for f in figs.values():
            plt.close(f)
    return written
