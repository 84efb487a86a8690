"""Drawing helpers shared by the figure modules: decimation, lines with the guide's "std" legend.

Long runs (5 h at 100 Hz) have millions of samples; drawing them all takes minutes (guide C.2.1
note).  What is *drawn* is decimated with a min/max rule that keeps every bucket's extremes, so a
single wild point still shows; the numbers (the "std" in the legends and the summary) are always
computed from the full data (guide 4.2.2, Appendix B).
"""

from __future__ import annotations

import numpy as np

from navlab.plot.reduce import envelope
from navlab.plot.style import MAX_DRAWN_POINTS, style
from navlab.core.stochastic import rms  # noqa: F401  (the guide's "std", re-exported)


def decimate_indices(y, max_points: int = MAX_DRAWN_POINTS) -> np.ndarray:
    """Indices (sorted, unique) of at most about ``max_points`` samples of the 1-D series ``y``.

    The series is cut into buckets of equal length; of each bucket the minimum and maximum sample
    are kept (plus the first and last sample), so the drawn envelope equals the true one.  Samples
    that are NaN (breaks in a line, e.g. yaw at the 360/0 wrap) are kept too while there are
    fewer than ``max_points`` of them, so a broken line stays broken.
    """
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if n <= max_points:
        return np.arange(n)
    b = int(np.ceil(2 * n / max_points))
    nb = n // b
    body = y[: nb * b].reshape(nb, b)
    finite = np.isfinite(body)
    lo = np.argmin(np.where(finite, body, np.inf), axis=1)
    hi = np.argmax(np.where(finite, body, -np.inf), axis=1)
    start = np.arange(nb) * b
    parts = [start + lo, start + hi, np.arange(nb * b, n), [0, n - 1]]
    gaps = np.flatnonzero(~np.isfinite(y))
    if 0 < gaps.size < max_points:
        parts.append(gaps)
    return np.unique(np.concatenate(parts))


def plot_line(ax, t, y, role: str, label: str | None = None, *, with_std: bool = False,
              unit: str = "", scale: float = 1.0, **kw):
    """Draw ``y(t)`` (1-D) on ``ax`` in the colour of ``role``, decimated for drawing.

    ``scale`` multiplies ``y`` for display (e.g. rad -> deg).  With ``with_std`` the legend label
    ends with the guide's "std" (RMS about zero of the full, undecimated, scaled data, 4.2.2).
    Returns the Line2D (or None when there is nothing to draw).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float) * scale
    if t.size == 0:
        return None
    return plot_envelope(ax, envelope(t, y), role, label, with_std=with_std, unit=unit, **kw)


def plot_envelope(ax, env, role: str, label: str | None = None, *, with_std: bool = False,
                  unit: str = "", **kw):
    """Draw a series reduced for drawing (:class:`navlab.plot.reduce.Envelope`, drawing units)
    on ``ax`` in the colour of ``role``, as :func:`plot_line` draws a series held in memory.

    With ``with_std`` the legend label ends with the guide's "std" of the full series.  Returns
    the Line2D (or None when the series is empty).
    """
    if env.n == 0:
        return None
    st = style(role)
    text = st.label if label is None else label
    if with_std:
        text = f"{text}, std {env.rms:.3g} {unit}".rstrip()
    args = st.kwargs()
    args.update(kw)
    (line,) = ax.plot(env.x, env.y, label=text, **args)
    return line


def sigma_label(base: str, k: float) -> str:
    """Legend text of a +-k sigma band: ``KF std +-1 sigma``, ``KF std +-3 sigma``."""
    return f"{base} +-{k:g} sigma"


def plot_band(ax, t, s, role: str, label: str | None = None, *, scale: float = 1.0,
              sigmas=(1.0,), center=None):
    """Draw ``center +- k s(t)`` for each k in ``sigmas`` (first solid/dashed per style, the rest
    dotted), each band with its own legend entry ``<label> +-k sigma`` (:func:`sigma_label`;
    ``label`` defaults to the role's, e.g. ``KF std``).  ``s`` is a 1-D std history (same unit as
    the plotted quantity before ``scale``) or a scalar (a constant model); ``center`` defaults to
    zero."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return
    s = np.broadcast_to(np.asarray(s, dtype=float) * scale, t.shape)
    c = 0.0 if center is None else np.broadcast_to(np.asarray(center, dtype=float) * scale, t.shape)
    st = style(role)
    idx = decimate_indices(s)
    for i, k in enumerate(sigmas):
        args = st.kwargs()
        if i > 0:
            args["linestyle"] = ":"
        lab = sigma_label(st.label if label is None else label, k)
        cc = c if np.ndim(c) == 0 else c[idx]
        ax.plot(t[idx], cc + k * s[idx], label=lab, **args)
        ax.plot(t[idx], cc - k * s[idx], **args)


def finish_axes(ax, ylabel: str, xlabel: str | None = "time [s]", legend: bool = True):
    """Label, grid and (when there are labelled lines) a small legend."""
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3)
    if legend and any(not h.get_label().startswith("_") for h in ax.get_lines()):
        ax.legend(fontsize="x-small", loc="best")


def no_data(fig, text: str) -> None:
    """Fill ``fig`` with a centred note (used when a figure has nothing to show)."""
    ax = fig.add_subplot(1, 1, 1)
    ax.set_axis_off()
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
