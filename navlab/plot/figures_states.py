"""Plots of total states with the measurements (guide C.2.1.1): figures 1-5, 11, 13.

Colours (guide 2.1, C.2.1.1): blue measurement, green real-time KF, red smoothed, black truth,
magenta navigation equations.  Angles are drawn in degrees, positions in degrees or metres (M frame,
guide Table A.1), velocities in m/s decomposed in B.
"""

from __future__ import annotations

import numpy as np

from navlab.core import geo
from navlab.plot import reduce
from navlab.plot.data import DEG, SOURCE_ROLE, interp_state
from navlab.plot.draw import finish_axes, plot_envelope, plot_line
from navlab.plot.registry import FigureList
from navlab.sensors import registry

_FIGS = FigureList()
figure = _FIGS.figure

POS_SOURCES = ("true", "naveq_c", "KF_u", "smooth")


def _position_sources(data):
    return [(s, data.state(s)) for s in POS_SOURCES if data.state(s) is not None]


def overlays(data, quantity: str) -> list:
    """``[(sensor, (tv, values)), ...]``: the measurements of every aiding sensor drawn on the
    figures of ``quantity`` (its definition's ``overlay``: ``n_E``, ``z``, ``yaw``, ``v_EB_B``)."""
    out = []
    for s in registry.aiding_sensors():
        if s.overlay == quantity:
            m = data.meas_values(s.name)
            if m is not None:
                out.append((s.name, m))
    return out


def _has_position(data) -> bool:
    return bool(_position_sources(data)) or bool(overlays(data, "n_E"))


def yaw_for_plot(yaw):
    """Yaw [rad] -> degrees in [0, 360) with NaN at the wrap so no line crosses the figure."""
    y = np.mod(np.asarray(yaw, dtype=float) * DEG, 360.0)
    jump = np.abs(np.diff(y)) > 180.0
    y[1:][jump] = np.nan
    return y


# ---- what the figures draw of a state, block by block for long histories ------------------
def _lon_lat_z(st):
    """longitude, latitude [deg], depth [m] vs time and latitude vs longitude (the track)."""
    lat, lon = geo.n_E2lat_long(st.n_E)
    lon, lat = lon * DEG, lat * DEG
    return [st.tv, st.tv, st.tv, lon], np.column_stack([lon, lat, st.z * 1.0, lat])


def _attitude(st):
    return st.tv, np.column_stack([st.roll * DEG, st.pitch * DEG, yaw_for_plot(st.yaw)])


def _velocity(st):
    return st.tv, st.v_EB_B


def state_lines(data, src: str, what: str) -> list:
    """The drawn points (:class:`navlab.plot.reduce.Envelope` per line) of ``src`` on the state
    figures: ``pos`` longitude, latitude [deg] and depth [m] vs time (fig 2), then latitude vs
    longitude [deg] (fig 1); ``att`` roll, pitch [deg], yaw north [deg, 0-360) (figs 3, 4);
    ``vel`` v_EB_B [m/s] (fig 11); ``M`` north vs east [m] in the M frame (fig 5)."""
    if what == "M":
        n0 = data.n_M0_E

        def fn(st):
            p = geo.n_E2M(st.n_E, st.z, n0)
            return p[:, 1], p[:, :1]
        return data.state_envelopes(src, "M", fn, 1, ("n_E", "z"))
    fn, ncols, fields, overlap = {
        "pos": (_lon_lat_z, 4, ("n_E", "z"), 0),
        "att": (_attitude, 3, ("roll", "pitch", "yaw"), 1),
        "vel": (_velocity, 3, ("v_EB_B",), 0)}[what]
    return data.state_envelopes(src, what, fn, ncols, fields, overlap)


@figure(1, "long_lat", "Longitude vs latitude", _has_position)
def fig_long_lat(data, fig):
    """Figure 1: horizontal track, longitude [deg] (x) vs geodetic latitude [deg] (y)."""
    ax = fig.add_subplot(1, 1, 1)
    for name, pm in overlays(data, "n_E"):
        lat, lon = geo.n_E2lat_long(pm[1])
        ax.plot(lon * DEG, lat * DEG, ".", color="tab:blue", markersize=2,
                label=f"{name} measurement")
    for src, _ in _position_sources(data):
        plot_envelope(ax, state_lines(data, src, "pos")[3], SOURCE_ROLE[src])
    ax.set_xlabel("longitude [deg]")
    finish_axes(ax, "latitude [deg]", xlabel=None)
    ax.ticklabel_format(useOffset=False)
    fig.suptitle("Fig. 1: longitude vs latitude")


