"""navlab-new real --vehicle: the vehicle profiles' template values (navlab.templates.vehicles)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from navlab.cli import main_new
from navlab.core.config import load_config
from navlab.core.errors import ConfigError
from navlab.core.ini import read_ini
from navlab.templates import VEHICLES, new_workdir, template_classes
from navlab.templates.vehicles import Setting, VehicleProfile

ROOT = Path(__file__).resolve().parents[1]


def _same(a, b) -> bool:
    return np.array_equal(np.atleast_1d(np.asarray(a, dtype=float)),
                          np.atleast_1d(np.asarray(b, dtype=float)))


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_every_profile_loads_cleanly_with_its_values_and_reasons(tmp_path, name):
    wd = tmp_path / name
    new_workdir("real", wd, name)
    profile = VEHICLES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for cls in template_classes("real"):
            cfg = load_config(cls, wd)
            entries = read_ini(wd / cls.FILENAME).entries
            for key, setting in profile.files.get(cls.FILENAME, {}).items():
                assert _same(getattr(cfg, key), setting.value), (cls.FILENAME, key)
                assert f"[{name}: {setting.why}]" in entries[key].comment, (cls.FILENAME, key)
    assert f"Vehicle profile {name}" in (wd / "estimator.ini").read_text()


def test_auv_is_the_guides_example_and_the_default(tmp_path):
    new_workdir("real", tmp_path / "default")
    new_workdir("real", tmp_path / "auv", "auv")
    for cls in template_classes("real"):
        a = (tmp_path / "default" / cls.FILENAME).read_bytes()
        assert a == (tmp_path / "auv" / cls.FILENAME).read_bytes()
        assert VEHICLES["auv"].files.get(cls.FILENAME) is None


def test_car_and_walker_differ_in_the_constraint():
    car, walker = (VEHICLES[n].files["estimator.ini"] for n in ("car", "walker"))
    assert car["use_NHC"].value == 1 and walker["use_NHC"].value == 0
    assert "use_NHC" not in VEHICLES["ship"].files["estimator.ini"]     # a ship slides: off


#: the walk example's keys that navlab-tune estimated on that walk's own data (its
#: estimator.ini header, docs/real-data.md "The walk"): the walker profile keeps the datasheet
#: values a newcomer starts from and tunes (docs/tutorial-own-data.md); and its NHC, switched on
#: with a model fitted to how that walker carried that device (docs/real-data.md "The NHC of a
#: walker"), which a profile cannot know: the walker profile keeps it off
WALK_TUNED = ("pd_mn_", "std_Domg_gyro_bias", "T_Domg", "std_Df_acc_bias", "pd_w_ZARU", "use_NHC")


@pytest.mark.parametrize("name, example, tuned", [("car", "rtk-drive", ()),
                                                  ("walker", "walk", WALK_TUNED)])
def test_land_profiles_carry_their_examples_imu_tuning(name, example, tuned):
    """The car profile says it is the rtk-drive example's tuning: its IMU noise, bias and
    constraint keys agree with examples/rtk-drive/estimator.ini (a retuned example must retune
    its profile); the walker profile agrees with the walk example except where that was tuned
    on the walk's own data."""
    shipped = read_ini(ROOT / "examples" / example / "estimator.ini").entries
    checked = 0
    for key, setting in VEHICLES[name].files["estimator.ini"].items():
        if key.startswith(tuned):
            continue
        if key.startswith(("pd_mn_", "std_Domg_gyro_bias", "T_Domg", "std_Df_acc_bias", "T_Df",
                           "use_NHC", "use_ZARU", "pd_w_ZARU", "n_of_k", "max_KF",
                           "innov_gate")):
            assert _same(shipped[key].value, setting.value), (example, key)
            checked += 1
    assert checked >= (25 if not tuned else 12)


def test_a_profile_with_an_unknown_key_writes_nothing(tmp_path, monkeypatch):
    bad = VehicleProfile("bad", "a profile with a typo", {
        "estimator.ini": {"use_NHC": Setting(1, "ok")},
        "cov_matrix.ini": {"std_e_LB_L_x": Setting(0.5, "the _deg is missing")}})
    monkeypatch.setitem(VEHICLES, "bad", bad)
    with pytest.raises(ConfigError, match="std_e_LB_L_x"):
        new_workdir("real", tmp_path / "wd", "bad")
    assert not (tmp_path / "wd").exists()


def test_vehicle_is_for_real_workdirs_and_known_names(tmp_path, capsys):
    with pytest.raises(ConfigError, match="real-data working directory"):
        new_workdir("sim", tmp_path / "s", "car")
    with pytest.raises(ConfigError, match="car, walker, auv, ship"):
        new_workdir("real", tmp_path / "r", "tractor")
    assert main_new(["real", str(tmp_path / "w"), "--vehicle", "walker"]) == 0
    assert "for a walker" in capsys.readouterr().out
    assert main_new(["sim", str(tmp_path / "s2"), "--vehicle", "walker"]) == 2
    assert not (tmp_path / "s2").exists()
