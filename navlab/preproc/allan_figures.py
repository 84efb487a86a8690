"""navlab-allan's figures: one log-log figure per sensor (gyro, accelerometer).

Each axis: the overlapping Allan deviation (points), its 68 % confidence band, the joint fit
(white + Markov (+ RRW), dashed), the Allan deviation of the maximum-likelihood model
(navlab.preproc.allan_ml, thin solid; "not used" when its tests fail) and the lines the
standard reads: slope -1/2 through N at tau = 1 s, slope +1/2 through K at tau = 3 s (dotted),
the bias-instability floor 0.664 B (dash-dotted).  Units as the bias figures (navlab.sensors:
gyro deg/h, accelerometer mg).
Saved as ``allan_gyro.png`` / ``allan_acc.png`` into the ``save`` folder off-screen (no pyplot,
no window); shown only when asked or when a person sits at a display and nothing is saved.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from navlab.preproc.allan import ARW_TAU_S, BI_FACTOR, RRW_TAU_S, model_adev
from navlab.sensors import registry

__all__ = ["draw_sensor", "draw_all"]

_COLORS = {"x": "tab:blue", "y": "tab:orange", "z": "tab:green"}


def _draw_axis(ax, a, scale: float, unit: str) -> None:
    c, f = a.curve, a.fit
    col = _COLORS[a.name[-1]]
    ax.fill_between(c.tau, c.lo * scale, c.hi * scale, color=col, alpha=0.2, lw=0)
    ax.loglog(c.tau, c.adev * scale, "o", ms=3, color=col, label=f"{a.name} Allan deviation")
    tau = np.logspace(math.log10(c.tau[0]), math.log10(c.tau[-1]), 200)
    ax.loglog(tau, model_adev(tau, f.N_fit, f.q, f.T, f.K_fit) * scale, "--", color=col,
              label=f"fit: q {f.q * scale:.3g} {unit}, T {f.T:.3g} s")
    ml = getattr(a, "ml", None)
    if ml is not None:
        tag = "" if ml.fits else " (not used)"
        ax.loglog(tau, model_adev(tau, ml.N, ml.q, ml.T) * scale, "-", color=col, lw=1,
                  label=f"ML{tag}: q {ml.q * scale:.3g} {unit}, T {ml.T:.3g} s")
    if math.isfinite(f.N):
        ax.loglog(tau, f.N * np.sqrt(ARW_TAU_S / tau) * scale, ":", color=col, lw=1)
    if math.isfinite(f.K):
        ax.loglog(tau, f.K * np.sqrt(tau / RRW_TAU_S) * scale, ":", color=col, lw=1)
    ax.axhline(BI_FACTOR * f.B * scale, color=col, ls="-.", lw=0.8)


def draw_sensor(group: str, axes: list, path=None, show: bool = False):
    """The log-log figure of one sensor (module docstring).

    Parameters
    ----------
    group : str
        ``gyro`` or ``acc``.
    axes : list of navlab.preproc.allan_run.AxisResult
        That sensor's analysed axes.
    path : str or os.PathLike, optional
        Save the figure there (PNG).
    show : bool, optional
        A pyplot figure (for a window) instead of an off-screen one.

    Returns
    -------
    matplotlib.figure.Figure
    """
    bias = registry.imu().parts[group][0]
    title = "gyro" if group == "gyro" else "accelerometer"
    if show:
        import matplotlib.pyplot as plt
        fig = plt.figure(num=f"navlab-allan: {title}", figsize=(8, 6), clear=True,
                         layout="constrained")
    else:
        from matplotlib.figure import Figure
        fig = Figure(figsize=(8, 6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for a in axes:
        _draw_axis(ax, a, bias.display_scale, bias.display_unit)
    ax.set_xlabel("averaging time tau [s]")
    ax.set_ylabel(f"Allan deviation [{bias.display_unit}]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: overlapping Allan deviation, 68 % band; dashed: Allan fit, solid: "
                 "ML model;\ndotted: slopes -1/2 (N at 1 s), +1/2 (K at 3 s); dash-dot: 0.664 B",
                 fontsize=9)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=90)
    return fig


def draw_all(axes: list, save=None, show: bool | None = None) -> list:
    """Draw the figure of each sensor present in ``axes``.

    Parameters
    ----------
    axes : list of navlab.preproc.allan_run.AxisResult
        The analysed axes.
    save : str or os.PathLike, optional
        Folder for ``allan_gyro.png`` and ``allan_acc.png``.
    show : bool, optional
        Open windows; None: when nothing is saved and a window may open
        (navlab.core.terminal.may_open_window).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    if show is None:
        from navlab.core.terminal import may_open_window
        show = save is None and may_open_window()
    written = []
    if save is None and not show:
        return written
    for group in ("gyro", "acc"):
        mine = [a for a in axes if a.group == group]
        if not mine:
            continue
        path = None if save is None else Path(save) / f"allan_{group}.png"
        draw_sensor(group, mine, path, show)
        if path is not None:
            written.append(path)
    if show:
        import matplotlib.pyplot as plt
        plt.show()
    return written
