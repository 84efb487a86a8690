"""navlab-calib and the DVL lever-arm block (docs/marine.md "Calibration (navlab-calib)")."""

from __future__ import annotations

import numpy as np

from navlab.core.rotation import rotvec2R, zyx2R
from navlab.sensors.context import MAX_READS, NAV_N, NAV_OMG_B, NAV_R_EL, NAV_R_LB, NAV_V_L
from navlab.sensors.dvl import DVL


def _ctx(R_EL, R_LB, v_L, omg_B):
    c = np.zeros(NAV_N)
    c[NAV_R_EL:NAV_R_EL + 9] = R_EL.ravel()
    c[NAV_R_LB:NAV_R_LB + 9] = R_LB.ravel()
    c[NAV_V_L:NAV_V_L + 3] = v_L
    c[NAV_OMG_B:NAV_OMG_B + 3] = omg_B
    return c


def _h(model, ctx, b, offs, n, par):
    """The model's prediction h = val - zv at val = 0, and its H."""
    zv, H, R = np.zeros(3), np.zeros((3, n)), np.zeros((3, 3))
    model(ctx, np.zeros(4), np.full(4, 0.01), par, offs, b, zv, H, R, 0)
    return -zv, H


def test_dvl_lever_arm_H_matches_finite_differences():
    """H of the calibrated DVL model (bias, 3 scale factors, misalignment, lever arm) against
    central differences of its own prediction: the blocks additively, dv as v_L + dv, eps as
    R_LB -> exp([eps]x) R_LB (the convention of body_velocity_row)."""
    rng = np.random.default_rng(4)
    model = DVL.compiled_model()
    o_bias, o_sf, o_mis, o_lev = 9, 12, 15, 18
    n = 21
    offs = np.full(MAX_READS, -1, np.int64)
    offs[:4] = (o_bias, o_sf, o_mis, o_lev)
    b = np.zeros(n)
    b[o_bias:o_bias + 3] = [0.01, -0.02, 0.005]
    b[o_sf:o_sf + 3] = [0.004, -0.003, 0.002]
    b[o_mis:o_mis + 3] = np.radians([0.5, 0.3, 1.0])
    b[o_lev:o_lev + 3] = [-2.0, 0.1, 0.4]
    R_EL = zyx2R(0.3, -1.0, 0.2)
    R_LB = zyx2R(1.1, 0.05, -0.03)
    v_L = np.array([1.2, -0.8, 0.1])
    omg_B = np.array([0.02, -0.03, 0.15])
    par = np.zeros(8)
    par[0] = 3.0
    ctx = _ctx(R_EL, R_LB, v_L, omg_B)
    h0, H = _h(model, ctx, b, offs, n, par)
    Hfd = np.zeros((3, n))
    d = 1e-6
    for j in range(n):
        hs = []
        for s in (1.0, -1.0):
            if 3 <= j < 6:                     # dv
                dv = np.zeros(3); dv[j - 3] = s * d
                hs.append(_h(model, _ctx(R_EL, R_LB, v_L + dv, omg_B), b, offs, n, par)[0])
            elif 6 <= j < 9:                   # eps
                e = np.zeros(3); e[j - 6] = s * d
                hs.append(_h(model, _ctx(R_EL, rotvec2R(e) @ R_LB, v_L, omg_B), b, offs, n,
                             par)[0])
            elif j >= 9:
                bb = b.copy(); bb[j] += s * d
                hs.append(_h(model, ctx, bb, offs, n, par)[0])
            else:
                hs.append(h0)
        Hfd[:, j] = (hs[0] - hs[1]) / (2 * d)
    np.testing.assert_allclose(H[:, 3:], Hfd[:, 3:], rtol=1e-6, atol=1e-9)
    # the lever arm's own columns are D S [omg_EB_B]x, not zero, and its eps terms are there
    assert np.abs(H[:, o_lev:o_lev + 3]).max() > 0.1
    offs2 = offs.copy(); offs2[3] = -1
    _, H2 = _h(model, ctx, b, offs2, n, par)
    assert np.abs(H[:, 6:9] - H2[:, 6:9]).max() > 0           # Earth-rate term of the lever


def test_dvl_model_without_calibration_blocks_is_the_guides():
    """Every calibration block absent: z = v_m - b - R_BL v_L exactly, H as body_velocity_row."""
    model = DVL.compiled_model()
    offs = np.full(MAX_READS, -1, np.int64)
    offs[0] = 9
    b = np.zeros(12); b[9:12] = [0.01, 0.02, -0.03]
    R_LB = zyx2R(0.4, 0.1, 0.2)
    v_L = np.array([1.0, 2.0, 0.5])
    ctx = _ctx(np.eye(3), R_LB, v_L, np.array([0.1, 0.2, 0.3]))
    h, H = _h(model, ctx, b, offs, 12, np.zeros(8))
    np.testing.assert_allclose(h, R_LB.T @ v_L + b[9:12], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(H[:, 9:12], np.eye(3))
