"""A toy aiding sensor defined outside navlab: speed over ground (1-D), for the registry test.

Everything navlab needs to know of it is in this one definition (navlab.sensors.base): its D.2
files ``sog_tv.txt`` + ``sav_v_sog_m.txt``, its ``sog_sim.ini``, its estimator.ini keys, its bias
block, its compiled measurement model, how it is simulated and compared with a state, and its
figure numbers.  tests/test_toy_sensor.py registers it with one line and runs the simulator, the
estimator and the plot menu.

Measured: the horizontal speed ``s = |v_EB_L_xy - w|`` [m/s] plus a first-order Markov bias and
white noise, ``w`` the toy environment block :data:`WIND` (a horizontal wind in L, a random
constant; zero when not simulated).  Model: ``z = s_m - b - s_c``, ``s_c = |a|``,
``a = v_xy - w_hat`` (``w_hat`` = 0 without the wind block in the state), ``H[dv_x, dv_y] =
a / s_c`` (dv in L_c: the error of the horizontal velocity components), ``H[b] = 1``,
``H[w] = -a / s_c``.  Below 0.1 m/s the model writes no row (the speed gives no direction
there).  The wind block is declared once below (its estimator.ini and simulator.ini keys, its
simulated truth, its figures) and registered with one line (``registry.registered_block``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.config.base import IniConfig, Section, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DV
from navlab.core.rotation import rpy_north_and_wa2R_LB
from navlab.sensors.base import AidingSensor, BiasFigures, BiasModel, StateBlock
from navlab.sensors.context import NAV_V_L

_SW = Section("sog white measurement noise (w_sog)")
_SB = Section("sog bias (Dv_sog_bias), first-order Markov")
_sog_tv, _sog_h = rate_keys("sog", 1.0)


@dataclass(kw_only=True)
class SogSimConfig(IniConfig):
    """``sog_sim.ini``: speed-over-ground rate and error model."""

    FILENAME = "sog_sim.ini"
    DESCRIPTION = "Speed over ground (sog) simulation parameters, read by navlab-sim."

    sog_tv_from_file: int = _sog_tv
    h_sog: float = _sog_h
    std_w_sog: float = _SW.key("m/s", "white noise std", "std", ex=0.02)
    std_Dv_sog_bias: float = _SB.key("m/s", "bias std", "std", ex=0.01)
    T_Dv_sog_bias: float = _SB.key("s", "bias time constant", "T", ex=300)


_EW = Section("sog white measurement noise (w_sog)")
_EB = Section("sog bias (Dv_sog_bias)")


_WE = Section("toy wind state (tests/toy_sensor.py)")
_WS = Section("toy wind, simulated (tests/toy_sensor.py)")

#: the toy environment block: a horizontal wind in L [m/s], a random constant
WIND = StateBlock(
    "wind", "wind", ("L x", "L y"), ("x", "y"), "m/s", "m/s", 1.0,
    ("std_wind", "std_wind"), ("T_wind_s", "T_wind_s"), BiasFigures(106, 107, None, None),
    sim_tv="wind_tv", title="toy wind", kind="environment", switch="estimate_wind",
    est_keys=key_fields(
        estimate_wind=_WE.key("-", "estimate the toy wind (1) or not (0)", "flag01", default=0),
        std_wind=_WE.key("m/s", "toy wind std per component", "std", default=0.1),
        T_wind_s=_WE.key("s", "toy wind time constant (inf: constant)", "T",
                         default=float("inf"))),
    sim_keys=key_fields(
        simulate_wind=_WS.key("-", "simulate the toy wind (1) or not (0)", "flag01", default=0),
        std_wind_const=_WS.key("m/s", "toy wind std per component", "std", default=0.1),
        h_wind=_WS.key("s", "time step of the simulated toy wind", "step", default=1.0)),
    sim_switch="simulate_wind", sim_const_keys=("std_wind_const", "std_wind_const"),
    sim_h_key="h_wind")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """Speed-over-ground model (module docstring): 1 row, none below 0.1 m/s."""
    o = offs[0]
    ow = offs[1]
    vx = ctx[NAV_V_L]
    vy = ctx[NAV_V_L + 1]
    if ow >= 0:
        vx -= b[ow]
        vy -= b[ow + 1]
    s = math.sqrt(vx * vx + vy * vy)
    if s < 0.1:
        return 0
    R[r0, r0] = sw[0] * sw[0]
    H[r0, I_DV] = vx / s
    H[r0, I_DV + 1] = vy / s
    if ow >= 0:
        H[r0, ow] = -vx / s
        H[r0, ow + 1] = -vy / s
    bo = 0.0
    if o >= 0:
        H[r0, o] = 1.0
        bo = b[o]
    zv[r0] = val[0] - bo - s
    return 1


class SpeedOverGround(AidingSensor):
    """The toy sensor's definition (module docstring)."""

    name = "sog"
    title = "speed over ground"
    dim = 1
    unit = "m/s"
    axes = ("speed",)
    display_unit = "m/s"
    innov_figure = 105
    tv_file = "sog_tv.txt"
    value_file = "sav_v_sog_m.txt"
    value_cols = 1
    value_unit = "m/s"
    white_keys = ("std_w_sog",)
    bias = BiasModel("sog", "Dv_sog_bias", ("speed",), (), "m/s", "m/s", 1.0,
                     ("std_Dv_sog_bias",), ("T_Dv_sog_bias",),
                     BiasFigures(101, 102, 103, 104),
                     white_keys=("std_w_sog",), sim_tv="sog_tv")
    sim_config = SogSimConfig
    reads = ("sog", WIND.group)
    state_fields = ("roll", "pitch", "yaw", "v_EB_B")
    available_meaning = "simulate speed-over-ground measurements (0 or 1)"
    init_meaning = "sog gave an initial value (0 or 1)"
    sim_white = "w_sog"
    model = _model
    est_keys = key_fields(
        std_w_sog=_EW.key("m/s", "white noise std", "std", default=0.02),
        std_Dv_sog_bias=_EB.key("m/s", "bias std", "std", default=0.01),
        T_Dv_sog_bias=_EB.key("s", "bias time constant", "T", default=300.0),
    )

    def sim_model(self, cfg, depth):
        return [cfg.std_w_sog], [cfg.std_Dv_sog_bias], [cfg.T_Dv_sog_bias]

    def sim_errors(self, cfg):
        return {"std_const": [0.0]}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        v = np.asarray(truth.v_EB_L[k], float)[:, :2]
        if blocks and WIND.group in blocks:
            v = v - blocks[WIND.group].at(np.asarray(truth.t[k], float))
        return np.hypot(v[:, 0], v[:, 1]) + err.total_additive[:, 0]

    def residual(self, values, state, cfg=None):
        if state.v_EB_B is None or state.yaw is None:
            return None
        R_NB = rpy_north_and_wa2R_LB(state.roll, state.pitch, state.yaw, np.zeros(len(state.yaw)))
        v_N = np.einsum("nij,nj->ni", R_NB, state.v_EB_B)
        return (values.reshape(-1) - np.hypot(v_N[:, 0], v_N[:, 1]))[:, None]


SOG = SpeedOverGround()
