"""The estimator's results as store variables (docs/results.md): navigation states, bias
estimates, physical standard deviations and the KF models, under the guide's names.
"""

from __future__ import annotations

import numba
import numpy as np

from navlab.core.errorstate import (DP, DV, EPS, I_DP, N_NAV, transport_matrix,
                                    wander_and_tanlat)
from navlab.estimator import naveq
from navlab.sensors import registry

__all__ = ["physical_stds", "STD_UNITS", "nav_vars", "bias_vars", "std_vars", "models_meta",
           "innovation_vars", "cov_block_vars", "rejected_vars"]


def _geometry(R_EL, z):
    """Per epoch: wander azimuth alpha (N,), tan(lat) (N,), transport matrix C (N,2,2)."""
    N = R_EL.shape[0]
    alpha = np.empty(N)
    tl = np.empty(N)
    C = np.empty((N, 2, 2))
    _geometry_steps(np.ascontiguousarray(R_EL, dtype=np.float64),
                    np.ascontiguousarray(z, dtype=np.float64), alpha, tl, C)
    return alpha, tl, C


@numba.njit(cache=True)
def _geometry_steps(R_EL, z, alpha, tl, C):
    """:func:`_geometry`'s loop, compiled: the same functions per epoch (R_EL (N, 3, 3) [-],
    z (N,) [m]; alpha, tl, C filled)."""
    c = np.zeros((2, 2))
    for k in range(R_EL.shape[0]):
        R = R_EL[k]
        a, t = wander_and_tanlat(R)
        alpha[k] = a
        tl[k] = t
        transport_matrix(R, z[k], c)
        for i in range(2):
            for j in range(2):
                C[k, i, j] = c[i, j]


#: KF steps per block of :func:`physical_stds` (bounded temporaries, released history pages)
STD_BLOCK = 8192


def physical_stds(P, R_EL, z, R_LB, v_L, roll, pitch, yaw, layout, release=None) -> dict:
    """Standard deviations with physical names from the error covariances P (N, n, n).

    Computed in blocks of STD_BLOCK steps (every value depends on its own step only);
    ``release(k0, k1)`` is called after each block (a memory-mapped history's pages).

    north/east [m] (L x/y rotated by the wander azimuth), z [m], roll/pitch/yaw [rad] (yaw
    relative north; Jacobian of the zyx Euler angles to the attitude error relative to the true
    north frame, which includes the rotation of north by the position error), v_EB_B [m/s]
    (dv_B = R_BL dv_L + R_BL [v_L]x eps), the raw states dp_L, dv_L, eps_L, and every bias.
    """
    N = P.shape[0]
    out = None
    for k0 in range(0, max(N, 1), STD_BLOCK):
        k1 = min(N, k0 + STD_BLOCK)
        part = _physical_stds(np.asarray(P[k0:k1]), R_EL[k0:k1], z[k0:k1], R_LB[k0:k1],
                              v_L[k0:k1], roll[k0:k1], pitch[k0:k1], yaw[k0:k1], layout)
        if out is None:
            out = {k: np.empty((N,) + a.shape[1:]) for k, a in part.items()}
        for k, a in part.items():
            out[k][k0:k1] = a
        if release is not None:
            release(k0, k1)
    return out


