"""Lever arms, misalignment and known constant errors (guide C.1, E.3 ``preproc.ini``).

Frames: B body (x forward, y starboard, z down) with its origin at the IMU after preproc (the
Estimator's results are given at the IMU); N north-east-down; E NavLab's Earth frame (x to the
North Pole); S a sensor's own (misaligned) axes.  Lever arm of a sensor, in B [m]:
``l = p_Bref_B<sensor>_B - p_Bref_BIMU_B``.

* Misalignment ``<sensor>_roll/pitch/yaw_deg`` are the zyx angles from the true B to the sensor
  axes (from true to error): ``R_BS = zyx2R(yaw, pitch, roll)``; a vector sensor reports
  ``v_S = R_BS^T v_B``.
* Compass: reports heading/roll/pitch of S, ``R_NS = R_NB R_BS``, so ``R_NB = R_NS R_BS^T``.
* posm: the transducer is at ``p_IMU + R_EN R_NB l``; the horizontal fix is moved by
  ``-(R_NB l)`` north/east (exact ECEF conversions, navlab.core.nvector).
* depthm: ``z_sensor = z_IMU + (R_NB l)_z``.
* DVL: ``v_EB_B(IMU) = R_BS diag(1 + sf)^-1 v_S - omg_EB_B x l`` (``sf``: ``DVL_sf_x/y/z``,
  the scale-factor errors along the DVL's own axes, 0 by default) with ``omg_EB_B = omg_IB_B - R_BN omg_IE_N``
  from the gyros (the transport rate, < 1e-6 rad/s for an AUV, is neglected).
* IMU: known constant errors are removed from the increments, ``dtheta - Domg dt``,
  ``dv - Df dt`` (``Df`` in milli g with g = 9.80665 m/s^2).
"""

from __future__ import annotations

import numpy as np

from navlab.core import nvector
from navlab.core.earth import OMEGA_IE
from navlab.core.rotation import R2rotvec, R2zyx, rotvec2R, wrap_2pi, zyx2R

__all__ = ["G0", "lever_arm", "misalignment_R_BS", "compass_R_NB", "R_NB2yaw_north",
           "interpolate_R", "dvl_scale_factor", "compensate_posm", "compensate_depthm", "compensate_DVL",
           "compensate_IMU", "gyro_rate_at", "imu_constant_errors"]

G0 = 9.80665                     # m/s^2 per g (milli g inputs of preproc.ini)
_DEG = np.pi / 180.0
_DEG_PR_H = _DEG / 3600.0


def lever_arm(cfg, sensor: str) -> np.ndarray:
    """(3,) vector from the IMU to ``sensor`` in B [m]: ``p_Bref_B<sensor>_B - p_Bref_BIMU_B``."""
    return cfg.vec(f"p_Bref_B{sensor}_B{{}}") - cfg.vec("p_Bref_BIMU_B{}")


def dvl_scale_factor(cfg, name: str = "DVL") -> np.ndarray:
    """(3,) the DVL ``name``'s scale-factor errors along its own axes, ``<name>_sf_x/y/z`` [-]
    (``DVL_sf_x`` ..., a further DVL's ``DVL2_sf_x`` ...)."""
    return cfg.vec(f"{name}_sf_{{}}")


def misalignment_R_BS(cfg, sensor: str) -> np.ndarray:
    """R_BS (3, 3) from ``<sensor>_roll/pitch/yaw_deg`` (angles from true B to sensor axes)."""
    return zyx2R(getattr(cfg, f"{sensor}_yaw_deg") * _DEG, getattr(cfg, f"{sensor}_pitch_deg") * _DEG,
                 getattr(cfg, f"{sensor}_roll_deg") * _DEG)


def compass_R_NB(heading_deg, roll_deg, pitch_deg, R_BS) -> np.ndarray:
    """R_NB (K, 3, 3) of the vehicle from the compass's heading, roll, pitch [deg] of its own
    axes S and its misalignment R_BS: ``R_NB = zyx2R(heading, pitch, roll) R_BS^T``."""
    R_NS = zyx2R(np.asarray(heading_deg) * _DEG, np.asarray(pitch_deg) * _DEG,
                 np.asarray(roll_deg) * _DEG)
    return R_NS @ np.asarray(R_BS).T


def R_NB2yaw_north(R_NB) -> np.ndarray:
    """Yaw relative north [rad] in [0, 2 pi) of R_NB (..., 3, 3) (guide D.2.5)."""
    yaw, _, _ = R2zyx(R_NB)
    return wrap_2pi(yaw)


