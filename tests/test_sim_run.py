"""navlab-sim end to end in temporary working directories: the guide's example, reproducibility,
sensor switching, time-vector and quality files, stale files, bad input."""

import filecmp
import math
from pathlib import Path

import numpy as np
import pytest

from navlab.core.errors import ConfigError, NavlabError
from navlab.simulator.run import run_simulator
from navlab.simulator.timevectors import make_and_save_sensor_tv, parse_tv_intervals

from legacy_fixtures import SIM_FILES, legacy_workdir

CMPS_KEYS = "std_w_cmps_deg = 0.01\nstd_Dyaw_cmps_bias_deg = 0.9\nT_Dyaw_cmps_bias = 600\n"

SIM_INI = """sim_starttime = 0
sim_stoptime = {stop}
h = {h}
IMU_available = 1
posm_available = {posm}
depthm_available = 1
DVL_available = 1
cmps_available = 1
save_sim_data_to_files = 1
random_seed = {seed}
skip_simulation_plot = 1
Latitude_deg = 60
Longitude_deg = 10
Wander_azimuth_deg = 0
z = 50
roll_deg = 0
pitch_deg = 0
yaw_deg = 90
v_EB_B_x = 2
v_EB_B_y = 0
v_EB_B_z = 0
"""
SENSOR_INI = {
    "IMU_sim.ini": """IMU_tv_from_file = 0\nh_IMU = {h_IMU}
pd_mn_gyro_x = 2.91e-5\npd_mn_gyro_y = 2.91e-5\npd_mn_gyro_z = 2.91e-5
std_Domg_gyro_bias_x = 4.85e-6\nstd_Domg_gyro_bias_y = 4.85e-6\nstd_Domg_gyro_bias_z = 4.85e-6
T_Domg_gyro_bias_x = 600\nT_Domg_gyro_bias_y = 600\nT_Domg_gyro_bias_z = 600
std_Domg_gyro_sf_x = 1e-4\nstd_Domg_gyro_sf_y = 1e-4\nstd_Domg_gyro_sf_z = 1e-4
pd_mn_acc_x = 9.81e-5\npd_mn_acc_y = 9.81e-5\npd_mn_acc_z = 9.81e-5
std_Df_acc_bias_x = 1.1e-2\nstd_Df_acc_bias_y = 1.1e-2\nstd_Df_acc_bias_z = 1.1e-2
T_Df_acc_bias_x = 600\nT_Df_acc_bias_y = 600\nT_Df_acc_bias_z = 600
std_Df_acc_sf_x = 2e-4\nstd_Df_acc_sf_y = 2e-4\nstd_Df_acc_sf_z = 2e-4
std_gyro_misalign_deg_x = 0.01\nstd_acc_misalign_deg_z = 0.01
""",
    "posm_sim.ini": """posm_tv_from_file = {posm_tv}\nh_posm = 5
std_w_posm_dp_x = 1.5\nstd_w_posm_dp_y = 1.5\nstd_posm_bias_is_depth_dependent = 0
std_Dp_posm_bias_angle_deg = 0.3\nstd_Dp_posm_bias_x = 2\nstd_Dp_posm_bias_y = 2
T_Dp_posm_bias_x = 60\nT_Dp_posm_bias_y = 60
""",
    "depthm_sim.ini": """depthm_tv_from_file = 0\nh_depthm = 0.5
std_w_depthm = 0.02\nstd_Dz_depthm_bias = 0.15\nT_Dz_depthm_bias = 100
""",
    "DVL_sim.ini": """DVL_tv_from_file = 0\nh_DVL = 1
std_w_DVL_x = 6e-3\nstd_w_DVL_y = 6e-3\nstd_w_DVL_z = 6e-3
std_Dv_DVL_bias_x = 3e-3\nstd_Dv_DVL_bias_y = 3e-3\nstd_Dv_DVL_bias_z = 3e-3
T_Dv_DVL_bias_x = 800\nT_Dv_DVL_bias_y = 800\nT_Dv_DVL_bias_z = 800
std_Dv_DVL_sf_x = 100e-6\nstd_Dv_DVL_sf_y = 100e-6\nstd_Dv_DVL_sf_z = 100e-6
""",
    "cmps_sim.ini": "cmps_tv_from_file = 0\nh_cmps = 0.4\n" + CMPS_KEYS,
}
TRAJRATE_PY = """import math
def trajrate(t, h):
    omg = [0.0, math.radians(7 * math.sin(0.17 * 2 * math.pi * t)), 0.01]
    vd = [0.21, 0.0, 0.0] if 10 <= t < 20 else [0.0, 0.0, 0.0]
    return omg, vd
"""