def _physical_stds(P, R_EL, z, R_LB, v_L, roll, pitch, yaw, layout) -> dict:
    """:func:`physical_stds` of one block."""
    N = P.shape[0]
    alpha, tl, C = _geometry(R_EL, z)
    ca, sa = np.cos(alpha), np.sin(alpha)
    Rz = np.zeros((N, 3, 3))
    Rz[:, 0, 0] = ca; Rz[:, 0, 1] = -sa; Rz[:, 1, 0] = sa; Rz[:, 1, 1] = ca; Rz[:, 2, 2] = 1.0
    Pn = P[:, :N_NAV, :N_NAV]
    G = np.zeros((N, 6, 9))           # rows: north, east, roll, pitch, yaw, (spare)
    G[:, 0:2, I_DP:I_DP + 2] = Rz[:, 0:2, 0:2]
    # Euler-angle Jacobian: omega_N = W [droll, dpitch, dyaw]
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    W = np.zeros((N, 3, 3))
    W[:, 0, 0] = cy * cp; W[:, 0, 1] = -sy
    W[:, 1, 0] = sy * cp; W[:, 1, 1] = cy
    W[:, 2, 0] = -sp; W[:, 2, 2] = 1.0
    with np.errstate(all="ignore"):
        J = np.linalg.inv(W)
    C3 = np.zeros((N, 3, 2))
    C3[:, 0:2, :] = C
    dbeta = np.einsum("nij,njk->nik", Rz, C3)
    dbeta[:, 2, :] -= tl[:, None] * dbeta[:, 0, :]
    G[:, 2:5, EPS] = np.einsum("nij,njk->nik", J, Rz)
    G[:, 2:5, I_DP:I_DP + 2] = -np.einsum("nij,njk->nik", J, dbeta)
    var = np.einsum("nij,njk,nik->ni", G, Pn, G)
    Hv = np.zeros((N, 3, 9))
    R_BL = np.transpose(R_LB, (0, 2, 1))
    Hv[:, :, DV] = R_BL
    vx = np.zeros((N, 3, 3))
    vx[:, 0, 1] = -v_L[:, 2]; vx[:, 0, 2] = v_L[:, 1]; vx[:, 1, 0] = v_L[:, 2]
    vx[:, 1, 2] = -v_L[:, 0]; vx[:, 2, 0] = -v_L[:, 1]; vx[:, 2, 1] = v_L[:, 0]
    Hv[:, :, EPS] = np.einsum("nij,njk->nik", R_BL, vx)
    var_v = np.einsum("nij,njk,nik->ni", Hv, Pn, Hv)
    d = np.sqrt(np.maximum(np.einsum("nii->ni", P), 0.0))
    sq = lambda a: np.sqrt(np.maximum(a, 0.0))
    out = {"north": sq(var[:, 0]), "east": sq(var[:, 1]), "z": d[:, I_DP + 2],
           "roll": sq(var[:, 2]), "pitch": sq(var[:, 3]), "yaw": sq(var[:, 4]), "v_EB_B": sq(var_v),
           "dp_L": d[:, DP], "dv_L": d[:, DV], "eps_L": d[:, EPS]}
    for blk in layout.bias_blocks:
        a = d[:, blk.slice]
        out[blk.bias.state] = a[:, 0] if a.shape[1] == 1 else a
    return out


STD_UNITS = {"north": "m", "east": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad",
             "v_EB_B": "m/s", "dp_L": "m", "dv_L": "m/s", "eps_L": "rad"}


def nav_vars(src, R_EL, z, R_LB, v_L, V, U):
    """``sav_<quantity>_<src>`` of the navigation states (naveq.nav_outputs) into V, U; returns
    the outputs."""
    o = naveq.nav_outputs(R_EL, z, R_LB, v_L)
    for key, unit in (("n_E", ""), ("z", "m"), ("lat", "rad"), ("long", "rad"), ("roll", "rad"),
                      ("pitch", "rad"), ("yaw", "rad"), ("v_EB_B", "m/s"),
                      ("wander_azimuth", "rad")):
        V[f"sav_{key}_{src}"] = o[key]
        U[f"sav_{key}_{src}"] = unit
    return o


def bias_vars(src, b, layout, V, U):
    """``sav_<bias state>_<src>`` of every bias block into V (and units into U) from the bias
    estimates b (N, n - N_NAV)."""
    for blk in layout.bias_blocks:
        a = b[:, layout.bias_slice(blk.name)]
        name = f"sav_{blk.bias.state}_{src}"
        V[name] = a[:, 0] if a.shape[1] == 1 else a
        U[name] = blk.unit


def std_vars(src, stds, layout, V, U):
    """``sav_std_<name>_<src>`` of every std history of :func:`physical_stds` into V, U."""
    units = dict(STD_UNITS)
    units.update({blk.bias.state: blk.unit for blk in layout.bias_blocks})
    for k, a in stds.items():
        name = f"sav_std_{k}_{src}"
        V[name] = a
        U[name] = units.get(k, "")


def cov_block_vars(src, P, V, U, release=None):
    """``sav_P_pos_<src>`` and ``sav_P_att_<src>`` into V (and units into U): the (N, 3, 3)
    covariance blocks of the position (dp_L, m^2) and attitude (eps_L, rad^2) error states of
    P (N, n, n), for NEES (:mod:`navlab.batch.metrics`).

    Copied in blocks of STD_BLOCK steps; ``release(k0, k1)`` is called after each block (a
    memory-mapped history's pages, as in :func:`physical_stds`), so a history on disk is never
    in memory whole."""
    N = P.shape[0]
    blocks = [(name, sl, unit, np.empty((N, 3, 3), dtype=P.dtype))
              for name, sl, unit in (("pos", DP, "m^2"), ("att", EPS, "rad^2"))]
    for k0 in range(0, N, STD_BLOCK):
        k1 = min(N, k0 + STD_BLOCK)
        part = np.asarray(P[k0:k1])
        for _, sl, _, out in blocks:
            out[k0:k1] = part[:, sl, sl]
        if release is not None:
            release(k0, k1)
    for name, _, unit, out in blocks:
        V[f"sav_P_{name}_{src}"] = out
        U[f"sav_P_{name}_{src}"] = unit


