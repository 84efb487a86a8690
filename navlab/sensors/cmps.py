"""cmps: compass, heading sensor (guide D.2.5): yaw relative north.

Measured: ``sav_yaw_north_cmps_m`` [rad, 0..2 pi] at ``cmps_tv``.  Model (docs/estimator.md
section 3): ``z = wrap(yaw_m - b_cmps - yaw_c)`` to (-pi, pi]; ``d yaw = a . (eps_N - beta_N)``
with ``a = [tan(pitch) cos(yaw), tan(pitch) sin(yaw), 1]``, ``eps_N = Rz(alpha) eps`` and
``beta_N`` the rotation of the north frame by the position error.  Its ini keys are in degrees.
"""

from __future__ import annotations

import math

import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import Section, assemble_config, key_fields, same_keys
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import (I_DP, I_EPS, transport_matrix, wander_and_tanlat,
                                    yaw_pitch_north)
from navlab.core.rotation import wrap_2pi, wrap_pi
from navlab.sensors.base import DEG, AidingSensor, BiasFigures, BiasModel, StateBlock, interp_at
from navlab.sensors.context import NAV_R_EL, NAV_R_LB, NAV_Z

__all__ = ["CmpsSimConfig", "Cmps", "CMPS", "CMPS_MISALIGN"]

_CW = Section("cmps white measurement noise (w_cmps)")
_CB = Section("cmps bias (Dyaw_cmps_bias), first-order Markov")
_CX = Section("navlab extensions (optional): random constant error")
_cmps_tv, _cmps_h = rate_keys("cmps", 0.4)


_SIM_OWN = key_fields(
    cmps_tv_from_file=_cmps_tv,
    h_cmps=_cmps_h,
    std_w_cmps_deg=_CW.key("deg", "white noise std", "std", ex=0.01),
    std_Dyaw_cmps_bias_deg=_CB.key("deg", "bias std", "std", ex=0.9),
    T_Dyaw_cmps_bias=_CB.key("s", "bias time constant", "T", ex=600),
    std_Dyaw_cmps_const_deg=_CX.key("deg", "random constant error std", "std", default=0.0,
                                    ext=True),
)
_SIM_KNOWN = key_fields(
    cmps_misalign_known_deg=_CX.key("deg", "mounting misalignment about the body z axis added "
                                    "to the draw", default=0.0, ext=True))

_CM = Section("cmps misalignment state (navlab extension, off by default)")

#: the compass's mounting misalignment about the body z axis that preproc.ini's
#: ``cmps_yaw_deg`` did not compensate: a heading offset ``yaw_m = yaw + m + b + w`` (a random
#: constant by default); simulated from cmps_sim.ini's ``std_cmps_misalign_deg`` plus
#: ``cmps_misalign_known_deg``; navlab-calib composes it into ``cmps_yaw_deg``
CMPS_MISALIGN = StateBlock(
    "cmps_misalign", "cmps_misalign", ("yaw",), (), "rad", "deg", 1.0 / DEG,
    ("std_cmps_misalign_deg",), ("T_cmps_misalign",), BiasFigures(119, 120, None, None),
    ini_scale=DEG, sim_tv="cmps_tv", title="compass misalignment", kind="calibration",
    switch="estimate_cmps_misalignment", reader="cmps", menu_late=True,
    est_keys=key_fields(
        estimate_cmps_misalignment=_CM.key("-", "estimate the compass mounting misalignment "
                                           "about z (1) or not (0)", "flag01", default=0,
                                           ext=True),
        std_cmps_misalign_deg=_CM.key("deg", "compass misalignment std about z", "std",
                                      default=1.0, ext=True),
        T_cmps_misalign=_CM.key("s", "compass misalignment time constant (inf: random "
                                "constant)", "T", default=float("inf"), ext=True)),
    sim_file="cmps",
    sim_keys=key_fields(std_cmps_misalign_deg=_CX.key(
        "deg", "mounting misalignment std about the body z axis (a heading offset)", "std",
        default=0.0, ext=True)),
    sim_const_keys=("std_cmps_misalign_deg",), sim_scale=DEG)

#: ``cmps_sim.ini``: compass (yaw relative north) rate and error model (Octans values); the
#: misalignment key is the calibration block's (declared once, above).  The guide's example
#: (E.1.6) lost the error keys on a page break; they are required here, with the values of
#: estimator.ini as template values
CmpsSimConfig = assemble_config(
    "CmpsSimConfig", "cmps_sim.ini", "Compass (cmps) simulation parameters, read by navlab-sim "
    "(E.1.6).",
    "``cmps_sim.ini``: compass (yaw relative north) rate and error model (Octans values).",
    [_SIM_OWN, CMPS_MISALIGN.sim_keys, _SIM_KNOWN])


