"""A walk for navlab-sim (guide 4.1.3): about 1.4 m/s, turns, a stop; no standing start.

Start walking at 1.4 m/s (``v_EB_B_x = 1.4`` in simulator.ini) on level ground.  A cycle of 120 s:

| t in cycle [s] | what |
|---|---|
| 0-30 | straight at 1.4 m/s |
| 30-33 | turn left at 30 deg/s (90 deg; centripetal 0.73 m/s^2) |
| 33-60 | straight |
| 60-62 | slow down at 0.7 m/s^2 to a stop |
| 62-70 | standing |
| 70-72 | speed up at 0.7 m/s^2 to 1.4 m/s |
| 72-75 | turn right, 90 deg |
| 75-120 | straight |

The GNSS course is never faster than the importer's old 3 m/s, so the initial yaw comes from the
estimator's yaw search (docs/estimator.md section 6).
"""

from trajrate_segments import segment_rates

CYCLE_S = 120.0
#: (start, end [s in the cycle], yaw rate [deg/s], forward acceleration [m/s^2])
SEGMENTS = ((30.0, 33.0, -30.0, 0.0), (60.0, 62.0, 0.0, -0.7), (70.0, 72.0, 0.0, 0.7),
            (72.0, 75.0, 30.0, 0.0))


def trajrate(t, h):
    """Angular rate omg_LB_B_a [rad/s] and acceleration v_EB_B_d_a [m/s^2], both in B, for the
    simulator step [t, t + h]."""
    return segment_rates(t, h, CYCLE_S, SEGMENTS)
