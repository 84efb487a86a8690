"""depthm: depth measurements (guide D.2.3), e.g. a Digiquartz pressure sensor.

Measured: the depth ``sav_z_depthm_m`` [m, positive down] at ``depthm_tv``.  Model:
``z = z_m - z_c - b_depthm``, ``H[dz] = 1``, ``H[depthm bias] = 1``; the bias a first-order Markov
process.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import IniConfig, Section, same_keys
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DP
from navlab.sensors.base import AidingSensor, BiasFigures, BiasModel, interp_at
from navlab.sensors.context import NAV_Z

__all__ = ["DepthmSimConfig", "Depthm", "DEPTHM"]

_DW = Section("depthm white measurement noise (w_depthm)")
_DB = Section("depthm bias (Dz_depthm_bias), first-order Markov")
_DX = Section("navlab extensions (optional): random constant error")
_depthm_tv, _depthm_h = rate_keys("depthm", 0.5)


@dataclass(kw_only=True)
class DepthmSimConfig(IniConfig):
    """``depthm_sim.ini``: depth measurement rate and error model (Digiquartz values)."""

    FILENAME = "depthm_sim.ini"
    DESCRIPTION = "Depth measurement (depthm) simulation parameters, read by navlab-sim (E.1.4)."

    depthm_tv_from_file: int = _depthm_tv
    h_depthm: float = _depthm_h
    std_w_depthm: float = _DW.key("m", "white noise std", "std", ex=0.02)
    std_Dz_depthm_bias: float = _DB.key("m", "bias std", "std", ex=0.15)
    T_Dz_depthm_bias: float = _DB.key("s", "bias time constant", "T", ex=100)
    std_Dz_depthm_const: float = _DX.key("m", "random constant error std", "std", default=0.0,
                                         ext=True)


_EW = Section("depthm white measurement noise (w_depthm)")
_EB = Section("depthm bias (Dz_depthm_bias)")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """depthm model (module docstring): 1 row."""
    o = offs[0]
    R[r0, r0] = sw[0] * sw[0]
    bo = b[o] if o >= 0 else 0.0
    zv[r0] = val[0] - ctx[NAV_Z] - bo
    H[r0, I_DP + 2] = 1.0
    if o >= 0:
        H[r0, o] = 1.0
    return 1


class Depthm(AidingSensor):
    """The depthm definition (module docstring)."""

    name = "depthm"
    title = "depth"
    dim = 1
    unit = "m"
    axes = ("depth",)
    display_unit = "m"
    innov_figure = 72
    tv_file = "depthm_tv.txt"
    value_file = "sav_z_depthm_m.txt"
    value_cols = 1
    value_unit = "m"
    white_keys = ("std_w_depthm",)
    bias = BiasModel("depthm", "Dz_depthm_bias", ("z",), (), "m", "m", 1.0,
                     ("std_Dz_depthm_bias",), ("T_Dz_depthm_bias",), BiasFigures(34, 40, 56, 64),
                     white_keys=("std_w_depthm",), sim_tv="depthm_tv")
    sim_config = DepthmSimConfig
    overlay = "z"
    state_fields = ("z",)
    init_rows = (2,)
    available_meaning = "simulate depth measurements (0 or 1)"
    init_meaning = "depthm gave the initial depth (0 or 1)"
    sim_white = "w_depthm"
    value_limit = Limit("value", "depth", -1.0e4, 1.2e4, "m",
                        "10 km above the surface (aircraft) to 12 km below it (the deepest "
                        "ocean is 10.9 km)")
    model = _model
    #: the same keys as depthm_sim.ini's (declared once there), in estimator.ini's sections
    est_keys = (same_keys(DepthmSimConfig, white_keys, _EW.title)
                + same_keys(DepthmSimConfig, bias.std_keys + bias.T_keys, _EB.title))

    def init_values(self, tv, values, t):
        z, inside = interp_at(tv, values, t)
        return {"z": float(z[0])}, inside

    def sim_model(self, cfg, depth):
        return [cfg.std_w_depthm], [cfg.std_Dz_depthm_bias], [cfg.T_Dz_depthm_bias]

    def sim_errors(self, cfg):
        return {"std_const": [cfg.std_Dz_depthm_const]}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``z_m = z + bias + const + white`` [m]."""
        return np.asarray(truth.z[k], float) + err.total_additive[:, 0]

    def residual(self, values, state, cfg=None):
        return (values.reshape(-1) - state.z)[:, None]


DEPTHM = Depthm()
