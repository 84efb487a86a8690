"""Helper of the segment-table trajectories (trajrate_car.py, trajrate_walk.py): a trajrate.py
may import a module placed next to it (docs/trajrate.md), so the working directory gets a copy."""

import math


def segment_rates(t, h, cycle_s, segments):
    """omg_LB_B_a [rad/s] and v_EB_B_d_a [m/s^2] (both in B) of the step [t, t + h] of a cycle of
    ``cycle_s`` seconds described by ``segments``: (start, end [s in the cycle], yaw rate [deg/s],
    forward acceleration [m/s^2]); the step's midpoint decides the segment, zero outside them."""
    tc = math.fmod(t + 0.5 * h, cycle_s)
    for t0, t1, rate_deg, acc in segments:
        if t0 <= tc < t1:
            return (0.0, 0.0, math.radians(rate_deg)), (acc, 0.0, 0.0)
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
