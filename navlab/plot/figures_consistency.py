"""Figure 93: is the run consistent?  The windowed normalised innovation squared of every
measurement against its chi-square band, and the NEES of position and attitude against the
chi2(3) band when the working directory has the simulator's truth (docs/consistency.md).

The histories are navlab-est's (:mod:`navlab.estimator.consistency`, docs/results.md):
``sav_nis_window_<s>`` (mean NIS / d over the sliding window ending at ``<s>_nis_window_tv``)
with ``sav_nis_window_lo_<s>`` / ``_hi_<s>``, and ``sav_nees_pos_<src>`` /
``sav_nees_att_<src>`` on ``KF_tv``; the bands and verdicts are in the store's meta
``consistency``.
"""

from __future__ import annotations

import numpy as np

from navlab.plot.draw import finish_axes
from navlab.plot.registry import FigureList
from navlab.sensors import registry

_FIGS = FigureList()

NUMBER = 93
#: the chi2(3) 95 % band of a NEES (the figure draws the one of the store's meta when present)
NEES_BAND_3 = (0.2158, 9.3484)


def _measurements(data) -> list[str]:
    return [m.name for m in registry.measurements() if data.est_has(f"sav_nis_window_{m.name}")]


def _nees_sources(data) -> list[str]:
    return [s for s in ("KF_u", "smooth") if data.est_has(f"sav_nees_pos_{s}")]


def _available(data) -> bool:
    return bool(_measurements(data))


def _meta(data) -> dict:
    est = getattr(data, "est", None)
    meta = getattr(est, "meta", None)
    try:
        out = meta.get("consistency", {}) if meta is not None else {}
    except AttributeError:
        return {}
    return out if hasattr(out, "get") else {}


def _label(ax, text: str) -> None:
    """The panel's name and verdict inside its top left corner."""
    ax.text(0.01, 0.96, text, transform=ax.transAxes, va="top", ha="left", fontsize=9,
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})


@_FIGS.figure(NUMBER, "consistency", "consistency: windowed NIS and NEES", _available,
              size=(9.0, 9.0))
def draw_consistency(data, fig):
    """One panel per measurement: the mean NIS / d over each sliding window (blue) with its
    two-sided 95 % chi-square band (grey; log scale), the verdict in the title; then one panel
    per estimate with truth: the NEES of position and attitude per KF step with the chi2(3)
    95 % band."""
    names = _measurements(data)
    srcs = _nees_sources(data)
    meta = _meta(data)
    axs = np.atleast_1d(fig.subplots(len(names) + len(srcs), 1, sharex=True))
    for ax, s in zip(axs, names):
        t = np.asarray(data.est_get(f"{s}_nis_window_tv"), dtype=float)
        r = np.asarray(data.est_get(f"sav_nis_window_{s}"), dtype=float)
        lo = np.asarray(data.est_get(f"sav_nis_window_lo_{s}"), dtype=float)
        hi = np.asarray(data.est_get(f"sav_nis_window_hi_{s}"), dtype=float)
        ax.fill_between(t, lo, hi, color="0.85", label="95 % band")
        ax.plot(t, r, color="tab:blue", lw=1.0, label="NIS / d (window)")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_yscale("log")
        m = meta.get("measurements", {}).get(s, {})
        verdict = m.get("verdict", "")
        _label(ax, f"{s}: {verdict}" if verdict else s)
        finish_axes(ax, "NIS / d", xlabel=None)
    band = meta.get("nees", {})
    for ax, src in zip(axs[len(names):], srcs):
        t = np.asarray(data.est_get("KF_tv"), dtype=float)
        b = band.get(src, {}).get("band", NEES_BAND_3)
        ax.axhspan(b[0], b[1], color="0.85", label="chi2(3) 95 % band")
        for q, col in (("pos", "tab:green"), ("att", "tab:red")):
            v = np.asarray(data.est_get(f"sav_nees_{q}_{src}"), dtype=float)
            ax.plot(t, np.maximum(v, 1e-6), color=col, lw=0.8, label=f"NEES {q}")
        ax.set_yscale("log")
        _label(ax, f"NEES {src}")
        finish_axes(ax, "NEES", xlabel=None)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig. {NUMBER}: consistency (windowed NIS, NEES)")


FIGURES = _FIGS.specs
