"""``mission.ini``: a mission plan as ordered sections (docs/mission-planning.md).

The file is NavLab's legacy ini syntax (``key = value % comment``, :mod:`navlab.core.ini`) split
into sections by header lines ``[kind name]``: ``[mission]``, ``[vehicle]``, ``[seabed]``,
``[availability]``, ``[usbl]``, any number of ``[transponder NAME]`` and, in the order they are
flown, ``[leg NAME]``.  Each section's lines are parsed by :func:`navlab.core.ini.parse_ini_text`
with their line numbers kept, so every error names ``mission.ini:LINE: KEY``.  Units: m, s, m/s,
degrees where the key says ``_deg``.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError, IniError
from navlab.core.ini import decode_ini_bytes, parse_ini_text

__all__ = ["MissionSpec", "MissionOptions", "Vehicle", "Seabed", "Availability", "Usbl",
           "Transponder", "Leg", "LEG_TYPES", "SECTION_KEYS", "read_mission", "parse_mission",
           "reference_markdown",
           "MISSION_NAME"]

MISSION_NAME = "mission.ini"
LEG_TYPES = ("waypoints", "lawnmower", "box", "spiral", "loiter")
HEADER = "[header]"          # the ``where`` key of a section's header line
_HEADER_RE = re.compile(r"^\s*\[\s*([^\]]*?)\s*\]\s*(?:[%#].*)?$")


def _k(default, unit: str, doc: str, check: str = "finite"):
    """A key: its default (None: required or optional without default), unit, doc, check."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "check": check})


@dataclass
class MissionOptions:
    """``[mission]``: the schedule of the whole mission."""
    surface_every_min: float = _k(0.0, "min", "surface every this many minutes of mission time "
                                  "(0: only at legs with surface_at_end = 1)", ">=0")
    surface_duration_s: float = _k(120.0, "s", "time spent at the surface once there (the GNSS "
                                   "fix delay is part of it)", ">=0")
    control_period_s: float = _k(1.0, "s", "guidance period: steering and speed commands are "
                                 "recomputed this often (a whole number of simulator steps)", ">0")
    look_ahead_m: float = _k(20.0, "m", "line-of-sight look-ahead distance of the cross-track "
                             "steering (at least 10 s of travel is used)", ">0")


@dataclass
class Vehicle:
    """``[vehicle]``: the limits the trajectory respects (the IMU stays smooth)."""
    max_turn_rate_deg_s: float = _k(6.0, "deg/s", "largest yaw rate", ">0")
    max_yaw_accel_deg_s2: float = _k(1.0, "deg/s^2", "largest yaw acceleration", ">0")
    max_accel_mps2: float = _k(0.1, "m/s^2", "largest forward acceleration", ">0")
    max_jerk_mps3: float = _k(0.05, "m/s^3", "largest change rate of the forward and vertical "
                              "accelerations", ">0")
    dive_rate_mps: float = _k(0.5, "m/s", "largest descent rate", ">0")
    climb_rate_mps: float = _k(0.5, "m/s", "largest ascent rate", ">0")
    max_vert_accel_mps2: float = _k(0.05, "m/s^2", "largest vertical acceleration", ">0")


@dataclass
class Seabed:
    """``[seabed]``: the seabed depth under the vehicle."""
    type: str = _k("constant", "", "'constant', 'plane' (depth_m + slope_north * north + "
                   "slope_east * east) or 'grid' (file)", "str")
    depth_m: float = _k(1000.0, "m", "seabed depth (at the start point for 'plane')", ">=0")
    slope_north: float = _k(0.0, "m/m", "depth increase per metre north ('plane')")
    slope_east: float = _k(0.0, "m/m", "depth increase per metre east ('plane')")
    file: str = _k("", "", "'grid': a text file next to mission.ini, rows 'north_m east_m "
                   "depth_m' on a regular grid (bilinear interpolation)", "str")


@dataclass
class Availability:
    """``[availability]``: when each sensor measures, from the geometry."""
    DVL_max_altitude_m: float = _k(100.0, "m", "bottom lock when the altitude above the seabed "
                                   "is at most this", ">0")
    DVL_min_altitude_m: float = _k(0.5, "m", "no bottom lock closer to the seabed than this",
                                   ">=0")
    gnss_max_depth_m: float = _k(0.5, "m", "GNSS (surface sensors) only at depths <= this", ">=0")
    gnss_fix_delay_s: float = _k(30.0, "s", "first GNSS fix this long after reaching the "
                                 "surface", ">=0")
    surface_depth_m: float = _k(0.2, "m", "depth the vehicle holds while surfaced", ">=0")
    LBL_max_range_m: float = _k(3000.0, "m", "acoustic range to a transponder measured when the "
                                "slant range is at most this", ">0")


