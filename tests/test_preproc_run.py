"""navlab-preproc end to end on raw logs written by the simulator (navlab.simulator.rawlogs):
the D.2 output against the simulator's clean files, messy logs, interaction, file selection,
no partial output, and (slow) the Estimator fed by preproc against the Estimator fed by the
simulator's clean files."""

from __future__ import annotations

import importlib.util
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from ini_helpers import set_keys

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D

TRAJRATE = '''import numpy as np
def trajrate(t, h):
    """gentle pitch and yaw oscillations at constant speed"""
    return (np.array([0.0, np.deg2rad(1.0) * np.cos(2 * np.pi * t / 40.0),
                      np.deg2rad(2.0) * np.sin(2 * np.pi * t / 90.0)]), np.zeros(3))
'''

PREPROC = dict(  # lever arms are the guide's HUGIN 3000 values (template); these are added
    DVL_roll_deg=0.5, DVL_pitch_deg=-0.3, DVL_yaw_deg=1.0, cmps_roll_deg=0.2, cmps_pitch_deg=0.1,
    cmps_yaw_deg=-0.7, Domg_gyro_constant_deg_pr_h_x=1.0, Domg_gyro_constant_deg_pr_h_z=-2.0,
    Df_acc_constant_mg_y=1.5, use_entire_interval_first_time=1,
    use_entire_interval_second_time=1, decimate_depthm=0, decimate_cmps=0,
    std_DGPS_HiPAP_bias_fxd_x=2.0, std_DGPS_HiPAP_bias_fxd_y=2.0, T_Dp_DGPS_HiPAP_bias_x=60,
    T_Dp_DGPS_HiPAP_bias_y=60)


def make_sim(root: Path, *, stop=120.0, seed=11, wild_fraction=0.05, posm_std=0.5,
             file_length=30.0, sim_extra=None):
    """Simulate in root/sim, write raw logs to root/raw, prepare root/real for preproc.
    Returns (sim workdir, raw dir, real workdir, SimResult)."""
    from navlab.simulator.rawlogs import write_raw_logs
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    sim, raw, real = root / "sim", root / "raw", root / "real"
    new_workdir("sim", sim)
    new_workdir("real", real)
    (sim / "trajrate.py").write_text(TRAJRATE)
    set_keys(sim / "simulator.ini", skip_simulation_plot=1, start_time_unix=1234567890,
             sim_stoptime=stop, random_seed=seed, z=100, raw_posm_wildpoint_fraction=wild_fraction,
             **(sim_extra or {}))
    set_keys(sim / "posm_sim.ini", h_posm=1, std_w_posm_dp_x=posm_std, std_w_posm_dp_y=posm_std)
    set_keys(sim / "estimator.ini", z=100, std_w_posm_dp_x=posm_std, std_w_posm_dp_y=posm_std)
    set_keys(real / "preproc.ini", **PREPROC)
    shutil.copy(real / "preproc.ini", sim / "preproc.ini")
    res = run_simulator(sim, quiet=True, plot=False)
    write_raw_logs(sim, raw, res, file_length_s=file_length)
    for p in raw.iterdir():
        if not p.name.startswith("true_"):
            shutil.copy(p, real / "data" / p.name)
    for name in ("estimator.ini", "cov_matrix.ini"):
        shutil.copy(sim / name, real / name)
    return sim, raw, real, res


@pytest.fixture(scope="module")
def simdir(tmp_path_factory):
    root = tmp_path_factory.mktemp("preproc")
    return make_sim(root)


@pytest.fixture
def real(simdir, tmp_path):
    """A fresh copy of the preproc working directory."""
    dst = tmp_path / "real"
    shutil.copytree(simdir[2], dst)
    return dst


def run(wd, **kw):
    from navlab.preproc.run import run_preproc
    return run_preproc(wd, quiet=True, **kw)


