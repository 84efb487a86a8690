"""More bottom-tracking DVLs (navlab extension): instances of the DVL definition with own keys.

:func:`bottom_track_sensor` makes a DVL definition called ``name`` (e.g. ``DVL2``): the guide's
DVL model and simulation (:mod:`navlab.sensors.dvl`: ``z = v_m - b - R_LB^T v_L``, the bias a
first-order Markov process per body axis) with its own files (``<name>_tv.txt``,
``sav_v_EB_B_<name>_m.txt``), ``<name>_sim.ini`` (rate, white noise ``std_w_<name>_*``, bias
``std_Dv_<name>_bias_*`` / ``T_Dv_<name>_bias_*``, random constant ``std_Dv_<name>_const_*``),
estimator.ini keys, quality files, bias state ``Dv_<name>_bias`` and figures.  Its water track
is ``water_track_sensor("<name>wt", ..., bottom=name)`` (:mod:`navlab.sensors.dvl_wt`).

With ``calib_figures`` the instance has calibration blocks of its own, the first DVL's made by
name (:func:`navlab.sensors.dvl_calib.calibration_blocks`: ``<name>_sf``, ``<name>_misalign``,
``<name>_lever``, switched on by ``estimate_<name>_sf`` ...; register them with
:func:`navlab.sensors.registry.register_block`), and the simulator gives it a scale factor and
misalignment (``<name>_sim.ini``'s ``std_Dv_<name>_sf_*``, ``std_<name>_misalign_deg_*``,
``<name>_sf_known_*``, ``<name>_misalign_known_deg_*``): the first DVL's model, bit for bit.
Without, it is the guide's DVL model.  It shares the seabed plane of the DVL ``seabed``
(``DVL_sim.ini``; bottom lock everywhere when that DVL is not simulated or no seabed is
modelled) and has a range of its own, ``<name>_max_altitude_m`` (0: that DVL's
``DVL_max_altitude_m``; :func:`navlab.sensors.seabed.sim_bottom_lock`).
"""

from __future__ import annotations

import numpy as np

from navlab.sensors.dvl import Dvl
from navlab.sensors.dvl_calib import calibration_blocks
from navlab.sensors.dvl_keys import velocity_keys
from navlab.sensors.seabed import own_range, range_keys, sim_bottom_lock

__all__ = ["DvlBottomTrack", "bottom_track_sensor"]


class DvlBottomTrack(Dvl):
    """A further bottom-tracking DVL (module docstring); instances from
    :func:`bottom_track_sensor`."""

    optional_keys = True
    own_stream = True
    reads: tuple = ()
    #: its calibration blocks (:class:`navlab.sensors.dvl_calib.CalibrationBlocks`), or None
    calib = None
    #: the DVL whose DVL_sim.ini seabed plane and range decide its bottom lock
    seabed = "DVL"

    def params(self, cfg) -> np.ndarray:
        """``[3]`` without calibration blocks (the model's guide path); else the DVL's."""
        return super().params(cfg) if self.calib else np.array([3.0])

    def linearisation_values(self, cfg, workdir, tv):
        """None without calibration blocks; else the DVL's (its own file)."""
        return super().linearisation_values(cfg, workdir, tv) if self.calib else None

    def sim_model(self, cfg, depth):
        n = self.name
        return (cfg.vec(f"std_w_{n}"), cfg.vec(f"std_Dv_{n}_bias"), cfg.vec(f"T_Dv_{n}_bias"))

    def sim_errors(self, cfg):
        if self.calib:
            return super().sim_errors(cfg)
        return {"std_const": cfg.vec(f"std_Dv_{self.name}_const")}

    def sim_select(self, truth, cfgs):
        """Bottom track where the seabed DVL's plane and its own range
        (``<name>_max_altitude_m``; 0: the seabed DVL's) give bottom lock."""
        return sim_bottom_lock(cfgs, truth, self.seabed, own_range(cfgs, self.name))

    def measure(self, truth, k, err, cfg=None, blocks=None):
        """``v_EB_B_m = v_EB_B + bias + const + white`` [m/s] (with calibration blocks
        ``diag(1 + sf) R_SB v_EB_B + ...``, the DVL's)."""
        if self.calib:
            return super().measure(truth, k, err, cfg, blocks)
        return np.asarray(truth.v_EB_B[k], float) + err.total_additive

    def sim_extra_variables(self, err):
        return super().sim_extra_variables(err) if self.calib else {}


def bottom_track_sensor(name: str, figures: tuple[int, int, int, int, int],
                        seabed: str = "DVL",
                        calib_figures: tuple[int, ...] | None = None) -> DvlBottomTrack:
    """A bottom-tracking DVL definition called ``name`` (its own files, keys and figures).

    Parameters
    ----------
    name : str
        The sensor's name (``DVL2``): files ``<name>_tv.txt``, ``sav_v_EB_B_<name>_m.txt``,
        ``<name>_sim.ini``; keys ``std_w_<name>_x`` ..., ``std_Dv_<name>_bias_x`` ...
    figures : tuple of 5 int
        Figure numbers: bias estimate, bias estimate error, quality control, true measurement
        error, innovations.
    seabed : str
        The DVL whose ``<seabed>_sim.ini`` seabed and range keys decide its bottom lock in the
        simulator.
    calib_figures : tuple of 6 int, optional
        Figure numbers of its own calibration blocks (module docstring): scale factor, its
        error, misalignment, its error, lever arm, its error; None: no calibration blocks.

    Returns
    -------
    DvlBottomTrack
        The definition (register it with :func:`navlab.sensors.registry.register`).
    """
    n = name
    cal = calibration_blocks(n, tuple(calib_figures)) if calib_figures is not None else None
    extra = (range_keys(n),) + ((cal.sf.sim_keys, cal.misalign.sim_keys, cal.known) if cal
                                else ())
    keys = velocity_keys(n, "a further bottom-tracking DVL", figures, 6e-3, 3e-3, 800,
                         sim_extra=extra)
    w, sim_cls, est = keys.white, keys.sim_config, keys.est_keys
    f = figures
    attrs = dict(
        name=n, title=f"{n} velocity over ground", innov_figure=f[4], tv_file=f"{n}_tv.txt",
        value_file=f"sav_v_EB_B_{n}_m.txt", white_keys=w,
        bias=keys.bias, calib=cal,
        sim_config=sim_cls, reads=(n, *cal.groups) if cal else (n,), seabed=seabed,
        sim_white=f"w_{n}",
        available_meaning=f"simulate {n} (a further DVL) measurements (0 or 1)",
        init_meaning=f"{n} gave the initial velocity (0 or 1)", est_keys=est)
    return type(f"DvlBottomTrack_{n}", (DvlBottomTrack,), attrs)()
