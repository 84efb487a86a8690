"""How well the mission guidance flies its plan (docs/mission-planning.md, "From plan to
trajectory"): long waypoint legs and lawn-mowers at several latitudes, speeds and headings.

For each case: the largest miss distance of a waypoint, the largest cross-track error on
straight segments more than 100 m after a turn, the distance flown against the planned one,
and the planning time.  Run: ``python benchmarks/bench_mission.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from navlab.core.config.initial import InitialState
from navlab.simulator.mission.path import map_from_geodetic
from navlab.simulator.mission.run import plan_from_spec
from navlab.simulator.mission.spec import parse_mission

WAYPOINTS = """
[vehicle]
max_turn_rate_deg_s = 6
[seabed]
depth_m = 500
[leg legs]
type = 'waypoints'
lat_deg = [{lat1} {lat1} {lat0}]
lon_deg = [{lon0} {lon2} {lon2}]
speed_mps = {u}
depth_m = 40
turn_radius_m = 40
"""
LAWN = """
[vehicle]
max_turn_rate_deg_s = 6
[seabed]
depth_m = 200
[leg lines]
type = 'lawnmower'
altitude_m = 50
heading_deg = {hdg}
line_length_m = 3000
line_spacing_m = 100
n_lines = 6
turn_radius_m = 50
speed_mps = {u}
"""


def run_case(text: str, lat: float, u: float, h: float = 0.1):
    spec = parse_mission(text, "mission.ini")
    init = InitialState(math.radians(lat), math.radians(10.0), 0.0, 40.0, 0.0, 0.0,
                        math.radians(45.0), np.array([u, 0.0, 0.0]))
    n = int(round(32000 / u / h))            # long enough for every case
    t0 = time.perf_counter()
    plan = plan_from_spec(spec, init, 0.0, h, n)
    wall = time.perf_counter() - t0
    r = plan.run
    lines = [i for i, s in enumerate(plan.track.segments) if s.kappa == 0.0]
    sel = np.isin(r.segment, lines) & (r.leg >= 0) & (r.along > 100.0)
    miss = np.nan
    leg = spec.legs[0]
    if leg.type == "waypoints":
        wn, we = map_from_geodetic(plan.track.origin, np.radians(leg.lat_deg),
                                   np.radians(leg.lon_deg))
        miss = max(np.hypot(r.north - a, r.east - b).min() for a, b in zip(wn, we))
    k = np.searchsorted(r.t, r.t_end_mission) if math.isfinite(r.t_end_mission) else len(r.t)
    flown = np.hypot(np.diff(r.north[:k]), np.diff(r.east[:k])).sum()
    return miss, np.abs(r.cross_track[sel]).max(), flown / plan.track.length - 1, wall, \
        r.t_end_mission


def main() -> None:
    print("| case | latitude | speed [m/s] | waypoint miss [m] | max cross-track on lines [m] "
          "| flown / planned - 1 | planning wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for lat in (0.0, 60.0, 80.0):
        for u in (1.5, 3.0):
            d = 0.09            # deg: 10 km legs
            text = WAYPOINTS.format(lat0=lat, lat1=lat + d, lon0=10.0,
                                    lon2=10.0 + d / math.cos(math.radians(lat)), u=u)
            m, xt, rel, wall, _ = run_case(text, lat, u)
            print(f"| waypoints 10 km | {lat:g} | {u:g} | {m:.3f} | {xt:.3f} | {rel:+.2e} | "
                  f"{wall:.1f} |")
            m, xt, rel, wall, _ = run_case(LAWN.format(hdg=30.0, u=u), lat, u)
            print(f"| lawn-mower 6 x 3 km | {lat:g} | {u:g} | - | {xt:.3f} | {rel:+.2e} | "
                  f"{wall:.1f} |")


if __name__ == "__main__":
    main()
