"""Varying posm quality (guide 5.2.2.2, E.3 "Varying sensor quality") -> ``posm_est_quality.txt``.

Each position measurement comes from one source with its own reported numbers (docs/raw-logs.md):

1. DGPS-HiPAP: ``DGPS_qlty`` and ``HiPAP_qlty`` [m], plus a depth dependent part
   ``d = |z| tan(depth2std_fctr_deg)`` (z the vehicle depth at the fix);
2. own GPS: ``GPS_qlty`` [m];
3. ShipGPS: ``ShipGPS_qlty`` [m].

The reported numbers are standard deviations of independent error sources; each is scaled by its
``*_qlty2std_fctr`` and split into a white part and a coloured part (fractions of the std).
Independent parts add in variance, so for DGPS-HiPAP, per L axis a = x, y (L = N at the start):

``std_w_a^2 = std_w_DGPS_HiPAP_fxd_a^2 + (wht_part_DGPS f_D DGPS_qlty)^2
+ (wht_part_HiPAP f_H HiPAP_qlty)^2 + (wht_part_depth d)^2``

``std_bias_a^2 = std_DGPS_HiPAP_bias_fxd_a^2 + (col_part_DGPS f_D DGPS_qlty)^2
+ (col_part_HiPAP f_H HiPAP_qlty)^2 + (col_part_depth d)^2``, ``T_a = T_Dp_DGPS_HiPAP_bias_a``,

and the same for GPS and ShipGPS with their one number.  The file has one row per measurement:
``std_w_x std_w_y std_bias_x std_bias_y T_x T_y`` [m, m, m, m, s, s] (guide 5.2.2).
"""

from __future__ import annotations

import numpy as np

__all__ = ["SOURCE_NAMES", "STD_FLOOR", "posm_quality_coefficients", "posm_quality"]

SOURCE_NAMES = {1: "DGPS-HiPAP", 2: "GPS", 3: "ShipGPS"}
STD_FLOOR = 1e-3   # m: a white-noise std of zero would make the Kalman update singular


def posm_quality_coefficients(cfg, source: int):
    """Model of one source: (fixed white var (2,), fixed bias var (2,), T (2,) [s],
    white coefficients (m,), bias coefficients (m,)) where the variances are
    ``fixed + sum_j (coef_j q_j)^2`` over the source's m = 3 numbers (DGPS, HiPAP, depth part)
    or 1 number (GPS, ShipGPS)."""
    if source == 1:
        fD, fH = cfg.DGPS_qlty2std_fctr, cfg.HiPAP_qlty2std_fctr
        return (cfg.vec("std_w_DGPS_HiPAP_fxd") ** 2, cfg.vec("std_DGPS_HiPAP_bias_fxd") ** 2,
                cfg.vec("T_Dp_DGPS_HiPAP_bias"),
                np.array([cfg.wht_part_DGPS * fD, cfg.wht_part_HiPAP * fH, cfg.wht_part_depth]),
                np.array([cfg.col_part_DGPS * fD, cfg.col_part_HiPAP * fH, cfg.col_part_depth]))
    name = {2: "GPS", 3: "ShipGPS"}[source]
    f = getattr(cfg, f"{name}_qlty2std_fctr")
    return (cfg.vec(f"std_w_{name}_fxd") ** 2, cfg.vec(f"std_{name}_bias_fxd") ** 2,
            cfg.vec(f"T_Dp_{name}_bias"), np.array([getattr(cfg, f"wht_part_{name}") * f]),
            np.array([getattr(cfg, f"col_part_{name}") * f]))


def posm_quality(cfg, source, qlty1, qlty2, depth):
    """Per-measurement posm quality (module docstring).

    source (K,) 1/2/3; qlty1 (K,) DGPS_qlty / GPS_qlty / ShipGPS_qlty [m]; qlty2 (K,) HiPAP_qlty
    [m] (source 1 only); depth (K,) vehicle depth [m].  Returns (std_w (K, 2), std_bias (K, 2),
    T (K, 2)) [m, m, s] with std_w at least :data:`STD_FLOOR`.
    """
    source = np.asarray(source).astype(int)
    q1 = np.asarray(qlty1, float)
    q2 = np.asarray(qlty2, float)
    K = source.size
    std_w, std_b, T = np.zeros((K, 2)), np.zeros((K, 2)), np.zeros((K, 2))
    d = np.abs(np.asarray(depth, float)) * np.tan(np.deg2rad(cfg.depth2std_fctr_deg))
    for s in (1, 2, 3):
        m = source == s
        if not m.any():
            continue
        fw, fb, Ts, cw, cb = posm_quality_coefficients(cfg, s)
        q = np.column_stack([q1[m], q2[m], d[m]]) if s == 1 else q1[m][:, None]
        vw = fw[None, :] + ((q * cw) ** 2).sum(axis=1)[:, None]
        vb = fb[None, :] + ((q * cb) ** 2).sum(axis=1)[:, None]
        std_w[m] = np.sqrt(vw)
        std_b[m] = np.sqrt(vb)
        T[m] = Ts
    unknown = ~np.isin(source, (1, 2, 3))
    if unknown.any():
        raise ValueError(f"unknown position source {source[unknown][0]} (1, 2 or 3)")
    return np.maximum(std_w, STD_FLOOR), std_b, T