def interpolate_R(t_ref, R_ref, t) -> np.ndarray:
    """Rotation matrices at times ``t`` (M,) [s] by geodesic interpolation of ``R_ref`` (K, 3, 3)
    given at increasing ``t_ref`` (K,): ``R_a exp(u log(R_a^T R_b))``; held constant outside."""
    t_ref = np.asarray(t_ref, float)
    t = np.asarray(t, float)
    R_ref = np.asarray(R_ref, float)
    if t_ref.size == 1:
        return np.broadcast_to(R_ref[0], (t.size, 3, 3)).copy()
    j = np.clip(np.searchsorted(t_ref, t, side="right") - 1, 0, t_ref.size - 2)
    u = np.clip((t - t_ref[j]) / (t_ref[j + 1] - t_ref[j]), 0.0, 1.0)
    Ra, Rb = R_ref[j], R_ref[j + 1]
    phi = R2rotvec(np.swapaxes(Ra, -1, -2) @ Rb)
    return Ra @ rotvec2R(phi * u[:, None])


def compensate_posm(n_E_m, R_NB, l, z=None) -> np.ndarray:
    """Horizontal position of the IMU (K, 3) n-vectors from the transducer's ``n_E_m`` (K, 3),
    attitude R_NB (K, 3, 3), lever arm l (3,) [m] in B and the IMU depth ``z`` (K,) [m] (None:
    0; it only scales the shift by (R + h)/R, 5e-4 at 3000 m).  Exact ECEF:
    ``p_IMU = p_EB_E(n_m, z + (R_NB l)_z) - R_EN (R_NB l)``."""
    n = np.asarray(n_E_m, float)
    dp_N = np.asarray(R_NB) @ np.asarray(l, float)
    z = np.zeros(len(n)) if z is None else np.asarray(z, float)
    R_EN = nvector.n_E2R_EN(n)
    p = np.asarray(nvector.n_EB_E2p_EB_E(n, z + dp_N[:, 2]), float)
    p = p - np.einsum("kij,kj->ki", R_EN, dp_N)
    n_out, _ = nvector.p_EB_E2n_EB_E(p)
    return np.asarray(n_out, float)


def compensate_depthm(z_m, R_NB, l) -> np.ndarray:
    """Depth of the IMU (K,) [m] from the depth sensor's ``z_m`` (K,): ``z_m - (R_NB l)_z``."""
    return np.asarray(z_m, float) - np.asarray(R_NB)[:, 2, :] @ np.asarray(l, float)


def compensate_DVL(v_S, R_BS, omg_EB_B, l, sf=None) -> np.ndarray:
    """v_EB_B at the IMU (K, 3) [m/s] from the DVL's ``v_S`` (K, 3) in its axes, misalignment
    R_BS (3, 3), vehicle rate ``omg_EB_B`` (K, 3) [rad/s], lever arm l (3,) [m] and its
    scale-factor errors ``sf`` (3,) [-] along its own axes (None or zeros: none):
    ``R_BS diag(1 + sf)^-1 v_S - omg_EB_B x l``."""
    v_S = np.asarray(v_S, float)
    if sf is not None and np.any(np.asarray(sf) != 0.0):
        v_S = v_S / (1.0 + np.asarray(sf, float))
    v_B = v_S @ np.asarray(R_BS).T
    return v_B - np.cross(np.asarray(omg_EB_B, float), np.asarray(l, float))


def imu_constant_errors(cfg) -> tuple[np.ndarray, np.ndarray]:
    """(Domg [rad/s], Df [m/s^2]) (3,) each from ``Domg_gyro_constant_deg_pr_h_*`` and
    ``Df_acc_constant_mg_*`` of preproc.ini."""
    return (cfg.vec("Domg_gyro_constant_deg_pr_h") * _DEG_PR_H,
            cfg.vec("Df_acc_constant_mg") * 1e-3 * G0)


def _intervals(tv) -> np.ndarray:
    tv = np.asarray(tv, float)
    if tv.size < 2:
        return np.ones_like(tv)
    dt = np.diff(tv)
    return np.concatenate([[np.median(dt)], dt])


def compensate_IMU(tv, dtheta, dv, Domg, Df):
    """IMU increments with known constant errors removed: ``dtheta - Domg dt``, ``dv - Df dt``
    (K, 3) [rad, m/s]; dt = interval ending at each sample (the median for the first)."""
    dt = _intervals(tv)[:, None]
    return (np.asarray(dtheta, float) - dt * np.asarray(Domg, float),
            np.asarray(dv, float) - dt * np.asarray(Df, float))


def gyro_rate_at(tv, dtheta, t) -> np.ndarray:
    """omg_IB_B (M, 3) [rad/s] at times ``t`` from increments over ``(tv[k-1], tv[k]]``: the
    interval mean rate assigned to the interval's midpoint, linearly interpolated."""
    tv = np.asarray(tv, float)
    dt = _intervals(tv)
    mid = tv - 0.5 * dt
    rate = np.asarray(dtheta, float) / dt[:, None]
    return np.column_stack([np.interp(t, mid, rate[:, i]) for i in range(3)])


def earth_rate_B(R_NB, lat: float) -> np.ndarray:
    """omg_IE_B (K, 3) [rad/s] = R_BN [Omega cos lat, 0, -Omega sin lat]."""
    w_N = OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
    return np.einsum("kji,j->ki", np.asarray(R_NB), w_N)
