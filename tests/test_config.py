"""navlab.core.config: the typed ini dataclasses against the guide's example files (Appendix E)."""

from __future__ import annotations

import dataclasses
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import navlab.sensors.configs as cfgmod
from navlab.core.config import PreprocConfig, ini_items, key_specs, load_config, write_config
from navlab.sensors.configs import CONFIG_CLASSES, CmpsSimConfig, CovMatrixConfig, DVLSimConfig, EstimatorConfig, IMUSimConfig, PosmSimConfig, SimulatorConfig, load_simulator_configs, reference_markdown
from navlab.core.errors import ConfigError, NavlabWarning
from navlab.sensors import registry
from navlab.core.ini import read_ini

from legacy_fixtures import APPENDIX_E, WORKDIR_2003, set_key

ROOT = Path(__file__).parents[1]

CMPS_MISSING = ("std_w_cmps_deg = 0.01 % deg\nstd_Dyaw_cmps_bias_deg = 0.9 % deg\n"
                "T_Dyaw_cmps_bias = 600 % s\n")
#: the navlab extension keys with their defaults, as specified for navlab (not in the 2003 guide)
EXTENSIONS = {
    SimulatorConfig: {"start_time_unix": 0, "raw_posm_wildpoint_fraction": 0.02,
                      "max_memory_MB": 1000.0, "max_sim_steps": 2e8,
                      "raw_posm_wildpoint_size_m": 25, "velm_available": 0,
                      "LBL_available": 0, "USBL_available": 0, "DVLwt_available": 0,
                      # base motion (navlab/simulator/basemotion.py): off by default
                      **{f"base_{n}_{k}": d for n, u, T in (
                          ("roll", "deg", 8.0), ("pitch", "deg", 6.0), ("yaw", "deg", 20.0),
                          ("heave", "m", 7.0))
                         for k, d in ((f"amplitude_{u}", 0.0), ("period_s", T),
                                      ("phase_deg", 0.0))},
                      "base_random_phase": 0, "vib_std_rate_deg_s": 0.0,
                      "vib_std_acc_horizontal": 0.0, "vib_std_acc_vertical": 0.0,
                      "vib_freq_low_Hz": 5.0, "vib_freq_high_Hz": 30.0, "vib_components": 16,
                      # the simulated ocean current (navlab/sensors/current.py): off
                      "simulate_current": 0, "current_components": 2, "std_current": 0.05, "T_current_s": 3600.0,
                      "std_current_const": 0.2, "h_current": 1.0},
    IMUSimConfig: {f"{p}_{a}": 0 for p in ("std_Domg_gyro_const", "std_Df_acc_const",
                                           "std_gyro_misalign_deg", "std_acc_misalign_deg")
                   for a in "xyz"},
    PosmSimConfig: {"std_Dp_posm_const_x": 0, "std_Dp_posm_const_y": 0},
    cfgmod.DepthmSimConfig: {"std_Dz_depthm_const": 0},
    DVLSimConfig: {**{f"{p}_{a}": 0 for p in ("std_Dv_DVL_const", "std_DVL_misalign_deg",
                                              "DVL_sf_known", "DVL_misalign_known_deg")
                      for a in "xyz"},
                   # the seabed and bottom lock (navlab/sensors/seabed.py): no seabed
                   "DVL_max_altitude_m": 200.0, "DVL_seabed_depth_m": 0.0,
                   "DVL_seabed_slope_north": 0.0, "DVL_seabed_slope_east": 0.0},
    CmpsSimConfig: {"std_Dyaw_cmps_const_deg": 0, "std_cmps_misalign_deg": 0,
                    "cmps_misalign_known_deg": 0},
    EstimatorConfig: {"max_KF_interval_s": 1.0, "std_w_ZUPT": 0.01, "ZUPT_rate_hz": 0.0,
                      "pd_mn_acc_per_speed": 0.0, "max_memory_MB": 1000.0,
                      "yaw_search_hypotheses": 1,
                      "yaw_search_window_s": 60.0, "estimate_IMU_scale_factors": 0,
                      "estimate_IMU_misalignment": 0,
                      **{f"{k}_{a}": d for a in "xyz" for k, d in (
                          ("std_Domg_gyro_sf", 1e-4), ("T_Domg_gyro_sf", float("inf")),
                          ("std_Df_acc_sf", 2e-4), ("T_Df_acc_sf", float("inf")),
                          ("std_gyro_misalign_deg", 0.05), ("T_gyro_misalign", float("inf")),
                          ("std_acc_misalign_deg", 0.05), ("T_acc_misalign", float("inf")))},
                      # GNSS velocity (navlab/sensors/velm.py)
                      **{f"std_w_velm_{a}": 0.05 for a in "xyz"},
                      "std_Dv_velm_bias_x": 0.005, "std_Dv_velm_bias_y": 0.005,
                      "std_Dv_velm_bias_z": 0.01, **{f"T_Dv_velm_bias_{a}": 60.0 for a in "xyz"},
                      # LBL acoustic ranges (navlab/sensors/lbl.py)
                      "std_w_LBL_m": 0.2, "std_w_LBL_rel": 5e-4, "std_Drho_LBL_bias": 0.1,
                      "T_Drho_LBL_bias": 600.0, "LBL_sound_speed_mps": 1500.0,
                      "LBL_turnaround_delay_s": 0.0,
                      **{f"LBL_lever_arm_{a}": 0.0 for a in "xyz"},
                      "LBL_transponder_file": "LBL_transponders.txt",
                      # USBL position fixes (navlab/sensors/usbl.py)
                      "std_w_USBL_m": 1.0, "std_w_USBL_rel": 0.005,
                      **{f"std_Dp_USBL_bias_{a}": 0.5 for a in "xy"},
                      **{f"T_Dp_USBL_bias_{a}": 300.0 for a in "xy"}, "USBL_vessel_depth_m": 3.0,
                      # DVL water track (navlab/sensors/dvl_wt.py)
                      **{f"{k}_{a}": d for a in "xyz" for k, d in (
                          ("std_w_DVLwt", 0.02), ("std_Dv_DVLwt_bias", 0.005),
                          ("T_Dv_DVLwt_bias", 600.0))},
                      # ZARU and NHC (navlab/sensors/zaru.py, nhc.py): off by default
                      "use_ZARU": 0, "pd_w_ZARU": 0.0, "use_NHC": 0, "std_w_NHC_y": 0.1,
                      "std_w_NHC_z": 0.1, "NHC_min_speed_mps": 1.0, "NHC_rate_hz": 0.0,
                      **{f"p_BIMU_BNHC_B{a}": 0.0 for a in "xyz"}, "NHC_vertical_dx_m": 0.0,
                      # the innovation gates (navlab/sensors/gating.py): off
                      **{f"innov_gate_{m}_pct": 0.0 for m in ("posm", "depthm", "DVL", "cmps",
                                                              "velm", "LBL", "USBL", "DVLwt",
                                                              "ZUPT", "ZARU", "NHC")},
                      "innov_gate_max_in_row": 0,
                      # the aiding sensors' rates (navlab/sensors/decimation.py): every one
                      **{f"{m}_rate_hz": 0.0 for m in ("posm", "depthm", "DVL", "cmps", "velm",
                                                       "LBL", "USBL", "DVLwt")},
                      # state blocks of their own (navlab/sensors/current.py, dvl.py): off
                      "estimate_current": 0, "current_components": 2, "std_current": 0.2, "T_current_s": 3600.0,
                      "estimate_DVL_sf": 0, "DVL_sf_components": 3, "DVL_calib_lin_from_file": 0,
                      "estimate_DVL_misalignment": 0,
                      **{f"{k}_{a}": d for a in "xyz" for k, d in (
                          ("std_Dv_DVL_sf", 5e-3), ("T_Dv_DVL_sf", float("inf")),
                          ("std_DVL_misalign_deg", 1.0), ("T_DVL_misalign", float("inf")),
                          ("std_DVL_lever_arm", 1.0), ("T_DVL_lever_arm", float("inf")))},
                      "estimate_DVL_lever_arm": 0,
                      # the compass misalignment block (navlab/sensors/cmps.py): off
                      "estimate_cmps_misalignment": 0, "std_cmps_misalign_deg": 1.0,
                      "T_cmps_misalign": float("inf")},
    CovMatrixConfig: {"velm_was_used_for_init": 0, "LBL_was_used_for_init": 0,
                      "USBL_was_used_for_init": 0, "DVLwt_was_used_for_init": 0},
    PreprocConfig: {**{f"IMU_{p}{a}_deg": 0 for p in ("orientation_", "") for a in ("roll", "pitch", "yaw")},
                    "IMU_time_lag_s": 0, "IMU_gyro_bias_from_static": 0, "rtk_max_Q": 0,
                    "DVL_water_track": 0, "DVL_seabed_depth_file": "",
                    "ZUPT_detect_speed_mps": 0, "ZUPT_min_duration_s": 3.0, "ZUPT_margin_s": 0.5,
                    "yaw_init_speed_mps": 1.0, "rtk_velocity": 0, "GNSS_vel_lag_s": 0.0,
                    "GNSS_vel_qlty2std_fctr": 1.0, "std_w_GNSS_vel_fxd": 0.0,
                    # GNSS errors that grow with the speed (navlab/preproc/importer.py)
                    "std_w_GNSS_vel_per_speed": 0.0, "std_w_GNSS_pos_per_speed_s": 0.0,
                    "std_w_GNSS_height_fxd": 0.0, "std_w_GNSS_height_per_speed_s": 0.0,
                    # the DVL scale factor navlab-calib writes (navlab/estimator/calib.py)
                    "DVL_sf_x": 0.0, "DVL_sf_y": 0.0, "DVL_sf_z": 0.0,
                    # the CSV column map (navlab/preproc/csv_logs.py): every csv_ key optional,
                    # a sensor without a file is not imported
                    **{k: s.default for k, s in key_specs(PreprocConfig).items()
                       if k.startswith("csv_")}},
}