@dataclass
class Usbl:
    """``[usbl]``: a USBL transceiver on a ship holding station (optional section)."""
    lat_deg: float = _k(math.nan, "deg", "transceiver latitude (or north_m)", "any")
    lon_deg: float = _k(math.nan, "deg", "transceiver longitude (or east_m)", "any")
    north_m: float = _k(math.nan, "m", "transceiver north of the start point", "any")
    east_m: float = _k(math.nan, "m", "transceiver east of the start point", "any")
    depth_m: float = _k(3.0, "m", "transducer depth", ">=0")
    max_range_m: float = _k(4000.0, "m", "largest slant range", ">0")
    cone_half_angle_deg: float = _k(60.0, "deg", "half angle of the cone around straight down",
                                    ">0")


@dataclass
class Transponder:
    """``[transponder NAME]``: a seabed acoustic transponder (LBL)."""
    name: str = ""
    line: int = 0
    number: float = _k(math.nan, "", "its number in LBL_transponders.txt (default: 1, 2, ... "
                       "in file order)", "any")
    lat_deg: float = _k(math.nan, "deg", "latitude (or north_m)", "any")
    lon_deg: float = _k(math.nan, "deg", "longitude (or east_m)", "any")
    north_m: float = _k(math.nan, "m", "north of the start point", "any")
    east_m: float = _k(math.nan, "m", "east of the start point", "any")
    depth_m: float = _k(math.nan, "m", "depth (default: the seabed's there)", "any")


@dataclass
class Leg:
    """``[leg NAME]``: one leg; which keys apply depends on ``type`` (docs/mission-planning.md)."""
    name: str = ""
    line: int = 0
    type: str = _k("", "", "'waypoints', 'lawnmower', 'box', 'spiral' or 'loiter'", "str")
    speed_mps: float = _k(2.0, "m/s", "speed through the water (= over ground)", ">0")
    depth_m: float = _k(math.nan, "m", "depth to hold (or altitude_m)", "any")
    altitude_m: float = _k(math.nan, "m", "altitude above the seabed to hold (or depth_m)",
                           "any")
    turn_radius_m: float = _k(20.0, "m", "radius of every turn", ">0")
    surface_at_end: float = _k(0.0, "", "1: surface at the end of the leg", "flag")
    north_m: np.ndarray = _k(None, "m", "waypoints: north of the start point", "vector")
    east_m: np.ndarray = _k(None, "m", "waypoints: east of the start point", "vector")
    lat_deg: np.ndarray = _k(None, "deg", "waypoints: latitudes (instead of north_m)", "vector")
    lon_deg: np.ndarray = _k(None, "deg", "waypoints: longitudes (instead of east_m)", "vector")
    heading_deg: float = _k(0.0, "deg", "lawnmower/box/spiral: heading of the first line")
    line_length_m: float = _k(1000.0, "m", "lawnmower: length of each line", ">0")
    line_spacing_m: float = _k(50.0, "m", "lawnmower: distance between lines (>= 2 "
                               "turn_radius_m)", ">0")
    n_lines: float = _k(2.0, "", "lawnmower: number of lines", "count")
    length_m: float = _k(500.0, "m", "box: side along heading_deg", ">0")
    width_m: float = _k(200.0, "m", "box: side across", ">0")
    n_laps: float = _k(1.0, "", "box: laps", "count")
    spacing_m: float = _k(50.0, "m", "spiral: growth of the side per two sides", ">0")
    n_sides: float = _k(8.0, "", "spiral: number of sides (1, 1, 2, 2, 3, 3, ... x spacing_m)",
                        "count")
    first_turn: str = _k("right", "", "lawnmower/box/spiral/loiter: 'right' or 'left'", "str")
    duration_s: float = _k(600.0, "s", "loiter: time circling at the turn radius", ">0")


#: section kind -> (dataclass, named: takes a name, repeatable)
SECTIONS = {"mission": (MissionOptions, False), "vehicle": (Vehicle, False),
            "seabed": (Seabed, False), "availability": (Availability, False),
            "usbl": (Usbl, False), "transponder": (Transponder, True), "leg": (Leg, True)}
#: section kind -> its keys (for the reference and did-you-mean)
SECTION_KEYS = {kind: [f.name for f in fields(cls) if f.metadata]
                for kind, (cls, _) in SECTIONS.items()}