_EW = Section("cmps measurement noise (w_cmps)")
_EB = Section("cmps bias (Dyaw_cmps_bias)")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """Compass model (module docstring): 1 row; ``offs[1]``: the misalignment block (a heading
    offset subtracted like the bias), -1 absent."""
    o = offs[0]
    om = offs[1]
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    R[r0, r0] = sw[0] * sw[0]
    bo = b[o] if o >= 0 else 0.0
    alpha, tanlat = wander_and_tanlat(R_EL)
    yaw, pitch = yaw_pitch_north(R_EL, R_LB)
    ca, sa = math.cos(alpha), math.sin(alpha)
    tp = math.tan(pitch)
    a = np.array([tp * math.cos(yaw), tp * math.sin(yaw), 1.0])
    # a T with T = Rz(alpha): H_eps
    T = np.array([[ca, -sa, 0.0], [sa, ca, 0.0], [0.0, 0.0, 1.0]])
    aT = np.zeros(3)
    for j in range(3):
        aT[j] = a[0] * T[0, j] + a[1] * T[1, j] + a[2] * T[2, j]
    for j in range(3):
        H[r0, I_EPS + j] = aT[j]
    # position: (-a T + tan(lat) e1^T T)[:, 0:2] C
    C = np.zeros((2, 2))
    transport_matrix(R_EL, ctx[NAV_Z], C)
    g0 = -aT[0] + tanlat * T[0, 0]
    g1 = -aT[1] + tanlat * T[0, 1]
    H[r0, I_DP] = g0 * C[0, 0] + g1 * C[1, 0]
    H[r0, I_DP + 1] = g0 * C[0, 1] + g1 * C[1, 1]
    if o >= 0:
        H[r0, o] = 1.0
    bm = 0.0
    if om >= 0:
        H[r0, om] = 1.0
        bm = b[om]
    d = val[0] - bo - bm - yaw            # wrapped to (-pi, pi] as math.remainder
    w = d - 2.0 * math.pi * np.rint(d / (2.0 * math.pi))
    zv[r0] = math.pi if w <= -math.pi else w
    return 1


class Cmps(AidingSensor):
    """The compass definition (module docstring)."""

    name = "cmps"
    title = "compass"
    dim = 1
    unit = "rad"
    axes = ("yaw",)
    display_unit = "deg"
    display_scale = 1.0 / DEG
    innov_figure = 74
    tv_file = "cmps_tv.txt"
    value_file = "sav_yaw_north_cmps_m.txt"
    value_cols = 1
    value_unit = "rad"
    ini_scale = DEG
    white_keys = ("std_w_cmps_deg",)
    bias = BiasModel("cmps", "Dyaw_cmps_bias", ("yaw",), (), "rad", "deg", 1.0 / DEG,
                     ("std_Dyaw_cmps_bias_deg",), ("T_Dyaw_cmps_bias",), BiasFigures(36, 42, 58, 66),
                     ini_scale=DEG, white_keys=("std_w_cmps_deg",), white_scale=DEG,
                     sim_tv="cmps_tv")
    sim_config = CmpsSimConfig
    reads = ("cmps", CMPS_MISALIGN.group)
    overlay = "yaw"
    state_fields = ("yaw",)
    init_rows = (8,)
    available_meaning = "simulate compass measurements (0 or 1)"
    init_meaning = "cmps gave the initial heading (0 or 1)"
    sim_white = "w_cmps"
    value_limit = Limit("value", "yaw", -2 * np.pi, 4 * np.pi, "rad",
                        "(-pi, pi] or [0, 2 pi) and one more turn either way; a file in degrees "
                        "fails here")
    model = _model
    #: the same keys as cmps_sim.ini's (declared once there), in estimator.ini's sections
    est_keys = (same_keys(_SIM_OWN, white_keys, _EW.title)
                + same_keys(_SIM_OWN, bias.std_keys + bias.T_keys, _EB.title, {
                    "std_Dyaw_cmps_bias_deg": "bias std (specification 0.7 deg * sec(lat))"}))

    def init_values(self, tv, values, t):
        """Yaw [deg] of the unwrapped, interpolated compass, wrapped to (-180, 180]."""
        yaw = np.unwrap(np.asarray(values, dtype=float).reshape(-1))
        y, inside = interp_at(tv, yaw, t)
        return {"yaw_deg": math.degrees(math.remainder(float(y[0]), 2 * math.pi))}, inside

    def sim_model(self, cfg, depth):
        return [cfg.std_w_cmps_deg], [cfg.std_Dyaw_cmps_bias_deg], [cfg.T_Dyaw_cmps_bias]

    def sim_errors(self, cfg):
        """The random constant; with a misalignment std or a known misalignment also the
        misalignment (a rotation vector about z; drawn only then, so that other runs keep their
        random stream)."""
        out = {"std_const": [cfg.std_Dyaw_cmps_const_deg * DEG]}
        std_m = float(getattr(cfg, "std_cmps_misalign_deg", 0.0))
        known = float(getattr(cfg, "cmps_misalign_known_deg", 0.0))
        if std_m > 0.0 or known != 0.0:
            out["std_misalign"] = [0.0, 0.0, std_m * DEG]
            out["known_misalign"] = [0.0, 0.0, known * DEG]
        return out

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``yaw_m = wrap_2pi(yaw_north + m + bias + const + white)`` [rad] in [0, 2 pi)
        (``m`` the misalignment about z, when simulated)."""
        yaw = np.asarray(truth.yaw_north[k], float) + err.total_additive[:, 0]
        if err.misalign is not None:
            yaw = yaw + err.misalign[2]
        return np.asarray(wrap_2pi(yaw), float)

    def sim_extra_variables(self, err):
        return {} if err.misalign is None else {CMPS_MISALIGN.state: (err.misalign[2:3], "rad")}

    def residual(self, values, state, cfg=None):
        """Yaw difference [rad] wrapped to (-pi, pi]."""
        return None if state.yaw is None else wrap_pi(values.reshape(-1) - state.yaw)[:, None]


CMPS = Cmps()
