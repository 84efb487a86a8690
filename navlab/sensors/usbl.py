"""USBL: acoustic position fixes from a surface vessel (ultra-short baseline), posm-like.

Files (docs/data-files.md, docs/marine.md "Acoustic ranges"): ``data/USBL_tv.txt`` (times [s]),
``data/sav_n_E_USBL_m.txt`` (N, 5): the n-vector of the fix (x, y, z in E) and the latitude and
longitude [rad] of the vessel's USBL transducer at that time (from the vessel's own GNSS and
attitude, as the USBL system reports them).

Model: as posm's (docs/estimator.md section 3): ``z = dp_xy(n_m) - b``, the exact horizontal
difference of the fix from the computed position along L x/y, ``H = [I2 0 ... | I2 (USBL
bias)]``; the bias a first-order Markov process per L axis.  A USBL measures a direction and a
range, so its error grows with the slant range ``s``: the white-noise std of each axis is
``std_w_USBL_m + std_w_USBL_rel * s``, ``s = sqrt(d_h^2 + (z_c - z_v)^2)`` with ``d_h`` the
horizontal distance from the vessel's transducer to the fix (computed when the file is read),
``z_c`` the computed depth and ``z_v`` = ``USBL_vessel_depth_m`` (the transducer's depth below
the surface).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.core.config.base import IniConfig, Section, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.errors import DataFileError
from navlab.core.errorstate import I_DP, dp_xy_from_n_jit
from navlab.core.geo import p_AB_N
from navlab.sensors.base import AidingSensor, BiasFigures, BiasModel, SimPlan
from navlab.sensors.context import NAV_R_EL, NAV_Z

__all__ = ["UsblSimConfig", "Usbl", "USBL"]

_AXES = ("north (L x)", "east (L y)")
_SW = Section("USBL white fix noise (w_USBL), per L axis: std = std_w_USBL_m + std_w_USBL_rel * "
              "slant range")
_SB = Section("USBL bias (Dp_USBL_bias), first-order Markov, in L")
_SV = Section("USBL vessel")
_USBL_tv, _USBL_h = rate_keys("USBL", 5)


@dataclass(kw_only=True)
class UsblSimConfig(IniConfig):
    """``USBL_sim.ini``: USBL fix rate, error model and the vessel's position."""

    FILENAME = "USBL_sim.ini"
    DESCRIPTION = "USBL position fix simulation parameters, read by navlab-sim (navlab extension)."

    USBL_tv_from_file: int = _USBL_tv
    h_USBL: float = _USBL_h
    std_w_USBL_m: float = _SW.key("m", "white noise std per axis, constant part", "std",
                                  default=0.5, ext=True)
    std_w_USBL_rel: float = _SW.key("-", "white noise std per axis per metre of slant range",
                                    "std", default=0.003, ext=True)
    std_Dp_USBL_bias_x: float = _SB.key("m", "bias std, L x", "std", default=0.3, ext=True)
    std_Dp_USBL_bias_y: float = _SB.key("m", "bias std, L y", "std", default=0.3, ext=True)
    T_Dp_USBL_bias_x: float = _SB.key("s", "bias time constant, L x", "T", default=300.0,
                                      ext=True)
    T_Dp_USBL_bias_y: float = _SB.key("s", "bias time constant, L y", "T", default=300.0,
                                      ext=True)
    std_Dp_USBL_const_x: float = _SB.key("m", "random constant error std, L x", "std",
                                         default=0.0, ext=True)
    std_Dp_USBL_const_y: float = _SB.key("m", "random constant error std, L y", "std",
                                         default=0.0, ext=True)
    USBL_vessel_depth_m: float = _SV.key("m", "depth of the vessel's USBL transducer",
                                         default=3.0, ext=True)
    USBL_vessel_north_m: float = _SV.key("m", "the vessel's position north of the vehicle",
                                         default=0.0, ext=True)
    USBL_vessel_east_m: float = _SV.key("m", "the vessel's position east of the vehicle",
                                        default=0.0, ext=True)
    USBL_dropout_prob: float = _SV.key("-", "probability that a fix is lost", "fraction",
                                       default=0.0, ext=True)


