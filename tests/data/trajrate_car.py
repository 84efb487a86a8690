"""A car-like trajectory for navlab-sim (guide 4.1.3): straight legs, turns, stops.

Start at rest (v_EB_B = 0 in simulator.ini) on level ground.  A cycle of 210 s, repeated:

| t in cycle [s] | what |
|---|---|
| 0-20 | standing still |
| 20-27 | accelerate at 2 m/s^2 to 14 m/s (50 km/h) |
| 27-50 | straight |
| 50-56 | turn right at 15 deg/s (90 deg; centripetal 3.7 m/s^2) |
| 56-80 | straight |
| 80-86 | turn right, 90 deg |
| 86-100 | straight |
| 100-107 | brake at 2 m/s^2 to a stop |
| 107-117 | standing still |
| 117-124 | accelerate to 14 m/s |
| 124-136 | U-turn to the left (180 deg) |
| 136-160 | straight |
| 160-166 | turn left, 90 deg |
| 166-190 | straight |
| 190-197 | brake to a stop |
| 197-210 | standing still |

A car's velocity is constant seen from the body in a turn (``v_EB_B_d_a = 0``; the centripetal
acceleration comes from the rotation), so a turn is a yaw rate alone.
"""

from trajrate_segments import segment_rates

CYCLE_S = 210.0
#: (start, end [s in the cycle], yaw rate [deg/s], forward acceleration [m/s^2])
SEGMENTS = ((20.0, 27.0, 0.0, 2.0), (50.0, 56.0, 15.0, 0.0), (80.0, 86.0, 15.0, 0.0),
            (100.0, 107.0, 0.0, -2.0), (117.0, 124.0, 0.0, 2.0), (124.0, 136.0, -15.0, 0.0),
            (160.0, 166.0, -15.0, 0.0), (190.0, 197.0, 0.0, -2.0))


def trajrate(t, h):
    """Angular rate omg_LB_B_a [rad/s] and acceleration v_EB_B_d_a [m/s^2], both in B, for the
    simulator step [t, t + h]."""
    return segment_rates(t, h, CYCLE_S, SEGMENTS)