@pytest.fixture(params=["appendix-e", "workdir-2003"])
def legacy_dir(tmp_path, request):
    """A working directory holding the legacy ini files: the guide's Appendix E as printed
    (LF, ASCII) with the three lost compass keys appended, or the 2003 working directory
    (CRLF, latin-1 comments, the keys restored in its cmps_sim.ini)."""
    wd = tmp_path / "wd"
    wd.mkdir()
    src = APPENDIX_E if request.param == "appendix-e" else WORKDIR_2003
    for p in src.glob("*.ini"):
        shutil.copy(p, wd / p.name)
    if src == APPENDIX_E:
        with open(wd / "cmps_sim.ini", "a") as fh:
            fh.write("\n" + CMPS_MISSING)
    return wd


def legacy_path(wd: Path, cls) -> Path:
    return next(p for p in wd.iterdir() if p.name.lower() == cls.FILENAME.lower())


def set_line(path: Path, key: str, value: str) -> int:
    """Replace the value of ``key`` in an ini file (every other byte kept); return its line
    number."""
    assert re.search(rf"(?m)^\s*{key}\s*=", path.read_bytes().decode("latin-1")), (key, path)
    return set_key(path, key, value)


#: the ini classes of the 2003 NavLab (not those of navlab's own extension sensors: velm_sim.ini)
LEGACY_CLASSES = [c for c in CONFIG_CLASSES
                  if c not in {s.sim_config for s in registry.aiding_sensors() if s.optional_keys}]


