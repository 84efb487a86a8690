"""Numerical summary (guide 4.2.1, 4.2.2, 5.2 note, C.2.1.2): figures 45 (general, with the IMU) and
46 (posm, depthm, DVL, cmps); figure 48 shows the graph colours (menu button 7, guide 5.4).

For every bias the summary gives the "std" of the estimate (RMS about zero of the whole run,
Appendix B; the same number as in the legends) next to the value modelled in the Kalman filter,
in **bold red** when the std is more than 3 times the model.  A model given per measurement
(``<sensor>_est_quality.txt``) or depth dependent is shown as "varying": use the QC figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.plot.data import block_spec
from navlab.plot.draw import rms
from navlab.plot.registry import FigureList
from navlab.plot.style import ALARM_COLOR, STYLES
from navlab.sensors import registry

_FIGS = FigureList()
figure = _FIGS.figure

#: the summary colours a bias when its std exceeds this many times the model (guide 4.2.1)
ALARM_FACTOR = 3.0


@dataclass(frozen=True)
class BiasRow:
    """One line of the bias summary: std of the estimate and the model, display units.

    ``std``: RMS of the bias estimate of ``src`` (NaN when absent); ``model``: modelled std or None
    (unknown or varying); ``varying``: model given per measurement; ``alarm``: std > 3 x model.
    """

    sensor: str
    axis: str
    src: str
    std: float
    model: float | None
    varying: bool
    unit: str

    @property
    def alarm(self) -> bool:
        return (self.model is not None and np.isfinite(self.std)
                and self.std > ALARM_FACTOR * self.model)


def bias_rows(data, sensor: str) -> list[BiasRow]:
    """Summary rows of one sensor's bias estimates, one per axis and estimate source."""
    spec = block_spec(data, sensor)
    varying = data.is_varying(sensor)
    model = data.bias_model(sensor)
    rows = []
    for src in data.sources:
        b = data.bias(sensor, src)
        if b is None:
            continue
        s = rms(b, axis=0) * spec.display_scale
        for j, ax in enumerate(spec.axes):
            m = None if model is None else float(model[j] * spec.display_scale)
            rows.append(BiasRow(sensor, ax, src, float(s[j]), m, varying, spec.display_unit))
    return rows


_CELL = 12                       # characters per column of the bias tables


def _workdir_text(workdir) -> str:
    """The working directory for a title: its absolute path (``.`` says nothing), shortened
    from the left to 60 characters."""
    text = str(Path(workdir).resolve())
    return text if len(text) <= 60 else "..." + text[-57:]


def _fmt(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.3g}"


class _TextPage:
    """Write lines of text top-down on a figure (monospace), some in bold red."""

    def __init__(self, fig):
        self.fig = fig
        self.y = 0.95

    def line(self, text: str, *, x: float = 0.04, color="black", bold=False, size=9):
        """Write ``text`` at column ``x`` of the current line (call :meth:`nl` to advance)."""
        self.fig.text(x, self.y, text, family="monospace", fontsize=size, color=color,
                      fontweight="bold" if bold else "normal", va="top")

    def nl(self, step: float = 0.028):
        self.y -= step

    def heading(self, text: str):
        self.nl(0.012)
        self.line(text, bold=True, size=10)
        self.nl()

    def bias_table(self, data, sensor: str):
        """One line per axis: std of the KF and smoothed estimates (bold red above 3 x model)
        and the model (or "varying")."""
        spec = block_spec(data, sensor)
        rows = bias_rows(data, sensor)
        self.heading(f"{sensor} bias ({spec.state}) [{spec.display_unit}]: std of estimate vs KF "
                     "model")
        if not rows:
            self.line("  no bias estimate")
            self.nl()
            return
        srcs = list(dict.fromkeys(r.src for r in rows))
        # every cell of a column has the same width and is right-aligned (monospace), header too
        self.line("  axis")
        for i, src in enumerate(srcs):
            self.line(f"{'std ' + src:>{_CELL}}", x=0.30 + 0.17 * i)
        self.line(f"{'KF model':>{_CELL}}", x=0.30 + 0.17 * len(srcs))
        self.nl()
        for axis in spec.axes:
            mine = {r.src: r for r in rows if r.axis == axis}
            self.line(f"  {axis}")
            for i, src in enumerate(srcs):
                r = mine.get(src)
                if r is not None:
                    self.line(f"{_fmt(r.std):>{_CELL}}", x=0.30 + 0.17 * i,
                              color=ALARM_COLOR if r.alarm else "black", bold=r.alarm)
            r = next(iter(mine.values()))
            self.line(f"{'varying' if r.varying else _fmt(r.model):>{_CELL}}",
                      x=0.30 + 0.17 * len(srcs))
            self.nl()


