"""Kalman filter figures: standard deviations (21, 23, 25; guide C.2.1.4), bias estimates (31-36),
KF timing (47; guide 4.2.3) and innovations (71-75).

The std histories are the square roots of the diagonal of the KF (green) and smoother (red)
covariance of the error states, in the units of the states (rad shown as deg).
"""

from __future__ import annotations

import numpy as np

from navlab.plot.data import DEG, SOURCE_ROLE, bias_spec, block_spec
from navlab.plot import reduce
from navlab.plot.draw import finish_axes, plot_band, plot_envelope, plot_line
from navlab.plot.registry import FigureList
from navlab.sensors import registry

_FIGS = FigureList()
figure = _FIGS.figure

#: est-store std histories of each total-state group, as the estimator saves them
#: (docs/results.md): physical stds of roll/pitch/yaw, v_EB_B (in B) and north/east/depth
STD_NAMES = {
    "att": ("sav_std_roll_{src}", "sav_std_pitch_{src}", "sav_std_yaw_{src}"),
    "vel": ("sav_std_v_EB_B_{src}",),
    "pos": ("sav_std_north_{src}", "sav_std_east_{src}", "sav_std_z_{src}"),
}
STD_LABELS = {
    "att": (("roll", "pitch", "yaw"), "deg", DEG),
    "vel": (("v_EB_B x", "v_EB_B y", "v_EB_B z"), "m/s", 1.0),
    "pos": (("north", "east", "depth"), "m", 1.0),
}


def state_std(data, group: str, src: str):
    """Std history (N, 3) SI of the total-state error ``group`` (att: roll, pitch, yaw [rad];
    vel: v_EB_B [m/s]; pos: north, east, depth [m]) from ``src`` (``KF_u``, ``smooth``), or None
    when the est store has none of its parts (a missing part is NaN)."""
    parts = [data.est_get(p.format(src=src)) for p in STD_NAMES[group]]
    if all(p is None for p in parts):
        return None
    n = next(len(p) for p in parts if p is not None)
    cols = [np.full((n, 1), np.nan) if p is None else np.asarray(p, dtype=float).reshape(n, -1)
            for p in parts]
    return np.column_stack(cols)


def _std_available(group):
    return lambda d: any(state_std(d, group, s) is not None for s in d.sources)


def _draw_std(data, fig, group: str, number: int, title: str):
    labels, unit, scale = STD_LABELS[group]
    axs = fig.subplots(3, 1, sharex=True)
    tv = data.est_get("KF_tv")
    for src in data.sources:
        s = state_std(data, group, src)
        if s is None:
            continue
        for j, ax in enumerate(axs):
            plot_line(ax, tv, s[:, j], SOURCE_ROLE[src], f"{src} std", scale=scale)
    for j, ax in enumerate(axs):
        finish_axes(ax, f"{labels[j]} [{unit}]", xlabel="time [s]" if j == 2 else None)
    fig.suptitle(f"Fig. {number}: {title}")


@figure(21, "std_attitude", "KF std of attitude", _std_available("att"))
def fig_std_att(data, fig):
    """Figure 21: KF (green) and smoother (red) std of the attitude error [deg] (guide C.2.1.4)."""
    _draw_std(data, fig, "att", 21, "standard deviation of the attitude estimate")


@figure(23, "std_velocity", "KF std of velocity", _std_available("vel"))
def fig_std_vel(data, fig):
    """Figure 23: KF (green) and smoother (red) std of the velocity error [m/s]."""
    _draw_std(data, fig, "vel", 23, "standard deviation of the velocity estimate")


@figure(25, "std_position", "KF std of position", _std_available("pos"))
def fig_std_pos(data, fig):
    """Figure 25: KF (green) and smoother (red) std of the position error, north/east/depth [m]."""
    _draw_std(data, fig, "pos", 25, "standard deviation of the position estimate")


# ---- bias estimates ---------------------------------------------------------------------------
def bias_figures() -> dict:
    """bias group -> the number of its bias-estimate figure (the registry's, 31-36 for the
    guide's sensors)."""
    return registry.stable_order({b.group: b.figures.bias for b in registry.bias_models()})


def innov_figures() -> dict:
    """measurement -> the number of its innovation figure (71-75 for the guide's sensors)."""
    return registry.stable_order({m.name: m.innov_figure for m in registry.menu_measurements()
                                  if m.innov_figure})