_EW = Section("USBL white fix noise (w_USBL): std = std_w_USBL_m + std_w_USBL_rel * slant range")
_EB = Section("USBL bias (Dp_USBL_bias), in L")
_EV = Section("USBL vessel")


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """USBL model (module docstring): 2 rows."""
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    dp = dp_xy_from_n_jit(R_EL, ctx[NAV_Z], val[0:3])
    dz = ctx[NAV_Z] - par[1]
    s = math.sqrt(val[3] * val[3] + dz * dz)
    ob = offs[0]            # the USBL bias block (the sensor's own block)
    for i in range(2):
        sd = sw[i] + par[0] * s
        R[r0 + i, r0 + i] = sd * sd
        H[r0 + i, I_DP + i] = 1.0
        zv[r0 + i] = dp[i]
        if ob >= 0:
            zv[r0 + i] -= b[ob + i]
            H[r0 + i, ob + i] = 1.0
    return 2


class Usbl(AidingSensor):
    """The USBL definition (module docstring)."""

    name = "USBL"
    title = "USBL position fix"
    dim = 2
    unit = "m"
    axes = _AXES
    display_unit = "m"
    innov_figure = 80
    tv_file = "USBL_tv.txt"
    value_file = "sav_n_E_USBL_m.txt"
    value_cols = 5
    value_unit = "-, rad"
    white_keys = ("std_w_USBL_m", "std_w_USBL_m")
    bias = BiasModel("USBL", "Dp_USBL_bias", _AXES, ("x", "y"), "m", "m", 1.0,
                     ("std_Dp_USBL_bias_x", "std_Dp_USBL_bias_y"),
                     ("T_Dp_USBL_bias_x", "T_Dp_USBL_bias_y"), BiasFigures(51, 52, 69, 70),
                     white_keys=("std_w_USBL_m", "std_w_USBL_m"), sim_tv="USBL_tv")
    sim_config = UsblSimConfig
    state_fields = ("n_E",)
    init_rows = (0, 1)
    available_meaning = "simulate USBL position fixes from a surface vessel (0 or 1)"
    init_meaning = "USBL gave the initial position (0 or 1)"
    sim_white = "w_USBL"
    optional_keys = True
    menu_late = True
    availability = "usbl"
    model = _model
    est_keys = key_fields(
        std_w_USBL_m=_EW.key("m", "white noise std per axis, constant part (USBL_est_quality.txt "
                             "overrides)", "std", default=1.0, ext=True),
        std_w_USBL_rel=_EW.key("-", "white noise std per axis per metre of slant range", "std",
                               default=0.005, ext=True),
        std_Dp_USBL_bias_x=_EB.key("m", "bias std, L x", "std", default=0.5, ext=True),
        std_Dp_USBL_bias_y=_EB.key("m", "bias std, L y", "std", default=0.5, ext=True),
        T_Dp_USBL_bias_x=_EB.key("s", "bias time constant, L x", "T", default=300.0, ext=True),
        T_Dp_USBL_bias_y=_EB.key("s", "bias time constant, L y", "T", default=300.0, ext=True),
        USBL_vessel_depth_m=_EV.key("m", "depth of the vessel's USBL transducer", default=3.0,
                                    ext=True),
    )

    def params(self, cfg):
        """``[std_w_USBL_rel, USBL_vessel_depth_m]``."""
        return np.array([cfg.std_w_USBL_rel, cfg.USBL_vessel_depth_m], float)

    def read_values(self, values, path):
        """``[n_m (3), d_h [m]]`` (N, 4): the fix's n-vector (checked of unit length, 1e-6, and
        normalised) and its horizontal distance from the vessel's transducer (exact, WGS-84);
        DataFileError naming file and line for a bad n-vector or vessel latitude."""
        from navlab.core.nvector import lat_long2n_E
        v = np.asarray(values, float).reshape(-1, 5)
        nrm = np.linalg.norm(v[:, 0:3], axis=1)
        bad = np.flatnonzero(np.abs(nrm - 1.0) > 1e-6)
        if bad.size:
            raise DataFileError(f"fix n-vector of length {nrm[bad[0]]:.9g} (must be 1) in row "
                                f"{bad[0] + 1}", file=path, line=int(bad[0]) + 1)
        bad = np.flatnonzero(np.abs(v[:, 3]) > math.pi / 2 + 1e-12)
        if bad.size:
            raise DataFileError(f"vessel latitude {v[bad[0], 3]:.6g} rad outside [-pi/2, pi/2] "
                                "(a file in degrees?)", file=path, line=int(bad[0]) + 1)
        n_m = v[:, 0:3] / nrm[:, None]
        n_v = np.asarray(lat_long2n_E(v[:, 3], v[:, 4]), float).reshape(-1, 3)
        d_h = np.hypot(*p_AB_N(n_v, n_m, 0.0, 0.0)[:, :2].T)
        return np.column_stack([n_m, d_h])

    def init_values(self, tv, values, t):
        """Latitude and longitude [deg] of the interpolated fix."""
        from navlab.sensors.base import interp_at
        n, inside = interp_at(tv, np.asarray(values, float).reshape(len(tv), -1)[:, 0:3], t)
        n = n / np.linalg.norm(n)
        lat = math.atan2(n[0], math.hypot(n[1], n[2]))
        lon = math.atan2(n[1], -n[2])
        return {"Latitude_deg": math.degrees(lat), "Longitude_deg": math.degrees(lon)}, inside

    # ---- simulator -------------------------------------------------------------------------
    def sim_model(self, cfg, depth):
        return ([cfg.std_w_USBL_m] * 2, cfg.vec("std_Dp_USBL_bias"), cfg.vec("T_Dp_USBL_bias"))

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec("std_Dp_USBL_const")}

    def sim_plan(self, workdir, cfg, truth, rng):
        """Fixes at every epoch but those lost (``USBL_dropout_prob``: K uniforms drawn); the
        vessel at ``USBL_vessel_north_m``/``_east_m`` of the vehicle, its transducer at
        ``USBL_vessel_depth_m``; white-noise std ``std_w_USBL_m + std_w_USBL_rel * s`` with the
        true slant range s."""
        from navlab.core.nvector import n_E2lat_long, n_E2R_EN, n_EB_E2p_EB_E, p_EB_E2n_EB_E
        K = len(truth.t)
        rows = np.flatnonzero(rng.random(K) >= cfg.USBL_dropout_prob)
        n = np.asarray(truth.n_EB_E, float)[rows]
        z = np.asarray(truth.z, float)[rows]
        R_EN = np.asarray(n_E2R_EN(n), float).reshape(-1, 3, 3)
        off = np.array([cfg.USBL_vessel_north_m, cfg.USBL_vessel_east_m])
        p_v = np.asarray(n_EB_E2p_EB_E(n, np.full(len(rows), cfg.USBL_vessel_depth_m)), float) \
            + R_EN[:, :, :2] @ off
        p = np.asarray(n_EB_E2p_EB_E(n, z), float)
        s = np.linalg.norm(p - p_v, axis=1)
        n_v, _ = p_EB_E2n_EB_E(p_v)
        lat_v, lon_v = n_E2lat_long(np.asarray(n_v, float))
        std_w = (cfg.std_w_USBL_m + cfg.std_w_USBL_rel * s)[:, None] * np.ones((1, 2))

        def measure(truth_rows, err, rng_m):
            dp = np.einsum("kij,kj->ki", np.asarray(truth_rows.R_EL, float)[:, :, :2],
                           err.total_additive)
            n_m, _ = p_EB_E2n_EB_E(p + dp)
            err.extra["rho_USBL_true"] = (s, "m")
            return np.column_stack([np.asarray(n_m, float), lat_v, lon_v])
        return SimPlan(rows=rows, std_w=std_w, measure=measure)

    def sim_extra_variables(self, err):
        return dict(getattr(err, "extra", {}) or {})

    def residual(self, values, state, cfg=None):
        """North/east [m] of the fix from the state's position (in N at the state)."""
        if state.n_E is None:
            return None
        v = np.asarray(values, float).reshape(len(state.n_E), -1)
        n_m = v[:, 0:3] / np.linalg.norm(v[:, 0:3], axis=1)[:, None]
        return p_AB_N(state.n_E, n_m, 0.0, 0.0)[:, :2]


USBL = Usbl()