def test_legacy_set_loads_with_guide_values(legacy_dir, recwarn):
    for cls in LEGACY_CLASSES:
        cfg = load_config(cls, legacy_dir)
        ini = read_ini(legacy_path(legacy_dir, cls))
        specs = key_specs(cls)
        # every key of the guide's file is a required key, and nothing else is required
        assert {k for k, s in specs.items() if s.required} == set(ini.entries), cls.__name__
        for key, entry in ini.entries.items():
            assert getattr(cfg, key) == entry.value
            assert specs[key].example == entry.value, key      # templates = the guide's values
            assert cfg.where(key) == (legacy_path(legacy_dir, cls), entry.line)
        for key, spec in specs.items():
            if not spec.required:
                assert getattr(cfg, key) == spec.default
    assert not [w for w in recwarn if issubclass(w.category, NavlabWarning)]
    pre = load_config(PreprocConfig, legacy_dir)
    assert pre.alternative_sequentialfile_location == "G:\\RecordedData\\Run20010710_2\\data\\"
    assert pre.p_Bref_BIMU_Bx == -3.620 and type(pre.decimate_depthm) is int
    assert load_config(EstimatorConfig, legacy_dir).pd_mn_gyro_x == 2.91e-5
    assert load_config(PosmSimConfig, legacy_dir).std_posm_bias_is_depth_dependent == 0


def test_extension_keys_optional_with_defaults():
    for cls, ext in EXTENSIONS.items():
        specs = key_specs(cls)
        assert {k for k, s in specs.items() if s.extension} == set(ext), cls.__name__
        for k, d in ext.items():
            assert not specs[k].required and specs[k].default == d and specs[k].unit


