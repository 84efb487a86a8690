"""navlab.templates.new_workdir: template working directories for navlab-new."""

from __future__ import annotations

import importlib.util
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from navlab.core.config import key_specs, load_config
from navlab.sensors.configs import CONFIG_CLASSES, CmpsSimConfig, EstimatorConfig, load_simulator_configs
from navlab.core.errors import ConfigError
from navlab.core.ini import read_ini
from navlab.templates import new_workdir, template_classes

from legacy_fixtures import APPENDIX_E


def load_trajrate(wd: Path):
    spec = importlib.util.spec_from_file_location("user_trajrate", wd / "trajrate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.trajrate


def test_sim_workdir_loads_cleanly(tmp_path):
    wd = tmp_path / "run1"
    created = new_workdir("sim", wd)
    names = sorted(p.name for p in wd.iterdir())
    assert names == sorted(["simulator.ini", "IMU_sim.ini", "posm_sim.ini", "depthm_sim.ini",
                            "DVL_sim.ini", "cmps_sim.ini", "velm_sim.ini", "LBL_sim.ini",
                            "USBL_sim.ini", "DVLwt_sim.ini", "estimator.ini",
                            "cov_matrix.ini", "trajrate.py", "data"])
    assert (wd / "data").is_dir() and set(created) == set(wd.iterdir())
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # no unknown or duplicate keys
        sc = load_simulator_configs(wd)
        for cls in template_classes("sim"):
            cfg = load_config(cls, wd)
            assert cfg == cls.example()
    assert sc.cmps.std_w_cmps_deg == 0.01 and sc.cmps.std_Dyaw_cmps_bias_deg == 0.9
    assert sc.cmps.T_Dyaw_cmps_bias == 600


def test_every_key_with_a_unit_comment(tmp_path):
    new_workdir("sim", tmp_path / "s")
    new_workdir("real", tmp_path / "r")
    for cls in CONFIG_CLASSES:
        folder = tmp_path / ("r" if cls in template_classes("real") else "s")
        ini = read_ini(folder / cls.FILENAME)
        specs = key_specs(cls)
        assert list(ini.entries) == list(specs)          # every key, extensions included
        for key, entry in ini.entries.items():
            unit = specs[key].unit
            assert entry.comment, key
            if unit not in ("", "-"):
                assert entry.comment.startswith(unit + ": "), (key, entry.comment)
            if specs[key].extension:
                assert "navlab extension" in entry.comment


def test_template_values_are_the_guides(tmp_path):
    new_workdir("sim", tmp_path / "s")
    new_workdir("real", tmp_path / "r")
    checked = 0
    for legacy in APPENDIX_E.glob("*.ini"):
        folder = tmp_path / ("r" if legacy.name == "preproc.ini" else "s")
        ours = read_ini(folder / legacy.name.lower().replace("imu_sim", "IMU_sim")
                        .replace("dvl_sim", "DVL_sim"))
        for key, entry in read_ini(legacy).entries.items():
            assert ours[key] == entry.value, (legacy.name, key)
            checked += 1
    assert checked == 227
    est = read_ini(tmp_path / "s" / "estimator.ini")
    cmps = read_ini(tmp_path / "s" / "cmps_sim.ini")
    for key in ("std_w_cmps_deg", "std_Dyaw_cmps_bias_deg", "T_Dyaw_cmps_bias"):
        assert cmps[key] == est[key]


def test_real_workdir(tmp_path):
    wd = tmp_path / "real"
    new_workdir("real", wd)
    assert sorted(p.name for p in wd.iterdir()) == ["cov_matrix.ini", "data", "estimator.ini",
                                                    "preproc.ini"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for cls in template_classes("real"):
            load_config(cls, wd)


def test_refuses_to_overwrite(tmp_path):
    wd = tmp_path / "w"
    new_workdir("sim", wd)
    (wd / "estimator.ini").write_text("% mine\n")
    before = {p.name: p.read_bytes() for p in wd.iterdir() if p.is_file()}
    with pytest.raises(ConfigError, match="refusing to overwrite"):
        new_workdir("sim", wd)
    with pytest.raises(ConfigError, match="estimator.ini"):
        new_workdir("real", wd)
    assert {p.name: p.read_bytes() for p in wd.iterdir() if p.is_file()} == before
    other = tmp_path / "o"
    other.mkdir()
    (other / "Simulator.ini").write_text("% legacy spelling\n")
    with pytest.raises(ConfigError, match="Simulator.ini"):
        new_workdir("sim", other)
    assert sorted(p.name for p in other.iterdir()) == ["Simulator.ini"]   # nothing written


def test_existing_empty_folder_and_bad_kind(tmp_path):
    (tmp_path / "e" / "data").mkdir(parents=True)
    new_workdir("real", tmp_path / "e")
    assert (tmp_path / "e" / "preproc.ini").is_file()
    with pytest.raises(ConfigError, match="unknown working directory kind"):
        new_workdir("both", tmp_path / "x")


def test_trajrate_reproduces_the_guides_example(tmp_path):
    new_workdir("sim", tmp_path / "s")
    trajrate = load_trajrate(tmp_path / "s")
    f = 0.17
    omg, vd = trajrate(0.0, 0.1)
    omg, vd = np.asarray(omg, dtype=float), np.asarray(vd, dtype=float)
    assert omg.shape == (3,) and vd.shape == (3,)
    np.testing.assert_array_equal(omg, 0) and np.testing.assert_array_equal(vd, 0)
    omg, _ = trajrate(1 / (4 * f), 0.1)                  # quarter period: peak rate 7 deg/s
    np.testing.assert_allclose(omg, [0, 7 * np.pi / 180, 0], rtol=1e-14, atol=1e-17)
    omg, _ = trajrate(3 / (4 * f), 0.1)
    np.testing.assert_allclose(omg, [0, -7 * np.pi / 180, 0], rtol=1e-14, atol=1e-17)
    # the guide: "increase the forward speed with 2.1 m/s in the interval 100 to 110 seconds"
    h = 0.1
    t = np.arange(2400) * h
    dv = sum(np.asarray(trajrate(ti, h)[1]) * h for ti in t)
    np.testing.assert_allclose(dv, [2.1, 0, 0], rtol=1e-9, atol=1e-15)
    assert trajrate(99.99, h)[1][0] == 0 and trajrate(100.0, h)[1][0] == 0.21
    assert trajrate(110.0, h)[1][0] == 0
    # the pitch rate follows 7 deg/s * sin(2 pi 0.17 t) at any time, roll and yaw rates stay zero
    rng = np.random.default_rng(3)
    for ti in rng.uniform(0, 240, 50):
        omg, _ = trajrate(ti, h)
        assert omg[0] == 0 and omg[2] == 0
        assert abs(omg[1] - np.deg2rad(7) * np.sin(2 * np.pi * f * ti)) < 1e-15


def test_estimator_template_matches_example(tmp_path):
    new_workdir("real", tmp_path / "r")
    est = load_config(EstimatorConfig, tmp_path / "r")
    assert est.max_KF_interval_s == 1.0 and est.std_w_ZUPT == 0.01
    assert est.pd_mn_gyro_x == 2.91e-5 and est.n_of_k_KF_per_reset == 5
    assert CmpsSimConfig.example().std_Dyaw_cmps_const_deg == 0
    text = (tmp_path / "r" / "estimator.ini").read_text()
    assert re.search(r"^max_KF_interval_s\s+= 1\s+% s: ", text, re.M)
