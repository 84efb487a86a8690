"""ZUPT: the zero-velocity update (guide 5.3), a pseudo-measurement without data files.

Inside each interval of ``ZUPT_intervals.txt`` (working directory, ``t0 t1`` per line) the vehicle
is known to stand still: at every KF step there (KF steps are added so there is one at least
every second) the filter processes ``z = -v_L`` (the true velocity is zero), ``H[dv] = I3``,
``R = std_w_ZUPT^2 I3``; with ``ZUPT_rate_hz`` > 0 only at the first KF step in each
``1 / ZUPT_rate_hz`` interval (:func:`navlab.sensors.decimation.decimation_mask`).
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
        ZUPT_rate_hz=_Z.key("Hz", "apply the ZUPT at most at this rate (the first KF step in each "
                            "1/rate interval of the time after start_time: for a residual "
                            "motion at rest that is correlated, e.g. a handheld device's "
                            "sway); 0: at every KF step inside the intervals", "nonneg",
                            default=0.0, ext=True),
    )

    def params(self, cfg) -> np.ndarray:
        return np.array([float(cfg.std_w_ZUPT)])

    def rate_hz(self, cfg) -> float:
        return float(getattr(cfg, "ZUPT_rate_hz", 0.0))


ZUPT = Zupt()
