"""A further bottom-tracking DVL with calibration blocks of its own (navlab.sensors.dvl_calib):
the first DVL's blocks made by name, keys and all; the simulator gives the instance a scale
factor and misalignment; the estimator recovers them through its own blocks, the first DVL's
untouched."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from navlab.core.results import load_results
from navlab.sensors import registry
from navlab.sensors.dvl import DVL, DVL_LEVER, DVL_MISALIGN, DVL_SF
from navlab.sensors.dvl_bt import bottom_track_sensor
from navlab.sensors.dvl_calib import calibration_blocks

from ini_helpers import set_keys
from test_calib import _lawn_mission

FIGS = (141, 142, 143, 144, 145)
CALIB_FIGS = (146, 147, 148, 149, 150, 151)


def test_the_first_dvls_blocks_are_the_factorys():
    """``calibration_blocks("DVL", ...)`` is what the DVL reads: the same groups, keys,
    figures and switches; an instance's are named after it."""
    cal = calibration_blocks("DVL", (113, 114, 115, 116, 117, 118))
    def spec(fields):
        return [(name, typ, f.default, f.metadata["navlab"]) for name, typ, f in fields]
    for made, first in zip(cal.all, (DVL_SF, DVL_MISALIGN, DVL_LEVER)):
        assert dataclasses.replace(made, est_keys=(), sim_keys=()) == \
            dataclasses.replace(first, est_keys=(), sim_keys=())
        assert spec(made.est_keys) == spec(first.est_keys)
        assert spec(made.sim_keys) == spec(first.sim_keys)
    assert DVL.reads == ("DVL", *cal.groups) and spec(DVL.calib.known) == spec(cal.known)
    d2 = bottom_track_sensor("DVL2", FIGS, calib_figures=CALIB_FIGS)
    assert d2.reads == ("DVL2", "DVL2_sf", "DVL2_misalign", "DVL2_lever")
    assert d2.calib.sf.switch == "estimate_DVL2_sf"
    assert d2.calib.sf.std_keys == ("std_Dv_DVL2_sf_x", "std_Dv_DVL2_sf_y", "std_Dv_DVL2_sf_z")
    assert (d2.calib.misalign.figures.bias, d2.calib.lever.figures.bias_err) == (148, 151)
    names = [f.name for f in dataclasses.fields(d2.sim_config)]
    assert "std_Dv_DVL2_sf_x" in names and "DVL2_misalign_known_deg_z" in names
    plain = bottom_track_sensor("DVL3", (152, 153, 154, 155, 156))
    assert plain.reads == ("DVL3",) and plain.calib is None


@pytest.mark.slow
def test_a_second_dvl_is_calibrated_through_its_own_blocks(tmp_path):
    """15 min of the lawn-mower with fixes every 60 s: DVL2 with a scale factor 1.005 and a
    yaw misalignment of 1 deg, the first DVL perfect but for its white noise and bias; with
    ``estimate_DVL2_sf`` and ``estimate_DVL2_misalignment`` the smoothed DVL2 factor and yaw
    are within 3 of their own std of the truth (measured: 0.00526 +- 0.00128, 0.93 +- 0.09
    deg; the priors 0.005 and 1 deg), and the first DVL's blocks stay off."""
    from navlab.estimator.run import run_estimator
    d2 = bottom_track_sensor("DVL2", FIGS, calib_figures=CALIB_FIGS)
    with registry.registered(d2):                      # and its three blocks
        assert [b.group for b in registry.state_blocks()][-3:] == list(d2.calib.groups)
        wd = tmp_path / "wd"
        perfect = {f"std_Dv_DVL_sf_{a}": 0.0 for a in "xyz"}
        set_keys_later = {**{f"std_Dv_DVL2_sf_{a}": 0.0 for a in "xyz"},
                          **{f"DVL2_sf_known_{a}": 0.005 for a in "xyz"},
                          "DVL2_misalign_known_deg_z": 1.0}
        _lawn_mission(wd, 11, perfect, perfect_imu=True,
                      before_sim=lambda w: (set_keys(w / "simulator.ini", DVL2_available=1),
                                            set_keys(w / "DVL2_sim.ini", **set_keys_later)))
        sim = load_results(wd, "sim")
        assert np.allclose(np.asarray(sim["Dv_DVL2_sf"]).ravel(), 0.005)
        assert np.allclose(np.degrees(np.asarray(sim["DVL2_misalign"]).ravel()), [0, 0, 1])
        set_keys(wd / "estimator.ini", estimate_DVL2_sf=1, DVL2_sf_components=1,
                 estimate_DVL2_misalignment=1)
        res = run_estimator(wd, quiet=True, plot=False)
        assert res.summary["n_measurements_used"]["DVL2"] > 800
        st = load_results(wd)
        sf = np.atleast_1d(np.asarray(st["sav_Dv_DVL2_sf_smooth"])[-1])
        sf_std = np.atleast_1d(np.asarray(st["sav_std_Dv_DVL2_sf_smooth"])[-1])
        mis = np.asarray(st["sav_DVL2_misalign_smooth"])[-1]
        mis_std = np.asarray(st["sav_std_DVL2_misalign_smooth"])[-1]
        assert abs(sf[0] - 0.005) < 3 * sf_std[0] and sf_std[0] < 2e-3, (sf, sf_std)
        assert abs(np.degrees(mis[2]) - 1.0) < 3 * np.degrees(mis_std[2]), (mis, mis_std)
        assert np.degrees(mis_std[2]) < 0.3
        assert "sav_Dv_DVL_sf_smooth" not in st
    assert "DVL2_sf" not in [b.group for b in registry.state_blocks()]