def make_workdir(d: Path, *, stop=60, h=0.1, h_IMU=0.1, seed=1977, posm=1, posm_tv=0,
                 trajrate=TRAJRATE_PY) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "simulator.ini").write_text(SIM_INI.format(stop=stop, h=h, seed=seed, posm=posm))
    for name, text in SENSOR_INI.items():
        (d / name).write_text(text.format(h_IMU=h_IMU, posm_tv=posm_tv))
    (d / "trajrate.py").write_text(trajrate)
    return d


def _data_files(d: Path):
    return sorted(p.name for p in (d / "data").glob("*.txt"))


def test_guide_example_workdir_runs_as_is(tmp_path):
    """The 2003 legacy working directory (tests/data/legacy/workdir-2003: the guide's Simulator.ini
    and sensor files, CRLF, latin-1 comments, Trajrate.m with a function header) runs as it is."""
    wd = legacy_workdir(tmp_path / "guide", names=SIM_FILES + ("Trajrate.m",))
    r = run_simulator(wd, quiet=True, plot=False)
    assert r.seed == 1977
    assert r.counts == {"IMU": 2400, "posm": 49, "depthm": 481, "DVL": 241, "cmps": 601}
    d = wd / "data"
    imu_tv = np.loadtxt(d / "IMU_tv.txt")
    assert imu_tv[0] == pytest.approx(0.1) and imu_tv[-1] == pytest.approx(240.0)
    pos = np.loadtxt(d / "true_position.txt")
    assert pos.shape == (2401, 4) and pos[0, 0] == 0.0
    assert pos[0, 1] == pytest.approx(math.radians(60)) and pos[0, 3] == 50.0
    vel = np.loadtxt(d / "true_velocity.txt")
    assert vel[-1, 1] == pytest.approx(2.0 + 2.1, abs=1e-12)   # accelerated 100..110 s
    att = np.loadtxt(d / "true_attitude.txt")
    # pitch = int 7 sin(2 pi 0.17 t) deg/s: max 2 * 7 / (2 pi 0.17) deg
    assert np.degrees(att[:, 2].max()) == pytest.approx(14 / (2 * math.pi * 0.17), rel=1e-3)
    assert float(np.loadtxt(d / "start_time.txt")) == 0.0
    yaw = np.loadtxt(d / "sav_yaw_north_cmps_m.txt")
    assert np.all((yaw >= 0) & (yaw < 2 * math.pi))
    assert (d / "sim_ini_used" / "Trajrate.m").is_file()
    from navlab.core.results import load_results
    res = load_results(wd, store="sim")
    assert res["sav_Domg_gyro_bias"].shape == (2400, 3)
    assert "random_seed = 1977" in (wd / "simulator_log.txt").read_text()


def test_same_seed_gives_byte_identical_files_and_sensors_are_independent(tmp_path):
    a = run_simulator(make_workdir(tmp_path / "a"), quiet=True, plot=False)
    b = run_simulator(make_workdir(tmp_path / "b"), quiet=True, plot=False)
    names = _data_files(tmp_path / "a")
    assert names == _data_files(tmp_path / "b") and "sav_n_E_posm_m.txt" in names
    match, mismatch, errors = filecmp.cmpfiles(tmp_path / "a" / "data", tmp_path / "b" / "data",
                                               names, shallow=False)
    assert not mismatch and not errors
    c = run_simulator(make_workdir(tmp_path / "c", posm=0), quiet=True, plot=False)
    assert "posm" not in c.counts
    for name in ("sav_delta_theta_gyro_m.txt", "sav_v_EB_B_DVL_m.txt", "sav_z_depthm_m.txt"):
        assert filecmp.cmp(tmp_path / "a" / "data" / name, tmp_path / "c" / "data" / name,
                           shallow=False)
    d = run_simulator(make_workdir(tmp_path / "d", seed=1978), quiet=True, plot=False)
    assert not filecmp.cmp(tmp_path / "a" / "data" / "sav_delta_v_acc_m.txt",
                           tmp_path / "d" / "data" / "sav_delta_v_acc_m.txt", shallow=False)
    assert a.counts == b.counts == d.counts


