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
from navlab.core.rotation import R2zyx, rotvec2R, zyx2R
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


def _two_dvls(tmp_path, common=COMMON, **dvl2):
    wd = _workdir(tmp_path, **common)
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
    kept, the two-beam row its water track DVL2wt, the row 150 m above the seabed of the
    seabed depth file within its range of 200 m but not the first DVL's 100 m), each
    compensated with its own lever arm, 90 deg yaw and scale factor: ``R_BS diag(1 + sf)^-1
    v_S - omg x l`` by hand; the first DVL as without DVL2; a figure per sensor."""
    import test_seabed_depth as SB
    common = dict(COMMON, **SB._depth_file(tmp_path), csv_DVL_max_altitude_m=100.0,
                  DVL_seabed_depth_file="seabed.txt")
    ref = _workdir(tmp_path / "one", **common)
    SB._seabed(ref, SB.DEEP_AT_05)
    run_preproc(ref, import_format="csv", batch=True, quiet=True)
    wd = _two_dvls(tmp_path, common)
    SB._seabed(wd, SB.DEEP_AT_05)
    with workdir_sensors(wd):
        r = run_preproc(wd, import_format="csv", batch=True, quiet=True)
    assert "DVL2" not in registry.aiding_names()
    d = wd / "data"
    for name in ("DVL_tv.txt", "sav_v_EB_B_DVL_m.txt"):
        assert (d / name).read_bytes() == (ref / "data" / name).read_bytes()
    assert np.loadtxt(d / "DVL_tv.txt").tolist() == pytest.approx([0.0, 2.5])
    assert r.counts["DVL"] == 2 and r.counts["DVL2"] == 4 and r.counts["DVL2wt"] == 1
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
    assert "DVL: 1 row(s) with altitude above 100 m (seabed depth file seabed.txt) dropped" in log
    assert "(range csv_DVL2_max_altitude_m = 200 m)" in log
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
    one DVL) warns that DVL2 is not imported; DVL2's keys without sensors.ini are warned about
    as an undeclared DVL's."""
    wd = _workdir(tmp_path, **COMMON)
    (wd / "sensors.ini").write_text("further_DVLs = DVL2\n")
    with workdir_sensors(wd), pytest.raises(ConfigError, match="p_Bref_BDVL2_Bx"):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    wd = _two_dvls(tmp_path / "hugin")
    with workdir_sensors(wd), pytest.raises(ConfigError, match="no IMU data"):
        run_preproc(wd, batch=True, quiet=True)             # no HUGIN logs here at all
    log = (wd / "preproc_log.txt").read_text()
    assert "DVL2: declared in sensors.ini but not imported" in log
    (wd / "sensors.ini").unlink()                         # DVL2's keys, but not declared
    with pytest.raises(ConfigError):
        run_preproc(wd, batch=True, quiet=True)
    log = (wd / "preproc_log.txt").read_text()
    assert "p_Bref_BDVL2_Bx: a lever arm of 'DVL2', which is not declared" in log


def test_navlab_new_and_calib_know_the_declared_dvl(tmp_path, capsys):
    """navlab-new real on a directory with sensors.ini writes DVL2's preproc.ini keys;
    navlab-calib takes DVL2's blocks only where DVL2 is declared, and a preproc.ini without
    DVL2's lever arm is one line naming the key (before anything runs)."""
    from navlab.cli import main_calib, main_new
    wd = tmp_path / "wd"
    wd.mkdir()
    (wd / "sensors.ini").write_text("further_DVLs = DVL2\n")
    assert main_new(["real", str(wd), "-q"]) == 0
    text = (wd / "preproc.ini").read_text()
    assert "p_Bref_BDVL2_Bx" in text and "csv_DVL2_columns" in text and "DVL2_sf_x" in text
    assert main_calib(["-C", str(wd), "--blocks", "DVL2_sf,DVL2_nonsense", "-q"]) == 2
    err = capsys.readouterr().err
    assert "DVL2_nonsense" in err and "DVL2_lever" in err and len(err.strip().splitlines()) == 1
    (wd / "preproc.ini").write_text("".join(line for line in text.splitlines(True)
                                            if not line.startswith("p_Bref_BDVL2_Bx")))
    assert main_calib(["-C", str(wd), "--blocks", "DVL2_sf", "--write", "-q"]) == 2
    err = capsys.readouterr().err
    assert "preproc.ini" in err and "p_Bref_BDVL2_Bx" in err, err
    assert not (wd / "navlab-calib").exists()
    (wd / "sensors.ini").unlink()                          # DVL2 no longer declared
    assert main_calib(["-C", str(wd), "--blocks", "DVL2_sf", "-q"]) == 2
    assert "unknown calibration block(s) DVL2_sf" in capsys.readouterr().err


