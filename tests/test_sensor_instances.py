"""Further sensors a working directory declares in sensors.ini (navlab/sensors/instances.py):
the file's checks, the registration for a command's run only, figure numbers that do not move
when a name is appended, and the commands end to end with a second DVL."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.cli import main_est, main_new, main_sim
from navlab.core.errors import ConfigError
from navlab.sensors import registry
from navlab.sensors.instances import (FIGURES_PER_DVL, FIRST_FIGURE, declared_dvls,
                                      workdir_sensors)

from ini_helpers import set_keys


def _wd(tmp_path, text: str):
    wd = tmp_path / "wd"
    wd.mkdir(exist_ok=True)
    (wd / "sensors.ini").write_text(text)
    return wd


def test_no_file_no_sensors(tmp_path):
    assert declared_dvls(tmp_path) == ()
    with workdir_sensors(tmp_path) as names:
        assert names == ()


@pytest.mark.parametrize("text, line, what", [
    ("% two DVLs\nfurther_DVL = DVL2\n", 2, "unknown key"),
    ("further_DVLs = DVL2, 2nd\n", 1, "'2nd' is not a name"),
    ("further_DVLs = DVL2, dvl2\n", 1, "given twice"),
    ("further_DVLs = posm\n", 1, "built-in sensor"),
    ("further_DVLs = DVL2wt\n", 1, "ends in 'wt'"),
    ("further_DVLs = " + ", ".join(f"D{k}" for k in range(11)) + "\n", 1, "at most 10"),
])
def test_a_bad_file_is_one_error_naming_file_line_and_key(tmp_path, text, line, what):
    wd = _wd(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        declared_dvls(wd)
    msg = str(exc.value)
    assert "sensors.ini" in msg and f":{line}" in msg and what in msg, msg


@settings(max_examples=30, deadline=None)
@given(st.lists(st.from_regex(r"D[a-v][0-9]{0,3}", fullmatch=True), min_size=1, max_size=10,
                unique_by=str.lower))
def test_the_names_come_back_as_written(tmp_path_factory, names):
    wd = _wd(tmp_path_factory.mktemp("p"), "further_DVLs = " + ", ".join(names) + "  % names\n")
    assert declared_dvls(wd) == tuple(names)


def test_registered_for_the_block_only_with_stable_figures(tmp_path):
    wd = _wd(tmp_path, "further_DVLs = DVL2\n")
    before = (registry.aiding_names(), [b.group for b in registry.state_blocks()])
    with workdir_sensors(wd) as names:
        assert names == ("DVL2",)
        assert registry.aiding_names()[-2:] == ("DVL2", "DVL2wt")
        assert [b.group for b in registry.state_blocks()][-3:] == ["DVL2_sf", "DVL2_misalign",
                                                                    "DVL2_lever"]
        d2 = registry.get("DVL2")
        first = (d2.bias.figures, d2.innov_figure, d2.calib.sf.figures)
        assert d2.bias.figures.bias == FIRST_FIGURE and d2.innov_figure == FIRST_FIGURE + 4
        assert registry.get("DVL2wt").innov_figure == FIRST_FIGURE + 9
        with workdir_sensors(wd):                 # nested (a command calling a command)
            assert registry.aiding_names().count("DVL2") == 1
        assert "DVL2" in registry.aiding_names()
    assert (registry.aiding_names(), [b.group for b in registry.state_blocks()]) == before
    (wd / "sensors.ini").write_text("further_DVLs = DVL2, DVL3\n")   # one appended
    with workdir_sensors(wd):
        d2 = registry.get("DVL2")
        assert (d2.bias.figures, d2.innov_figure, d2.calib.sf.figures) == first
        assert registry.get("DVL3").bias.figures.bias == FIRST_FIGURE + FIGURES_PER_DVL
    inner = tmp_path / "inner"                    # a nested command on another directory
    inner.mkdir()
    (inner / "sensors.ini").write_text("further_DVLs = DVL2, DVL3\n")
    with workdir_sensors(_wd(tmp_path, "further_DVLs = DVL2\n")):
        with workdir_sensors(inner):              # DVL2 made already: DVL3 keeps its place
            assert registry.get("DVL3").bias.figures.bias == FIRST_FIGURE + FIGURES_PER_DVL
            assert registry.aiding_names().count("DVL2") == 1
        assert "DVL3" not in registry.aiding_names()


@pytest.mark.slow
def test_the_commands_simulate_and_estimate_a_second_dvl(tmp_path):
    """navlab-new writes DVL2's ini files when sensors.ini is there first; navlab-sim simulates
    it (DVL2_available = 1) and navlab-est uses it, each registering it for its own run."""
    wd = _wd(tmp_path, "further_DVLs = DVL2   % the second DVL\n")
    assert main_new(["sim", str(wd), "-q"]) == 0
    assert (wd / "DVL2_sim.ini").is_file() and (wd / "DVL2wt_sim.ini").is_file()
    assert "std_w_DVL2_x" in (wd / "estimator.ini").read_text()
    assert "estimate_DVL2_sf" in (wd / "estimator.ini").read_text()
    set_keys(wd / "simulator.ini", sim_stoptime=60.0, DVL2_available=1, skip_simulation_plot=1)
    set_keys(wd / "estimator.ini", skip_estimation_plot=1)
    assert main_sim(["-C", str(wd), "-q"]) == 0
    tv = np.loadtxt(wd / "data" / "DVL2_tv.txt")
    assert tv.size >= 50
    assert "DVL2" not in registry.aiding_names()
    assert main_est(["-C", str(wd), "-q"]) == 0
    from navlab.core.results import load_results
    st = load_results(wd)
    assert np.asarray(st["sav_Dv_DVL2_bias_smooth"]).shape == (np.asarray(st["KF_tv"]).size, 3)
    assert np.asarray(st["DVL2_innov_tv"]).size >= 0.9 * tv.size      # its measurements used
    assert "DVL2" not in registry.aiding_names()


def test_a_further_dvl_has_a_range_of_its_own():
    """``<name>_max_altitude_m`` in its <name>_sim.ini: bottom lock of DVL2 (and water track of
    DVL2wt, its complement) from the first DVL's seabed plane and DVL2's own range; 0: the
    first DVL's range."""
    from types import SimpleNamespace as NS

    from navlab.sensors.dvl_bt import bottom_track_sensor
    from navlab.sensors.dvl_wt import water_track_sensor
    d2 = bottom_track_sensor("DVL2", (141, 142, 143, 144, 145))
    wt = water_track_sensor("DVL2wt", (136, 137, 138, 139, 140), bottom="DVL2")
    assert "DVL2_max_altitude_m" in d2.sim_config.__dataclass_fields__
    dvl = NS(DVL_seabed_depth_m=300.0, DVL_seabed_slope_north=0.0, DVL_seabed_slope_east=0.0,
             DVL_max_altitude_m=200.0)
    cfgs = NS(simulator=NS(Latitude_deg=60.0, Longitude_deg=5.0),
              sensors={"DVL": dvl, "DVL2": NS(DVL2_max_altitude_m=100.0)})
    truth = NS(lat=np.radians(np.full(5, 60.0)), lon=np.radians(np.full(5, 5.0)),
               z=np.array([50.0, 150.0, 210.0, 250.0, 320.0]))     # altitude 250 .. -20 m
    assert d2.sim_select(truth, cfgs).tolist() == [False, False, True, True, False]
    assert wt.sim_select(truth, cfgs).tolist() == [True, True, False, False, True]
    cfgs.sensors["DVL2"] = NS(DVL2_max_altitude_m=0.0)
    assert d2.sim_select(truth, cfgs).tolist() == [False, True, True, True, False]
    from navlab.sensors.dvl import DVL
    assert DVL.sim_select(truth, cfgs).tolist() == [False, True, True, True, False]


def test_removing_and_registering_a_built_in_again_moves_no_menu_path():
    """The built-in late definitions (LBL, USBL, DVLwt, the compass misalignment block) keep
    their own order in the menus after a temporary removal (registry.stable_order)."""
    import navlab.plot.menu as M
    before = M.all_paths(M.build_main_menu())
    defs = [registry.get(n) for n in ("LBL", "USBL", "DVLwt")]
    try:
        for d in defs:
            registry.unregister(d.name)
    finally:
        for d in defs:
            registry.register(d)
    assert M.all_paths(M.build_main_menu()) == before