@dataclass
class MissionSpec:
    """A parsed mission.ini: options, vehicle, seabed, availability, optional USBL, the
    transponders and the legs in flight order; ``path`` the file; ``where[(section, key)]`` the
    line of each key given."""
    path: Path
    options: MissionOptions
    vehicle: Vehicle
    seabed: Seabed
    availability: Availability
    usbl: Usbl | None
    transponders: list
    legs: list
    where: dict = field(default_factory=dict)

    def error(self, message: str, section=None, key: str | None = None) -> ConfigError:
        """A ConfigError naming this file, the line of ``key`` in ``section`` (or the section's
        header line) and the key."""
        line = (self.where.get((id(section), key)) or self.where.get((id(section), HEADER))
                or getattr(section, "line", None) or None)
        return ConfigError(message, file=self.path, line=line, key=key)


def read_mission(path: str | os.PathLike) -> MissionSpec:
    """Read and check a ``mission.ini``.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    MissionSpec
        The sections as dataclasses (SI units except the ``_deg`` keys).

    Raises
    ------
    navlab.core.errors.IniError, navlab.core.errors.ConfigError
        Bad syntax, an unknown section or key (with a did-you-mean), a bad value, a missing
        required key: ``mission.ini:LINE: KEY: message``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the mission file: {exc.strerror}", file=path) from exc
    return parse_mission(decode_ini_bytes(data, path)[0], path)


def parse_mission(text: str, path: str | os.PathLike = MISSION_NAME) -> MissionSpec:
    """:func:`read_mission` of a text (``path`` names it in messages)."""
    path = Path(path)
    lines = text.splitlines()
    sections = []                   # (kind, name, header line, [line numbers])
    current = None
    for i, line in enumerate(lines, 1):
        m = _HEADER_RE.match(line)
        if m:
            current = _header(m.group(1), path, i)
            sections.append(current)
        elif current is not None:
            current[3].append(i)
        elif "=" in line.split("%", 1)[0] and line.strip()[:1] not in ("%", "#"):
            raise IniError("a key before the first section header: mission.ini is made of "
                           "sections such as [mission], [vehicle], [leg 1] (docs/mission-"
                           "planning.md)", file=path, line=i)
    where: dict = {}
    single = {}
    transponders, legs = [], []
    for kind, name, hline, body in sections:
        cls, named = SECTIONS[kind]
        if not named and kind in single:
            raise IniError(f"section [{kind}] given twice (also on line {single[kind][1]})",
                           file=path, line=hline)
        sub = [""] * len(lines)
        for i in body:
            sub[i - 1] = lines[i - 1]
        ini = parse_ini_text("\n".join(sub), path)
        obj = cls(name=name, line=hline) if named else cls()
        where[(id(obj), HEADER)] = hline
        _fill(obj, kind, ini, path, where)
        if not named:
            single[kind] = (obj, hline)
        elif kind == "leg":
            legs.append(obj)
        else:
            transponders.append(obj)
    if not legs:
        raise ConfigError("the mission has no leg: add a section such as [leg 1] with "
                          "type = 'lawnmower' (docs/mission-planning.md)", file=path)
    names = {}
    for leg in legs:
        if leg.name in names:
            raise ConfigError(f"leg name {leg.name!r} is used twice (also on line "
                              f"{names[leg.name]})", file=path, line=leg.line)
        names[leg.name] = leg.line
        _check_leg(leg, path, where)
    spec = MissionSpec(path, *(single[k][0] if k in single else SECTIONS[k][0]()
                               for k in ("mission", "vehicle", "seabed", "availability")),
                       single["usbl"][0] if "usbl" in single else None, transponders, legs,
                       where)
    _check_seabed(spec)
    return spec


def _header(text: str, path: Path, line: int):
    parts = text.split(None, 1)
    kind = parts[0].lower() if parts else ""
    name = parts[1].strip() if len(parts) > 1 else ""
    if kind not in SECTIONS:
        close = difflib.get_close_matches(kind, SECTIONS, n=1)
        hint = f"; did you mean [{close[0]}]?" if close else ""
        raise IniError(f"unknown section [{text}]: the sections are "
                       f"{', '.join('[' + k + ']' for k in SECTIONS)}{hint}", file=path,
                       line=line)
    if SECTIONS[kind][1] and not name:
        raise IniError(f"section [{kind}] needs a name, e.g. [{kind} 1]", file=path, line=line)
    if not SECTIONS[kind][1] and name:
        raise IniError(f"section [{kind}] takes no name (got [{text}])", file=path, line=line)
    return (kind, name, line, [])


def _fill(obj, kind: str, ini, path: Path, where: dict) -> None:
    """Set ``obj``'s keys from the section's entries, each checked (IniError file:line:key)."""
    allowed = {f.name: f for f in fields(obj) if f.metadata}
    for key, e in ini.entries.items():
        f = allowed.get(key)
        if f is None:
            close = difflib.get_close_matches(key, allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise IniError(f"[{kind}] has no key {key!r}{hint}", file=path, line=e.line,
                           key=key)
        setattr(obj, key, _value(e.value, f.metadata["check"], path, e.line, key))
        where[(id(obj), key)] = e.line


def _value(v, check: str, path: Path, line: int, key: str):
    """The checked value of one key."""
    def bad(what):
        return IniError(f"must be {what}, got {v!r}", file=path, line=line, key=key)
    if check == "str":
        if not isinstance(v, str):
            raise bad("a quoted text")
        return v.strip()
    if check == "vector":
        arr = np.atleast_1d(np.asarray(v, dtype=float)) if not isinstance(v, str) else None
        if arr is None or not np.all(np.isfinite(arr)):
            raise bad("a vector of finite numbers such as [0 500 1000]")
        return arr
    if not isinstance(v, float):
        raise bad("a number")
    if check == "any":
        if math.isinf(v):
            raise bad("a finite number")
        return v
    if not math.isfinite(v):
        raise bad("a finite number")
    if check == ">0" and not v > 0:
        raise bad("> 0")
    if check == ">=0" and not v >= 0:
        raise bad(">= 0")
    if check == "flag" and v not in (0.0, 1.0):
        raise bad("0 or 1")
    if check == "count" and not (v >= 1 and v == int(v) and v <= 100000):
        raise bad("a whole number from 1 to 100000")
    return v


def _check_leg(leg: Leg, path: Path, where: dict) -> None:
    def err(msg, key=None):
        return ConfigError(f"[leg {leg.name}]: {msg}", file=path,
                           line=where.get((id(leg), key), leg.line), key=key)
    leg.type = leg.type.lower()
    if leg.type not in LEG_TYPES:
        raise err(f"type must be one of {', '.join(repr(t) for t in LEG_TYPES)}, got "
                  f"{leg.type!r}", "type")
    has_d, has_a = not math.isnan(leg.depth_m), not math.isnan(leg.altitude_m)
    if has_d == has_a:
        raise err("give exactly one of depth_m and altitude_m", "altitude_m" if has_a else
                  "depth_m")
    for key in ("depth_m", "altitude_m"):
        v = getattr(leg, key)
        if not math.isnan(v) and v < 0:
            raise err(f"must be >= 0, got {v:g}", key)
    leg.first_turn = leg.first_turn.lower()
    if leg.first_turn not in ("right", "left"):
        raise err(f"first_turn must be 'right' or 'left', got {leg.first_turn!r}", "first_turn")
    if leg.type == "waypoints":
        ne = leg.north_m is not None or leg.east_m is not None
        ll = leg.lat_deg is not None or leg.lon_deg is not None
        if ne == ll:
            raise err("waypoints need north_m and east_m, or lat_deg and lon_deg", "north_m")
        a, b = ("north_m", "east_m") if ne else ("lat_deg", "lon_deg")
        if getattr(leg, a) is None or getattr(leg, b) is None:
            raise err(f"give both {a} and {b}", b if getattr(leg, b) is None else a)
        if len(getattr(leg, a)) != len(getattr(leg, b)):
            raise err(f"{a} has {len(getattr(leg, a))} values but {b} "
                      f"{len(getattr(leg, b))}", b)


def _check_seabed(spec: MissionSpec) -> None:
    sb = spec.seabed
    sb.type = sb.type.lower()
    if sb.type not in ("constant", "plane", "grid"):
        raise spec.error(f"type must be 'constant', 'plane' or 'grid', got {sb.type!r}", sb,
                         "type")
    if sb.type == "grid" and not sb.file:
        raise spec.error("type = 'grid' needs file = 'NAME' (rows north_m east_m depth_m)", sb,
                         "file")


def reference_markdown() -> str:
    """The key reference of mission.ini (docs/mission-planning.md): one table per section
    with every key's unit, default and meaning, from the dataclasses."""
    out = []
    for kind, (cls, named) in SECTIONS.items():
        title = f"[{kind} NAME]" if named else f"[{kind}]"
        out += [f"### `{title}`", "", (cls.__doc__ or "").split(":", 1)[-1].strip(), "",
                "| key | unit | default | meaning |", "|---|---|---|---|"]
        for f in fields(cls):
            if not f.metadata:
                continue
            d = f.default
            if isinstance(d, float) and math.isnan(d) or d is None:
                dtext = "-"
            elif isinstance(d, str):
                dtext = f"'{d}'" if d else "''"
            else:
                dtext = f"{d:g}"
            out.append(f"| `{f.name}` | {f.metadata['unit'] or '-'} | {dtext} | "
                       f"{f.metadata['doc']} |")
        out.append("")
    return "\n".join(out)
