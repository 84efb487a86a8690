"""DVL water track (navlab extension): the velocity of the vehicle relative to the water, in B.

Measured: ``sav_v_WB_B_<name>_m`` (N, 3) [m/s], ``v_WB_B`` (W: the water, moving over ground
with the ocean current) at ``<name>_tv`` (lever arm compensated by preproc, as the bottom
track).  The definition is one class, :class:`DvlWaterTrack`; each instance
(:func:`water_track_sensor`) has its own name, files, ini keys (``std_w_<name>_x`` ...,
``<name>_sim.ini``), quality files and figures.  ``DVLwt`` (the water track of the DVL) is
registered; a second DVL's water track is ``water_track_sensor("DVL2wt", ...)``.

Model (docs/marine.md "Water track and current").  With the current ``c_N = (c_north, c_east,
0)`` [m/s] in north-east-down and ``R_NL = Rz(alpha)`` (alpha the wander azimuth), the water
velocity in L is ``c_L = R_NL^T c_N`` and

    z = v_m - b - R_BL (v_L - c_L),
    H = [0 | R_BL | R_BL [v_L - c_L]x | ... | b: I3 | c: -R_BL R_NL^T[:, 0:2]]

(the navigation columns those of the bottom track with the water-relative velocity; the
position error's rotation of N relative to L, ~|c| / R_Earth per metre, is left out).  The bias
``b`` (``Dv_<name>_bias``) is a first-order Markov process per body axis; the current ``c`` is
the environment block :data:`navlab.sensors.current.CURRENT` (``estimate_current = 1``).  A
run with water track and the current block off treats water track as velocity over ground; the
estimator warns.

Simulated: ``v_WB_B_m = R_BL (v_EB_L - c_L) + bias + const + white`` with the simulated current
(``simulate_current = 1``; none otherwise) at the epochs where the bottom-tracking DVL
``bottom`` has no bottom lock (:func:`navlab.sensors.seabed.sim_bottom_lock` with the DVL ``seabed``'s
keys; everywhere when no seabed is modelled).
"""

from __future__ import annotations

import math

import numpy as np

from navlab.core.datafiles import Limit
from navlab.core.errorstate import wander_and_tanlat
from navlab.sensors.base import AidingSensor
from navlab.sensors.context import NAV_R_EL, NAV_R_LB, NAV_V_L
from navlab.sensors.current import CURRENT
from navlab.sensors.dvl import body_velocity_row
from navlab.sensors.dvl_keys import velocity_keys
from navlab.sensors.seabed import own_range, sim_bottom_lock

__all__ = ["DvlWaterTrack", "water_track_sensor", "water_velocity_L", "DVLWT"]


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """Water-track model (module docstring): 3 rows; ``offs`` its bias and the current."""
    o = offs[0]
    oc = offs[1]
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    v_rel = ctx[NAV_V_L:NAV_V_L + 3].copy()
    ca, sa = 1.0, 0.0
    if oc >= 0:
        alpha, _ = wander_and_tanlat(ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3)))
        ca, sa = math.cos(alpha), math.sin(alpha)
        v_rel[0] -= ca * b[oc] + sa * b[oc + 1]
        v_rel[1] -= -sa * b[oc] + ca * b[oc + 1]
    for i in range(3):
        R[r0 + i, r0 + i] = sw[i] * sw[i]
        body_velocity_row(R_LB, v_rel, i, H, r0 + i)
        vb = R_LB[0, i] * v_rel[0] + R_LB[1, i] * v_rel[1] + R_LB[2, i] * v_rel[2]
        zv[r0 + i] = val[i] - vb
        if o >= 0:
            H[r0 + i, o + i] = 1.0
            zv[r0 + i] -= b[o + i]
        if oc >= 0:
            # d(v_B)/d(c_N) = -R_BL R_NL^T[:, 0:2], R_NL^T = [[ca, sa, 0], [-sa, ca, 0], ...]
            H[r0 + i, oc] = -(R_LB[0, i] * ca - R_LB[1, i] * sa)
            H[r0 + i, oc + 1] = -(R_LB[0, i] * sa + R_LB[1, i] * ca)
    return 3


def water_velocity_L(c_N: np.ndarray, wa: np.ndarray) -> np.ndarray:
    """The water's velocity over ground in L, ``c_L = Rz(wa)^T [c_north, c_east, 0]``.

    Parameters
    ----------
    c_N : numpy.ndarray (K, 2)
        The horizontal current, north and east [m/s].
    wa : numpy.ndarray (K,)
        Wander azimuth [rad] (``R_NL = Rz(wa)``).

    Returns
    -------
    numpy.ndarray (K, 3)
        ``c_L`` [m/s].
    """
    c, s = np.cos(wa), np.sin(wa)
    cN, cE = c_N[:, 0], c_N[:, 1]
    return np.column_stack([c * cN + s * cE, -s * cN + c * cE, np.zeros(len(wa))])


