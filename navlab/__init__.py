"""navlab: an aided inertial navigation laboratory.

A Python re-implementation of FFI's NavLab (2003): a trajectory and sensor simulator, strapdown
navigation equations, an error-state Kalman filter with feedback and a Rauch-Tung-Striebel smoother,
preprocessing of real sensor logs and export of the results.  The conventions (frames, names, units)
are fixed once in ``docs/conventions.md``.
"""

__version__ = "0.1.0"
