"""A car on residential streets (tests/test_land_vehicle.py): straight legs, turns, a hill and
two stops, 280 s.  The velocity stays along the body x axis (v_EB_B_d_a only along x), so the
non-holonomic constraint holds exactly at the IMU: turning is a yaw rate about body z, a hill a
pitch rate about body y.

    0 - 20 s    standing (ZUPT)             130 - 150   straight
   20 - 30      accelerate to 10 m/s         150 - 160   right turn, 90 deg
   30 - 45      straight                     160 - 175   straight
   45 - 55      right turn, 90 deg           175 - 185   left turn, 90 deg
   55 - 70      straight, a hill 60 - 72     185 - 200   straight
   70 - 80      left turn, 180 deg           200 - 210   S bend: +-30 deg
   80 - 95      straight                     210 - 220   right turn, 90 deg
   95 - 100     brake to a stop              220 - 250   straight
  100 - 120     standing (ZUPT)              250 - 257.5 brake to a stop
  120 - 130     accelerate to 15 m/s         257.5 - 280 standing (ZUPT)
"""

import math

#: (t0, t1, yaw rate deg/s)
_TURNS = ((45, 55, 9.0), (70, 80, -18.0), (150, 160, 9.0), (175, 185, -9.0),
          (200, 205, 6.0), (205, 210, -6.0), (210, 220, 9.0))
#: (t0, t1, pitch rate deg/s): up 3 deg, over the top, down again
_HILL = ((60, 63, 1.0), (63, 69, -1.0), (69, 72, 1.0))
#: (t0, t1, forward acceleration m/s^2)
_SPEED = ((20, 30, 1.0), (95, 100, -2.0), (120, 130, 1.5), (250, 257.5, -2.0))
#: the stops, for ZUPT_intervals.txt (with 1 s margins)
STOPS = ((1.0, 19.0), (101.0, 119.0), (258.5, 279.0))


def _rate(table, t):
    for t0, t1, r in table:
        if t0 <= t < t1:
            return r
    return 0.0


def trajrate(t, h):
    """Angular rate omg_LB_B_a (rad/s, in B) and acceleration v_EB_B_d_a (m/s^2, in B) at time t
    (s) for the simulator step of length h (s)."""
    tm = t + 0.5 * h                     # the step's midpoint: the tables' edges fall on steps
    omg_LB_B_a = (0.0, math.radians(_rate(_HILL, tm)), math.radians(_rate(_TURNS, tm)))
    v_EB_B_d_a = (_rate(_SPEED, tm), 0.0, 0.0)
    return omg_LB_B_a, v_EB_B_d_a