def test_preproc_lines_of_two_dvls_are_each_their_own():
    """Each DVL's blocks give that DVL's keys, composed with what preproc.ini holds for it
    (lever arm added, ``R_BS(new) = exp([e]x) R_BS(old)``, factors multiplied); the same
    numbers for the two DVLs give the same composition."""
    from contextlib import ExitStack

    from navlab.estimator.calib import CalibValue, dvl_block_roles, preproc_lines
    from navlab.sensors.instances import instance_definitions
    V = lambda g, a, x, ok=True: CalibValue(g, a, x, 0.1, 1.0, "-", 1.0, ok)
    e = np.radians([0.2, -0.1, 0.3])
    cur = {}
    for n, yaw in (("DVL", 1.0), ("DVL2", 90.0)):
        cur.update({f"p_Bref_B{n}_Bx": -3.0, f"p_Bref_B{n}_By": 0.1, f"p_Bref_B{n}_Bz": 0.4,
                    f"{n}_roll_deg": 0.5, f"{n}_pitch_deg": -0.3, f"{n}_yaw_deg": yaw,
                    **{f"{n}_sf_{a}": 0.001 for a in "xyz"}})
    with ExitStack() as stack:
        for d in instance_definitions(["DVL2"]):
            stack.enter_context(registry.registered(d))
        vals = {n: [V(f"{n}_lever", "x", 0.5), V(f"{n}_lever", "y", -0.2),
                    V(f"{n}_lever", "z", 9.0, False), V(f"{n}_misalign", "x", e[0]),
                    V(f"{n}_misalign", "y", e[1]), V(f"{n}_misalign", "z", e[2]),
                    V(f"{n}_sf", "common", 0.004)] for n in ("DVL", "DVL2")}
        assert dvl_block_roles(["cmps_misalign", "DVL2_sf", "DVL_lever"]) == {
            "DVL2": {"sf": "DVL2_sf"}, "DVL": {"lever": "DVL_lever"}}
        both = preproc_lines(vals["DVL"] + vals["DVL2"], cur)
        one = preproc_lines(vals["DVL2"], cur)
        first = preproc_lines(vals["DVL"], cur)
    assert both == {**first, **one} and all(k.startswith(("p_Bref_BDVL2", "DVL2_")) for k in one)
    assert [one[f"p_Bref_BDVL2_B{a}"] for a in "xyz"] == pytest.approx([-2.5, -0.1, 0.4])
    R = rotvec2R(e) @ zyx2R(*np.radians([90.0, -0.3, 0.5]))
    yaw, pitch, roll = np.degrees(R2zyx(R))
    assert [one["DVL2_roll_deg"], one["DVL2_pitch_deg"], one["DVL2_yaw_deg"]] == \
        pytest.approx([roll, pitch, yaw], abs=1e-12)
    assert one["DVL2_sf_y"] == pytest.approx(1.001 * 1.004 - 1.0, abs=1e-15)
    assert first["DVL_yaw_deg"] != pytest.approx(one["DVL2_yaw_deg"])


# ------------------- simulate two DVLs, import, calibrate DVL2, write, re-import, calibrate ----
SF2, MIS2_DEG = 0.005, (-0.4, 0.6, -1.5)        # DVL2's errors beyond what preproc.ini knows
PRE2 = {**{f"p_Bref_BDVL2_B{a}": v for a, v in zip("xyz", LEVER2)}, "DVL2_roll_deg": 0.3,
        "DVL2_pitch_deg": -0.2, "DVL2_yaw_deg": 90.0, "DVL2_sf_x": 0.002, "DVL2_sf_y": 0.002,
        "DVL2_sf_z": 0.002, "csv_DVL2_file": "logs/dvl2.csv",
        "csv_DVL2_time_columns": "time_unix", "csv_DVL2_columns": "'vx, vy, vz'"}


