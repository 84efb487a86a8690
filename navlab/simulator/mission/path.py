"""The planned track of a mission: straight lines and circular arcs in a local north/east map.

A :class:`Segment` starts at ``(north, east)`` [m] with heading ``psi0`` [rad, from north toward
east] and has a length ``length`` [m] and a curvature ``kappa`` [1/m] (0: a line, > 0 a turn to
the right, < 0 to the left).  :class:`PathBuilder` appends the legs of mission.ini one after
the other from the end of the previous one: waypoints are flown over (turn at the turn radius
toward the next waypoint, then the tangent line through it), a lawn-mower's lines are joined by
U-turns, box and spiral sides by quarter turns, a loiter circles.  The map is the local
equirectangular one of :func:`map_from_geodetic` (docs/mission-planning.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.earth import radii_of_curvature

__all__ = ["Segment", "PathBuilder", "MapOrigin", "map_from_geodetic", "geodetic_from_map",
           "sample_path", "wrap_pi"]


def wrap_pi(a: float) -> float:
    """``a`` wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class MapOrigin:
    """The map's origin (the mission's start point): ``lat``, ``lon`` [rad]; ``R_M``, ``R_N``
    [m] the meridian and prime-vertical radii there."""
    lat: float
    lon: float
    R_M: float
    R_N: float

    @classmethod
    def at(cls, lat: float, lon: float) -> "MapOrigin":
        R_M, R_N = radii_of_curvature(math.sin(lat) ** 2)
        return cls(float(lat), float(lon), float(R_M), float(R_N))


def map_from_geodetic(origin: MapOrigin, lat, lon):
    """(north [m], east [m]) of latitudes/longitudes [rad] in the local equirectangular map:
    ``north = R_M (lat - lat0)``, ``east = R_N cos(lat0) wrap(lon - lon0)`` (radii at the
    origin; the steering keeps the vehicle on the map's straight lines)."""
    lat = np.asarray(lat, dtype=float)
    dlon = (np.asarray(lon, dtype=float) - origin.lon + math.pi) % (2 * math.pi) - math.pi
    return origin.R_M * (lat - origin.lat), origin.R_N * math.cos(origin.lat) * dlon


def geodetic_from_map(origin: MapOrigin, north, east):
    """(lat, lon) [rad] of map points [m]; the inverse of :func:`map_from_geodetic`."""
    return (origin.lat + np.asarray(north, dtype=float) / origin.R_M,
            origin.lon + np.asarray(east, dtype=float) / (origin.R_N * math.cos(origin.lat)))


@dataclass(frozen=True)
class Segment:
    """One piece of the track (module docstring); ``leg`` its leg's index."""
    north: float
    east: float
    psi0: float
    length: float
    kappa: float
    leg: int

    def at(self, s):
        """(north [m], east [m], heading [rad]) at arc length ``s`` [m] (scalar or array)."""
        s = np.asarray(s, dtype=float)
        if self.kappa == 0.0:
            c, d = math.cos(self.psi0), math.sin(self.psi0)
            return self.north + s * c, self.east + s * d, np.full(s.shape, self.psi0)
        psi = self.psi0 + self.kappa * s
        return (self.north + (np.sin(psi) - math.sin(self.psi0)) / self.kappa,
                self.east - (np.cos(psi) - math.cos(self.psi0)) / self.kappa, psi)

    def end(self):
        n, e, p = self.at(self.length)
        return float(n), float(e), float(p)

    def project(self, north: float, east: float, s_guess: float):
        """(s [m], cross-track [m], positive right of the track) of a point near arc length
        ``s_guess`` (arcs: the nearest point continuing from ``s_guess``, so circles of more
        than one turn are followed turn by turn)."""
        if self.kappa == 0.0:
            c, d = math.cos(self.psi0), math.sin(self.psi0)
            dn, de = north - self.north, east - self.east
            return dn * c + de * d, c * de - d * dn
        R = 1.0 / abs(self.kappa)
        sg = 1.0 if self.kappa > 0 else -1.0
        cn = self.north - sg * R * math.sin(self.psi0)
        ce = self.east + sg * R * math.cos(self.psi0)
        dn, de = north - cn, east - ce
        rho = math.hypot(dn, de)
        psi_p = math.atan2(de, dn) + sg * 0.5 * math.pi        # track heading at the point
        psi_g = self.psi0 + self.kappa * s_guess
        s = s_guess + wrap_pi(psi_p - psi_g) / self.kappa
        return s, sg * (R - rho)


