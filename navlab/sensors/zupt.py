"""ZUPT: the zero-velocity update (guide 5.3), a pseudo-measurement without data files.

Inside each interval of ``ZUPT_intervals.txt`` (working directory, ``t0 t1`` per line) the vehicle
is known to stand still: at every KF step there (and at least ``zupt_rate_hz`` often) the filter
processes ``z = -v_L`` (the true velocity is zero), ``H[dv] = I3``, ``R = std_w_ZUPT^2 I3``.
"""

from __future__ import annotations

import numpy as np

from navlab.core import datafiles
from navlab.core.config.base import Section, key_fields
from navlab.core.errorstate import I_DV
from navlab.sensors.base import Measurement
from navlab.sensors.context import NAV_V_L

__all__ = ["Zupt", "ZUPT"]

_Z = Section("ZUPT (zero velocity update, guide 5.3)")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """ZUPT model (module docstring): 3 rows; ``par[0]`` = std_w_ZUPT [m/s]."""
    for i in range(3):
        R[r0 + i, r0 + i] = par[0] * par[0]
    for i in range(3):
        zv[r0 + i] = -ctx[NAV_V_L + i]
        H[r0 + i, I_DV + i] = 1.0
    return 3


class Zupt(Measurement):
    """The ZUPT definition (module docstring); ``intervals_file``: where its intervals are (the
    filter processes it at every KF step inside them)."""

    name = "ZUPT"
    dim = 3
    unit = "m/s"
    axes = ("x", "y", "z")
    display_unit = "m/s"
    innov_figure = 75
    intervals_file = datafiles.ZUPT_FILE
    model = _model
    est_keys = key_fields(
        std_w_ZUPT=_Z.key("m/s", "ZUPT measurement noise std (velocity relative to E)", "std",
                          default=0.01, ext=True),
    )

    def params(self, cfg) -> np.ndarray:
        return np.array([float(cfg.std_w_ZUPT)])


ZUPT = Zupt()