def _write_dvl2_log(sim, path, pcfg) -> np.ndarray:
    """DVL2's CSV log of the simulation ``sim``: its measurement moved to the DVL and into its
    axes with preproc.ini's lever arm, misalignment and scale factor (``pcfg``) reversed,
    ``diag(1 + sf) R_BS^T (v_m + omg_EB_B x l)`` (true ``omg_EB_B``); returns v_m (K, 3)."""
    from types import SimpleNamespace

    from navlab.core.results import load_results
    from navlab.simulator.rawlogs import _omg_EB_B, format_unix_times
    st = load_results(sim, "sim")
    truth = SimpleNamespace(**{k: np.asarray(st[k]) for k in ("R_LB", "R_EL", "v_EB_L", "z",
                                                                "omg_LB_B_a")})
    t = np.asarray(st["t"])
    tv = np.loadtxt(sim / "data" / "DVL2_tv.txt")
    v_m = np.loadtxt(sim / "data" / "sav_v_EB_B_DVL2_m.txt")
    k = np.searchsorted(t, tv - 1e-9)
    lever = pcfg.vec("p_Bref_BDVL2_B{}") - pcfg.vec("p_Bref_BIMU_B{}")
    R_BS = zyx2R(*np.radians([pcfg.DVL2_yaw_deg, pcfg.DVL2_pitch_deg, pcfg.DVL2_roll_deg]))
    v_S = (v_m + np.cross(_omg_EB_B(truth, k), lever)) @ R_BS * (1.0 + pcfg.vec("DVL2_sf_{}"))
    rows = ["time_unix,vx,vy,vz"] + [f"{s},{a:.7f},{b:.7f},{c:.7f}" for s, (a, b, c) in zip(
        format_unix_times(1234567890, tv), v_S)]
    path.write_text("\n".join(rows) + "\n")
    return v_m