def _error_lines(page, data):
    from navlab.plot.figures_errors import ERR_FIGS, estimation_error, _needs
    for group, (_n, _s, title, labels, unit, scale) in ERR_FIGS.items():
        if not _needs(group)(data):
            continue
        page.heading(f"{title} (std = RMS of estimate minus truth) [{unit}]")
        for src in data.sources:
            e = rms(estimation_error(data, group, src), axis=0) * scale
            page.line(f"  {src:<7} " + "  ".join(f"{lab} {_fmt(v):>9}" for lab, v in zip(labels, e)))
            page.nl()


def _has_summary(data) -> bool:
    return bool(data.sources) or data.has_naveq or data.has_truth or bool(data.meas)


@figure(45, "summary_general", "General summary (with IMU)", _has_summary)
def fig_summary_general(data, fig):
    """Figure 45: run facts, true estimation error std (simulations) and IMU bias summary."""
    page = _TextPage(fig)
    t0, t1 = data.t_span
    page.line(f"Fig. 45: general summary   {_workdir_text(data.workdir)}", bold=True, size=11)
    page.nl(0.04)
    page.line(f"kind of run: {data.kind}    time {t0:.6g} .. {t1:.6g} s ({t1 - t0:.6g} s)")
    page.nl()
    if data.est_has("KF_tv"):
        kf = np.asarray(data.est_get("KF_tv"))
        rate = (len(kf) - 1) / (kf[-1] - kf[0]) if len(kf) > 1 and kf[-1] > kf[0] else float("nan")
        page.line(f"KF steps: {len(kf)} (mean rate {_fmt(rate)} Hz), sources: "
                  + ", ".join(data.sources))
        page.nl()
    sensors = ", ".join(f"{s} ({data.meas_count(s)})" for s in data.meas)
    page.line(f"measurements: {sensors or 'none'}")
    page.nl()
    if data.sources and data.has_truth:
        _error_lines(page, data)
    for b in registry.imu().bias_models:
        if data.sources:
            page.bias_table(data, b.group)


def _aiding_summary_figure(figs):
    names = registry.aiding_names()
    listing = ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else "".join(names)

    @figs.figure(46, "summary_aiding", f"Summary for {', '.join(names)}",
                 lambda d: bool(d.sources) or any(s in d.meas for s in names))
    def fig_summary_aiding(data, fig):
        """Figure 46: per aiding sensor the number of measurements, the white-noise model, the
        bias estimate std vs model (bold red above 3x) and the std of measurement minus
        estimate."""
        _draw_aiding_summary(data, fig, names, listing)
    return fig_summary_aiding


def _draw_aiding_summary(data, fig, names, listing):
    from navlab.plot.figures_qc import meas_minus_estimate, qc_source
    page = _TextPage(fig)
    page.line(f"Fig. 46: summary for {listing}", bold=True, size=11)
    page.nl(0.04)
    for sensor in names:
        spec = registry.get(sensor)
        n = data.meas_count(sensor)
        white = data.white_model(sensor)
        wtxt = (white if isinstance(white, str) else "-" if white is None
                else " ".join(_fmt(w * spec.display_scale) for w in white))
        page.heading(f"{sensor}: {n} measurements, white-noise model [{spec.display_unit}]: "
                     f"{wtxt}")
        src = qc_source(data, sensor)
        mme = None if src is None else meas_minus_estimate(data, sensor, src)
        if mme is not None:
            s = rms(mme[1], axis=0) * spec.display_scale
            axes = spec.bias.axes if spec.bias is not None else spec.axes
            page.line("  measurement - estimate std: "
                      + "  ".join(f"{a} {_fmt(v)}" for a, v in zip(axes, s)))
            page.nl()
        if data.sources and spec.bias is not None:
            page.bias_table(data, sensor)


@figure(48, "colours", "Graph colours", lambda d: True)
def fig_colours(data, fig):
    """Figure 48 (menu button 7): the colour and line style of every kind of graph."""
    ax = fig.add_subplot(1, 1, 1)
    x = np.linspace(0.0, 1.0, 20)
    for i, (role, st) in enumerate(STYLES.items()):
        y = np.full_like(x, -i)
        ax.plot(x, y, **st.kwargs())
        ax.text(1.05, -i, f"{st.label}  ({role}: {st.color} {st.linestyle})", va="center")
    ax.text(1.05, -len(STYLES), "bold red number in the summary: std > 3 x KF model",
            color=ALARM_COLOR, fontweight="bold", va="center")
    ax.set_xlim(-0.05, 2.6)
    ax.set_ylim(-len(STYLES) - 1, 1)
    ax.set_axis_off()
    fig.suptitle("Fig. 48: graph colours (blue measurement, red smoothed, green real-time KF)")

FIGURES = _FIGS.specs


def sensor_figures() -> list:
    """Figure 46, which lists every registered aiding sensor."""
    figs = FigureList()
    _aiding_summary_figure(figs)
    return figs.specs
