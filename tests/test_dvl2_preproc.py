"""A further DVL through navlab-preproc (its own preproc.ini keys, lever arm, misalignment, scale
factor, water track and CSV log; navlab.core.config.preproc.dvl_preproc_keys) and navlab-calib
(its own blocks, second pass and preproc.ini lines), declared in ``sensors.ini``."""

from __future__ import annotations

import numpy as np
import pytest
from test_csv_import import DATA, DEPTH, DVL, GNSS, HRP, INS, _workdir

from navlab.core.config import PreprocConfig
from navlab.core.config.base import key_specs
from navlab.core.config.preproc import dvl_preproc_keys
from navlab.core.errors import ConfigError
from navlab.core.ini import update_values
from navlab.core.rotation import zyx2R
from navlab.preproc.run import run_preproc
from navlab.sensors import files as sensor_files
from navlab.sensors import registry
from navlab.sensors.instances import workdir_sensors

COMMON = dict(**INS, **GNSS, **DVL, **DEPTH, **HRP, IMU_orientation_roll_deg=180.0,
              wp_posm_velocity_limit=50, std_w_GPS_fxd_x=0.0, std_w_GPS_fxd_y=0.0,
              wht_part_GPS=1.0, col_part_GPS=0.0)
# DVL2: the fixture's DVL log again, with a lever arm, a 90 deg yaw mounting and a scale factor
# of its own, its water track on and a looser figure-of-merit limit than the first DVL's
LEVER2 = (-1.0, 0.5, 0.8)
DVL2 = {**{f"p_Bref_BDVL2_B{a}": v for a, v in zip("xyz", LEVER2)},
        "DVL2_roll_deg": 0, "DVL2_pitch_deg": 0, "DVL2_yaw_deg": 90, "DVL2_sf_x": 0.01,
        "csv_DVL2_file": f"'{DATA / 'dvl_rdi.csv'}'", "csv_DVL2_time_columns": "SOW",
        "csv_DVL2_time_system": "gps_sow", "csv_DVL2_unit": "mm/s",
        "csv_DVL2_columns": "'BtVel X (mm/s), BtVel Y (mm/s), BtVel Z (mm/s)'",
        "csv_DVL2_status_column": "'Good Beams'", "csv_DVL2_status_min": 3,
        "csv_DVL2_fom_column": "'FOM (mm/s)'", "csv_DVL2_fom_max_mps": 0.1,
        "DVL2_water_track": 1}


def _two_dvls(tmp_path, **dvl2):
    wd = _workdir(tmp_path, **COMMON)
    (wd / "sensors.ini").write_text("further_DVLs = DVL2   % a second DVL\n")
    update_values(wd / "preproc.ini", {k: str(v) for k, v in {**DVL2, **dvl2}.items()},
                  backup=False)
    return wd


def test_the_first_dvls_keys_are_the_factorys():
    """``dvl_preproc_keys("DVL")`` is what PreprocConfig declares (unit, meaning, check,
    default, section); a further DVL's are the same named after it."""
    specs = key_specs(PreprocConfig)
    made = dvl_preproc_keys("DVL", (-3.355, 0, 0.456), hugin=True)
    assert {k: f.metadata["navlab"] for k, f in made.items()} == {k: specs[k] for k in made}
    d2 = dvl_preproc_keys("DVL2")
    assert [k.replace("DVL2", "DVL") for k in d2] == list(made)
    assert d2["p_Bref_BDVL2_Bx"].metadata["navlab"].required       # as the guide's DVL's