def test_batch_output_matches_the_simulators_clean_files(simdir, real):
    sim = simdir[0]
    res = run(real, batch=True)
    assert D.read_start_time(real / "data") == (1234567890.0, True)
    wild_truth = np.loadtxt(simdir[1] / "true_wildpoints.txt", comments="%", ndmin=2)
    a_all = {s: sensor_files.read_sensor(sim / "data", s) for s in sensor_files.registry.sensor_names()}
    tol = {"sav_delta_theta_gyro_m": 1e-13, "sav_delta_v_acc_m": 1e-11,
           "sav_z_depthm_m": 2e-4,          # 5-decimal raw depth + attitude from the compass
           "sav_v_EB_B_DVL_m": 3e-4,        # gyro rate vs the true body rate for omg x l
           "sav_yaw_north_cmps_m": 1e-7,    # 6-decimal raw degrees
           "sav_n_E_posm_m": 3e-9}          # 2 cm: lever arm through the compass attitude
    for s in [s for s in sensor_files.registry.sensor_names() if a_all[s] is not None]:
        a, b = a_all[s], sensor_files.read_sensor(real / "data", s)
        idx = np.searchsorted(a.tv, b.tv)
        np.testing.assert_allclose(a.tv[idx], b.tv, atol=1e-9)
        for stem, va in a.values.items():
            d = b.values[stem] - va[idx]
            if "yaw" in stem:
                d = (d + np.pi) % (2 * np.pi) - np.pi
            good = np.ones(len(idx), bool)
            if s == "posm":        # wild points left in are far off; removed ones are absent
                good = ~np.isin(b.tv + 1234567890, wild_truth[:, 0])
            assert np.abs(d[good]).max() < tol[stem], stem
    # DVL rows without bottom lock are dropped; every wild point is gone, few good ones lost
    assert len(sensor_files.read_sensor(real / "data", "DVL")) < len(a_all["DVL"])
    posm = sensor_files.read_sensor(real / "data", "posm")
    assert not np.isin(posm.tv + 1234567890, wild_truth[:, 0]).any()
    assert len(posm) >= len(a_all["posm"]) - len(wild_truth) - 2
    q = D.read_est_quality(real / "posm_est_quality.txt", len(posm), 2)
    # the quality numbers written by the simulator give back its noise model (1 sigma 0.5 m,
    # bias 2 m, T 60 s) through preproc.ini's model (depth part 100 m tan 0.1 deg on the bias)
    np.testing.assert_allclose(q.std_w, 0.5, rtol=1e-3)
    np.testing.assert_allclose(q.std_bias, np.hypot(2.0, 100 * np.tan(np.deg2rad(0.1))),
                               rtol=2e-3)
    np.testing.assert_allclose(q.T, 60.0)
    for name in ("raw_IMU.txt", "raw_DVL.txt", "raw_depthm.txt", "raw_cmps.txt",
                 "posm_wildpoints.txt"):
        assert (real / "data" / name).exists(), name
    assert (real / "preproc_figures" / "posm_track.png").exists()
    assert (real / "preproc_figures" / "DVL.png").exists()
    log = (real / "preproc_log.txt").read_text()
    assert "batch mode" in log and "wild-point detection" in log
    assert res.counts["posm"] == len(posm)


def _edit(path: Path, fn):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(fn(lines)) + "\n")


def _shift(line: str, dt: float) -> str:
    """A raw log line with its time stamp moved by ``dt`` seconds."""
    t, rest = line.split(None, 1)
    return f"{float(t) + dt:.6f} {rest}"