@figure(2, "long_lat_depth", "Longitude, latitude, depth vs time", _has_position)
def fig_long_lat_depth(data, fig):
    """Figure 2: longitude [deg], latitude [deg] and depth z [m, positive down] vs time [s]."""
    axs = fig.subplots(3, 1, sharex=True)
    for name, pm in overlays(data, "n_E"):
        lat, lon = geo.n_E2lat_long(pm[1])
        plot_line(axs[0], pm[0], lon * DEG, "meas", name, marker=".", linestyle="none", markersize=2)
        plot_line(axs[1], pm[0], lat * DEG, "meas", name, marker=".", linestyle="none", markersize=2)
    for name, dm in overlays(data, "z"):
        plot_line(axs[2], dm[0], dm[1], "meas", name)
    for src, _ in _position_sources(data):
        for ax, env in zip(axs, state_lines(data, src, "pos")):
            plot_envelope(ax, env, SOURCE_ROLE[src])
    finish_axes(axs[0], "longitude [deg]", xlabel=None)
    finish_axes(axs[1], "latitude [deg]", xlabel=None)
    finish_axes(axs[2], "depth z [m]")
    axs[2].invert_yaxis()
    for ax in axs[:2]:
        ax.ticklabel_format(axis="y", useOffset=False)
    fig.suptitle("Fig. 2: longitude, latitude, depth")


def _attitude_sources(data):
    return [(s, data.state(s)) for s in POS_SOURCES
            if data.state(s) is not None and data.state(s).roll is not None]


@figure(3, "roll_pitch_yaw", "Roll, pitch, yaw", lambda d: bool(_attitude_sources(d)))
def fig_roll_pitch_yaw(data, fig):
    """Figure 3: roll, pitch [deg] and yaw relative north [deg, 0-360] vs time [s]."""
    axs = fig.subplots(3, 1, sharex=True)
    for src, _ in _attitude_sources(data):
        for ax, env in zip(axs, state_lines(data, src, "att")):
            plot_envelope(ax, env, SOURCE_ROLE[src])
    finish_axes(axs[0], "roll [deg]", xlabel=None)
    finish_axes(axs[1], "pitch [deg]", xlabel=None)
    finish_axes(axs[2], "yaw north [deg]")
    fig.suptitle("Fig. 3: roll, pitch, yaw")


def _has_yaw(data) -> bool:
    return bool(_attitude_sources(data)) or bool(overlays(data, "yaw"))


@figure(4, "yaw_north_cmps", "Yaw relative north with compass", _has_yaw)
def fig_yaw_cmps(data, fig):
    """Figure 4: yaw relative north [deg, 0-360] with the compass measurement (blue)."""
    ax = fig.add_subplot(1, 1, 1)
    for name, cm in overlays(data, "yaw"):
        plot_line(ax, cm[0], yaw_for_plot(cm[1]), "meas", f"{name} measurement")
    for src, _ in _attitude_sources(data):
        plot_envelope(ax, state_lines(data, src, "att")[2], SOURCE_ROLE[src])
    finish_axes(ax, "yaw relative north [deg]")
    fig.suptitle("Fig. 4: yaw relative north (with compass)")


def position_M(data, src: str):
    """Positions of ``src`` (a State source, or a position sensor's name for its measurements at
    depth 0) in the M frame, north/east/down [m] (N, 3); computed once (the figure draws a
    State's through :func:`state_lines`)."""
    def compute():
        st = data.state(src)
        if st is None:
            pm = data.meas_values(src)
            return geo.n_E2M(pm[1], 0.0, data.n_M0_E)
        return geo.n_E2M(st.n_E, st.z, data.n_M0_E)
    return data.cached(("M", src), compute)