def test_seed_zero_is_drawn_logged_and_repeatable(tmp_path):
    r = run_simulator(make_workdir(tmp_path / "z", seed=0, stop=5), quiet=True, plot=False)
    assert r.seed > 0
    assert f"random_seed = {r.seed}" in (tmp_path / "z" / "simulator_log.txt").read_text()
    r2 = run_simulator(make_workdir(tmp_path / "z2", seed=r.seed, stop=5), quiet=True, plot=False)
    assert filecmp.cmp(tmp_path / "z" / "data" / "sav_delta_v_acc_m.txt",
                       tmp_path / "z2" / "data" / "sav_delta_v_acc_m.txt", shallow=False)
    assert r2.seed == r.seed


def test_error_free_imu_measures_the_truth(tmp_path):
    wd = make_workdir(tmp_path / "w", stop=10, h=0.01, h_IMU=0.05)
    text = (wd / "IMU_sim.ini").read_text()
    import re
    text = re.sub(r"(= )[0-9.e-]+", r"\g<1>0", text)
    text = text.replace("h_IMU = 0", "h_IMU = 0.05").replace("T_Domg_gyro_bias_x = 0",
                                                             "T_Domg_gyro_bias_x = 600")
    text = re.sub(r"(T_\w+ = )0\b", r"\g<1>600", text)
    (wd / "IMU_sim.ini").write_text(text)
    r = run_simulator(wd, quiet=True, plot=False)
    imu = r.sensors["IMU"]
    tv, dth = imu.tv, imu.measurements["sav_delta_theta_gyro_m"]
    assert tv[0] == pytest.approx(0.05) and len(tv) == 200
    true = r.truth.delta_theta.reshape(200, 5, 3).sum(axis=1)
    np.testing.assert_array_equal(dth, true)


def test_tv_file_quality_intervals_and_stale_files(tmp_path, capsys):
    wd = make_workdir(tmp_path / "q", posm_tv=1)
    p = make_and_save_sensor_tv(wd, "posm", parse_tv_intervals("0 20 0.5\n40 50 1 % dense"))
    assert p.name == "posm_tv_desired.txt"
    (wd / "DVL_sim_quality_intervals.txt").write_text(
        "10 20 0.1 0.1 0.1 0.05 0.05 0.05 600 600 600\n30 40 0.3 0.3 0.3 0.05 0.05 0.05 60 60 60\n")
    r = run_simulator(wd, quiet=True, plot=False)
    posm_tv = np.loadtxt(wd / "data" / "posm_tv.txt")
    expected = np.r_[np.arange(0, 20.01, 2.0), np.arange(40, 50.01, 1.0)]
    np.testing.assert_allclose(posm_tv, expected, atol=1e-9)
    q = np.loadtxt(wd / "DVL_sim_quality.txt")
    dvl_tv = np.loadtxt(wd / "data" / "DVL_tv.txt")
    assert q.shape == (len(dvl_tv), 9)
    np.testing.assert_array_equal(q[(dvl_tv >= 10) & (dvl_tv <= 20), 0], 0.1)
    np.testing.assert_array_equal(q[(dvl_tv >= 30) & (dvl_tv <= 40), :3], 0.3)
    np.testing.assert_array_equal(q[dvl_tv < 10, 3], 3e-3)
    w = r.sensors["DVL"].errors.white
    assert np.std(w[(dvl_tv >= 30) & (dvl_tv <= 40)]) > 10 * np.std(w[dvl_tv < 10])
    # switch posm off: its old files stay and are named in a warning
    (wd / "simulator.ini").write_text(SIM_INI.format(stop=60, h=0.1, seed=1977, posm=0))
    capsys.readouterr()
    run_simulator(wd, quiet=True, plot=False)
    err = capsys.readouterr().err
    assert "posm_tv.txt" in err and "sav_n_E_posm_m.txt" in err
    assert (wd / "data" / "posm_tv.txt").is_file()


