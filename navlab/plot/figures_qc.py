"""Real Data Quality Control (guide C.2.1.3): figures 53-58 (gyro, acc, posm, depthm, DVL, cmps).

Each figure shows, per axis, the bias estimate as a thick red line (smoothed, else real-time KF),
the Kalman filter model as green lines at +-1 and +-3 sigma (constant, per measurement from
``<sensor>_est_quality.txt``, or depth-dependent for posm) and, for the aiding sensors, the
measurement minus the estimate as a dotted red line (bias + white noise: shows wild points).
The bias estimate should be inside +-1 sigma 68 % and inside +-3 sigma 99.7 % of the time.
"""

from __future__ import annotations

import numpy as np

from navlab.plot import geo
from navlab.plot.data import BIAS_SPECS
from navlab.plot.draw import finish_axes, plot_band, plot_line
from navlab.plot.registry import FigureList

_FIGS = FigureList()
figure = _FIGS.figure

QC_FIGURES = {"gyro": 53, "acc": 54, "posm": 55, "depthm": 56, "DVL": 57, "cmps": 58}
#: button order of the Real Data Quality Control submenu (guide 5.4: button 5 is DVL)
QC_ORDER = ("gyro", "acc", "posm", "depthm", "DVL", "cmps")


def meas_minus_estimate(data, sensor: str, src: str):
    """(tv, measurement minus estimate (N, k) SI) at the measurement times of an aiding sensor,
    the estimate of ``src`` interpolated linearly; None for gyro/acc or missing data.

    posm: north/east [m] (in N at the estimate; equals L when the wander azimuth is ~0);
    depthm [m]; DVL v_EB_B [m/s]; cmps yaw north [rad] wrapped to (-pi, pi].
    """
    if sensor in ("gyro", "acc") or data.state(src) is None or sensor not in data.meas:
        return None
    return data.cached(("mme", sensor, src), lambda: _meas_minus_estimate(data, sensor, src))


_NEEDS = {"posm": ("n_E",), "depthm": ("z",), "DVL": ("v_EB_B",), "cmps": ("yaw",)}


def _meas_minus_estimate(data, sensor: str, src: str):
    m = data.meas_values(sensor)
    if m is None:
        return None
    tv, val = m
    est = data.state_at(src, sensor, _NEEDS[sensor])
    if sensor == "posm":
        d = geo.p_AB_N(est.n_E, val, 0.0, 0.0)[:, :2]
    elif sensor == "depthm":
        d = (val.reshape(-1) - est.z)[:, None]
    elif sensor == "DVL":
        if est.v_EB_B is None:
            return None
        d = val - est.v_EB_B
    else:
        if est.yaw is None:
            return None
        d = geo.wrap_pi(val.reshape(-1) - est.yaw)[:, None]
    return tv, d


def qc_source(data, sensor: str):
    """The source whose bias estimate the QC figure shows: smooth, else KF_u, else None."""
    for src in ("smooth", "KF_u"):
        if src in data.sources and data.bias(sensor, src) is not None:
            return src
    return None


def _register_qc(sensor: str, number: int):
    spec = BIAS_SPECS[sensor]

    @figure(number, f"QC_{sensor}", f"QC {sensor}", lambda d: qc_source(d, sensor) is not None)
    def draw(data, fig):
        """Quality control of one sensor (see the module docstring)."""
        src = qc_source(data, sensor)
        tv = np.asarray(data.est_get("KF_tv"), dtype=float)
        b = data.bias(sensor, src)
        model = data.bias_model_history(sensor, tv)
        mme = meas_minus_estimate(data, sensor, src)
        n = len(spec.axes)
        axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
        for j, ax in enumerate(axs):
            if mme is not None:
                plot_line(ax, mme[0], mme[1][:, j], "meas_minus_est", with_std=True,
                          unit=spec.unit, scale=spec.scale)
            plot_line(ax, tv, b[:, j], "bias_est", f"{src} bias estimate", with_std=True,
                      unit=spec.unit, scale=spec.scale)
            if model is not None:
                plot_band(ax, tv, model[:, j], "model", "KF model", scale=spec.scale,
                          sigmas=(1.0, 3.0))
                inside = np.mean(np.abs(b[:, j]) <= model[:, j])
                ax.set_title(f"{spec.axes[j]}: {100 * inside:.0f} % inside 1 sigma",
                             fontsize="small", loc="right")
            finish_axes(ax, f"{spec.axes[j]} [{spec.unit}]", xlabel="time [s]" if j == n - 1 else None)
        fig.suptitle(f"Fig. {number}: quality control, {sensor} error ({src})")
    return draw


for _s, _n in QC_FIGURES.items():
    _register_qc(_s, _n)

FIGURES = _FIGS.specs
