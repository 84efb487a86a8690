"""DVL: Doppler velocity log (guide D.2.4): velocity over ground in the body frame.

Measured: ``sav_v_EB_B_DVL_m`` (N, 3) [m/s], v_EB_B at ``DVL_tv`` (lever arm compensated by
preproc).  Model: ``z = v_m - b_DVL - R_LB^T v_L``, ``H = [0 | R_BL | R_BL [v_L]x | ... | I3]``
(docs/estimator.md section 3); the bias a first-order Markov process per body axis.  The
simulator adds a scale factor and a mounting misalignment (``DVL_sim.ini``).

Calibration (navlab extension): the state blocks :data:`DVL_SF` (``estimate_DVL_sf = 1``) and
:data:`DVL_MISALIGN` (``estimate_DVL_misalignment = 1``) are read by the same model (``reads``):
``z = v_m - b_DVL - diag(1 + sf) R_SB(e) R_LB^T v_L`` with ``R_SB(e) = exp([e]x)^T``, H to first
order about the estimates (``dh/dsf = diag(R_SB v_B)``, ``dh/de = diag(1 + sf) R_SB [v_B]x
J_l(e)``, the navigation columns times ``diag(1 + sf) R_SB``).  With both off the model is the
guide's, bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import Section, assemble_config, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DV, I_EPS, N_NAV, left_jacobian_so3_jit
from navlab.core.kernels import mattvec3, rotvec2R_jit
from navlab.sensors.base import (DEG, AidingSensor, BiasFigures, BiasModel, StateBlock,
                                 interp_at, misalignment_R_SB, scale_and_misalign)
from navlab.sensors.context import NAV_R_LB, NAV_V_L
from navlab.sensors.seabed import SEABED_KEYS, sim_bottom_lock

__all__ = ["DVLSimConfig", "Dvl", "DVL", "DVL_SF", "DVL_MISALIGN", "body_velocity_row"]

_VW = Section("DVL white measurement noise (w_DVL), in B")
_VB = Section("DVL bias (Dv_DVL_bias), first-order Markov, in B")
_VS = Section("DVL scale factor error (Dv_DVL_sf)")
_VX = Section("navlab extensions (optional): random constant error, misalignment")
_DVL_tv, _DVL_h = rate_keys("DVL", 1)


_SIM_OWN = key_fields(
    DVL_tv_from_file=_DVL_tv,
    h_DVL=_DVL_h,
    std_w_DVL_x=_VW.key("m/s", "white noise std, x", "std", ex=6e-3),
    std_w_DVL_y=_VW.key("m/s", "white noise std, y", "std", ex=6e-3),
    std_w_DVL_z=_VW.key("m/s", "white noise std, z", "std", ex=6e-3),
    std_Dv_DVL_bias_x=_VB.key("m/s", "bias std, x", "std", ex=3e-3),
    std_Dv_DVL_bias_y=_VB.key("m/s", "bias std, y", "std", ex=3e-3),
    std_Dv_DVL_bias_z=_VB.key("m/s", "bias std, z", "std", ex=3e-3),
    T_Dv_DVL_bias_x=_VB.key("s", "bias time constant, x", "T", ex=800),
    T_Dv_DVL_bias_y=_VB.key("s", "bias time constant, y", "T", ex=800),
    T_Dv_DVL_bias_z=_VB.key("s", "bias time constant, z", "T", ex=800),
)
_SIM_CONST = key_fields(**{
    f"std_Dv_DVL_const_{a}": _VX.key("m/s", f"random constant error std, {a}", "std",
                                     default=0.0, ext=True) for a in "xyz"})

# ---- the DVL's calibration blocks (state blocks of their own, read by the DVL model) --------
_CS = Section("DVL scale factor and misalignment states (navlab extension, off by default)")

#: the DVL scale-factor error: ``v_m = diag(1 + sf) R_SB v_EB_B + ...`` (1 component common to
#: the axes with ``DVL_sf_components = 1``); simulated as a random constant per axis from
#: DVL_sim.ini's guide keys ``std_Dv_DVL_sf_*``
DVL_SF = StateBlock(
    "DVL_sf", "Dv_DVL_sf", ("x", "y", "z"), ("x", "y", "z"), "-", "ppm", 1e6,
    tuple(f"std_Dv_DVL_sf_{a}" for a in "xyz"), tuple(f"T_Dv_DVL_sf_{a}" for a in "xyz"),
    BiasFigures(113, 114, None, None), sim_tv="DVL_tv", title="DVL scale factor",
    kind="calibration", switch="estimate_DVL_sf", reader="DVL", dim_key="DVL_sf_components",
    est_keys=key_fields(
        estimate_DVL_sf=_CS.key("-", "estimate the DVL scale-factor error (1) or not (0)",
                                "flag01", default=0, ext=True),
        DVL_sf_components=_CS.key("-", "DVL scale-factor states: 3 (one per axis) or 1 "
                                  "(common to the axes)", "count", default=3, ext=True),
        **{f"std_Dv_DVL_sf_{a}": _CS.key("-", f"scale factor error std, {a} (1 component: x)",
                                         "std", default=5e-3, ext=True) for a in "xyz"},
        **{f"T_Dv_DVL_sf_{a}": _CS.key("s", f"scale factor time constant, {a} (inf: random "
                                       "constant)", "T", default=float("inf"), ext=True)
           for a in "xyz"}),
    sim_file="DVL",
    sim_keys=key_fields(**{
        f"std_Dv_DVL_sf_{a}": _VS.key("-", f"scale factor error std, {a}", "std", ex=100e-6)
        for a in "xyz"}),
    sim_const_keys=tuple(f"std_Dv_DVL_sf_{a}" for a in "xyz"))

#: the DVL mounting misalignment: the rotation vector ``e`` of the DVL axes relative to B,
#: ``R_SB = exp([e]x)^T``; simulated as a random constant from ``std_DVL_misalign_deg_*``
DVL_MISALIGN = StateBlock(
    "DVL_misalign", "DVL_misalign", ("x", "y", "z"), ("x", "y", "z"), "rad", "deg", 1.0 / DEG,
    tuple(f"std_DVL_misalign_deg_{a}" for a in "xyz"),
    tuple(f"T_DVL_misalign_{a}" for a in "xyz"), BiasFigures(115, 116, None, None),
    ini_scale=DEG, sim_tv="DVL_tv", title="DVL misalignment", kind="calibration",
    switch="estimate_DVL_misalignment", reader="DVL",
    est_keys=key_fields(
        estimate_DVL_misalignment=_CS.key("-", "estimate the DVL mounting misalignment (1) or "
                                          "not (0)", "flag01", default=0, ext=True),
        **{f"std_DVL_misalign_deg_{a}": _CS.key("deg", f"mounting misalignment std about {a}",
                                                "std", default=1.0, ext=True) for a in "xyz"},
        **{f"T_DVL_misalign_{a}": _CS.key("s", f"misalignment time constant about {a} (inf: "
                                          "random constant)", "T", default=float("inf"),
                                          ext=True) for a in "xyz"}),
    sim_file="DVL",
    sim_keys=key_fields(**{
        f"std_DVL_misalign_deg_{a}": _VX.key("deg", f"mounting misalignment std about {a}",
                                             "std", default=0.0, ext=True) for a in "xyz"}),
    sim_const_keys=tuple(f"std_DVL_misalign_deg_{a}" for a in "xyz"), sim_scale=DEG)

#: ``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values); the
#: scale-factor and misalignment keys are the calibration blocks' (declared once, above)
DVLSimConfig = assemble_config(
    "DVLSimConfig", "DVL_sim.ini", "DVL simulation parameters, read by navlab-sim (E.1.5).",
    "``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values).",
    [_SIM_OWN, DVL_SF.sim_keys, _SIM_CONST, DVL_MISALIGN.sim_keys, SEABED_KEYS])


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


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """DVL model (module docstring): 3 rows; ``offs`` its bias, scale-factor and misalignment
    blocks (``par[0]``: the scale factor's components, 1 or 3)."""
    o = offs[0]
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    v_L = ctx[NAV_V_L:NAV_V_L + 3]
    for i in range(3):
        R[r0 + i, r0 + i] = sw[i] * sw[i]
    vB = mattvec3(R_LB, v_L, np.zeros(3))         # v_B = R_BL v_L
    for i in range(3):
        body_velocity_row(R_LB, v_L, i, H, r0 + i)
        if o >= 0:
            H[r0 + i, o + i] = 1.0
    if offs[1] < 0 and offs[2] < 0:
        for i in range(3):
            zv[r0 + i] = val[i] - vB[i] - (b[o + i] if o >= 0 else 0.0)
        return 3
    # calibrated: v_m = D S v_B + bias, D = diag(1 + sf), S = R_SB = exp([e]x)^T; to first
    # order about the estimates: d(S v_B) = S d(v_B) + S [v_B]x J_l(e) de
    os_, om = offs[1], offs[2]
    S = np.eye(3)
    if om >= 0:
        Rbs = np.empty((3, 3))
        rotvec2R_jit(b[om:om + 3], Rbs)
        S = Rbs.T.copy()
    su = np.zeros(3)
    for i in range(3):
        for k in range(3):
            su[i] += S[i, k] * vB[k]
    d = np.ones(3)
    if os_ >= 0:
        for i in range(3):
            d[i] += b[os_] if par[0] == 1.0 else b[os_ + i]
    Hu = H[r0:r0 + 3, 0:N_NAV].copy()
    for i in range(3):
        for j in range(N_NAV):
            s = 0.0
            for k in range(3):
                s += S[i, k] * Hu[k, j]
            H[r0 + i, j] = d[i] * s
        if os_ >= 0:
            H[r0 + i, os_ if par[0] == 1.0 else os_ + i] = su[i]
    if om >= 0:
        J = np.empty((3, 3))
        left_jacobian_so3_jit(b[om:om + 3], J)
        ux = np.array([[0.0, -vB[2], vB[1]], [vB[2], 0.0, -vB[0]], [-vB[1], vB[0], 0.0]])
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    for m in range(3):
                        s += S[i, k] * ux[k, m] * J[m, j]
                H[r0 + i, om + j] = d[i] * s
    for i in range(3):
        zv[r0 + i] = val[i] - d[i] * su[i] - (b[o + i] if o >= 0 else 0.0)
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
    reads = ("DVL", DVL_SF.group, DVL_MISALIGN.group)
    overlay = "v_EB_B"
    state_fields = ("v_EB_B",)
    init_rows = (3, 4, 5)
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

    def params(self, cfg) -> np.ndarray:
        """``[n]``: the scale-factor block's components (1 or 3; estimator.ini)."""
        return np.array([float(DVL_SF.for_config(cfg).dim)])

    def init_values(self, tv, values, t):
        v, inside = interp_at(tv, values, t)
        return {f"v_EB_B_{a}": float(val) for a, val in zip("xyz", v)}, inside

    def sim_model(self, cfg, depth):
        return cfg.vec("std_w_DVL"), cfg.vec("std_Dv_DVL_bias"), cfg.vec("T_Dv_DVL_bias")

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec("std_Dv_DVL_const"), "std_sf": DVL_SF.sim_model(cfg)[2],
                "std_misalign": DVL_MISALIGN.sim_model(cfg)[2]}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``v_EB_B_m = diag(1 + sf) R_SB v_EB_B + bias + const + white`` [m/s]."""
        v = scale_and_misalign(np.asarray(truth.v_EB_B[k], float), err.sf,
                               misalignment_R_SB(err.misalign))
        return v + err.total_additive

    def sim_select(self, truth, cfgs):
        """Bottom track only where the DVL has bottom lock (:mod:`navlab.sensors.seabed`)."""
        return sim_bottom_lock(cfgs, truth, self.name)

    def sim_extra_variables(self, err):
        return {"Dv_DVL_sf": (err.sf, "-"), "DVL_misalign": (err.misalign, "rad")}

    def residual(self, values, state, cfg=None):
        return None if state.v_EB_B is None else values - state.v_EB_B


DVL = Dvl()