class DvlWaterTrack(AidingSensor):
    """The water-track DVL definition (module docstring); instances from
    :func:`water_track_sensor`."""

    dim = 3
    unit = "m/s"
    axes = ("x", "y", "z")
    display_unit = "m/s"
    value_cols = 3
    value_unit = "m/s"
    overlay = None
    state_fields = ("v_EB_B",)
    init_rows = ()
    optional_keys = True
    own_stream = True
    menu_late = True
    model = _model
    #: the bottom-tracking DVL this water track belongs to (the QC figures' switch partner)
    bottom = "DVL"
    #: the DVL whose DVL_sim.ini seabed plane and range decide, in the simulator, where there is
    #: no bottom lock
    seabed = "DVL"
    value_limit = Limit("norm", "speed", 0.0, 20.0, "m/s",
                        "20 m/s (39 knots): above the velocity range of DVLs")

    def sim_model(self, cfg, depth):
        n = self.name
        return (cfg.vec(f"std_w_{n}"), cfg.vec(f"std_Dv_{n}_bias"), cfg.vec(f"T_Dv_{n}_bias"))

    def sim_errors(self, cfg):
        return {"std_const": cfg.vec(f"std_Dv_{self.name}_const")}

    def sim_select(self, truth, cfgs):
        """Water track where the bottom-tracking DVL has no bottom lock (everywhere when no
        seabed is modelled)."""
        lock = sim_bottom_lock(cfgs, truth, self.seabed, own_range(cfgs, self.bottom))
        return None if lock is None else ~lock

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``v_WB_B_m = R_BL (v_EB_L - c_L) + bias + const + white`` [m/s]."""
        v_L = np.asarray(truth.v_EB_L[k], float)
        if blocks and CURRENT.group in blocks:
            c_N = blocks[CURRENT.group].at(np.asarray(truth.t[k], float))
            v_L = v_L - water_velocity_L(c_N, np.asarray(truth.wa[k], float))
        v_B = np.einsum("nji,nj->ni", np.asarray(truth.R_LB[k], float), v_L)
        return v_B + err.total_additive

    def init_values(self, tv, values, t):
        return {}, True

    def residual(self, values, state, cfg=None):
        """Measured water-relative velocity minus the state's velocity over ground ``v_EB_B``
        [m/s]: minus the current in B, plus the measurement error."""
        return None if state.v_EB_B is None else values - state.v_EB_B


def water_track_sensor(name: str, figures: tuple[int, int, int, int, int],
                       bottom: str = "DVL", title: str = "",
                       seabed: str = "DVL") -> DvlWaterTrack:
    """A water-track DVL definition called ``name`` (its own files, keys and figures).

    Parameters
    ----------
    name : str
        The sensor's name: files ``<name>_tv.txt``, ``sav_v_WB_B_<name>_m.txt``,
        ``<name>_sim.ini``; keys ``std_w_<name>_x`` ..., ``std_Dv_<name>_bias_x`` ...
    figures : tuple of 5 int
        Figure numbers: bias estimate, bias estimate error, quality control, true measurement
        error, innovations.
    bottom : str
        The bottom-tracking DVL it belongs to (its QC figures' switch partner).
    title : str
        What it measures, in ini texts (default ``"<bottom> water-track velocity"``).
    seabed : str
        The DVL whose ``<seabed>_sim.ini`` seabed and range keys decide, in the simulator,
        where there is no bottom lock (and this water track measures).

    Returns
    -------
    DvlWaterTrack
        The definition (register it with :func:`navlab.sensors.registry.register`).
    """
    n = name
    keys = velocity_keys(n, "DVL water track", figures, 0.02, 0.005, 600)
    w, sim_cls, est = keys.white, keys.sim_config, keys.est_keys
    f = figures
    attrs = dict(
        name=n, title=title or f"{bottom} water-track velocity", innov_figure=f[4],
        tv_file=f"{n}_tv.txt", value_file=f"sav_v_WB_B_{n}_m.txt", white_keys=w,
        bias=keys.bias,
        sim_config=sim_cls, reads=(n, CURRENT.group), bottom=bottom, switch_partner=bottom,
        seabed=seabed,
        available_meaning=f"simulate {bottom} water-track measurements ({n}, 0 or 1)",
        init_meaning=f"{n} gave an initial value (0 or 1; water track gives none)",
        sim_white=f"w_{n}", est_keys=est)
    return type(f"DvlWaterTrack_{n}", (DvlWaterTrack,), attrs)()


#: the DVL's water track (registered)
DVLWT = water_track_sensor("DVLwt", (131, 132, 133, 134, 135))