class PathBuilder:
    """Appends segments from the current end point ``(north, east)`` [m] and heading ``psi``
    [rad]; every method raises ValueError (with the reason) for an impossible geometry."""

    def __init__(self, north: float = 0.0, east: float = 0.0, psi: float = 0.0):
        self.north, self.east, self.psi = float(north), float(east), float(psi)
        self.segments: list[Segment] = []
        self.leg = 0

    def _add(self, length: float, kappa: float) -> None:
        if length <= 1e-9:
            return
        seg = Segment(self.north, self.east, self.psi, float(length), float(kappa), self.leg)
        self.segments.append(seg)
        self.north, self.east, self.psi = seg.end()

    def straight(self, length: float) -> None:
        """A line of ``length`` [m] along the current heading."""
        self._add(length, 0.0)

    def arc(self, angle: float, radius: float, direction: float) -> None:
        """A turn of ``angle`` [rad, >= 0] at ``radius`` [m]; ``direction`` +1 right, -1 left."""
        self._add(angle * radius, direction / radius)

    def turn_to(self, psi: float, radius: float, direction: float | None = None) -> None:
        """Turn to the heading ``psi`` [rad] (``direction`` None: the shorter way)."""
        d = wrap_pi(psi - self.psi)
        if abs(d) < 1e-12:
            return
        if direction is None:
            direction = 1.0 if d > 0 else -1.0
        angle = d % (2 * math.pi) if direction > 0 else (-d) % (2 * math.pi)
        self.arc(angle, radius, direction)

    def line_to(self, north: float, east: float, radius: float) -> None:
        """Fly over the point: turn toward it at ``radius`` [m], then the tangent line to it."""
        dn, de = north - self.north, east - self.east
        dist = math.hypot(dn, de)
        if dist < 1e-6:
            return
        c, s = math.cos(self.psi), math.sin(self.psi)
        cross = c * de - s * dn
        along = c * dn + s * de
        if abs(cross) <= 1e-9 * dist and along > 0:
            self.straight(dist)
            return
        sg = 1.0 if cross > 0 else -1.0
        cn, ce = self.north - sg * radius * s, self.east + sg * radius * c
        D = math.hypot(north - cn, east - ce)
        if D <= radius * (1 + 1e-9):
            raise ValueError(f"the point ({north:.1f}, {east:.1f}) m north/east is inside the "
                             f"turning circle (radius {radius:g} m): move it, or make the "
                             "turn radius smaller")
        beta = math.atan2(east - ce, north - cn)
        psi_out = beta + sg * math.asin(radius / D)
        self.turn_to(psi_out, radius, sg)
        self.straight(math.sqrt(max(D * D - radius * radius, 0.0)))
        # round-off: put the end exactly on the point
        self.north, self.east = float(north), float(east)

    @property
    def length(self) -> float:
        """Total length of the track so far [m]."""
        return float(sum(s.length for s in self.segments))


def sample_path(segments, step: float = 5.0):
    """(north, east) [m] points along ``segments`` about every ``step`` m (for figures)."""
    ns, es = [], []
    for seg in segments:
        s = np.linspace(0.0, seg.length, max(2, int(math.ceil(seg.length / step)) + 1))
        n, e, _ = seg.at(s)
        ns.append(n)
        es.append(e)
    if not ns:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(ns), np.concatenate(es)

