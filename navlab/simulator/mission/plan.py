"""A mission.ini turned into a track (:mod:`.path`) and the per-leg targets the guidance holds.

:func:`build_track` appends the legs in flight order from the start point (the origin of the
local map) and heading: ``waypoints`` flies over each point; ``lawnmower`` turns to
``heading_deg`` and flies ``n_lines`` lines of ``line_length_m``, joined by U-turns alternating
side (``first_turn`` first): a half circle when ``line_spacing_m = 2 turn_radius_m``, else a
quarter turn, ``line_spacing_m - 2 turn_radius_m`` straight, a quarter turn; ``box`` turns to
``heading_deg`` and flies ``n_laps`` x (length, width, length, width) joined by quarter turns;
``spiral`` an expanding square spiral (sides 1, 1, 2, 2, ... x ``spacing_m``) joined by quarter
turns; ``loiter`` circles at ``turn_radius_m`` for ``duration_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.simulator.mission.path import MapOrigin, PathBuilder, map_from_geodetic
from navlab.simulator.mission.spec import Leg, MissionSpec

__all__ = ["Track", "build_track", "leg_length"]

_DEG = math.pi / 180.0


@dataclass
class Track:
    """The planned track: ``segments`` (list of :class:`.path.Segment`), ``origin``
    (:class:`.path.MapOrigin`), ``legs`` (the spec's legs, in order), ``leg_lengths`` [m]."""
    segments: list
    origin: MapOrigin
    legs: list
    leg_lengths: list

    @property
    def length(self) -> float:
        """Total planned distance [m]."""
        return float(sum(s.length for s in self.segments))


def leg_length(track: Track, leg: int) -> float:
    """Planned distance of leg number ``leg`` (0-based) [m]."""
    return float(sum(s.length for s in track.segments if s.leg == leg))


def build_track(spec: MissionSpec, lat0: float, lon0: float, psi0: float) -> Track:
    """The track of ``spec`` from the start point ``lat0``, ``lon0`` [rad], heading ``psi0``
    [rad from north].

    Raises
    ------
    navlab.core.errors.ConfigError
        A geometry that cannot be flown (a waypoint inside the turning circle, lines closer
        than two turn radii, a turn tighter than the vehicle's turn rate allows), naming the
        leg's line in mission.ini.
    """
    origin = MapOrigin.at(lat0, lon0)
    b = PathBuilder(0.0, 0.0, psi0)
    r_max = spec.vehicle.max_turn_rate_deg_s * _DEG
    for i, leg in enumerate(spec.legs):
        b.leg = i
        if leg.speed_mps / leg.turn_radius_m > r_max * (1 - 1e-12):
            need = leg.speed_mps / leg.turn_radius_m / _DEG
            raise spec.error(f"[leg {leg.name}]: a turn of radius {leg.turn_radius_m:g} m at "
                             f"{leg.speed_mps:g} m/s needs {need:.3g} deg/s, more than "
                             f"max_turn_rate_deg_s = {spec.vehicle.max_turn_rate_deg_s:g}: make "
                             "turn_radius_m larger "
                             "or the speed lower", leg, "turn_radius_m")
        try:
            _LEG_BUILDERS[leg.type](b, leg, origin)
        except ValueError as exc:
            raise spec.error(f"[leg {leg.name}]: {exc}", leg, "type") from None
    lengths = [float(sum(s.length for s in b.segments if s.leg == i))
               for i in range(len(spec.legs))]
    return Track(b.segments, origin, list(spec.legs), lengths)


def _side(leg: Leg) -> float:
    return 1.0 if leg.first_turn == "right" else -1.0


def _waypoints(b: PathBuilder, leg: Leg, origin: MapOrigin) -> None:
    if leg.north_m is not None:
        north, east = leg.north_m, leg.east_m
    else:
        north, east = map_from_geodetic(origin, leg.lat_deg * _DEG, leg.lon_deg * _DEG)
    for n, e in zip(np.atleast_1d(north), np.atleast_1d(east)):
        b.line_to(float(n), float(e), leg.turn_radius_m)


def _lawnmower(b: PathBuilder, leg: Leg, origin: MapOrigin) -> None:
    R, s = leg.turn_radius_m, leg.line_spacing_m
    if s < 2 * R * (1 - 1e-12):
        raise ValueError(f"line_spacing_m = {s:g} m is less than 2 turn_radius_m = {2 * R:g} m: "
                         "the U-turns cannot join the lines")
    b.turn_to(leg.heading_deg * _DEG, R)
    side = _side(leg)
    for i in range(int(leg.n_lines)):
        b.straight(leg.line_length_m)
        if i == int(leg.n_lines) - 1:
            break
        d = side if i % 2 == 0 else -side
        if abs(s - 2 * R) <= 1e-9 * s:
            b.arc(math.pi, R, d)
        else:
            b.arc(0.5 * math.pi, R, d)
            b.straight(s - 2 * R)
            b.arc(0.5 * math.pi, R, d)


def _box(b: PathBuilder, leg: Leg, origin: MapOrigin) -> None:
    R = leg.turn_radius_m
    b.turn_to(leg.heading_deg * _DEG, R)
    d = _side(leg)
    for _ in range(int(leg.n_laps)):
        for side in (leg.length_m, leg.width_m, leg.length_m, leg.width_m):
            b.straight(side)
            b.arc(0.5 * math.pi, R, d)


def _spiral(b: PathBuilder, leg: Leg, origin: MapOrigin) -> None:
    R = leg.turn_radius_m
    b.turn_to(leg.heading_deg * _DEG, R)
    d = _side(leg)
    for i in range(int(leg.n_sides)):
        b.straight((i // 2 + 1) * leg.spacing_m)
        if i < int(leg.n_sides) - 1:
            b.arc(0.5 * math.pi, R, d)


def _loiter(b: PathBuilder, leg: Leg, origin: MapOrigin) -> None:
    b.arc(leg.duration_s * leg.speed_mps / leg.turn_radius_m, leg.turn_radius_m, _side(leg))


_LEG_BUILDERS = {"waypoints": _waypoints, "lawnmower": _lawnmower, "box": _box,
                 "spiral": _spiral, "loiter": _loiter}


