"""Error figures that need the simulator's truth (guide 4.2.4): true estimation errors (22, 24, 26),
bias estimation errors (37-42) and true total measurement errors of each sensor (61-66).

Every error is "estimate (or measurement) minus truth", truth interpolated linearly to the
estimate's times.  Legends give the guide's "std" (RMS about zero, Appendix B) of the full data.
With real data (no truth) these figures are simply absent.
"""

from __future__ import annotations

import numpy as np

from navlab.core import geo
from navlab.plot.data import DEG, SOURCE_ROLE, bias_spec, block_spec, meas_part, residual_input
from navlab.plot import reduce
from navlab.plot.draw import finish_axes, plot_band, plot_envelope, plot_line
from navlab.plot.figures_kf import state_std, true_bias
from navlab.plot.registry import FigureList
from navlab.sensors import registry

_FIGS = FigureList()
figure = _FIGS.figure


def estimation_error(data, group: str, src: str):
    """True estimation error (N, 3) of ``src`` at KF_tv, SI, estimate minus truth
    (docs/conventions.md), in the same terms as the estimator's std histories:
    ``att`` roll, pitch, yaw relative north [rad] (wrapped to (-pi, pi]); ``vel`` v_EB_B [m/s]
    (in B); ``pos`` north, east, down [m] from the true to the estimated position (exact, in N at
    the true position)."""
    return data.cached(("est_err", group, src), lambda: _estimation_error(data, group, src))


def _estimation_error(data, group: str, src: str):
    est = data.state(src)
    tru = data.state_at("true", "KF", GROUP_FIELDS[group])
    if group == "pos":
        return geo.p_AB_N(tru.n_E, est.n_E, tru.z, est.z)
    if group == "att":
        return np.column_stack([geo.wrap_pi(np.asarray(getattr(est, a), dtype=float)
                                            - getattr(tru, a)) for a in ("roll", "pitch", "yaw")])
    return np.asarray(est.v_EB_B, dtype=float) - tru.v_EB_B


#: the State fields each error group needs
GROUP_FIELDS = {"att": ("roll", "pitch", "yaw"), "vel": ("v_EB_B",), "pos": ("n_E", "z")}


def _needs(group):
    attrs = {"att": ("roll",), "vel": ("v_EB_B",), "pos": ("n_E",)}[group]

    def available(data):
        ok = (lambda st: st is not None and all(getattr(st, a) is not None for a in attrs))
        return all(data.truth_has(a) for a in attrs) and any(ok(data.state(s))
                                                             for s in data.sources)
    return available


ERR_FIGS = {
    "att": (22, "err_attitude", "Attitude estimation error",
            ("roll", "pitch", "yaw"), "deg", DEG),
    "vel": (24, "err_velocity", "Velocity estimation error",
            ("v_EB_B x", "v_EB_B y", "v_EB_B z"), "m/s", 1.0),
    "pos": (26, "err_position", "Position estimation error",
            ("north", "east", "depth"), "m", 1.0),
}


def _register_err(group: str):
    number, short, title, labels, unit, scale = ERR_FIGS[group]

    @figure(number, short, title, _needs(group))
    def draw(data, fig):
        """Estimate minus truth for KF (green) and smoother (red) with their +-1/+-3 std."""
        axs = fig.subplots(3, 1, sharex=True)
        for src in data.sources:
            st = data.state(src)
            err = estimation_error(data, group, src)
            std = state_std(data, group, src)
            for j, ax in enumerate(axs):
                plot_line(ax, st.tv, err[:, j], SOURCE_ROLE[src], f"{src} error", with_std=True,
                          unit=unit, scale=scale)
                if std is not None:
                    plot_band(ax, st.tv, std[:, j], "std_" + SOURCE_ROLE[src], f"{src} std",
                              scale=scale, sigmas=(1.0, 3.0))
        for j, ax in enumerate(axs):
            finish_axes(ax, f"{labels[j]} [{unit}]", xlabel="time [s]" if j == 2 else None)
        fig.suptitle(f"Fig. {number}: {title.lower()} (estimate minus truth)")
    return draw


for _g in ERR_FIGS:
    _register_err(_g)