def test_parse_tv_intervals_forms():
    assert parse_tv_intervals(["0:100:1", "200:300:0.5"]) == [(0, 100, 1), (200, 300, 0.5)]
    assert parse_tv_intervals(["0", "10", "2"]) == [(0, 10, 2)]
    with pytest.raises(ConfigError):
        parse_tv_intervals("0 10")
    with pytest.raises(ConfigError):
        parse_tv_intervals("0 10 x")


@pytest.mark.parametrize("change,match", [
    (("simulator.ini", "h = 0.1", "h = 0"), "h"),
    (("simulator.ini", "sim_stoptime = 5", "sim_stoptime = 0"), "sim_stoptime"),
    (("DVL_sim.ini", "h_DVL = 1", "h_DVL = 0.05"), "h_DVL"),
    (("IMU_sim.ini", "h_IMU = 0.1", "h_IMU = 0.15"), "h_IMU"),
    (("trajrate.py", "return omg, vd", "return omg, vd[:2]"), "v_EB_B_d_a"),
    (("trajrate.py", "return omg, vd", "return omg, 1 / 0"), "ZeroDivision"),
])
def test_bad_input_is_one_clear_error(tmp_path, change, match):
    wd = make_workdir(tmp_path / "bad", stop=5)
    name, old, new = change
    text = (wd / name).read_text()
    assert old in text
    (wd / name).write_text(text.replace(old, new))
    with pytest.raises(NavlabError, match=match):
        run_simulator(wd, quiet=True, plot=False)


def test_raw_logs_are_written_through_the_command(tmp_path):
    """navlab-sim --raw-logs DIR writes the raw sensor logs and the absolute-time truth files."""
    from navlab.cli import main_sim
    wd = make_workdir(tmp_path / "r", stop=20)
    raw = tmp_path / "raw"
    assert main_sim(["-C", str(wd), "-q", "--no-plot", "--raw-logs", str(raw)]) == 0
    names = {p.name for p in raw.rglob("*.txt")}
    assert {"IMUInertialData0001.txt", "raw_posm.txt", "true_wildpoints.txt",
            "true_position.txt"} <= names
    truth = np.loadtxt(raw / "true_position.txt")
    rel = np.loadtxt(wd / "data" / "true_position.txt")
    start = float((wd / "data" / "start_time.txt").read_text())
    assert np.allclose(truth[:, 0], rel[:, 0] + start, rtol=0, atol=1e-6)


def test_true_imu_increments_are_stored_for_the_error_plots(tmp_path):
    """The sim store holds the error-free increments: measured minus true, less the stored scale
    factor, misalignment and biases, leaves exactly white noise of std pd sqrt(h_IMU)."""
    from navlab.core.config import load_config
    from navlab.sensors.configs import IMUSimConfig
    from navlab.core.results import load_results
    from navlab.simulator import sensors as S
    wd = make_workdir(tmp_path / "t", stop=120)
    run_simulator(wd, quiet=True, plot=False)
    sim = load_results(wd, store="sim")
    from navlab.sensors.base import misalignment_R_SB, scale_and_misalign
    cfg = load_config(IMUSimConfig, wd)
    h_IMU = cfg.h_IMU
    for meas, true, sf, mis, bias, const, pd in (
            ("sav_delta_theta_gyro_m", "sav_delta_theta_true", "Domg_gyro_sf", "gyro_misalign",
             "sav_Domg_gyro_bias", "Domg_gyro_const", cfg.vec("pd_mn_gyro")),
            ("sav_delta_v_acc_m", "sav_delta_v_true", "Df_acc_sf", "acc_misalign",
             "sav_Df_acc_bias", "Df_acc_const", cfg.vec("pd_mn_acc"))):
        m = np.loadtxt(wd / "data" / f"{meas}.txt")
        assert sim[true].shape == m.shape
        model = scale_and_misalign(np.asarray(sim[true]), np.asarray(sim[sf]),
                                   misalignment_R_SB(np.asarray(sim[mis])))
        white = m - model - (np.asarray(sim[bias]) + np.asarray(sim[const])) * h_IMU
        assert np.allclose(np.sqrt(np.mean(white ** 2, axis=0)), pd * np.sqrt(h_IMU), rtol=0.1)
