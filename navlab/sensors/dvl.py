"""DVL: Doppler velocity log (guide D.2.4): velocity over ground in the body frame.

Measured: ``sav_v_EB_B_DVL_m`` (N, 3) [m/s], v_EB_B at ``DVL_tv`` (lever arm compensated by
preproc).  Model: ``z = v_m - b_DVL - R_LB^T v_L``, ``H = [0 | R_BL | R_BL [v_L]x | ... | I3]``
(docs/estimator.md section 3); the bias a first-order Markov process per body axis.  The
simulator adds a scale factor and a mounting misalignment (``DVL_sim.ini``).

Calibration (navlab extension): the state blocks :data:`DVL_SF` (``estimate_DVL_sf = 1``) and
:data:`DVL_MISALIGN` (``estimate_DVL_misalignment = 1``) are read by the same model (``reads``):
``z = v_m - b_DVL - diag(1 + sf) R_SB(e) R_LB^T v_L`` with ``R_SB(e) = exp([e]x)^T``, H to first
order about the estimates (``dh/dsf = diag(R_SB v_B)``, ``dh/de = diag(1 + sf) R_SB [v_B]x
J_l(e)``, the navigation columns times ``diag(1 + sf) R_SB``).  The lever-arm block
:data:`DVL_LEVER` (``estimate_DVL_lever_arm = 1``, the lever arm ``l`` [m, B] preproc did not
compensate) adds ``omg_EB_B x l`` to ``v_B`` inside: ``omg_EB_B`` is the context's
bias-corrected gyro rate ``NAV_OMG_B`` minus the Earth rate ``R_BL R_EL^T omg_IE_E`` (the
transport rate neglected), ``dh/dl = diag(1 + sf) R_SB [omg_EB_B]x`` and the attitude columns
gain ``diag(1 + sf) R_SB [l]x R_BL [omg_IE_L]x`` (the gyro-bias error's ``l x db`` term, below
1e-6 m/s for a navigation-grade IMU, is neglected).  With all three off the model is the
guide's, bit for bit.  With ``DVL_calib_lin_from_file = 1`` (navlab-calib's second pass) the
scale-factor and misalignment columns take ``v_B`` from :data:`CALIB_LIN_FILE` (the first
pass's smoothed velocity, plus the lever-arm term) instead of the prior's; z and the other
columns are unchanged (docs/marine.md "Why two passes").
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.config.base import Section, assemble_config, key_fields, same_keys
from navlab.core.config.simulator import rate_keys
from navlab.core.errorstate import I_DV, I_EPS, N_NAV, left_jacobian_so3_jit
from navlab.core.kernels import cross3, mattvec3, omg_IE_L_jit, rotvec2R_jit, skew_jit
from navlab.sensors.base import (DEG, AidingSensor, BiasFigures, BiasModel,
                                 interp_at, misalignment_R_SB, scale_and_misalign)
from navlab.sensors.context import NAV_OMG_B, NAV_R_EL, NAV_R_LB, NAV_V_L
from navlab.sensors.dvl_calib import calib_lin_file, calibration_blocks
from navlab.sensors.seabed import SEABED_KEYS, sim_bottom_lock

__all__ = ["DVLSimConfig", "Dvl", "DVL", "DVL_SF", "DVL_MISALIGN", "DVL_LEVER", "CALIB_LIN_FILE",
           "body_velocity_row", "calibrated_velocity_rows", "read_calib_velocity"]

#: the velocity v_EB_B [m/s] (N, 3) per DVL epoch the calibration columns are linearised at
#: with ``DVL_calib_lin_from_file = 1`` (navlab-calib writes it from its first pass's smoothed
#: estimate)
CALIB_LIN_FILE = calib_lin_file("DVL")

_VW = Section("DVL white measurement noise (w_DVL), in B")
_VB = Section("DVL bias (Dv_DVL_bias), first-order Markov, in B")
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
#: the first DVL's calibration blocks (:mod:`navlab.sensors.dvl_calib`): ``DVL_sf``,
#: ``DVL_misalign``, ``DVL_lever``, figures 113-118
DVL_CALIB = calibration_blocks("DVL", (113, 114, 115, 116, 117, 118))
DVL_SF, DVL_MISALIGN, DVL_LEVER = DVL_CALIB.all
_SIM_KNOWN = DVL_CALIB.known

#: ``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values); the
#: scale-factor and misalignment keys are the calibration blocks' (declared once, above)
DVLSimConfig = assemble_config(
    "DVLSimConfig", "DVL_sim.ini", "DVL simulation parameters, read by navlab-sim (E.1.5).",
    "``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values).",
    [_SIM_OWN, DVL_SF.sim_keys, _SIM_CONST, DVL_MISALIGN.sim_keys, _SIM_KNOWN, SEABED_KEYS])


_EW = Section("DVL white measurement noise (w_DVL), in B")
_EB = Section("DVL bias (Dv_DVL_bias), in B")


@numba.njit(cache=True)
def body_velocity_row(R_LB, v_L, i, H, r):
    """Row ``r`` of H for the body velocity component ``i`` (``v_B = R_LB^T exp(-[eps]x)
    (v_L + dv)``): ``H[dv] = R_BL[i]``, ``H[eps] = (R_BL [v_L]x)[i]`` (shared with the NHC)."""
    vx = skew_jit(v_L, np.empty((3, 3)))
    for j in range(3):
        H[r, I_DV + j] = R_LB[j, i]
        s = 0.0
        for k in range(3):
            s += R_LB[k, i] * vx[k, j]
        H[r, I_EPS + j] = s


@numba.njit(cache=True)
def _lever_terms(ctx, l, u, Hu):
    """The lever-arm velocity ``u = omg_EB_B x l`` [m/s] (``omg_EB_B = omg_IB_B - R_BL
    R_EL^T omg_IE_E``: the context's bias-corrected gyro rate minus the Earth rate; the transport
    rate, < 1e-6 rad/s at AUV speeds, is neglected) into ``u``, ``du/deps = [l]x R_BL [w_L]x``
    into ``Hu`` (3, 3), and returns ``[omg_EB_B]x`` (``du/dl``)."""
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    w_L = np.empty(3)
    omg_IE_L_jit(R_EL, w_L)
    w_B = mattvec3(R_LB, w_L, np.zeros(3))
    w = np.empty(3)
    for i in range(3):
        w[i] = ctx[NAV_OMG_B + i] - w_B[i]
    cross3(w, l, u)
    wx = skew_jit(w, np.empty((3, 3)))
    lx = skew_jit(l, np.empty((3, 3)))
    Wx = skew_jit(w_L, np.empty((3, 3)))
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += lx[i, k] * R_LB[m, k] * Wx[m, j]
            Hu[i, j] = s
    return wx


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """DVL model (module docstring): 3 rows; ``offs`` its bias, scale-factor, misalignment and
    lever-arm blocks (``par[0]``: the scale factor's components, 1 or 3; ``par[1] = 1``: the
    calibration columns linearised at the velocity ``val[3:6]`` (plus the lever-arm term)
    instead of the prior's, :func:`calibrated_velocity_rows`)."""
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
    if offs[1] < 0 and offs[2] < 0 and offs[3] < 0:
        for i in range(3):
            zv[r0 + i] = val[i] - vB[i] - (b[o + i] if o >= 0 else 0.0)
        return 3
    ol = offs[3]
    vB0 = vB.copy()
    Hl = np.zeros((3, 3))
    if ol >= 0:                     # the lever arm: v_B + omg_EB_B x l (and its eps terms)
        u = np.empty(3)
        Hu = np.empty((3, 3))
        Hl = _lever_terms(ctx, b[ol:ol + 3], u, Hu)
        for i in range(3):
            vB[i] += u[i]
            for j in range(3):
                H[r0 + i, I_EPS + j] += Hu[i, j]
    vlin = vB
    if par[1] == 1.0:               # the calibration columns at the given velocity (+ lever)
        vlin = np.empty(3)
        for i in range(3):
            vlin[i] = val[3 + i] + vB[i] - vB0[i]
    return calibrated_velocity_rows(vB, vlin, b, offs[1], offs[2], ol, Hl, par[0] == 1.0, val,
                                    b[o:o + 3] if o >= 0 else np.zeros(3), zv, H, r0)


@numba.njit(cache=True)
def calibrated_velocity_rows(vB, vlin, b, os_, om, ol, Hl, one, val, bias, zv, H, r0):
    """Rows ``r0 .. r0+2`` of a body-velocity measurement read through the DVL's calibration
    blocks (module docstring): ``v_m = D S (v_B + omg_EB_B x l) + bias``, ``D = diag(1 + sf)``,
    ``S = R_SB(e) = exp([e]x)^T`` at the estimates in ``b`` (scale factor at ``os_``, one
    component common to the axes when ``one``; misalignment at ``om``; lever arm at ``ol``, its
    Jacobian ``Hl`` (3, 3) of ``omg_EB_B x l``; -1: absent), to first order
    ``d(S v_B) = S dv_B + S [v_B]x J_l(e) de``.  ``vB`` holds the velocity at the DVL (with the
    lever-arm term) and ``H`` the rows of it (navigation columns) on entry; they become ``D S``
    times those, plus the scale-factor, lever-arm and misalignment columns;
    ``zv = val - D S v_B - bias``.  The scale-factor and misalignment columns are taken at
    ``vlin`` (3,) instead of ``vB``: the same array for the extended filter; on navlab-calib's
    second pass the first pass's smoothed velocity, whose error is not correlated with this
    measurement's innovation (the prior estimate's is: the extended filter's columns then bias
    the factor low, docs/marine.md).  Returns 3 (shared by every velocity measurement that
    reads these blocks)."""
    S = np.eye(3)
    if om >= 0:
        Rbs = np.empty((3, 3))
        rotvec2R_jit(b[om:om + 3], Rbs)
        S = Rbs.T.copy()
    su = np.zeros(3)
    sl = np.zeros(3)
    for i in range(3):
        for k in range(3):
            su[i] += S[i, k] * vB[k]
            sl[i] += S[i, k] * vlin[k]
    d = np.ones(3)
    if os_ >= 0:
        for i in range(3):
            d[i] += b[os_] if one else b[os_ + i]
    Hu = H[r0:r0 + 3, 0:N_NAV].copy()
    for i in range(3):
        for j in range(N_NAV):
            s = 0.0
            for k in range(3):
                s += S[i, k] * Hu[k, j]
            H[r0 + i, j] = d[i] * s
        if os_ >= 0:
            H[r0 + i, os_ if one else os_ + i] = sl[i]
        if ol >= 0:
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += S[i, k] * Hl[k, j]
                H[r0 + i, ol + j] = d[i] * s
    if om >= 0:
        J = np.empty((3, 3))
        left_jacobian_so3_jit(b[om:om + 3], J)
        ux = skew_jit(vlin, np.empty((3, 3)))
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    for m in range(3):
                        s += S[i, k] * ux[k, m] * J[m, j]
                H[r0 + i, om + j] = d[i] * s
    for i in range(3):
        zv[r0 + i] = val[i] - d[i] * su[i] - bias[i]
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
    reads = ("DVL", DVL_SF.group, DVL_MISALIGN.group, DVL_LEVER.group)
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
    #: the same keys as DVL_sim.ini's (declared once there), in estimator.ini's sections
    est_keys = (same_keys(_SIM_OWN, white_keys, _EW.title)
                + same_keys(_SIM_OWN, bias.std_keys + bias.T_keys, _EB.title))

    #: its calibration blocks (:mod:`navlab.sensors.dvl_calib`), the model's offsets 1-3
    calib = DVL_CALIB

    def params(self, cfg) -> np.ndarray:
        """``[n, lin]``: the scale-factor block's components (1 or 3) and
        ``<name>_calib_lin_from_file`` (estimator.ini)."""
        return np.array([float(self.calib.sf.for_config(cfg).dim),
                         float(getattr(cfg, f"{self.name}_calib_lin_from_file", 0))])

    def linearisation_values(self, cfg, workdir, tv):
        """With ``<name>_calib_lin_from_file = 1``: the velocities of ``<name>_calib_velocity.txt``
        (:data:`CALIB_LIN_FILE` for the DVL; :func:`read_calib_velocity`), the model's
        ``val[3:6]``; else None."""
        if not int(getattr(cfg, f"{self.name}_calib_lin_from_file", 0)):
            return None
        return read_calib_velocity(workdir, len(tv), cfg, self.name)

    def init_values(self, tv, values, t):
        v, inside = interp_at(tv, values, t)
        return {f"v_EB_B_{a}": float(val) for a, val in zip("xyz", v)}, inside

    def sim_model(self, cfg, depth):
        return cfg.vec("std_w_DVL"), cfg.vec("std_Dv_DVL_bias"), cfg.vec("T_Dv_DVL_bias")

    def sim_errors(self, cfg):
        n = self.name
        return {"std_const": cfg.vec(f"std_Dv_{n}_const"),
                "std_sf": self.calib.sf.sim_model(cfg)[2],
                "std_misalign": self.calib.misalign.sim_model(cfg)[2],
                "known_sf": cfg.vec(f"{n}_sf_known"),
                "known_misalign": cfg.vec(f"{n}_misalign_known_deg") * DEG}

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``v_EB_B_m = diag(1 + sf) R_SB v_EB_B + bias + const + white`` [m/s]."""
        v = scale_and_misalign(np.asarray(truth.v_EB_B[k], float), err.sf,
                               misalignment_R_SB(err.misalign))
        return v + err.total_additive

    def sim_select(self, truth, cfgs):
        """Bottom track only where the DVL has bottom lock (:mod:`navlab.sensors.seabed`)."""
        return sim_bottom_lock(cfgs, truth, self.name)

    def sim_extra_variables(self, err):
        return {self.calib.sf.state: (err.sf, "-"), self.calib.misalign.state: (err.misalign,
                                                                                 "rad")}

    def residual(self, values, state, cfg=None):
        return None if state.v_EB_B is None else values - state.v_EB_B


def read_calib_velocity(workdir, n: int, cfg, name: str = "DVL") -> np.ndarray:
    """The velocities (n, 3) [m/s, v_EB_B] of the DVL ``name``'s ``<name>_calib_velocity.txt``
    (:data:`CALIB_LIN_FILE` for the DVL) in ``workdir`` (a :class:`navlab.core.workdir.Workdir`),
    one row per DVL epoch; a ConfigError at estimator.ini ``cfg``'s key when the file is
    missing, DataFileError when its shape or values are wrong."""
    from navlab.core.errors import DataFileError
    fname = calib_lin_file(name)
    path = workdir.file(fname)
    if path is None:
        raise cfg.error(f"{name}_calib_lin_from_file", f"{fname} is not in {workdir.path} "
                        "(navlab-calib writes it for its second pass)")
    try:
        a = np.loadtxt(path, dtype=float, ndmin=2)
    except ValueError as err:
        raise DataFileError(f"not a table of numbers: {err}", file=path) from None
    if a.shape != (n, 3) or not np.all(np.isfinite(a)):
        raise DataFileError(f"expected {n} rows of 3 finite velocities [m/s] (one per DVL "
                            f"epoch), got an array of shape {a.shape}", file=path)
    return a


DVL = Dvl()