class TrueBias:
    """The simulated colored error of a sensor, read block by block (the IMU's is at 100 Hz):
    ``tv`` (N,) [s] (memory-mapped), ``ncols``; ``read(s0, s1)`` its rows ``s0 .. s1-1``
    (SI): the Markov bias plus the random constant."""

    def __init__(self, tv, bias, const):
        self.tv, self._bias, self._const = tv, bias, const
        self.ncols = int(np.prod(bias.shape[1:], dtype=int))

    def __len__(self) -> int:
        return len(self.tv)

    def read(self, s0: int, s1: int) -> np.ndarray:
        """Rows ``s0 .. s1-1`` (SI)."""
        b = reduce.read_rows(self._bias, s0, s1).reshape(s1 - s0, -1)
        return b if self._const is None else b + self._const

    def take(self, idx) -> np.ndarray:
        """The rows ``idx`` (SI)."""
        b = reduce.take_rows(self._bias, idx).reshape(len(idx), -1)
        return b if self._const is None else b + self._const

    def lines(self, data, sensor: str, scale: float) -> list:
        """The drawn points of each axis times ``scale`` (Envelopes), computed once."""
        def rows(s0, s1):
            return reduce.read_rows(self.tv, s0, s1), self.read(s0, s1) * scale
        return data.cached(("true_bias_lines", sensor, scale),
                           lambda: reduce.reduce_rows(len(self), rows, self.ncols))

    def at(self, t) -> np.ndarray:
        """The bias (M, k) SI interpolated linearly to the increasing times ``t`` (NaN
        outside)."""
        return reduce.Bracket(t, self.tv)(self.take)


def true_bias(data, sensor: str):
    """The simulated colored error of ``sensor`` from the sim store (docs/simulator.md), a
    :class:`TrueBias`: the Markov bias ``sav_<state>`` at ``<sensor>_tv`` (``IMU_tv`` for
    gyro/acc) plus the random constant ``<state without _bias>_const`` when stored; None when
    the sim store has no such bias."""
    return data.cached(("true_bias", sensor), lambda: _true_bias(data, sensor))


def _true_bias(data, sensor: str):
    spec = block_spec(data, sensor)
    b = data.sim_get(f"sav_{spec.state}")
    tv = data.sim_get(spec.sim_tv)
    const = data.sim_get(spec.const_name)
    if b is None and const is not None and tv is not None:      # a constant only (scale factor)
        b = np.zeros((len(tv), np.size(const)))
    if b is None or tv is None or len(tv) != len(b):
        return None
    if const is not None:
        const = np.asarray(const, dtype=float).reshape(1, -1)
    ncols = int(np.prod(np.shape(b)[1:], dtype=int))
    if ncols != spec.dim or (const is not None and const.shape[1] != spec.dim):
        return None                 # simulated on other axes than estimated (one common sf)
    return TrueBias(tv, b, const)


def _bias_available(sensor):
    return lambda d: any(d.bias(sensor, s) is not None for s in d.sources)


def _draw_bias(data, fig, sensor: str):
    spec = block_spec(data, sensor)
    n = len(spec.axes)
    axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    tv = data.est_get("KF_tv")
    tb = true_bias(data, sensor)
    tb_lines = None if tb is None else tb.lines(data, sensor, spec.display_scale)
    for j, ax in enumerate(axs):
        if tb_lines is not None:
            plot_envelope(ax, tb_lines[j], "true")
        for src in data.sources:
            b = data.bias(sensor, src)
            if b is None:
                continue
            plot_line(ax, tv, b[:, j], SOURCE_ROLE[src], f"{src}", with_std=True, unit=spec.display_unit,
                      scale=spec.display_scale)
            s = data.bias_std(sensor, src)
            if s is not None:
                plot_band(ax, tv, s[:, j], "std_" + SOURCE_ROLE[src], f"{src} std",
                          scale=spec.display_scale, center=b[:, j])
        finish_axes(ax, f"{spec.axes[j]} [{spec.display_unit}]",
                    xlabel="time [s]" if j == n - 1 else None)


def _bias_drawer(sensor: str, number: int):
    def draw(data, fig):
        """Bias estimate of the sensor (KF green, smoothed red, +-1 sigma dashed; true black)."""
        _draw_bias(data, fig, sensor)
        spec = block_spec(data, sensor)
        fig.suptitle(f"Fig. {number}: {spec.label} estimate ({spec.state})")
    return draw


