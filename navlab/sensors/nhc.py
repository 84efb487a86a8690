"""NHC: the non-holonomic constraint of a land vehicle, a continuous pseudo-measurement.

A car's wheels neither slide sideways nor leave the road: at a point P on the rear axle (or
wherever the user chooses, lever arm ``p_BIMU_BNHC_B`` from the IMU in B) the body lateral
velocity is zero, and the body vertical velocity at the point ``NHC_vertical_dx_m`` further
ahead (0: P itself; half the wheelbase: between the axles, where a car following the vertical
curvature of a road has no vertical body velocity, since the chord between the axles turns
with the road), each with a std (``std_w_NHC_y``, ``std_w_NHC_z``: side-slip, suspension, the
residual mounting misalignment times the speed).  ``use_NHC = 1`` switches it on
(default off).  The filter processes it at every KF step, or on a grid of ``NHC_rate_hz`` (KF
steps added there), while the computed speed is at least ``NHC_min_speed_mps``; below it the
model writes no row (at a standstill the ZUPT holds).  A skid or a jump breaks the constraint:
its innovation gate (``innov_gate_NHC_pct``, :mod:`navlab.sensors.gating`) rejects it then.

Model: ``v_P,B = R_BL v_L + omg_EB_B x l`` (l with ``NHC_vertical_dx_m`` added to its x for
the vertical component) with ``omg_EB_B = omg_IB_B - R_BL omg_IE_L`` (the mean
corrected body rate of the last KF interval, the Earth rate removed), so for the components
y, z: ``z = -v_P,B``, ``H = [0 | R_BL | R_BL [v_L]x]`` (rows y, z; as the DVL's).  Left out of
H: the gyro-bias error in ``omg x l`` (``[l]x db``: 1.5e-3 m/s for a 300 deg/h bias error at
1 m, against a std of centimetres per second).
"""

from __future__ import annotations

import math

import numpy as np

from navlab.core.config.base import Section, key_fields
from navlab.core.earth import OMEGA_IE
from navlab.core.kernels import mattvec3
from navlab.sensors.base import Measurement
from navlab.sensors.context import NAV_OMG_B, NAV_R_EL, NAV_R_LB, NAV_V_L
from navlab.sensors.dvl import body_velocity_row

__all__ = ["Nhc", "NHC"]

_N = Section("NHC (non-holonomic constraint of a land vehicle, navlab extension)")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """NHC model (module docstring): ``par`` = [l_x, l_y, l_z, std_y, std_z, min speed,
    dx of the vertical point]; the rows of the components with a std > 0, none below the speed
    threshold."""
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    v_L = ctx[NAV_V_L:NAV_V_L + 3]
    speed = math.sqrt(v_L[0] * v_L[0] + v_L[1] * v_L[1] + v_L[2] * v_L[2])
    if speed < par[5]:
        return 0
    w = np.zeros(3)                     # omg_EB_B = omg_IB_B - R_BL omg_IE_L
    for i in range(3):
        s = 0.0
        for k in range(3):
            s += R_LB[k, i] * OMEGA_IE * R_EL[0, k]     # omg_IE_E = [OMEGA_IE, 0, 0]
        w[i] = ctx[NAV_OMG_B + i] - s
    l = par[0:3]
    vP = mattvec3(R_LB, v_L, np.zeros(3))         # R_BL v_L, then the lever arm's w x l
    vP[0] += w[1] * l[2] - w[2] * l[1]
    vP[1] += w[2] * l[0] - w[0] * l[2]
    vP[2] += w[0] * l[1] - w[1] * (l[0] + par[6])     # the vertical point: dx further ahead
    r = r0
    for i in (1, 2):
        std = par[2 + i]
        if not std > 0.0:
            continue
        R[r, r] = std * std
        body_velocity_row(R_LB, v_L, i, H, r)
        zv[r] = -vP[i]
        r += 1
    return r - r0


class Nhc(Measurement):
    """The NHC definition (module docstring)."""

    name = "NHC"
    dim = 2
    unit = "m/s"
    axes = ("lateral (B y)", "vertical (B z)")
    display_unit = "m/s"
    innov_figure = 77
    continuous = True
    model = _model
    est_keys = key_fields(
        use_NHC=_N.key("-", "apply the non-holonomic constraint (0 or 1)", "flag01", default=0,
                       ext=True),
        std_w_NHC_y=_N.key("m/s", "std of the body lateral velocity at the NHC point (0: not "
                           "constrained)", "std", default=0.1, ext=True),
        std_w_NHC_z=_N.key("m/s", "std of the body vertical velocity at the NHC point (0: not "
                           "constrained)", "std", default=0.1, ext=True),
        NHC_min_speed_mps=_N.key("m/s", "applied only while the speed is at least this",
                                 "nonneg", default=1.0, ext=True),
        NHC_rate_hz=_N.key("Hz", "applied on a grid of this rate (KF steps added there); 0: at "
                           "every KF step", "nonneg", default=0.0, ext=True),
        p_BIMU_BNHC_Bx=_N.key("m", "lever arm IMU to the NHC point (rear axle), x (forward)",
                              default=0.0, ext=True),
        p_BIMU_BNHC_By=_N.key("m", "lever arm IMU to the NHC point, y (starboard)", default=0.0,
                              ext=True),
        p_BIMU_BNHC_Bz=_N.key("m", "lever arm IMU to the NHC point, z (down)", default=0.0,
                              ext=True),
        NHC_vertical_dx_m=_N.key("m", "the vertical velocity is zero this far ahead of the NHC "
                                 "point (half the wheelbase; 0: at the NHC point)", default=0.0,
                                 ext=True),
    )

    def params(self, cfg) -> np.ndarray:
        return np.concatenate([cfg.vec("p_BIMU_BNHC_B{}"),
                               [cfg.std_w_NHC_y, cfg.std_w_NHC_z, cfg.NHC_min_speed_mps,
                                cfg.NHC_vertical_dx_m]])

    def enabled(self, cfg) -> bool:
        return int(cfg.use_NHC) == 1

    def rate_hz(self, cfg) -> float:
        return float(cfg.NHC_rate_hz)


NHC = Nhc()
