"""DVL: Doppler velocity log (guide D.2.4): velocity over ground in the body frame.

Measured: ``sav_v_EB_B_DVL_m`` (N, 3) [m/s], v_EB_B at ``DVL_tv`` (lever arm compensated by
preproc).  Model: ``z = v_m - b_DVL - R_LB^T v_L``, ``H = [0 | R_BL | R_BL [v_L]x | ... | I3]``
(docs/estimator.md section 3); the bias a first-order Markov process per body axis.  The
simulator adds a scale factor and a mounting misalignment (``DVL_sim.ini``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import IniConfig, Section, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DV, I_EPS
from navlab.core.kernels import mattvec3
from navlab.sensors.base import (DEG, AidingSensor, BiasFigures, BiasModel, interp_at,
                                 misalignment_R_SB, scale_and_misalign)
from navlab.sensors.context import NAV_R_LB, NAV_V_L

__all__ = ["DVLSimConfig", "Dvl", "DVL", "body_velocity_row"]

_VW = Section("DVL white measurement noise (w_DVL), in B")
_VB = Section("DVL bias (Dv_DVL_bias), first-order Markov, in B")
_VS = Section("DVL scale factor error (Dv_DVL_sf)")
_VX = Section("navlab extensions (optional): random constant error, misalignment")
_DVL_tv, _DVL_h = rate_keys("DVL", 1)


@dataclass(kw_only=True)
class DVLSimConfig(IniConfig):
    """``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values)."""

    FILENAME = "DVL_sim.ini"
    DESCRIPTION = "DVL simulation parameters, read by navlab-sim (E.1.5)."

    DVL_tv_from_file: int = _DVL_tv
    h_DVL: float = _DVL_h
    std_w_DVL_x: float = _VW.key("m/s", "white noise std, x", "std", ex=6e-3)
    std_w_DVL_y: float = _VW.key("m/s", "white noise std, y", "std", ex=6e-3)
    std_w_DVL_z: float = _VW.key("m/s", "white noise std, z", "std", ex=6e-3)
    std_Dv_DVL_bias_x: float = _VB.key("m/s", "bias std, x", "std", ex=3e-3)
    std_Dv_DVL_bias_y: float = _VB.key("m/s", "bias std, y", "std", ex=3e-3)
    std_Dv_DVL_bias_z: float = _VB.key("m/s", "bias std, z", "std", ex=3e-3)
    T_Dv_DVL_bias_x: float = _VB.key("s", "bias time constant, x", "T", ex=800)
    T_Dv_DVL_bias_y: float = _VB.key("s", "bias time constant, y", "T", ex=800)
    T_Dv_DVL_bias_z: float = _VB.key("s", "bias time constant, z", "T", ex=800)
    std_Dv_DVL_sf_x: float = _VS.key("-", "scale factor error std, x", "std", ex=100e-6)
    std_Dv_DVL_sf_y: float = _VS.key("-", "scale factor error std, y", "std", ex=100e-6)
    std_Dv_DVL_sf_z: float = _VS.key("-", "scale factor error std, z", "std", ex=100e-6)
    std_Dv_DVL_const_x: float = _VX.key("m/s", "random constant error std, x", "std",
                                        default=0.0, ext=True)
    std_Dv_DVL_const_y: float = _VX.key("m/s", "random constant error std, y", "std",
                                        default=0.0, ext=True)
    std_Dv_DVL_const_z: float = _VX.key("m/s", "random constant error std, z", "std",
                                        default=0.0, ext=True)
    std_DVL_misalign_deg_x: float = _VX.key("deg", "mounting misalignment std about x", "std",
                                            default=0.0, ext=True)
    std_DVL_misalign_deg_y: float = _VX.key("deg", "mounting misalignment std about y", "std",
                                            default=0.0, ext=True)
    std_DVL_misalign_deg_z: float = _VX.key("deg", "mounting misalignment std about z", "std",
                                            default=0.0, ext=True)


_EW = Section("DVL white measurement noise (w_DVL), in B")
_EB = Section("DVL bias (Dv_DVL_bias), in B")


@numba.njit(cache=True)
def body_velocity_row(R_LB, v_L, i, H, r):
    """Row ``r`` of H for the body velocity component ``i`` (``v_B = R_LB^T exp(-[eps]x)
    (v_L + dv)``): ``H[dv] = R_BL[i]``, ``H[eps] = (R_BL [v_L]x)[i]`` (shared with the NHC)."""
    vx = np.array([[0.0, -v_L[2], v_L[1]], [v_L[2], 0.0, -v_L[0]], [-v_L[1], v_L[0], 0.0]])
    for j in range(3):
        H[r, I_DV + j] = R_LB[j, i]
        s = 0.0
        for k in range(3):
            s += R_LB[k, i] * vx[k, j]
        H[r, I_EPS + j] = s


def _model(ctx, val, sw, par, o, b, zv, H, R, r0):
    """DVL model (module docstring): 3 rows."""
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    v_L = ctx[NAV_V_L:NAV_V_L + 3]
    for i in range(3):
        R[r0 + i, r0 + i] = sw[i] * sw[i]
    vB = mattvec3(R_LB, v_L, np.zeros(3))         # v_B = R_BL v_L
    for i in range(3):
        body_velocity_row(R_LB, v_L, i, H, r0 + i)
        if o >= 0:
            H[r0 + i, o + i] = 1.0
    for i in range(3):
        zv[r0 + i] = val[i] - vB[i] - (b[o + i] if o >= 0 else 0.0)
    return 3


class Dvl(AidingSensor):
    """The DVL definition (module docstring)."""

    name = "DVL"
    title = "DVL"
    dim = 3
    unit = "m/s"
    axes = ("x", "y", "z")
    display_unit = "m/s"
    innov_figure = 73
    tv_file = "DVL_tv.txt"
    value_file = "sav_v_EB_B_DVL_m.txt"
    value_cols = 3
    value_unit = "m/s"
    white_keys = ("std_w_DVL_x", "std_w_DVL_y", "std_w_DVL_z")
    bias = BiasModel("DVL", "Dv_DVL_bias", ("x", "y", "z"), ("x", "y", "z"), "m/s", "m/s", 1.0,
                     tuple(f"std_Dv_DVL_bias_{a}" for a in "xyz"),
                     tuple(f"T_Dv_DVL_bias_{a}" for a in "xyz"), BiasFigures(35, 41, 57, 65),
                     white_keys=tuple(f"std_w_DVL_{a}" for a in "xyz"), sim_tv="DVL_tv")
    sim_config = DVLSimConfig
    overlay = "v_EB_B"
    state_fields = ("v_EB_B",)
    init_rows = (3, 4, 5)
    availability = "bottom_lock"          # in a mission (mission.ini): bottom lock within the DVL's altitude range
    available_meaning = "simulate DVL measurements (0 or 1)"
    init_meaning = "DVL gave the initial velocity (0 or 1)"
    sim_white = "w_DVL"
    value_limit = Limit("norm", "speed", 0.0, 20.0, "m/s",
                        "20 m/s (39 knots): above the bottom-track velocity range of DVLs")
    model = _model
    est_keys = key_fields(
        std_w_DVL_x=_EW.key("m/s", "white noise std, x", "std", ex=6e-3),
        std_w_DVL_y=_EW.key("m/s", "white noise std, y", "std", ex=6e-3),
        std_w_DVL_z=_EW.key("m/s", "white noise std, z", "std", ex=6e-3),
        std_Dv_DVL_bias_x=_EB.key("m/s", "bias std, x", "std", ex=3e-3),
        std_Dv_DVL_bias_y=_EB.key("m/s", "bias std, y", "std", ex=3e-3),
        std_Dv_DVL_bias_z=_EB.key("m/s", "bias std, z", "std", ex=3e-3),
        T_Dv_DVL_bias_x=_EB.key("s", "bias time constant, x", "T", ex=800),
        T_Dv_DVL_bias_y=_EB.key("s", "bias time constant, y", "T", ex=800),
        T_Dv_DVL_bias_z=_EB.key("s", "bias time constant, z", "T", ex=800),
    )

    def init_values(self, tv, values, t):
        v, inside = interp_at(tv, values, t)
        return {f"v_EB_B_{a}": float(val) for a, val in zip("xyz", v)}, inside

    def sim_model(self, cfg, depth):
        return cfg.vec("std_w_DVL"), cfg.vec("std_Dv_DVL_bias"), cfg.vec("T_Dv_DVL_bias")

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec("std_Dv_DVL_const"), "std_sf": cfg.vec("std_Dv_DVL_sf"),
                "std_misalign": cfg.vec("std_DVL_misalign_deg_{}") * DEG}

    def measure(self, truth, k, err):
        """``v_EB_B_m = diag(1 + sf) R_SB v_EB_B + bias + const + white`` [m/s]."""
        v = scale_and_misalign(np.asarray(truth.v_EB_B[k], float), err.sf,
                               misalignment_R_SB(err.misalign))
        return v + err.total_additive

    def sim_extra_variables(self, err):
        return {"Dv_DVL_sf": (err.sf, "-"), "DVL_misalign": (err.misalign, "rad")}

    def residual(self, values, state):
        return None if state.v_EB_B is None else values - state.v_EB_B


DVL = Dvl()