# ---- KF timing ----------------------------------------------------------------------------
@figure(47, "KF_timing", "KF timing", lambda d: d.est_has("KF_tv") and d.est_has("sav_KF_n_meas"))
def fig_timing(data, fig):
    """Figure 47 (guide 4.2.3): an x per KF step (time-step length [s] vs time), a circle where
    the KF propagated without measurements, a plus where it used more than one; below, the number
    of measurements per step."""
    tv = np.asarray(data.est_get("KF_tv"), dtype=float)
    n_meas = np.asarray(data.est_get("sav_KF_n_meas"), dtype=float).reshape(-1)
    no_meas = data.est_get("sav_KF_no_meas")
    no_meas = (n_meas == 0) if no_meas is None else np.asarray(no_meas).reshape(-1).astype(bool)
    h = np.concatenate([[np.nan], np.diff(tv)]) if len(tv) > 1 else np.zeros(len(tv))
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    ax.plot(tv, h, "x", color="green", markersize=4, label=f"KF step ({len(tv)})")
    ax.plot(tv[no_meas], h[no_meas], "o", mfc="none", color="red", markersize=8,
            label=f"no measurements ({int(no_meas.sum())})")
    many = n_meas > 1
    ax.plot(tv[many], h[many], "+", color="tab:blue", markersize=9,
            label=f"more than one measurement ({int(many.sum())})")
    finish_axes(ax, "KF time step [s]", xlabel=None)
    ax2.plot(tv, n_meas, "x", color="green", markersize=3)
    finish_axes(ax2, "measurements per step", legend=False)
    fig.suptitle("Fig. 47: Kalman filter timing")


# ---- innovations --------------------------------------------------------------------------
def rejected_innovations(data, sensor: str):
    """(t (K,), innovation (K, d) SI) of the measurements the innovation gate rejected, or None
    when the run had no gate for ``sensor``."""
    name = f"sav_innov_rejected_{sensor}"
    if not (data.est_has(name) and data.est_has(f"{sensor}_innov_rejected_tv")):
        return None
    t = np.asarray(data.est_get(f"{sensor}_innov_rejected_tv"), dtype=float)
    dim = registry.get(sensor).dim            # (K, d) also when the gate rejected nothing
    return t, np.asarray(data.est_get(name), dtype=float).reshape(t.size, dim)


def _innov_figure(figs, sensor: str, number: int):
    m = registry.get(sensor)
    labels, unit, scale = m.axes, m.display_unit, m.display_scale

    @figs.figure(number, f"innov_{sensor}", f"{sensor} innovations",
                 lambda d: d.est_has(f"sav_innov_{sensor}") and d.est_has(f"{sensor}_innov_tv"))
    def draw(data, fig):
        """Innovations (measurement minus KF prediction, blue) with the filter's predicted
        innovation std ``sqrt(S_rr)`` (``sav_innov_sigma_<sensor>``) at 1 and 3 sigma; the
        measurements the innovation gate rejected as orange crosses (their innovation at the
        prior, ``sav_innov_rejected_<sensor>``)."""
        tv = data.est_get(f"{sensor}_innov_tv")
        y = np.asarray(data.est_get(f"sav_innov_{sensor}"), dtype=float).reshape(len(tv), -1)
        s = data.est_get(f"sav_innov_sigma_{sensor}")
        s = None if s is None else np.asarray(s, dtype=float).reshape(len(tv), -1)
        rej = rejected_innovations(data, sensor)
        k = y.shape[1]
        axs = np.atleast_1d(fig.subplots(k, 1, sharex=True))
        for j, ax in enumerate(axs):
            plot_line(ax, tv, y[:, j], "innov", with_std=True, unit=unit, scale=scale,
                      marker=".", markersize=2)
            if s is not None:
                plot_band(ax, tv, s[:, j], "innov_std", scale=scale, sigmas=(1.0, 3.0))
            if rej is not None and rej[0].size:
                plot_line(ax, rej[0], rej[1][:, j], "rejected",
                          f"rejected by the innovation gate ({rej[0].size})", scale=scale,
                          markersize=5)
            lab = labels[j] if j < len(labels) else str(j)
            finish_axes(ax, f"{lab} [{unit}]", xlabel="time [s]" if j == k - 1 else None)
        fig.suptitle(f"Fig. {number}: {sensor} innovations")
    return draw


FIGURES = _FIGS.specs


def sensor_figures() -> list:
    """The bias-estimate and innovation figures of every registered sensor (made for the
    registry as it is now)."""
    figs = FigureList()
    for group, number in bias_figures().items():
        figs.figure(number, f"bias_{group}", f"{bias_spec(group).label} estimate",
                    _bias_available(group))(_bias_drawer(group, number))
    for name, number in innov_figures().items():
        _innov_figure(figs, name, number)
    return figs.specs
