"""The simulated seabed and the DVL's bottom lock (navlab extension, keys in ``DVL_sim.ini``).

A DVL tracks the bottom while its altitude above the seabed is within its range; above it, it
measures the velocity relative to the water (water track, :mod:`navlab.sensors.dvl_wt`).  The
simulator models the seabed as a plane: its depth below the sea surface [m, down] is

    d_seabed = DVL_seabed_depth_m + DVL_seabed_slope_north * dN + DVL_seabed_slope_east * dE

with ``dN``, ``dE`` [m] the north and east displacement from the initial position of
simulator.ini (``Latitude_deg``, ``Longitude_deg``; a local flat-earth approximation:
``dN = R_M (lat - lat0)``, ``dE = R_N cos(lat0) (lon - lon0)``).  The altitude is
``d_seabed - z`` and the DVL has bottom lock where ``0 <= altitude <= DVL_max_altitude_m``.
``DVL_seabed_depth_m = 0`` (the default): no seabed modelled, bottom lock everywhere (as every
working directory written before the keys existed).
"""

from __future__ import annotations

import math

import numpy as np

from navlab.core.config.base import Section, key_fields
from navlab.core.earth import radii_of_curvature

__all__ = ["SEABED_KEYS", "seabed_modelled", "seabed_depth", "bottom_lock",
           "sim_bottom_lock", "range_key", "range_keys", "own_range"]

_S = Section("Seabed and bottom lock (navlab extension; water track above the range)")

#: the seabed and range keys of ``DVL_sim.ini`` (module docstring)
SEABED_KEYS = key_fields(
    DVL_max_altitude_m=_S.key("m", "DVL range: bottom lock at altitudes up to this value",
                              "positive", default=200.0, ext=True),
    DVL_seabed_depth_m=_S.key("m", "seabed depth at the initial position (0: no seabed "
                              "modelled, bottom lock everywhere)", "nonneg", default=0.0,
                              ext=True),
    DVL_seabed_slope_north=_S.key("-", "seabed depth gradient northwards [m/m]", "number",
                                  default=0.0, ext=True),
    DVL_seabed_slope_east=_S.key("-", "seabed depth gradient eastwards [m/m]", "number",
                                 default=0.0, ext=True),
)


def seabed_modelled(cfg) -> bool:
    """Whether the ``DVL_sim.ini`` configuration ``cfg`` models a seabed (depth key > 0)."""
    return cfg is not None and float(getattr(cfg, "DVL_seabed_depth_m", 0.0) or 0.0) > 0.0


def seabed_depth(cfg, lat, lon, lat0: float, lon0: float) -> np.ndarray:
    """Depth of the seabed plane below the sea surface [m] at the positions ``lat``, ``lon``.

    Parameters
    ----------
    cfg : IniConfig
        A ``DVL_sim.ini`` configuration with :data:`SEABED_KEYS`.
    lat, lon : array_like (K,)
        Geodetic latitude and longitude of the vehicle [rad].
    lat0, lon0 : float
        The plane's reference position (simulator.ini's initial position) [rad].

    Returns
    -------
    numpy.ndarray (K,)
        The seabed depth [m, positive down].
    """
    R_M, R_N = radii_of_curvature(math.sin(lat0) ** 2)
    dN = R_M * (np.asarray(lat, float) - lat0)
    dlon = (np.asarray(lon, float) - lon0 + math.pi) % (2.0 * math.pi) - math.pi
    dE = R_N * math.cos(lat0) * dlon
    return (float(cfg.DVL_seabed_depth_m) + float(cfg.DVL_seabed_slope_north) * dN
            + float(cfg.DVL_seabed_slope_east) * dE)


def bottom_lock(cfg, lat, lon, z, lat0: float, lon0: float,
                max_altitude: float | None = None) -> np.ndarray | None:
    """Where the DVL has bottom lock: ``0 <= d_seabed - z <= DVL_max_altitude_m``.

    Parameters
    ----------
    cfg : IniConfig or None
        The ``DVL_sim.ini`` configuration (None: the DVL is not simulated).
    lat, lon : array_like (K,)
        Vehicle latitude and longitude [rad].
    z : array_like (K,)
        Vehicle depth [m, positive down].
    lat0, lon0 : float
        The seabed plane's reference position [rad].
    max_altitude : float, optional
        The DVL's range [m] when it is not ``cfg``'s ``DVL_max_altitude_m`` (a further DVL's
        own, :func:`own_range`).

    Returns
    -------
    numpy.ndarray of bool (K,) or None
        The bottom-lock mask; None when no seabed is modelled (bottom lock everywhere).
    """
    if not seabed_modelled(cfg):
        return None
    alt = seabed_depth(cfg, lat, lon, lat0, lon0) - np.asarray(z, float)
    rng = float(cfg.DVL_max_altitude_m) if max_altitude is None else float(max_altitude)
    return (alt >= 0.0) & (alt <= rng)


def range_key(name: str) -> str:
    """The ``<name>_sim.ini`` key of a further DVL's own range (``<name>_max_altitude_m``)."""
    return f"{name}_max_altitude_m"


def range_keys(name: str):
    """The key fields of a further DVL ``name``'s own range in its ``<name>_sim.ini``
    (:func:`range_key`; 0, the default: the seabed DVL's ``DVL_max_altitude_m``)."""
    return key_fields(**{range_key(name): _S.key(
        "m", f"{name}'s range: bottom lock at altitudes up to this value (0: the range of the "
        "DVL whose seabed it shares, DVL_max_altitude_m)", "nonneg", default=0.0, ext=True)})


def own_range(cfgs, name: str) -> float | None:
    """The range [m] of the DVL ``name`` when its ``<name>_sim.ini`` gives one of its own
    (:func:`range_key` > 0), else None (the seabed DVL's)."""
    cfg = cfgs.sensors.get(name)
    v = float(getattr(cfg, range_key(name), 0.0) or 0.0) if cfg is not None else 0.0
    return v if v > 0.0 else None


def sim_bottom_lock(cfgs, truth, bottom: str = "DVL",
                    max_altitude: float | None = None) -> np.ndarray | None:
    """The bottom-lock mask of the simulated DVL ``bottom`` at the truth rows ``truth``.

    Parameters
    ----------
    cfgs : navlab.sensors.configs.SimConfigs
        The simulator's configurations (simulator.ini's initial position is the seabed plane's
        reference; ``<bottom>_sim.ini`` holds :data:`SEABED_KEYS`).
    truth : navlab.simulator.trajectory.Trajectory
        The true trajectory at the measurement epochs (``lat``, ``lon`` [rad], ``z`` [m]).
    bottom : str
        The bottom-tracking DVL whose ini file holds the seabed keys.
    max_altitude : float, optional
        The range [m] when it is not that DVL's (:func:`own_range`).

    Returns
    -------
    numpy.ndarray of bool (K,) or None
        True where that DVL tracks the bottom; None when no seabed is modelled (or that DVL is
        not simulated): bottom lock everywhere.
    """
    sim = cfgs.simulator
    cfg = cfgs.sensors.get(bottom)
    return bottom_lock(cfg, truth.lat, truth.lon, truth.z, math.radians(sim.Latitude_deg),
                       math.radians(sim.Longitude_deg), max_altitude)