# ---- bias estimation errors -------------------------------------------------------------------
def bias_error(data, sensor: str, src: str):
    """Bias estimate of ``src`` minus the simulated bias (interpolated to KF_tv), (N, k) SI
    (cmps wrapped to (-pi, pi]); computed once."""
    def compute():
        err = data.bias(sensor, src) - true_bias(data, sensor).at(data.times("KF"))
        return geo.wrap_pi(err) if bias_spec(sensor).unit == "rad" else err
    return data.cached(("bias_err", sensor, src), compute)


def _bias_err_figure(figs, sensor: str, number: int):
    spec = bias_spec(sensor)

    def available(data):
        return true_bias(data, sensor) is not None and any(
            data.bias(sensor, s) is not None for s in data.sources)

    @figs.figure(number, f"bias_err_{sensor}", f"{spec.label} estimation error", available)
    def draw(data, fig):
        """Bias estimate minus simulated bias (guide 4.2.4.1: other error parts show up here)."""
        spec = block_spec(data, sensor)
        n = len(spec.axes)
        axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
        tv = data.est_get("KF_tv")
        for src in data.sources:
            b = data.bias(sensor, src)
            if b is None:
                continue
            err = bias_error(data, sensor, src)
            s = data.bias_std(sensor, src)
            for j, ax in enumerate(axs):
                plot_line(ax, tv, err[:, j], SOURCE_ROLE[src], f"{src} error", with_std=True,
                          unit=spec.display_unit, scale=spec.display_scale)
                if s is not None:
                    plot_band(ax, tv, s[:, j], "std_" + SOURCE_ROLE[src], f"{src} std",
                              scale=spec.display_scale, sigmas=(1.0, 3.0))
        for j, ax in enumerate(axs):
            finish_axes(ax, f"{spec.axes[j]} [{spec.display_unit}]",
                        xlabel="time [s]" if j == n - 1 else None)
        fig.suptitle(f"Fig. {number}: {spec.label} estimate minus truth")
    return draw


# ---- true total measurement errors ----------------------------------------------------------
def true_err_figures() -> dict:
    """bias group -> the number of its sensor's true-measurement-error figure (61-66)."""
    return registry.stable_order({b.group: b.figures.true_err for b in registry.bias_models()
                                  if b.figures.true_err is not None})


def bias_err_figures() -> dict:
    """bias group -> the number of its bias-estimation-error figure (37-42)."""
    return registry.stable_order({b.group: b.figures.bias_err for b in registry.bias_models()})


def measurement_error(data, sensor: str):
    """(tv, error (N, k) SI) of the total measurement error "measured minus true" of ``sensor``.

    gyro/acc: (measured - true increment) / step length [rad/s, m/s^2] when the sim store holds the
    true increments; an aiding sensor: its definition's ``residual`` against the truth (posm:
    north/east [m] in N at the true position; depthm [m]; DVL v_EB_B [m/s]; cmps yaw [rad]
    wrapped).  None when the measurement or the truth is missing.  Computed once.
    """
    if not measurement_error_available(data, sensor):
        return None
    return data.cached(("meas_err", sensor), lambda: _measurement_error(data, sensor))


def measurement_error_available(data, sensor: str) -> bool:
    """Whether :func:`measurement_error` has data, decided without reading large files."""
    imu = registry.imu()
    if sensor in imu.parts:
        if imu.name not in data.meas or data.sim is None:
            return False
        names = [n for n in imu.parts[sensor][2] if data.sim_has(n)]
        return bool(names) and any(len(data.sim[n]) == data.meas_count(imu.name) for n in names)
    fields = registry.get(sensor).state_fields
    return sensor in data.meas and all(data.truth_has(a) for a in fields)


def _measurement_error(data, sensor: str):
    imu_def = registry.imu()
    if sensor in imu_def.parts:
        m = data.meas_values(sensor)
        imu = data.meas.get(imu_def.name)
        if m is None or imu is None:
            return None
        for name in imu_def.parts[sensor][2]:
            tru = data.sim_get(name)
            if tru is not None and len(tru) == len(m[0]):
                tv = m[0]
                h = np.diff(tv, prepend=tv[0] - (tv[1] - tv[0] if len(tv) > 1 else 1.0))
                return tv, (m[1] - tru) / h[:, None]
        return None
    m = residual_input(data, sensor)
    if m is None or data.truth is None:
        return None
    tv, val = m
    defn = registry.get(sensor)
    tru = data.state_at("true", sensor, defn.state_fields)
    r = defn.residual(val, tru, data.sensor_config(sensor))
    return None if r is None else (tv, r)


