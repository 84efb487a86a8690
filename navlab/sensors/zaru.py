"""ZARU: the zero angular-rate update, an interval pseudo-measurement at the ZUPTs.

Inside each interval of ``ZUPT_intervals.txt`` the vehicle stands still, so it does not rotate
relative to the Earth either: the gyros measure the Earth rate plus their bias.  With
``use_ZARU = 1`` (default off) the filter processes, at every KF step inside the intervals,
the mean gyro rate of the last KF interval ``omg_m`` (the navigation equations' corrected mean
plus the bias estimate they subtracted):

    z = omg_m - b - R_BL omg_IE_L,   H = [0 | 0 | R_BL [omg_IE_L]x | gyro bias: I3]

(``omg_IE_L = R_LE [OMEGA_IE, 0, 0]``; the attitude columns are the Earth rate's, ~1e-6 rad/s
per 0.01 rad), ``R = pd_w_ZARU^2 / dt`` per axis for a KF interval of ``dt`` seconds: the white
noise of the mean rate (gyro noise and engine vibration; 0 takes estimator.ini's
``pd_mn_gyro``).  The gyro bias becomes observable at every stop, not only through the slow
attitude drift the ZUPT sees.  The model's ``offs[0]`` is the gyro bias block (``bias_group``).
"""

from __future__ import annotations

import numpy as np

from navlab.core import datafiles
from navlab.core.config.base import Section, key_fields
from navlab.core.earth import OMEGA_IE
from navlab.core.errorstate import I_EPS
from navlab.core.kernels import skew_jit
from navlab.sensors.base import Measurement
from navlab.sensors.context import NAV_B_GYRO, NAV_DT, NAV_OMG_B, NAV_R_EL, NAV_R_LB
from navlab.sensors.imu import IMU

__all__ = ["Zaru", "ZARU"]

_Z = Section("ZARU (zero angular-rate update at the ZUPTs, navlab extension)")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """ZARU model (module docstring): 3 rows; ``par[0:3]`` the power density per axis
    [rad/sqrt(s)]; none at the first KF step (no interval yet) or without a gyro bias block."""
    o = offs[0]
    dt = ctx[NAV_DT]
    if not dt > 0.0 or o < 0:
        return 0
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    wL = np.zeros(3)
    for k in range(3):
        wL[k] = OMEGA_IE * R_EL[0, k]
    wx = skew_jit(wL, np.empty((3, 3)))
    for i in range(3):
        R[r0 + i, r0 + i] = par[i] * par[i] / dt
        wB = 0.0
        for k in range(3):
            wB += R_LB[k, i] * wL[k]
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += R_LB[k, i] * wx[k, j]
            H[r0 + i, I_EPS + j] = s
        H[r0 + i, o + i] = 1.0
        zv[r0 + i] = ctx[NAV_OMG_B + i] + ctx[NAV_B_GYRO + i] - b[o + i] - wB
    return 3


class Zaru(Measurement):
    """The ZARU definition (module docstring)."""

    name = "ZARU"
    dim = 3
    unit = "rad/s"
    axes = ("x", "y", "z")
    display_unit = "deg/h"
    display_scale = 180.0 / np.pi * 3600.0
    innov_figure = 78
    intervals_file = datafiles.ZUPT_FILE
    bias_group = IMU.gyro.group
    model = _model
    est_keys = key_fields(
        use_ZARU=_Z.key("-", "apply a zero angular-rate update at every KF step inside the "
                        "ZUPT intervals (0 or 1)", "flag01", default=0, ext=True),
        pd_w_ZARU=_Z.key("rad/sqrt(s)", "white-noise power density of the mean gyro rate at "
                         "rest (gyro noise and vibration): R = pd^2 / dt; 0: pd_mn_gyro",
                         "nonneg", default=0.0, ext=True),
    )

    def params(self, cfg) -> np.ndarray:
        pd = float(cfg.pd_w_ZARU)
        return cfg.vec("pd_mn_gyro") if pd == 0.0 else np.full(3, pd)

    def enabled(self, cfg) -> bool:
        return int(cfg.use_ZARU) == 1


ZARU = Zaru()
