"""Trajectory of the study: the guide's example (navlab/templates/trajrate.py, what navlab-new
sim writes): 2 m/s forward, pitch oscillation of 7 deg/s amplitude at 0.17 Hz, 0.21 m/s^2 from
100 s to 110 s."""

from navlab.templates.trajrate import trajrate  # noqa: F401  (navlab-sim calls trajrate(t, h))
