"""velm: GNSS velocity over ground, north-east-down (navlab extension, D.2-style files).

Measured: ``sav_v_EB_N_velm_m`` (N, 3) [m/s], the velocity of B relative to E in the
north-east-down frame N at the times ``velm_tv``: a GNSS receiver's Doppler velocity (RTKLIB
``.pos`` columns vn, ve, -vu; ``navlab-preproc --import rtklib`` moves it from the antenna to the
IMU), per-epoch std in ``velm_est_quality.txt`` (guide 5.2.2 format).

Model (docs/estimator.md section 3).  The computed velocity in N is ``v_N = Rz(alpha) v_L``
(``R_EL = R_EN Rz(alpha)``, alpha the wander azimuth).  The true one is
``v_N,t = exp(-[beta_N]x) Rz(alpha) (v_L + dv)``, where ``beta_N`` is the rotation of the
north-east-down frame by the position error (as for the compass):
``beta_N = M rho``, ``M = (I - tan(lat) e_z e_x^T) Rz(alpha)``, ``rho = [C dp_xy, 0]`` (C the
transport-rate matrix).  So, with the bias ``b`` (first-order Markov per N axis):

    z = v_m - b - v_N,   H = [ [v_N]x M[:, 0:2] C  0 | Rz(alpha) | 0 | ... | velm: I3 ]

(the position columns are ~|v| / R_Earth: 3e-6 m/s per metre at 20 m/s; kept for exactness).
No lever arm: preproc moves the velocity to the IMU as it does posm (guide C.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.config.base import IniConfig, Section, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.datafiles import Limit
from navlab.core.kernels import skew_jit
from navlab.core.errorstate import I_DP, I_DV, transport_matrix, wander_and_tanlat
from navlab.core.rotation import rpy_north_and_wa2R_LB, zyx2R
from navlab.sensors.base import AidingSensor, BiasFigures, BiasModel, interp_at
from navlab.sensors.context import NAV_R_EL, NAV_V_L, NAV_Z

__all__ = ["VelmSimConfig", "Velm", "VELM"]

_AXES = ("north (N x)", "east (N y)", "down (N z)")
_SW = Section("velm white measurement noise (w_velm), in N (north-east-down)")
_SB = Section("velm bias (Dv_velm_bias), first-order Markov, in N")
_SX = Section("navlab extensions (optional): random constant error")
_velm_tv, _velm_h = rate_keys("velm", 1)


@dataclass(kw_only=True)
class VelmSimConfig(IniConfig):
    """``velm_sim.ini``: GNSS velocity rate and error model (a Doppler velocity: a few cm/s)."""

    FILENAME = "velm_sim.ini"
    DESCRIPTION = ("GNSS velocity (velm) simulation parameters, read by navlab-sim (navlab "
                   "extension).")

    velm_tv_from_file: int = _velm_tv
    h_velm: float = _velm_h
    std_w_velm_x: float = _SW.key("m/s", "white noise std, north", "std", ex=0.03)
    std_w_velm_y: float = _SW.key("m/s", "white noise std, east", "std", ex=0.03)
    std_w_velm_z: float = _SW.key("m/s", "white noise std, down", "std", ex=0.05)
    std_Dv_velm_bias_x: float = _SB.key("m/s", "bias std, north", "std", ex=0.005)
    std_Dv_velm_bias_y: float = _SB.key("m/s", "bias std, east", "std", ex=0.005)
    std_Dv_velm_bias_z: float = _SB.key("m/s", "bias std, down", "std", ex=0.01)
    T_Dv_velm_bias_x: float = _SB.key("s", "bias time constant, north", "T", ex=60)
    T_Dv_velm_bias_y: float = _SB.key("s", "bias time constant, east", "T", ex=60)
    T_Dv_velm_bias_z: float = _SB.key("s", "bias time constant, down", "T", ex=60)
    std_Dv_velm_const_x: float = _SX.key("m/s", "random constant error std, north", "std",
                                         default=0.0, ext=True)
    std_Dv_velm_const_y: float = _SX.key("m/s", "random constant error std, east", "std",
                                         default=0.0, ext=True)
    std_Dv_velm_const_z: float = _SX.key("m/s", "random constant error std, down", "std",
                                         default=0.0, ext=True)


_EW = Section("velm white measurement noise (w_velm), in N (north-east-down)")
_EB = Section("velm bias (Dv_velm_bias), in N")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """GNSS velocity model (module docstring): 3 rows."""
    o = offs[0]
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    v_L = ctx[NAV_V_L:NAV_V_L + 3]
    alpha, tanlat = wander_and_tanlat(R_EL)
    ca, sa = math.cos(alpha), math.sin(alpha)
    T = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    vN = np.zeros(3)
    for i in range(3):
        vN[i] = T[i, 0] * v_L[0] + T[i, 1] * v_L[1] + T[i, 2] * v_L[2]
    C = np.zeros((2, 2))
    transport_matrix(R_EL, ctx[NAV_Z], C)
    # M[:, 0:2] C with M = (I - tan(lat) e_z e_x^T) T (rho_z = 0)
    MC = np.zeros((3, 2))
    for j in range(2):
        for k in range(2):
            MC[0, j] += T[0, k] * C[k, j]
            MC[1, j] += T[1, k] * C[k, j]
            MC[2, j] += (T[2, k] - tanlat * T[0, k]) * C[k, j]
    vx = skew_jit(vN, np.empty((3, 3)))
    for i in range(3):
        R[r0 + i, r0 + i] = sw[i] * sw[i]
        for j in range(2):
            H[r0 + i, I_DP + j] = vx[i, 0] * MC[0, j] + vx[i, 1] * MC[1, j] + vx[i, 2] * MC[2, j]
        for j in range(3):
            H[r0 + i, I_DV + j] = T[i, j]
        zv[r0 + i] = val[i] - vN[i]
        if o >= 0:
            H[r0 + i, o + i] = 1.0
            zv[r0 + i] -= b[o + i]
    return 3


class Velm(AidingSensor):
    """The GNSS-velocity definition (module docstring)."""

    name = "velm"
    title = "GNSS velocity"
    dim = 3
    unit = "m/s"
    axes = _AXES
    display_unit = "m/s"
    innov_figure = 76
    tv_file = "velm_tv.txt"
    value_file = "sav_v_EB_N_velm_m.txt"
    value_cols = 3
    value_unit = "m/s"
    white_keys = ("std_w_velm_x", "std_w_velm_y", "std_w_velm_z")
    bias = BiasModel("velm", "Dv_velm_bias", _AXES, ("x", "y", "z"), "m/s", "m/s", 1.0,
                     tuple(f"std_Dv_velm_bias_{a}" for a in "xyz"),
                     tuple(f"T_Dv_velm_bias_{a}" for a in "xyz"), BiasFigures(43, 44, 59, 67),
                     white_keys=tuple(f"std_w_velm_{a}" for a in "xyz"), sim_tv="velm_tv")
    sim_config = VelmSimConfig
    state_fields = ("roll", "pitch", "yaw", "v_EB_B")
    init_rows = (3, 4, 5)
    availability = "surface"          # in a mission (mission.ini): GNSS: only at the surface
    available_meaning = "simulate GNSS velocity measurements (velm, 0 or 1)"
    init_meaning = "velm gave the initial velocity (0 or 1)"
    sim_white = "w_velm"
    value_limit = Limit("norm", "speed", 0.0, 515.0, "m/s",
                        "515 m/s (1000 knots): the export limit above which GNSS receivers stop "
                        "giving a solution")
    optional_keys = True
    init_needs_attitude = True
    model = _model
    est_keys = key_fields(
        std_w_velm_x=_EW.key("m/s", "white noise std, north (velm_est_quality.txt overrides)",
                             "std", default=0.05, ext=True),
        std_w_velm_y=_EW.key("m/s", "white noise std, east", "std", default=0.05, ext=True),
        std_w_velm_z=_EW.key("m/s", "white noise std, down", "std", default=0.05, ext=True),
        std_Dv_velm_bias_x=_EB.key("m/s", "bias std, north", "std", default=0.005, ext=True),
        std_Dv_velm_bias_y=_EB.key("m/s", "bias std, east", "std", default=0.005, ext=True),
        std_Dv_velm_bias_z=_EB.key("m/s", "bias std, down", "std", default=0.01, ext=True),
        T_Dv_velm_bias_x=_EB.key("s", "bias time constant, north", "T", default=60.0, ext=True),
        T_Dv_velm_bias_y=_EB.key("s", "bias time constant, east", "T", default=60.0, ext=True),
        T_Dv_velm_bias_z=_EB.key("s", "bias time constant, down", "T", default=60.0, ext=True),
    )

    def init_values_with_attitude(self, tv, values, t, roll, pitch, yaw):
        """``v_EB_B = R_NB^T v_N`` [m/s] of the interpolated velocity at the initial attitude."""
        v, inside = interp_at(tv, values, t)
        v_B = np.asarray(zyx2R(yaw, pitch, roll), float).T @ v
        return {f"v_EB_B_{a}": float(x) for a, x in zip("xyz", v_B)}, inside

    def init_map(self, R_NB):
        """The initial v_EB_B from velm is ``R_BN v_m``: its error ``-R_BN (bias + noise)``."""
        return np.ascontiguousarray(np.asarray(R_NB, float).T)

    def sim_model(self, cfg, depth):
        return cfg.vec("std_w_velm"), cfg.vec("std_Dv_velm_bias"), cfg.vec("T_Dv_velm_bias")

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec("std_Dv_velm_const")}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``v_EB_N_m = Rz(wa) v_EB_L + bias + const + white`` [m/s]."""
        v = np.asarray(truth.v_EB_L[k], float)
        wa = np.asarray(truth.wa[k], float)
        c, s = np.cos(wa), np.sin(wa)
        v_N = np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])
        return v_N + err.total_additive

    def residual(self, values, state, cfg=None):
        """Measured minus the state's ``R_NB v_EB_B`` [m/s], north-east-down."""
        if state.v_EB_B is None or state.yaw is None:
            return None
        R_NB = rpy_north_and_wa2R_LB(state.roll, state.pitch, state.yaw,
                                     np.zeros(len(state.yaw)))
        return values - np.einsum("nij,nj->ni", R_NB, state.v_EB_B)


VELM = Velm()
