"""Real Data Quality Control (guide C.2.1.3): figures 53-58 (gyro, acc, posm, depthm, DVL, cmps).

Each figure shows, per axis, the bias estimate as a thick red line (smoothed, else real-time KF),
the Kalman filter model as green lines at +-1 and +-3 sigma (constant, per measurement from
``<sensor>_est_quality.txt``, or depth-dependent for posm) and, for the aiding sensors, the
measurement minus the estimate as a dotted red line (bias + white noise: shows wild points),
the measurements the innovation gate rejected marked with orange crosses.
The bias estimate should be inside +-1 sigma 68 % and inside +-3 sigma 99.7 % of the time.
Where a sensor alternates with another (a DVL's bottom track and its water track, the
definitions' ``switch_partner``), the other's epochs are shaded grey and counted in the legend:
the figure shows when the DVL switched.
"""

from __future__ import annotations

import numpy as np

from navlab.plot.data import bias_spec, block_spec, residual_input
from navlab.plot.draw import finish_axes, plot_band, plot_line
from navlab.plot.registry import FigureList
from navlab.sensors import registry

_FIGS = FigureList()
figure = _FIGS.figure



def qc_figures() -> dict:
    """bias group -> its quality-control figure number (53-58), in the button order of the Real
    Data Quality Control submenu (registry order: guide 5.4's button 5 is DVL)."""
    return registry.stable_order({b.group: b.figures.qc for b in registry.bias_models()
                                  if b.figures.qc is not None})


def meas_minus_estimate(data, sensor: str, src: str):
    """(tv, measurement minus estimate (N, k) SI) at the measurement times of an aiding sensor,
    the estimate of ``src`` interpolated linearly; None for gyro/acc or missing data.

    the sensor definition's ``residual`` (posm: north/east [m] in N at the estimate, equal to L
    when the wander azimuth is ~0; depthm [m]; DVL v_EB_B [m/s]; cmps yaw north [rad] wrapped to
    (-pi, pi]).
    """
    if sensor in registry.imu().parts or data.state(src) is None or sensor not in data.meas:
        return None
    return data.cached(("mme", sensor, src), lambda: _meas_minus_estimate(data, sensor, src))


def _meas_minus_estimate(data, sensor: str, src: str):
    m = residual_input(data, sensor)
    if m is None:
        return None
    tv, val = m
    defn = registry.get(sensor)
    est = data.state_at(src, sensor, defn.state_fields)
    d = defn.residual(val, est, data.sensor_config(sensor))
    return None if d is None else (tv, d)


def _rejected_points(data, sensor: str, mme):
    """Indices into the measurement-minus-estimate times of the measurements the innovation
    gate rejected (None without a gate or without that line)."""
    if mme is None or not data.est_has(f"{sensor}_innov_rejected_tv"):
        return None
    tr = np.asarray(data.est_get(f"{sensor}_innov_rejected_tv"), dtype=float)
    tv = np.asarray(mme[0], dtype=float)
    if not tr.size or not tv.size:
        return np.zeros(0, dtype=int)
    k = np.clip(np.searchsorted(tv, tr), 0, tv.size - 1)
    k0 = np.clip(k - 1, 0, tv.size - 1)
    k = np.where(np.abs(tv[k0] - tr) < np.abs(tv[k] - tr), k0, k)
    return np.unique(k[np.abs(tv[k] - tr) < 1e-6])


def switch_spans(data, sensor: str) -> list:
    """``[(partner, spans)]``: the sensors that measure at the epochs ``sensor`` does not (its
    ``switch_partner``, and the sensors naming it as theirs) present in the data, each with its
    epochs as time spans ``(t0, t1)`` [s] (a gap over 1.5 of its median step ends a span)."""
    names = [m.name for m in registry.aiding_sensors()
             if getattr(m, "switch_partner", "") == sensor]
    own = getattr(registry.get(sensor), "switch_partner", "")
    out = []
    for name in ([own] if own else []) + names:
        if name not in data.meas or data.meas_count(name) == 0:
            continue
        tv = np.asarray(data.meas_tv(name), dtype=float)
        step = float(np.median(np.diff(tv))) if tv.size > 1 else 1.0
        cut = np.flatnonzero(np.diff(tv) > 1.5 * step)
        starts = np.r_[tv[0], tv[cut + 1]]
        ends = np.r_[tv[cut], tv[-1]] + step / 2
        out.append((name, list(zip(starts - step / 2, ends))))
    return out


def _shade(ax, spans: list) -> None:
    for k, (name, sp) in enumerate(spans):
        for i, (t0, t1) in enumerate(sp):
            ax.axvspan(t0, t1, color="0.5" if k == 0 else "0.75", alpha=0.2, lw=0,
                       label=f"{name} epochs ({len(sp)} spans)" if i == 0 else None)


def qc_source(data, sensor: str):
    """The source whose bias estimate the QC figure shows: smooth, else KF_u, else None."""
    for src in ("smooth", "KF_u"):
        if src in data.sources and data.bias(sensor, src) is not None:
            return src
    return None


def _qc_figure(figs, sensor: str, number: int):
    spec = bias_spec(sensor)

    @figs.figure(number, f"QC_{sensor}", f"QC {spec.title or sensor}",
                 lambda d: qc_source(d, sensor) is not None)
    def draw(data, fig):
        """Quality control of one sensor (see the module docstring)."""
        spec = block_spec(data, sensor)
        src = qc_source(data, sensor)
        tv = np.asarray(data.est_get("KF_tv"), dtype=float)
        b = data.bias(sensor, src)
        model = data.bias_model_history(sensor, tv)
        mme = meas_minus_estimate(data, sensor, src)
        n = len(spec.axes)
        axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
        rej = _rejected_points(data, sensor, mme)
        spans = switch_spans(data, sensor) if sensor in registry.aiding_names() else []
        for j, ax in enumerate(axs):
            _shade(ax, spans)
            if mme is not None:
                plot_line(ax, mme[0], mme[1][:, j], "meas_minus_est", with_std=True,
                          unit=spec.display_unit, scale=spec.display_scale)
                if rej is not None and rej.size:
                    plot_line(ax, mme[0][rej], mme[1][rej, j], "rejected",
                              f"rejected by the innovation gate ({rej.size})",
                              scale=spec.display_scale, markersize=5)
            plot_line(ax, tv, b[:, j], "bias_est", f"{src} bias estimate", with_std=True,
                      unit=spec.display_unit, scale=spec.display_scale)
            if model is not None:
                plot_band(ax, tv, model[:, j], "model", "KF model", scale=spec.display_scale,
                          sigmas=(1.0, 3.0))
                inside = np.mean(np.abs(b[:, j]) <= model[:, j])
                ax.set_title(f"{spec.axes[j]}: {100 * inside:.0f} % inside 1 sigma",
                             fontsize="small", loc="right")
            finish_axes(ax, f"{spec.axes[j]} [{spec.display_unit}]",
                        xlabel="time [s]" if j == n - 1 else None)
        fig.suptitle(f"Fig. {number}: quality control, {sensor} error ({src})")
    return draw



FIGURES = _FIGS.specs


def sensor_figures() -> list:
    """The quality-control figure of every registered bias group."""
    figs = FigureList()
    for group, number in qc_figures().items():
        _qc_figure(figs, group, number)
    return figs.specs