def _imu_error_rows(data, sensor: str, scale: float):
    """(n, columns, rows) of :func:`measurement_error` of an IMU part (``gyro``/``acc``) times ``scale``
    for :func:`navlab.plot.reduce.reduce_rows`, block by block (the true increments read from
    the memory-mapped sim store a block at a time), or None."""
    imu_def = registry.imu()
    m = meas_part(data, sensor)
    if m is None:
        return None
    tv, vals = m
    vals = vals.reshape(len(tv), -1)
    for name in imu_def.parts[sensor][2]:
        if data.sim_has(name) and len(data.sim[name]) == len(tv):
            tru = data.sim[name]
            break
    else:
        return None

    def rows(s0, s1):
        if s0 == 0:
            h = np.diff(tv[:s1], prepend=tv[0] - (tv[1] - tv[0] if len(tv) > 1 else 1.0))
        else:
            h = np.diff(tv[s0 - 1:s1])
        err = (vals[s0:s1] - reduce.read_rows(tru, s0, s1).reshape(s1 - s0, -1)) / h[:, None]
        return tv[s0:s1], err * scale
    return len(tv), vals.shape[1], rows


def measurement_error_lines(data, sensor: str, scale: float) -> list | None:
    """The drawn points (one :class:`navlab.plot.reduce.Envelope` per axis, with the std of
    every sample) of :func:`measurement_error` times ``scale``, computed once; a long IMU
    history block by block (never the whole error history in memory).  None without data."""
    def compute():
        imu = registry.imu()
        if sensor in imu.parts and data.meas_count(imu.name) > reduce.CHUNK_ROWS:
            made = _imu_error_rows(data, sensor, scale)
            if made is None:
                return None
            n, k, rows = made
            return reduce.reduce_rows(n, rows, k)
        me = measurement_error(data, sensor)
        if me is None:
            return None
        tv, err = me
        err = np.asarray(err, dtype=float).reshape(len(tv), -1)
        return reduce.reduce_rows(len(tv), lambda s0, s1: (tv[s0:s1], err[s0:s1] * scale),
                                  err.shape[1])
    return data.cached(("meas_err_lines", sensor, scale), compute)


def _true_err_figure(figs, sensor: str, number: int):
    spec = bias_spec(sensor)

    @figs.figure(number, f"true_err_{sensor}", f"{sensor} true measurement error",
                 lambda d: measurement_error_available(d, sensor))
    def draw(data, fig):
        """Measured minus true (blue) with the simulated bias part (black) when stored."""
        lines = measurement_error_lines(data, sensor, spec.display_scale)
        tb = true_bias(data, sensor)
        tb_lines = None if tb is None else tb.lines(data, sensor, spec.display_scale)
        if lines is None and tb_lines is None:
            fig.text(0.5, 0.5, f"{sensor}: no measured-minus-true error (its definition's "
                     "residual gives none for this truth)", ha="center", va="center")
            return
        n = len(lines) if lines is not None else len(tb_lines)
        axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
        for j, ax in enumerate(axs):
            if lines is not None:
                plot_envelope(ax, lines[j], "meas", "measured - true", with_std=True,
                              unit=spec.display_unit)
            if tb_lines is not None and len(tb_lines) > j:
                plot_envelope(ax, tb_lines[j], "true", "true bias part", with_std=True,
                              unit=spec.display_unit)
            finish_axes(ax, f"{spec.axes[j]} [{spec.display_unit}]",
                        xlabel="time [s]" if j == n - 1 else None)
        fig.suptitle(f"Fig. {number}: {sensor} total measurement error (simulated)")
    return draw



FIGURES = _FIGS.specs


def sensor_figures() -> list:
    """The bias-estimation-error and true-measurement-error figures of every registered bias
    group (made for the registry as it is now)."""
    figs = FigureList()
    for group, number in bias_err_figures().items():
        _bias_err_figure(figs, group, number)
    for group, number in true_err_figures().items():
        _true_err_figure(figs, group, number)
    return figs.specs