def test_messy_logs_are_repaired_or_skipped_and_listed(simdir, real):
    d = real / "data"
    _edit(d / "IMUInertialData0002.txt", lambda L: L[:-1] + [L[-1][:25]])      # truncated
    _edit(d / "DVLData0001.txt", lambda L: L[:5] + ["#### DVL RESET ####", "xx yy",
                                                           "1234567895.5 a b c 1"] + L[5:])
    _edit(d / "DepthData0003.txt", lambda L: L[:10] + [L[9]] + L[10:])          # duplicated
    _edit(d / "CompassData0002.txt", lambda L: L[:8] + [_shift(L[3], 5e-4)] + L[8:])  # backwards
    _edit(d / "CompassData0002.txt", lambda L: L[:20] + [L[12]] + L[20:])       # re-sent later
    _edit(d / "IMUInertialData0001.txt", lambda L: L[:120] + [L[60]] + L[120:])  # re-sent later
    (d / "DVLData0003.txt").write_text("")                                      # empty file
    (d / "DepthData0002.txt").unlink()                                          # gap
    run(real, batch=True)
    log = (real / "preproc_log.txt").read_text()
    ln = len((d / "IMUInertialData0002.txt").read_text().splitlines())
    assert f"IMUInertialData0002.txt:{ln}: columns" in log
    assert "DVLData0001.txt:7: columns" in log and "DVLData0001.txt:8: garbage" in log
    assert "DepthData0003.txt:11: duplicate" in log
    assert "CompassData0002.txt:9: backwards" in log
    assert "CompassData0002.txt:21: duplicate: repeated line (same time and values as " \
           "CompassData0002.txt:13) dropped" in log
    assert "IMUInertialData0001.txt:121: duplicate: repeated line (same time and values as " \
           "IMUInertialData0001.txt:61) dropped" in log
    assert "IMUInertialData0001.txt:121: repaired" not in log
    assert "DVLData0003.txt: empty" in log
    assert "DVL: 1 empty file(s)" in log
    assert re.search(r"depthm: 1 gap\(s\)", log) and "s without data after DepthData0001.txt" in log
    depth = sensor_files.read_sensor(d, "depthm")
    assert np.all(np.diff(depth.tv) > 0)
    cm = sensor_files.read_sensor(d, "cmps")
    assert np.all(np.diff(cm.tv) > 0)
    # the merged raw files hold the cleaned rows
    raw_depth = (d / "raw_depthm.txt").read_text().splitlines()
    assert len(raw_depth) - 1 == len(depth)


def test_failed_run_changes_nothing_in_data(simdir, real):
    d = real / "data"
    (d / "IMU_tv.txt").write_text("1\n2\n")
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    set_keys(real / "preproc.ini", use_entire_interval_second_time=0)
    answers = iter(["n"])                            # first question answered, then Ctrl-D

    def fake_input(prompt):
        try:
            return next(answers)
        except StopIteration:
            raise EOFError from None
    with pytest.raises(EOFError):
        run(real, batch=False, input_fn=fake_input)
    after = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    assert after == before


