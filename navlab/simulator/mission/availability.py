"""Sensor availability from the geometry of a mission (docs/mission-planning.md).

Each rule is a vectorised mask function over a trajectory's epochs, with a reason code per
epoch (0: available) that the plan figure shows:

* bottom lock (the DVL): ``DVL_min_altitude_m <= altitude <= DVL_max_altitude_m``, with
  ``altitude = seabed depth - depth``;
* surface (GNSS position and velocity): ``depth <= gnss_max_depth_m`` continuously for at least
  ``gnss_fix_delay_s`` (the first fix after surfacing);
* acoustic range (LBL): slant range to each transponder ``<= LBL_max_range_m``;
* USBL: slant range ``<= max_range_m`` and the vehicle within the cone of half angle
  ``cone_half_angle_deg`` around straight down from the transceiver.

Which rule a sensor follows is its definition's ``availability`` (navlab.sensors):
``"always"``, ``"bottom_lock"``, ``"surface"``, ``"range"`` (LBL) or ``"usbl"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navlab.core.errors import ConfigError

__all__ = ["SeabedModel", "seabed_model", "bottom_lock_mask", "surface_mask", "range_mask",
           "usbl_mask", "REASONS", "OK", "TOO_HIGH", "TOO_LOW", "SUBMERGED", "FIX_DELAY",
           "OUT_OF_RANGE", "OUTSIDE_CONE"]

OK, TOO_HIGH, TOO_LOW, SUBMERGED, FIX_DELAY, OUT_OF_RANGE, OUTSIDE_CONE = range(7)
#: reason code -> text (legend of the plan figure's timeline)
REASONS = {OK: "available", TOO_HIGH: "altitude above DVL range", TOO_LOW: "too close to the "
           "seabed", SUBMERGED: "submerged", FIX_DELAY: "waiting for the first fix",
           OUT_OF_RANGE: "out of range", OUTSIDE_CONE: "outside the USBL cone"}


@dataclass
class SeabedModel:
    """Seabed depth [m] as a function of map north/east [m] (:func:`seabed_model`)."""
    kind: str
    depth: float = 0.0
    slope_north: float = 0.0
    slope_east: float = 0.0
    grid_n: np.ndarray | None = None
    grid_e: np.ndarray | None = None
    grid_d: np.ndarray | None = None

    def __call__(self, north, east) -> np.ndarray:
        """Seabed depth [m] at map points (arrays of the same shape) [m]."""
        north = np.asarray(north, dtype=float)
        east = np.asarray(east, dtype=float)
        if self.kind == "constant":
            return np.full(np.broadcast(north, east).shape, self.depth)
        if self.kind == "plane":
            return self.depth + self.slope_north * north + self.slope_east * east
        from scipy.interpolate import RegularGridInterpolator
        f = RegularGridInterpolator((self.grid_n, self.grid_e), self.grid_d,
                                    bounds_error=False, fill_value=None)
        pts = np.stack(np.broadcast_arrays(north, east), axis=-1)
        return f(pts.reshape(-1, 2)).reshape(pts.shape[:-1])


def seabed_model(spec) -> SeabedModel:
    """The seabed of a MissionSpec (``[seabed]``); a grid file is read here (rows
    ``north_m east_m depth_m`` covering a regular grid; outside it the depth is extrapolated
    linearly).  Raises ConfigError naming the file and line."""
    sb = spec.seabed
    if sb.type != "grid":
        return SeabedModel(sb.type, sb.depth_m, sb.slope_north, sb.slope_east)
    from navlab.core.datafiles import read_matrix
    path = spec.path.parent / sb.file
    if not path.is_file():
        raise spec.error(f"the seabed grid file {sb.file!r} does not exist next to mission.ini",
                         sb, "file")
    m = read_matrix(path, ncols=3)
    n_u, e_u = np.unique(m[:, 0]), np.unique(m[:, 1])
    if len(n_u) < 2 or len(e_u) < 2 or len(m) != len(n_u) * len(e_u):
        raise ConfigError(f"the seabed grid must hold every (north, east) pair of a regular "
                          f"grid once: {len(m)} rows, {len(n_u)} north and {len(e_u)} east "
                          "values", file=path)
    d = np.full((len(n_u), len(e_u)), np.nan)
    d[np.searchsorted(n_u, m[:, 0]), np.searchsorted(e_u, m[:, 1])] = m[:, 2]
    if np.isnan(d).any():
        raise ConfigError("the seabed grid has a (north, east) pair twice and misses another",
                          file=path)
    return SeabedModel("grid", grid_n=n_u, grid_e=e_u, grid_d=d)


def bottom_lock_mask(altitude, max_altitude: float, min_altitude: float = 0.0):
    """DVL bottom lock from the altitude above the seabed.

    Parameters
    ----------
    altitude : (N,) altitude above the seabed [m] (seabed depth - vehicle depth).
    max_altitude, min_altitude : the DVL's range [m].

    Returns
    -------
    (mask (N,) bool, reason (N,) int8): lock where ``min_altitude <= altitude <= max_altitude``;
    else ``TOO_HIGH`` or ``TOO_LOW``.
    """
    a = np.asarray(altitude, dtype=float)
    reason = np.where(a > max_altitude, TOO_HIGH, np.where(a < min_altitude, TOO_LOW, OK))
    return reason == OK, reason.astype(np.int8)


def surface_mask(t, z, max_depth: float, fix_delay: float):
    """GNSS availability: at the surface, after the first-fix delay.

    Parameters
    ----------
    t : (N,) increasing times [s]; z : (N,) depths [m, positive down].
    max_depth : GNSS is possible at depths <= this [m].
    fix_delay : the first fix comes this long after the vehicle reached ``max_depth`` [s].

    Returns
    -------
    (mask (N,) bool, reason (N,) int8): available where ``z <= max_depth`` has held since a
    time at least ``fix_delay`` before; else ``SUBMERGED`` or ``FIX_DELAY``.
    """
    t = np.asarray(t, dtype=float)
    up = np.asarray(z, dtype=float) <= max_depth
    # start time of the current surfaced stretch at every epoch
    starts = np.flatnonzero(up & ~np.concatenate(([False], up[:-1])))
    idx = np.searchsorted(starts, np.arange(len(t)), side="right") - 1
    t_start = np.full(len(t), np.inf)
    t_start[idx >= 0] = t[starts[idx[idx >= 0]]]
    since = np.where(up, t - t_start, -np.inf)
    ok = up & (since >= fix_delay)
    reason = np.where(ok, OK, np.where(up, FIX_DELAY, SUBMERGED)).astype(np.int8)
    return ok, reason


def range_mask(p_B, p_T, max_range: float):
    """Acoustic ranging: slant range to each transponder within ``max_range``.

    Parameters
    ----------
    p_B : (N, 3) vehicle positions, map north, east, depth [m].
    p_T : (K, 3) transponder positions, the same axes [m].
    max_range : largest slant range [m].

    Returns
    -------
    (mask (N, K) bool, rho (N, K) slant ranges [m]).
    """
    p_B = np.asarray(p_B, dtype=float).reshape(-1, 3)
    p_T = np.asarray(p_T, dtype=float).reshape(-1, 3)
    rho = np.linalg.norm(p_B[:, None, :] - p_T[None, :, :], axis=2)
    return rho <= max_range, rho


def usbl_mask(p_B, p_S, max_range: float, cone_half_angle: float):
    """USBL: the vehicle within range and within the cone below the transceiver.

    Parameters
    ----------
    p_B : (N, 3) vehicle positions, map north, east, depth [m].
    p_S : (3,) the transceiver's position, the same axes [m].
    max_range : largest slant range [m]; cone_half_angle : half angle around straight down
        [rad].

    Returns
    -------
    (mask (N,) bool, reason (N,) int8): ``OUT_OF_RANGE``, ``OUTSIDE_CONE`` (off-vertical angle
    ``atan2(horizontal, vertical) > cone_half_angle``, a vehicle above the transducer included).
    """
    d = np.asarray(p_B, dtype=float).reshape(-1, 3) - np.asarray(p_S, dtype=float).reshape(3)
    rho = np.linalg.norm(d, axis=1)
    off = np.arctan2(np.hypot(d[:, 0], d[:, 1]), d[:, 2])
    reason = np.where(rho > max_range, OUT_OF_RANGE,
                      np.where(off > cone_half_angle, OUTSIDE_CONE, OK)).astype(np.int8)
    return reason == OK, reason



