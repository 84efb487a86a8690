"""Trajectory changes for navlab-sim (guide 4.1.3 and Appendix E.1.7; NavLab's Trajrate.m).

navlab-sim calls ``trajrate(t, h)`` once per simulator step, t being the time (s) at the start of
the step and h the step length (s).  Return two 3-vectors (tuples, lists or numpy (3,) arrays), both
decomposed in B (x forward, y starboard, z down):

- ``omg_LB_B_a``: angular rate of the body relative to the local level frame L (rad/s);
- ``v_EB_B_d_a``: time derivative of the velocity v_EB_B (m/s^2).

Both zero (the default) means: the velocity stays constant seen from B and the attitude follows L,
so the vehicle travels along a great-circle-like path at constant depth.  Edit freely: any function
of t (and h) will do.  This example is the guide's: pitch oscillation of 7 deg/s amplitude at
0.17 Hz, and an acceleration of 0.21 m/s^2 from 100 s to 110 s (2.1 m/s faster forward).
Plain ``math`` on floats and tuples is used because the function runs once per step (360,000 calls
for 1 h at 100 Hz): about four times faster than numpy on 3-vectors.
"""

import math


def trajrate(t, h):
    """Angular rate omg_LB_B_a (rad/s, in B) and acceleration v_EB_B_d_a (m/s^2, in B) at time t
    (s) for the simulator step of length h (s)."""
    omg_LB_B_a_deg = (0.0, 7.0 * math.sin(0.17 * 2 * math.pi * t), 0.0)  # oscillate in pitch
    v_EB_B_d_a = (0.0, 0.0, 0.0)
    if 100 <= t < 110:
        v_EB_B_d_a = (0.21, 0.0, 0.0)  # accelerate
    # Converts the angular rate in deg/s to radians/s
    omg_LB_B_a = tuple(math.radians(w) for w in omg_LB_B_a_deg)
    return omg_LB_B_a, v_EB_B_d_a