@figure(5, "map_M", "Map in metres (M frame)", lambda d: _has_position(d) and d.n_M0_E is not None)
def fig_map_M(data, fig):
    """Figure 5: track in the M frame [m] (north vs east, origin at the first position of the run,
    guide Table A.1), with the position measurements."""
    ax = fig.add_subplot(1, 1, 1)
    for name, _ in overlays(data, "n_E"):
        p = position_M(data, name)
        ax.plot(p[:, 1], p[:, 0], ".", color="tab:blue", markersize=2, label=f"{name} measurement")
    for src, _ in _position_sources(data):
        plot_envelope(ax, state_lines(data, src, "M")[0], SOURCE_ROLE[src])
    ax.set_xlabel("east [m]")
    ax.set_aspect("equal", adjustable="datalim")
    finish_axes(ax, "north [m]", xlabel=None)
    fig.suptitle("Fig. 5: position in the M frame (NED at the first position)")


def _velocity_sources(data):
    return [(s, data.state(s)) for s in POS_SOURCES
            if data.state(s) is not None and data.state(s).v_EB_B is not None]


@figure(11, "v_EB_B_DVL", "Velocity in B with DVL",
        lambda d: bool(_velocity_sources(d)) or bool(overlays(d, "v_EB_B")))
def fig_velocity(data, fig):
    """Figure 11: velocity relative to E decomposed in B, v_EB_B x/y/z [m/s], with the DVL."""
    axs = fig.subplots(3, 1, sharex=True)
    vms = overlays(data, "v_EB_B")
    for j, ax in enumerate(axs):
        for name, dv in vms:
            plot_line(ax, dv[0], dv[1][:, j], "meas", f"{name} measurement")
        for src, _ in _velocity_sources(data):
            plot_envelope(ax, state_lines(data, src, "vel")[j], SOURCE_ROLE[src])
        finish_axes(ax, f"v_EB_B {'xyz'[j]} [m/s]", xlabel="time [s]" if j == 2 else None)
    fig.suptitle("Fig. 11: velocity decomposed in B (with DVL)")


def _drift_reference(data):
    for s in ("true", "smooth", "KF_u"):
        if data.state(s) is not None:
            return s
    return None


def naveq_drift(data, ref_name: str):
    """Navigation equations minus ``ref_name`` at naveq_tv: north, east, down [m] in N at the
    reference (N, 3); computed once."""
    def compute():
        nav = data.state("naveq_c")
        ref = data.state_at(ref_name, "naveq", ("n_E", "z"))
        return geo.p_AB_N(ref.n_E, nav.n_E, ref.z, nav.z)
    return data.cached(("drift", ref_name), compute)


def naveq_drift_lines(data, ref_name: str) -> list:
    """The drawn points of :func:`naveq_drift` (north, east, down [m]; one Envelope each, with
    the std of every sample), block by block when the navigation equations' history is long."""
    def compute():
        nav = data.state("naveq_c")
        n = len(nav)
        if n <= reduce.CHUNK_ROWS:
            d = naveq_drift(data, ref_name)
            return reduce.reduce_rows(n, lambda s0, s1: (nav.tv, d), 3)
        ref = data.state(ref_name)

        def rows(s0, s1):
            c = nav.rows(s0, s1, ("n_E", "z"))
            r = interp_state(ref, c.tv, ("n_E", "z"))
            return c.tv, geo.p_AB_N(r["n_E"], c.n_E, r["z"], c.z)
        return reduce.reduce_rows(n, rows, 3)
    return data.cached(("drift_lines", ref_name), compute)


@figure(13, "naveq_drift", "Navigation equations drift",
        lambda d: d.has_naveq and _drift_reference(d) is not None)
def fig_naveq_drift(data, fig):
    """Figure 13: navigation equations minus reference (truth, else smoothed, else KF): north and
    east [m] (in N at the reference) and depth [m] vs time; the saw-tooth shows the drift between
    the resets by the KF (``n_of_k_KF_per_reset``)."""
    ref_name = _drift_reference(data)
    lines = naveq_drift_lines(data, ref_name)
    axs = fig.subplots(3, 1, sharex=True)
    for j, (ax, lab) in enumerate(zip(axs, ("north", "east", "down"))):
        plot_envelope(ax, lines[j], "naveq", f"naveq - {ref_name}", with_std=True, unit="m")
        finish_axes(ax, f"{lab} [m]", xlabel="time [s]" if j == 2 else None)
    fig.suptitle(f"Fig. 13: navigation equations drift (relative to {ref_name})")

FIGURES = _FIGS.specs