def test_cmps_without_the_lost_keys_lists_all_three(tmp_path):
    shutil.copy(APPENDIX_E / "cmps_sim.ini", tmp_path / "cmps_sim.ini")
    with pytest.raises(ConfigError) as exc:
        load_config(CmpsSimConfig, tmp_path)
    msg = str(exc.value)
    assert "3 required keys missing" in msg
    for part in ("std_w_cmps_deg [deg]", "std_Dyaw_cmps_bias_deg [deg]", "T_Dyaw_cmps_bias [s]"):
        assert part in msg
    assert msg.startswith(str(tmp_path / "cmps_sim.ini"))


def test_two_spellings_is_an_error(legacy_dir):
    shutil.copy(legacy_dir / "Simulator.ini", legacy_dir / "simulator.ini")
    with pytest.raises(ConfigError) as exc:
        load_config(SimulatorConfig, legacy_dir)
    assert "Simulator.ini" in str(exc.value) and "simulator.ini" in str(exc.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="estimator.ini not found"):
        load_config(EstimatorConfig, tmp_path)
    assert load_config(EstimatorConfig, tmp_path, required=False) is None


def test_unknown_key_suggests(legacy_dir):
    path = legacy_dir / "DVL_sim.ini"
    n = len(path.read_bytes().splitlines())
    with open(path, "a") as fh:
        fh.write("std_w_DLV_x = 0.1 % typo\n")
    with pytest.warns(NavlabWarning) as rec:
        cfg = load_config(DVLSimConfig, legacy_dir)
    msg = str(rec[0].message)
    assert f"{path}:{n + 1}: std_w_DLV_x:" in msg and "did you mean 'std_w_DVL_x'" in msg
    assert cfg.std_w_DVL_x == 6e-3


def test_duplicate_key_last_wins(legacy_dir):
    path = legacy_dir / "DVL_sim.ini"
    first = set_line(path, "h_DVL", "1")
    n = len(path.read_bytes().splitlines())
    with open(path, "a") as fh:
        fh.write("h_DVL = 2\n")
    with pytest.warns(NavlabWarning, match=rf"{path}:{first}.*{path}:{n + 1}"):
        cfg = load_config(DVLSimConfig, legacy_dir)
    assert cfg.h_DVL == 2.0 and cfg.where("h_DVL")[1] == n + 1


@pytest.mark.parametrize("cls, key, value, what", [
    (DVLSimConfig, "std_w_DVL_y", "-6e-3", "standard deviation, >= 0"),
    (DVLSimConfig, "T_Dv_DVL_bias_z", "0", "time constant, > 0"),
    (DVLSimConfig, "h_DVL", "-1", "time step, > 0"),
    (SimulatorConfig, "h", "0", "time step, > 0"),
    (SimulatorConfig, "DVL_available", "2", "flag 0 or 1"),
    (SimulatorConfig, "random_seed", "1.5", "integer >= 0"),
    (SimulatorConfig, "Latitude_deg", "91", "latitude"),
    (PreprocConfig, "decimate_cmps", "3", "0, 1 or 2"),
    (PreprocConfig, "wht_part_GPS", "1.2", "fraction in [0, 1]"),
    (EstimatorConfig, "n_of_k_KF_per_reset", "0", "integer >= 1"),
    (EstimatorConfig, "yaw_deg", "north", "expected a number"),
    (EstimatorConfig, "z", "[1 2 3]", "vector"),
    (EstimatorConfig, "z", "NaN", "NaN"),
    (IMUSimConfig, "pd_mn_acc_x", "inf", "finite"),
])
def test_bad_value_names_file_line_key(legacy_dir, cls, key, value, what):
    path = legacy_path(legacy_dir, cls)
    line = set_line(path, key, value)
    with pytest.raises(ConfigError) as exc:
        load_config(cls, legacy_dir)
    assert str(exc.value).startswith(f"{path}:{line}: {key}: ")
    assert what in str(exc.value)


def test_values_that_are_allowed(legacy_dir):
    path = legacy_dir / "IMU_sim.ini"
    set_line(path, "T_Domg_gyro_bias_x", "Inf")         # infinite time constant: random constant
    set_line(path, "h_IMU", "[0.01]")                     # a 1-element Matlab vector is a number
    imu = load_config(IMUSimConfig, legacy_dir)
    assert imu.T_Domg_gyro_bias_x == np.inf and imu.h_IMU == 0.01
    set_line(legacy_dir / "preproc.ini", "alternative_sequentialfile_location", "2001")
    assert load_config(PreprocConfig, legacy_dir).alternative_sequentialfile_location == "2001"


