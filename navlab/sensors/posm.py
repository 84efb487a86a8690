"""posm: horizontal position measurements (guide D.2.2): DGPS, HiPAP/HPR acoustic positioning.

Measured: the n-vector ``sav_n_E_posm_m`` (N, 3) of the horizontal position, at the times
``posm_tv``.  Model (docs/estimator.md section 3): ``z = dp_xy(n_m) - b_posm``, the exact horizontal
difference of the measured n-vector from the computed position along L_c x/y
(:func:`navlab.core.errorstate.dp_xy_from_n_jit`, non-singular), ``H = [I2 0 ... | I2 (posm
bias)]``.  The bias is a first-order Markov process per L axis; with
``std_posm_bias_is_depth_dependent = 1`` its std grows with depth as acoustic positioning does
(``std = depth * tan(angle) + 1 mm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import IniConfig, Section, same_keys
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DP, dp_xy_from_n_jit
from navlab.core.errors import DataFileError
from navlab.core.geo import p_AB_N
from navlab.sensors.base import DEG, AidingSensor, BiasFigures, BiasModel, interp_at
from navlab.sensors.context import NAV_R_EL, NAV_Z

__all__ = ["PosmSimConfig", "Posm", "POSM"]

_PW = Section("posm white measurement noise (w_posm_dp), in L")
_PB = Section("posm bias (Dp_posm_bias), first-order Markov, in L")
_PX = Section("navlab extensions (optional): random constant error")
_posm_tv, _posm_h = rate_keys("posm", 5)


@dataclass(kw_only=True)
class PosmSimConfig(IniConfig):
    """``posm_sim.ini``: horizontal position measurement rate and error model."""

    FILENAME = "posm_sim.ini"
    DESCRIPTION = "Position measurement (posm) simulation parameters, read by navlab-sim (E.1.3)."

    posm_tv_from_file: int = _posm_tv
    h_posm: float = _posm_h
    std_w_posm_dp_x: float = _PW.key("m", "white noise std, L x (north at zero wander azimuth)",
                                     "std", ex=1.5)
    std_w_posm_dp_y: float = _PW.key("m", "white noise std, L y", "std", ex=1.5)
    std_posm_bias_is_depth_dependent: int = _PB.key(
        "-", "bias std grows with depth as acoustic positioning does (HPR/HiPAP) (0 or 1)",
        "flag01", ex=0)
    std_Dp_posm_bias_angle_deg: float = _PB.key(
        "deg", "angular bias uncertainty, used if depth dependent (std = depth * tan(angle))",
        "std", ex=0.3)
    std_Dp_posm_bias_x: float = _PB.key("m", "bias std, L x, used if not depth dependent", "std",
                                        ex=2)
    std_Dp_posm_bias_y: float = _PB.key("m", "bias std, L y, used if not depth dependent", "std",
                                        ex=2)
    T_Dp_posm_bias_x: float = _PB.key("s", "bias time constant, L x", "T", ex=60)
    T_Dp_posm_bias_y: float = _PB.key("s", "bias time constant, L y", "T", ex=60)
    std_Dp_posm_const_x: float = _PX.key("m", "random constant error std, L x", "std",
                                         default=0.0, ext=True)
    std_Dp_posm_const_y: float = _PX.key("m", "random constant error std, L y", "std",
                                         default=0.0, ext=True)


_EW = Section("posm white measurement noise (w_posm_dp), in L")
_EB = Section("posm bias (Dp_posm_bias), in L")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """posm model (module docstring): 2 rows."""
    o = offs[0]
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    dp = dp_xy_from_n_jit(R_EL, ctx[NAV_Z], val[0:3])
    for i in range(2):
        R[r0 + i, r0 + i] = sw[i] * sw[i]
    for i in range(2):
        H[r0 + i, I_DP + i] = 1.0
        zv[r0 + i] = dp[i]
        if o >= 0:
            zv[r0 + i] -= b[o + i]
            H[r0 + i, o + i] = 1.0
    return 2


class Posm(AidingSensor):
    """The posm definition (module docstring)."""

    name = "posm"
    title = "position"
    dim = 2
    unit = "m"
    axes = ("north (L x)", "east (L y)")
    display_unit = "m"
    innov_figure = 71
    tv_file = "posm_tv.txt"
    value_file = "sav_n_E_posm_m.txt"
    value_cols = 3
    value_unit = "-"
    white_keys = ("std_w_posm_dp_x", "std_w_posm_dp_y")
    bias = BiasModel("posm", "Dp_posm_bias", ("north (L x)", "east (L y)"), ("x", "y"), "m", "m",
                     1.0, ("std_Dp_posm_bias_x", "std_Dp_posm_bias_y"),
                     ("T_Dp_posm_bias_x", "T_Dp_posm_bias_y"), BiasFigures(33, 39, 55, 63),
                     white_keys=("std_w_posm_dp_x", "std_w_posm_dp_y"), sim_tv="posm_tv")
    sim_config = PosmSimConfig
    overlay = "n_E"
    state_fields = ("n_E",)
    init_rows = (0, 1)
    availability = "surface"          # in a mission (mission.ini): GNSS: only at the surface
    available_meaning = "simulate position measurements (0 or 1)"
    init_meaning = "posm gave the initial position (0 or 1)"
    sim_white = "w_posm_dp"
    value_limit = Limit("unit", "|n-vector length - 1|", 0.0, 1e-6, "-",
                        "an n-vector is a unit vector; 1e-6 allows files written with 7 "
                        "significant digits")
    model = _model
    #: the same keys as posm_sim.ini's (declared once there), in estimator.ini's sections
    est_keys = (same_keys(PosmSimConfig, white_keys, _EW.title)
                + same_keys(PosmSimConfig, ("std_posm_bias_is_depth_dependent",
                                            "std_Dp_posm_bias_angle_deg") + bias.std_keys
                            + bias.T_keys, _EB.title))

    def read_values(self, values, path):
        """The n-vectors, checked of unit length (1e-6) and normalised."""
        nrm = np.linalg.norm(values, axis=1)
        bad = np.flatnonzero(np.abs(nrm - 1.0) > 1e-6)
        if bad.size:
            raise DataFileError(f"n-vector of length {nrm[bad[0]]:.9g} (must be 1) in row "
                                f"{bad[0] + 1}", file=path, line=int(bad[0]) + 1)
        return values / nrm[:, None]

    def bias_depth_coefficient(self, cfg):
        if cfg.std_posm_bias_is_depth_dependent:
            return math.tan(cfg.std_Dp_posm_bias_angle_deg * DEG)
        return None

    def init_values(self, tv, values, t):
        """Latitude and longitude [deg] of the interpolated n-vector."""
        n, inside = interp_at(tv, values, t)
        n = n / np.linalg.norm(n)
        lat = math.atan2(n[0], math.hypot(n[1], n[2]))
        lon = math.atan2(n[1], -n[2])
        return {"Latitude_deg": math.degrees(lat), "Longitude_deg": math.degrees(lon)}, inside

    def sim_model(self, cfg, depth):
        std_b = cfg.vec("std_Dp_posm_bias")
        if cfg.std_posm_bias_is_depth_dependent == 1:
            std_b = np.abs(depth)[:, None] * np.tan(cfg.std_Dp_posm_bias_angle_deg * DEG) \
                * np.ones((1, 2))
        return cfg.vec("std_w_posm_dp"), std_b, cfg.vec("T_Dp_posm_bias")

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec("std_Dp_posm_const")}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``n_m`` = n-vector of ``p_EB_E + R_EL [dp_x, dp_y, 0]`` with the horizontal error
        ``dp_L`` = bias + constant + white noise along L x/y (exact Gade conversions)."""
        from navlab.core import nvector
        p = np.asarray(nvector.n_EB_E2p_EB_E(truth.n_EB_E[k], truth.z[k]), float)
        dp = np.einsum("kij,kj->ki", truth.R_EL[k][:, :, :2], err.total_additive)
        n_m, _ = nvector.p_EB_E2n_EB_E(p + dp)
        return np.asarray(n_m, float)

    def residual(self, values, state, cfg=None):
        """North/east [m] of the measured position from the state's (in N at the state)."""
        return p_AB_N(state.n_E, values, 0.0, 0.0)[:, :2]


POSM = Posm()
