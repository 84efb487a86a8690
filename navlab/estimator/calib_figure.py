"""navlab-calib's convergence figure: each calibration block's estimate +- std over time."""

from __future__ import annotations

from pathlib import Path

__all__ = ["convergence_figure"]


def convergence_figure(r, path: Path) -> Path:
    """One panel per block of ``r`` (:class:`navlab.estimator.calib.CalibResult`): the filter's
    estimate (lines) with its +- 1 std band and the smoothed estimate (dashed) +- std (dotted),
    per component, in the block's display unit, against time since the start [s]; written as a
    PNG (matplotlib's Agg canvas, no window) to ``path``, which is returned."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    groups = list(r.history)
    fig = Figure(figsize=(9, 3.2 * len(groups)), constrained_layout=True)
    FigureCanvasAgg(fig)
    axs = fig.subplots(len(groups), 1, squeeze=False)[:, 0]
    for ax, g in zip(axs, groups):
        h = r.history[g]
        vals = [v for v in r.values if v.group == g]
        k = vals[0].display_scale
        t = h["t"] - h["t"][0]
        for i, v in enumerate(vals):
            c = f"C{i}"
            if "x_KF" in h:
                x, s = h["x_KF"][:, i] * k, h["std_KF"][:, i] * k
                ax.plot(t, x, color=c, lw=1, label=f"{v.axis} filter")
                ax.fill_between(t, x - s, x + s, color=c, alpha=0.15, lw=0)
            xs, ss = h["x_smooth"][:, i] * k, h["std_smooth"][:, i] * k
            ax.plot(t, xs, color=c, ls="--", lw=1,
                    label=f"{v.axis} smoothed {v.value * k:.4g} +- {v.std * k:.2g}"
                          + ("" if v.observable else " (not observable)"))
            ax.plot(t, xs + ss, color=c, ls=":", lw=0.8)
            ax.plot(t, xs - ss, color=c, ls=":", lw=0.8)
        ax.set_title(f"{g}: estimate +- std (prior std "
                     f"{', '.join(f'{v.prior_std * k:.3g}' for v in vals)} {vals[0].display_unit})")
        ax.set_ylabel(vals[0].display_unit)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axs[-1].set_xlabel("time since start [s]")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path
