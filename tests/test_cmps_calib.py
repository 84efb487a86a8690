"""The compass misalignment block (navlab.sensors.cmps.CMPS_MISALIGN): simulated as a heading
offset, estimated through its own state, written by navlab-calib as preproc.ini's
``cmps_yaw_deg`` with the sign preproc applies (a compensated run has none left)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navlab.core.results import load_results
from navlab.core.rotation import zyx2R
from navlab.estimator.calib import preproc_lines, run_calib
from navlab.estimator.run import run_estimator
from navlab.preproc.leverarms import R_NB2yaw_north, compass_R_NB
from navlab.sensors.files import read_sensor, write_sensor

from ini_helpers import set_keys
from test_calib import _lawn_mission


def test_the_line_composes_with_the_old_misalignment():
    """``R_BS(new) = R_BS(old) Rz(m)``: a heading offset adds to an old yaw misalignment; with
    no old roll or pitch, none appears."""
    from navlab.estimator.calib import CalibValue
    deg = 180.0 / math.pi
    v = [CalibValue("cmps_misalign", "yaw", math.radians(0.5), math.radians(0.05),
                    math.radians(1.0), "deg", deg, True)]
    cur = {"cmps_roll_deg": 0.0, "cmps_pitch_deg": 0.0, "cmps_yaw_deg": 2.0}
    out = preproc_lines(v, {**{k: 0.0 for k in _dvl_keys()}, **cur})
    assert out["cmps_yaw_deg"] == pytest.approx(2.5) and abs(out["cmps_roll_deg"]) < 1e-12
    none = preproc_lines([CalibValue("cmps_misalign", "yaw", 0.01, 0.02, 0.02, "deg", deg,
                                     False)], None)
    assert "cmps_yaw_deg" not in none                        # not observable: no line


def _dvl_keys():
    return ([f"p_Bref_BDVL_B{a}" for a in "xyz"] + [f"DVL_{a}_deg" for a in ("roll", "pitch",
                                                                          "yaw")]
            + [f"DVL_sf_{a}" for a in "xyz"])


@pytest.mark.slow
def test_a_compass_misalignment_is_calibrated_and_compensated(tmp_path):
    """15 min of the lawn-mower with fixes every 60 s and a compass 1 deg off about z (its
    Markov bias 0.05 deg): navlab-calib finds 1 deg within 3 of its std, its cmps_yaw_deg line
    applied to the compass data as preproc does (compass_R_NB with R_BS of the line) leaves
    an offset within 3 std of 0."""
    wd = tmp_path / "wd"
    _lawn_mission(wd, 5, {}, before_sim=lambda w: set_keys(
        w / "cmps_sim.ini", std_Dyaw_cmps_bias_deg=0.05, cmps_misalign_known_deg=1.0))
    assert np.degrees(np.asarray(load_results(wd, "sim")["cmps_misalign"]).ravel()) == \
        pytest.approx([1.0])
    set_keys(wd / "estimator.ini", std_Dyaw_cmps_bias_deg=0.05)
    r = run_calib(wd, ("cmps_misalign",), quiet=True, plot=False)
    (v,) = r.values
    assert v.observable and abs(v.value - math.radians(1.0)) < 3 * v.std, v
    assert v.std < math.radians(0.2)
    yaw_deg = r.preproc["cmps_yaw_deg"]
    assert yaw_deg == pytest.approx(math.degrees(v.value), rel=1e-9)
    cm = read_sensor(wd / "data", "cmps")
    yaw_S = np.degrees(np.asarray(cm.values["sav_yaw_north_cmps_m"], float).ravel())
    R_NB = compass_R_NB(yaw_S, np.zeros_like(yaw_S), np.zeros_like(yaw_S),
                        zyx2R(math.radians(yaw_deg), 0.0, 0.0))
    write_sensor(wd / "data", "cmps", cm.tv, sav_yaw_north_cmps_m=R_NB2yaw_north(R_NB))
    set_keys(wd / "estimator.ini", estimate_cmps_misalignment=1)
    run_estimator(wd, quiet=True, plot=False)
    st = load_results(wd)
    m = float(np.asarray(st["sav_cmps_misalign_smooth"]).ravel()[-1])
    s = float(np.asarray(st["sav_std_cmps_misalign_smooth"]).ravel()[-1])
    assert abs(m) < 3 * s, (math.degrees(m), math.degrees(s))