def test_cross_checks_in_one_file(legacy_dir):
    line = set_line(legacy_dir / "Simulator.ini", "sim_stoptime", "0")
    with pytest.raises(ConfigError, match=rf"Simulator.ini:{line}: sim_stoptime: .*later"):
        load_config(SimulatorConfig, legacy_dir)
    set_line(legacy_dir / "Estimator.ini", "use_entire_IMU_interval", "0")
    set_line(legacy_dir / "Estimator.ini", "est_stoptime_desired", "10")
    with pytest.raises(ConfigError, match="est_stoptime_desired"):
        load_config(EstimatorConfig, legacy_dir)
    set_line(legacy_dir / "preproc.ini", "load_all_files", "0")
    set_line(legacy_dir / "preproc.ini", "file_stop_no", "3")
    with pytest.raises(ConfigError, match="file_stop_no"):
        load_config(PreprocConfig, legacy_dir)


def test_load_simulator_configs(legacy_dir):
    sc = load_simulator_configs(legacy_dir)
    assert sc.simulator.sim_stoptime == 240 and sc.IMU.h_IMU == 0.1 and sc.cmps.h_cmps == 0.4
    assert sc.DVL.vec("std_w_DVL").tolist() == [6e-3] * 3
    set_line(legacy_dir / "Simulator.ini", "DVL_available", "0")
    (legacy_dir / "DVL_sim.ini").unlink()                 # a disabled sensor needs no file
    sc = load_simulator_configs(legacy_dir)
    assert sc.DVL is None and sc.posm is not None


def test_sensor_step_shorter_than_h(legacy_dir):
    hline = set_line(legacy_dir / "Simulator.ini", "h", "0.1")
    line = set_line(legacy_dir / "cmps_sim.ini", "h_cmps", "0.05")
    with pytest.raises(ConfigError) as exc:
        load_simulator_configs(legacy_dir)
    msg = str(exc.value)
    assert msg.startswith(f"{legacy_dir / 'cmps_sim.ini'}:{line}: h_cmps: ")
    assert "h_cmps = 0.05 s" in msg and f"h = 0.1 s ({legacy_dir / 'Simulator.ini'}:{hline})" in msg


def test_write_config_round_trip(legacy_dir, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for cls in LEGACY_CLASSES:
        cfg = load_config(cls, legacy_dir)
        cfg = dataclasses.replace(cfg, **{k: (i + 1) / 7 for i, (k, s) in
                                          enumerate(key_specs(cls).items())
                                          if s.check in ("std", "number")})
        write_config(cfg, out / cls.FILENAME)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            again = load_config(cls, out)
        assert again == cfg
        items = [it for it in ini_items(cfg) if hasattr(it, "key")]
        assert [it.key for it in items] == list(key_specs(cls))


def test_direct_construction_is_checked():
    cfg = DVLSimConfig.example()
    assert cfg.h_DVL == 1.0 and cfg.source is None
    with pytest.raises(ConfigError, match="DVL_sim.ini: std_w_DVL_x: .*>= 0"):
        dataclasses.replace(cfg, std_w_DVL_x=-1.0)
    assert type(SimulatorConfig.example().IMU_available) is int


def test_vec_helper():
    cov = CovMatrixConfig.example()
    np.testing.assert_array_equal(cov.vec("std_e_LB_L_{}_deg"), [0.2, 0.2, 2])
    np.testing.assert_array_equal(cov.vec("std_dp_L"), [2, 2, 0.3])
    np.testing.assert_array_equal(PosmSimConfig.example().vec("std_w_posm_dp"), [1.5, 1.5])
    np.testing.assert_array_equal(PreprocConfig.example().vec("p_Bref_BDVL_B{}"),
                                  [-3.355, 0, 0.456])
    with pytest.raises(KeyError):
        cov.vec("nothing")


def test_every_key_documented():
    for cls in CONFIG_CLASSES:
        for key, spec in key_specs(cls).items():
            assert spec.unit and spec.meaning and spec.section, key


def test_reference_docs_up_to_date():
    committed = (ROOT / "docs" / "ini-reference.md").read_text(encoding="utf-8")
    assert committed == reference_markdown(), \
        "docs/ini-reference.md is stale: regenerate it with navlab.sensors.configs.reference_markdown()"
    rows = [line for line in committed.splitlines() if line.startswith("| `")]
    keys_of_rows = set()
    for line in rows:                     # one key a row, or the x, y, z keys of one quantity
        keys_of_rows.update(k.strip(" `") for k in line.split(" | ")[0].strip("| ").split(","))
    for cls in CONFIG_CLASSES:
        for key in key_specs(cls):
            assert key in keys_of_rows, key