def test_a_second_dvl_is_imported_with_its_own_keys(tmp_path):
    """The CSV fixture as DVL and DVL2: DVL2's rows by its own limits (the figure-of-merit row
    kept, the two-beam row its water track DVL2wt), each compensated with its own lever arm,
    90 deg yaw and scale factor: ``R_BS diag(1 + sf)^-1 v_S - omg x l`` by hand; the first
    DVL as without DVL2; a figure per sensor."""
    ref = _workdir(tmp_path / "one", **COMMON)
    run_preproc(ref, import_format="csv", batch=True, quiet=True)
    wd = _two_dvls(tmp_path)
    with workdir_sensors(wd):
        r = run_preproc(wd, import_format="csv", batch=True, quiet=True)
    assert "DVL2" not in registry.aiding_names()
    d = wd / "data"
    for name in ("DVL_tv.txt", "sav_v_EB_B_DVL_m.txt"):
        assert (d / name).read_bytes() == (ref / "data" / name).read_bytes()
    assert r.counts["DVL"] == 3 and r.counts["DVL2"] == 4 and r.counts["DVL2wt"] == 1
    assert np.loadtxt(d / "DVL2_tv.txt").tolist() == pytest.approx([0.0, 0.5, 2.0, 2.5])
    assert np.loadtxt(d / "DVL2wt_tv.txt").tolist() == pytest.approx(1.5)
    v_S = np.loadtxt(DATA / "dvl_rdi.csv", delimiter=",", skiprows=1)[:, 2:5] * 1e-3
    lever = np.array(LEVER2) - np.array([-3.620, 0.0, 0.076])
    omg = np.radians([0.1, 0.2, -0.3])

    def expect(rows):
        v = v_S[rows] / np.array([1.01, 1.0, 1.0])
        return v @ zyx2R(np.radians(90.0), 0.0, 0.0).T - np.cross(omg, lever)
    np.testing.assert_allclose(np.loadtxt(d / "sav_v_EB_B_DVL2_m.txt", ndmin=2),
                               expect([0, 1, 4, 5]), atol=2e-4)
    np.testing.assert_allclose(np.loadtxt(d / "sav_v_WB_B_DVL2wt_m.txt", ndmin=2),
                               expect([3]), atol=2e-4)
    assert not (d / "DVLwt_tv.txt").exists()               # the first DVL's water track off
    log = (wd / "preproc_log.txt").read_text()
    assert "DVL2: 1 rows without bottom lock (valid = 0) written as water track (DVL2wt" in log
    assert (wd / "preproc_figures" / "DVL2.png").is_file()
    assert (wd / "preproc_figures" / "DVL2wt.png").is_file()
    with workdir_sensors(wd):                             # and the sensors read them back
        assert set(sensor_files.present_sensors(d)) >= {"DVL", "DVL2", "DVL2wt"}


@pytest.mark.parametrize("change, where", [
    ({"DVL2_yaw_deg": "ninety"}, "DVL2_yaw_deg"),
    ({"csv_DVL2_columns": "'BtVel X, BtVel Y, nope'"}, "csv_DVL2_columns"),
    ({"csv_DVL2_fom_max_mps": "-1"}, "csv_DVL2_fom_max_mps"),
])
def test_bad_keys_of_the_second_dvl_name_file_line_and_key(tmp_path, change, where):
    wd = _two_dvls(tmp_path, **change)
    line = next(i for i, s in enumerate((wd / "preproc.ini").read_text().splitlines(), 1)
                if s.startswith(where))
    with workdir_sensors(wd), pytest.raises(ConfigError) as exc:
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    msg = str(exc.value)
    assert f"preproc.ini:{line}: {where}" in msg, msg


def test_a_declared_dvl_needs_its_lever_arm_and_hugin_logs_do_not_hold_it(tmp_path):
    """Without p_Bref_BDVL2_B* the run stops naming the keys; a HUGIN import (sequential logs:
    one DVL) warns that DVL2 is not imported."""
    wd = _workdir(tmp_path, **COMMON)
    (wd / "sensors.ini").write_text("further_DVLs = DVL2\n")
    with workdir_sensors(wd), pytest.raises(ConfigError, match="p_Bref_BDVL2_Bx"):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    wd = _two_dvls(tmp_path / "hugin")
    with workdir_sensors(wd), pytest.raises(Exception):
        run_preproc(wd, batch=True, quiet=True)             # no HUGIN logs here at all
    log = (wd / "preproc_log.txt").read_text()
    assert "DVL2: declared in sensors.ini but not imported" in log
