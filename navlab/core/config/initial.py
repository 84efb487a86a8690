"""The initial navigation state of simulator.ini ("Trajectory initialization") and estimator.ini
("Naveq initialization"): its ten keys, declared once, and their values in SI units."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from navlab.core.config.base import KeyFields, Section, key_fields

__all__ = ["InitialState", "initial_state_keys", "initial_state"]

_DEG = math.pi / 180.0


class InitialState(NamedTuple):
    """The initial state in SI units: geodetic ``lat``, ``lon`` [rad], wander azimuth ``wa``
    [rad], depth ``z`` [m, down], ``roll``, ``pitch``, ``yaw_north`` [rad] (zyx Euler angles of B
    relative to north-east-down) and ``v_EB_B`` (3,) [m/s]."""

    lat: float
    lon: float
    wa: float
    z: float
    roll: float
    pitch: float
    yaw_north: float
    v_EB_B: np.ndarray


def initial_state_keys(title: str) -> KeyFields:
    """The ten keys of the initial state, under the section banner ``title``.

    Parameters
    ----------
    title : str
        The section title ("Trajectory initialization" in simulator.ini, "Naveq initialization"
        in estimator.ini).

    Returns
    -------
    KeyFields
        ``Latitude_deg``, ``Longitude_deg``, ``Wander_azimuth_deg`` [deg], ``z`` [m],
        ``roll_deg``, ``pitch_deg``, ``yaw_deg`` [deg], ``v_EB_B_x/y/z`` [m/s], all required.
    """
    s = Section(title)
    return key_fields(
        Latitude_deg=s.key("deg", "initial latitude", "latitude", ex=60),
        Longitude_deg=s.key("deg", "initial longitude", ex=10),
        Wander_azimuth_deg=s.key("deg", "initial wander azimuth angle", ex=0),
        z=s.key("m", "initial depth (z = p_LB_L_z), positive below sea level", ex=50),
        roll_deg=s.key("deg", "initial roll", ex=0),
        pitch_deg=s.key("deg", "initial pitch", ex=0),
        yaw_deg=s.key("deg", "initial yaw", ex=90),
        v_EB_B_x=s.key("m/s", "initial velocity v_EB_B, x (forward)", ex=2),
        v_EB_B_y=s.key("m/s", "initial velocity v_EB_B, y (starboard)", ex=0),
        v_EB_B_z=s.key("m/s", "initial velocity v_EB_B, z (down)", ex=0),
    )


def initial_state(cfg) -> InitialState:
    """The initial state of a loaded simulator.ini or estimator.ini, in SI units.

    Parameters
    ----------
    cfg : IniConfig
        A configuration with the keys of :func:`initial_state_keys` (degrees, m, m/s).

    Returns
    -------
    InitialState
        ``lat``, ``lon``, ``wa``, ``roll``, ``pitch``, ``yaw_north`` [rad], ``z`` [m] and
        ``v_EB_B`` (3,) [m/s].
    """
    return InitialState(cfg.Latitude_deg * _DEG, cfg.Longitude_deg * _DEG,
                        cfg.Wander_azimuth_deg * _DEG, cfg.z, cfg.roll_deg * _DEG,
                        cfg.pitch_deg * _DEG, cfg.yaw_deg * _DEG,
                        np.array([cfg.v_EB_B_x, cfg.v_EB_B_y, cfg.v_EB_B_z], dtype=float))