def _varies(a) -> bool:
    """True when a model history (N, k) is not the same in every row (T = inf is constant)."""
    a = np.asarray(a)
    return bool(a.shape[0] and (a != a[:1]).any())


def models_meta(inp, fr, V, U):
    """The KF models for the store's meta (the plot menu's summary and QC figures): the IMU white
    noise, every pseudo-measurement's keys, per bias block its std and T (or ``"varying"`` with
    the histories ``sav_model_std_<state>``, ``sav_model_T_<state>``), per aiding sensor its
    white-noise std (or ``"varying"`` with ``sav_model_std_w_<sensor>``)."""
    lay = inp.layout
    models = {"pd_mn_gyro": inp.pd_gyro.tolist(), "pd_mn_acc": inp.pd_acc.tolist()}
    if getattr(inp, "pd_acc_per_speed", 0.0):
        models["pd_mn_acc_per_speed"] = float(inp.pd_acc_per_speed)
    for m in registry.pseudo_measurements():
        for key, _, _ in m.est_keys:
            models[key] = getattr(inp.cfg, key)
    for blk in lay.bias_blocks:
        g = blk.name
        sl = lay.bias_slice(g)
        name = blk.bias.state
        varies = fr is not None and (_varies(fr.bias_std_model[:, sl])
                                     or _varies(fr.bias_T_model[:, sl]))
        if varies:
            models[name] = {"std": "varying", "T": "varying"}
            V[f"sav_model_std_{name}"] = fr.bias_std_model[:, sl]
            V[f"sav_model_T_{name}"] = fr.bias_T_model[:, sl]
            U[f"sav_model_std_{name}"] = blk.unit
            U[f"sav_model_T_{name}"] = "s"
        else:
            models[name] = {"std": inp.bias_std[sl].tolist(), "T": inp.bias_T[sl].tolist()}
    for s, ser in inp.series.items():
        if ser.quality_varies or _varies(ser.std_w):
            models[f"std_w_{s}"] = "varying"
            V[f"sav_model_std_w_{s}"] = ser.std_w
            U[f"sav_model_std_w_{s}"] = registry.get(s).unit
        else:
            models[f"std_w_{s}"] = ser.std_w[0].tolist()
    return models


def innovation_vars(innov: dict, V, U):
    """``<s>_innov_tv``, ``sav_innov_<s>`` (measurement unit), ``sav_innov_std_<s>``
    (standardized, dimensionless), ``sav_innov_sigma_<s>`` (predicted std ``sqrt(S_rr)``,
    measurement unit) and ``sav_innov_rsigma_<s>`` (the measurement noise std ``sqrt(R_rr)``
    used, measurement unit; when the record has it) of every measurement processed."""
    for s, a in innov.items():
        unit = registry.get(s).unit
        V[f"{s}_innov_tv"] = a[0]
        V[f"sav_innov_{s}"] = a[1]
        V[f"sav_innov_std_{s}"] = a[2]
        V[f"sav_innov_sigma_{s}"] = a[3]
        U[f"{s}_innov_tv"] = "s"
        U[f"sav_innov_{s}"] = unit
        U[f"sav_innov_std_{s}"] = ""
        U[f"sav_innov_sigma_{s}"] = unit
        if len(a) > 4:
            V[f"sav_innov_rsigma_{s}"] = a[4]
            U[f"sav_innov_rsigma_{s}"] = unit


def rejected_vars(rejected: dict, V, U):
    """For every measurement with an innovation gate: ``<s>_innov_rejected_tv``,
    ``sav_innov_rejected_<s>`` (measurement unit), ``sav_innov_std_rejected_<s>``
    (standardized), ``sav_innov_sigma_rejected_<s>`` (predicted std) and
    ``sav_innov_d2_rejected_<s>`` (normalised innovation squared) of the events the gate
    rejected, at the prior (empty when none was)."""
    for s, (tt, nu, nus, sig, d2) in rejected.items():
        unit = registry.get(s).unit
        for name, a, u in ((f"{s}_innov_rejected_tv", tt, "s"),
                           (f"sav_innov_rejected_{s}", nu, unit),
                           (f"sav_innov_std_rejected_{s}", nus, ""),
                           (f"sav_innov_sigma_rejected_{s}", sig, unit),
                           (f"sav_innov_d2_rejected_{s}", d2, "")):
            V[name] = a
            U[name] = u