def test_interactive_answers(simdir, real, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    set_keys(real / "preproc.ini", use_entire_interval_first_time=0, decimate_depthm=2,
             decimate_cmps=1, desired_cmps_rate=1, use_entire_interval_second_time=0)
    answers = iter(["y", "10", "100",        # first interval
                    "y", "1",                # decimate depthm, to 1 Hz
                    "",                      # second interval: default (no)
                    "2", "1", "3", "1", "9", "4"])  # menu: poor quality, detect, undo, detect, ?, done
    prompts = []

    def fake_input(prompt):
        prompts.append(prompt)
        return next(answers)
    run(real, batch=False, input_fn=fake_input)
    assert next(answers, None) is None
    imu = sensor_files.read_sensor(real / "data", "IMU")
    assert imu.tv[0] >= 10 and imu.tv[-1] <= 100
    dep = sensor_files.read_sensor(real / "data", "depthm")
    np.testing.assert_allclose(np.diff(dep.tv), 1.0)
    cm = sensor_files.read_sensor(real / "data", "cmps")
    # 0.4 s samples, the first in each 1 s bin: steps of 1.2 and 0.8 s, one sample per bin
    assert set(np.round(np.diff(cm.tv), 6)) <= {0.8, 1.2}
    assert np.all(np.diff(np.floor(cm.tv - cm.tv[0] + 1e-9)) == 1)
    assert any("[n]" in p for p in prompts)
    log = (real / "preproc_log.txt").read_text()
    assert "undone" in log and "unknown choice '9'" in log
    assert log.count("wild-point detection (velocity limit 5 m/s") == 2


def test_no_plot_opens_no_window_where_windows_could_open(simdir, real, monkeypatch):
    """--no-plot (plot=False): the questions are asked, the figures only saved, no window."""
    import navlab.plot.menu as menu
    from navlab.preproc import run as R
    monkeypatch.setattr(menu, "can_show_windows", lambda: True)
    shown, original = [], R.plot_all

    def recording(*args, show=False, **kwargs):
        shown.append(show)
        return original(*args, show=False, **kwargs)
    monkeypatch.setattr(R, "plot_all", recording)
    answers = iter(["4"] * 20)                   # the wild-point menu: done
    R.run_preproc(real, batch=False, input_fn=lambda prompt: next(answers), plot=False)
    assert shown and not any(shown)
    assert (real / "preproc_figures").is_dir()


def test_file_selection_alternative_location_and_vehicle_positions(simdir, real, tmp_path):
    alt = tmp_path / "recorded"
    alt.mkdir()
    for p in (real / "data").glob("*Data0*.txt"):
        shutil.move(p, alt / p.name)
    ship = (real / "data" / "raw_posm.txt").read_bytes()
    set_keys(real / "preproc.ini", use_default_sequentialfile_location=0,
             alternative_sequentialfile_location=str(alt), load_all_files=0, file_start_no=2,
             file_stop_no=3, use_posm_from_surface_ship=0)
    run(real, batch=True)
    t0 = D.read_start_time(real / "data")[0] - 1234567890   # files 2, 3: [30, 90) s
    imu = sensor_files.read_sensor(real / "data", "IMU")
    assert imu.tv[0] + t0 >= 30.0 - 1e-9 and imu.tv[-1] + t0 < 90.0
    posm = sensor_files.read_sensor(real / "data", "posm")
    assert posm.tv[0] + t0 >= 30 and posm.tv[-1] + t0 < 90
    assert (real / "data" / "raw_DGPSHiPAP.txt").exists()
    # the vehicle's fixes replaced raw_posm.txt; the ship's file was kept
    assert (real / "data" / "raw_posm_ship.txt").read_bytes() == ship
    assert (real / "data" / "raw_posm.txt").read_bytes() != ship
    set_keys(real / "preproc.ini", alternative_sequentialfile_location=str(tmp_path / "nowhere"))
    from navlab.core.errors import ConfigError
    with pytest.raises(ConfigError, match="alternative_sequentialfile_location"):
        run(real, batch=True)


def test_second_run_from_merged_raw_files(simdir, real):
    run(real, batch=True)
    first = {p.name: p.read_bytes() for p in (real / "data").glob("sav_*.txt")}
    for p in (real / "data").glob("*Data0*.txt"):
        p.unlink()
    run(real, batch=True)
    second = {p.name: p.read_bytes() for p in (real / "data").glob("sav_*.txt")}
    assert first == second


def test_seabed_depth_file_on_hugin_logs(simdir, real):
    """preproc.ini ``DVL_seabed_depth_file`` on HUGIN's raw logs (tests/test_seabed_depth.py has
    the CSV import): the DVL rows whose altitude (seabed 350 m minus the ~100 m depth) is
    above the DVL's range of 200 m, from 40 to 80 s, lose their bottom lock (dropped: the
    simulator's raw logs hold no water-track velocity in rows without lock), the others keep
    their ``valid`` flag; raw_DVL.txt is unchanged."""
    run(real, batch=True)
    d = real / "data"
    before = {"DVL": sensor_files.read_sensor(d, "DVL").tv}
    raw = (d / "raw_DVL.txt").read_bytes()
    t0 = 1234567890
    rows = [(-100, 150), (39.5, 150), (39.501, 350), (80.5, 350), (80.501, 150), (1000, 150)]
    (real / "seabed.txt").write_text("".join(f"{t0 + t:.3f} {z}\n" for t, z in rows))
    set_keys(real / "preproc.ini", DVL_seabed_depth_file="seabed.txt")
    run(real, batch=True)
    after = {"DVL": sensor_files.read_sensor(d, "DVL").tv}
    t = before["DVL"]
    assert not ((t > 39.499) & (t < 39.502) | (t > 80.499) & (t < 80.502)).any()
    high = (t > 39.5) & (t < 80.501)
    assert 0 < high.sum() < len(t)
    np.testing.assert_array_equal(after["DVL"], t[~high])
    assert "DVLwt" not in sensor_files.present_sensors(d)
    assert (d / "raw_DVL.txt").read_bytes() == raw
    log = (real / "preproc_log.txt").read_text()
    assert (f"DVL: {int(high.sum())} row(s) with altitude above 200 m (seabed depth file "
            "seabed.txt) dropped") in log


def test_no_imu_is_a_user_error(tmp_path):
    from navlab.core.errors import ConfigError
    from navlab.templates import new_workdir
    new_workdir("real", tmp_path / "w")
    with pytest.raises(ConfigError, match="no IMU data"):
        run(tmp_path / "w", batch=True)


def test_no_imu_error_names_the_folder_and_the_pattern(tmp_path):
    """The error names the folder searched (which exists) and the file pattern, not a file that
    does not exist; with files that hold too little it says what was read."""
    from navlab.core.errors import ConfigError
    from navlab.templates import new_workdir
    wd = tmp_path / "w"
    new_workdir("real", wd)
    with pytest.raises(ConfigError) as exc:
        run(wd, batch=True)
    err = exc.value
    assert Path(err.file) == wd / "data" and Path(err.file).is_dir()
    assert str(err).startswith(f"{wd / 'data'}: no IMU data")
    assert "IMUInertialDataNNNN.txt" in str(err) and "raw_IMU.txt" in str(err)
    assert "0001" not in str(err)
    (wd / "data" / "IMUInertialData0007.txt").write_text("1234567890.0 0 0 0 0 0 -0.098\n")
    with pytest.raises(ConfigError) as exc:
        run(wd, batch=True)
    assert "IMUInertialData0007.txt" in str(exc.value) and "hold 1 good row(s)" in str(exc.value)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("navlab.estimator.run") is None,
                    reason="navlab.estimator.run not available yet")