@pytest.mark.slow
def test_a_second_dvl_is_simulated_imported_calibrated_and_compensated(tmp_path):
    """A simulated AUV with two DVLs (sensors.ini): DVL2 with a lever arm, a 90 deg yaw
    mounting, a misalignment and a scale factor of its own in preproc.ini (different from the
    first DVL's) and a scale factor 1.005 and misalignment (-0.4, 0.6, -1.5) deg beyond them.
    Its CSV log is imported (the compensation gives back the simulated DVL2 measurement);
    navlab-calib with the first DVL's scale factor and DVL2's blocks in one run finds DVL2's
    observable components within 3 std of the truth and the first DVL's factor within 3 std
    of its own small draw; --write changes DVL2's preproc.ini lines only (composed with what
    was there); after the re-import DVL2's residual estimates are within 3 std of zero (a sign
    or composition error would leave twice the truth).  Measured: z = error / std 0.63 (DVL
    factor), 0.78 (DVL2 factor), -0.89 and 0.20 (DVL2 misalignment y, z; x not observable on
    this run without sideways motion); after the re-import 0.36 (factor), 0.06 and -0.14
    (y, z)."""
    from contextlib import ExitStack

    from csv_helpers import make_csv_run

    from navlab.core.errors import NavlabWarning
    from navlab.core.ini import read_ini
    from navlab.core.results import load_results
    from navlab.estimator.calib import run_calib
    from navlab.sensors.configs import load_preproc_config
    from navlab.sensors.instances import instance_definitions
    d2 = {**{f"std_Dv_DVL2_sf_{a}": 0.0 for a in "xyz"},
          **{f"DVL2_sf_known_{a}": SF2 for a in "xyz"},
          **{f"DVL2_misalign_known_deg_{a}": m for a, m in zip("xyz", MIS2_DEG)},
          **{f"std_Dv_DVL2_bias_{a}": 3e-4 for a in "xyz"}}
    with ExitStack() as stack:                           # navlab-new and navlab-sim with DVL2
        for d in instance_definitions(["DVL2"]):
            stack.enter_context(registry.registered(d))
        sim, raw, real, wd, info = make_csv_run(
            tmp_path, stop=150.0, h_imu=0.02,
            sim_keys={"simulator.ini": {"DVL2_available": 1}, "DVL2_sim.ini": d2,
                      "posm_sim.ini": dict(std_Dp_posm_bias_x=0.0, std_Dp_posm_bias_y=0.0)})
    (wd / "sensors.ini").write_text("further_DVLs = DVL2\n")
    update_values(wd / "preproc.ini", {k: str(v) for k, v in PRE2.items()}, backup=False)
    update_values(wd / "estimator.ini", {
        "DVL2_sf_components": "1", "DVL_sf_components": "1", "std_Dp_posm_bias_x": "0.01",
        "std_Dp_posm_bias_y": "0.01", **{f"std_Dv_DVL2_bias_{a}": "3e-4" for a in "xyz"}},
        backup=False)
    with workdir_sensors(wd):
        v_m = _write_dvl2_log(sim, wd / "logs" / "dvl2.csv", load_preproc_config(wd))
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
        v_pp = np.loadtxt(wd / "data" / "sav_v_EB_B_DVL2_m.txt")
        assert v_pp.shape == v_m.shape
        # measured 0.14, 0.39, 0.42 mm/s RMS (x, y, z): the gyros' noise times the lever arm
        assert np.all(np.sqrt(np.mean((v_pp - v_m) ** 2, axis=0)) < 1e-3)
        pp_before = read_ini(wd / "preproc.ini").entries
        with pytest.warns(NavlabWarning, match="not observable"):
            r1 = run_calib(wd, ("DVL_sf", "DVL2_sf", "DVL2_misalign"), plot=False,
                           quiet=True, write=True)
        assert (r1.scratch / "DVL_calib_velocity.txt").is_file()
        assert (r1.scratch / "DVL2_calib_velocity.txt").is_file()
    truth = np.array([float(np.ravel(load_results(sim, "sim")["Dv_DVL_sf"])[0]), SF2,
                      *np.radians(MIS2_DEG)])
    obs = np.array([v.observable for v in r1.values])
    x1, s1 = (np.array([getattr(v, a) for v in r1.values]) for a in ("value", "std"))
    assert [v.group for v in r1.values] == ["DVL_sf", "DVL2_sf"] + ["DVL2_misalign"] * 3
    assert obs[0] and obs[1] and obs[4]          # the scale factors and DVL2's yaw
    assert np.all(np.abs(x1 - truth)[obs] < 3 * s1[obs]), ((x1 - truth) / s1, obs)
    pp = read_ini(wd / "preproc.ini").entries
    assert (wd / "preproc.ini.bak").is_file()
    assert float(pp["DVL2_sf_x"].value) == pytest.approx(1.002 * (1 + x1[1]) - 1, rel=1e-4)
    assert float(pp["DVL2_yaw_deg"].value) == pytest.approx(90.0 + np.degrees(x1[4]), abs=0.05)
    for k in ("DVL_roll_deg", "DVL_pitch_deg", "DVL_yaw_deg", "p_Bref_BDVL_Bx"):
        assert pp[k].value == pp_before[k].value            # the first DVL's mounting kept
    with workdir_sensors(wd):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
        with pytest.warns(NavlabWarning, match="not observable"):
            r2 = run_calib(wd, ("DVL2_sf", "DVL2_misalign"), plot=False, quiet=True)
    x2, s2 = (np.array([getattr(v, a) for v in r2.values]) for a in ("value", "std"))
    o2 = obs[1:]
    assert np.all(np.abs(x2)[o2] < 3 * s2[o2]), (x2 / s2, o2)
    sharp = o2 & (s1[1:] < 0.25 * np.abs(truth[1:]))
    assert sharp.sum() >= 2
    assert np.all(np.abs(x2)[sharp] < 0.5 * np.abs(truth[1:])[sharp])