def test_estimator_on_preproc_output_against_clean_files(tmp_path):
    """The issue's check: raw logs with lever arms, misalignment, constant errors and wild points
    -> navlab-preproc --batch -> navlab-est: smoothed horizontal position error no worse than
    1.5x that of the same run on the simulator's clean files; wild points found with recall
    >= 95 % and false alarms <= 1 %."""
    from navlab.estimator.run import run_estimator
    from navlab.core.results import load_results
    sim, raw, real, _ = make_sim(tmp_path, stop=900.0, seed=5, file_length=300.0)
    res = run(real, batch=True)
    truth = np.loadtxt(raw / "true_wildpoints.txt", comments="%", ndmin=2)
    is_wild = np.isin(res.posm_t + 1234567890, truth[:, 0])
    recall = (res.posm_removed & is_wild).sum() / is_wild.sum()
    false_alarm = (res.posm_removed & ~is_wild).sum() / (~is_wild).sum()
    assert is_wild.sum() == truth.shape[0] >= 40
    assert recall >= 0.95, recall
    assert false_alarm <= 0.01, false_alarm
    tp = D.read_timed(sim / "data" / "true_position.txt")
    errs = []
    for wd in (sim, real):
        run_estimator(wd, quiet=True, plot=False)
        r = load_results(wd)
        t = np.asarray(r["KF_tv"])
        lat = np.interp(t, tp[:, 0], tp[:, 1])
        lon = np.interp(t, tp[:, 0], tp[:, 2])
        dn = (np.asarray(r["sav_lat_smooth"]) - lat) * 6.36e6
        de = (np.asarray(r["sav_long_smooth"]) - lon) * 6.39e6 * np.cos(lat)
        errs.append(float(np.sqrt(np.mean(dn ** 2 + de ** 2))))
    print(f"smoothed horizontal rms error: clean {errs[0]:.3f} m, preproc {errs[1]:.3f} m; "
          f"wild-point recall {recall:.3f}, false alarms {false_alarm:.4f}")
    assert errs[1] <= 1.5 * errs[0], errs
