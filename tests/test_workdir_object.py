"""The working directory opened once (navlab.core.workdir.Workdir) on navlab-est's path."""

from __future__ import annotations

import os

import pytest

from navlab.core.errors import ConfigError
from navlab.core.workdir import Workdir
from navlab.sensors import files as sensor_files


def test_workdir_is_a_path_and_resolves_its_files(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "Estimator.INI").write_text("")
    (tmp_path / "data" / "DVL_tv.txt").write_text("0\n")
    wd = sensor_files.open_workdir(tmp_path)
    assert os.fspath(wd) == os.fspath(tmp_path) and wd / "x" == tmp_path / "x"
    assert wd.file("estimator.ini") == tmp_path / "Estimator.INI"
    assert wd.data_file("dvl_TV.txt") == tmp_path / "data" / "DVL_tv.txt"
    assert wd.results("sim") == tmp_path / "data" / "results" / "sim"
    assert wd.present == ("DVL",) and Workdir.of(wd) is wd
    assert sensor_files.present_in(wd) == ["DVL"]
    (tmp_path / "data" / "cmps_tv.txt").write_text("0\n")
    assert sensor_files.present_in(wd) == ["DVL"]            # resolved once, when opened
    assert sensor_files.present_in(tmp_path) == ["DVL", "cmps"]
    with pytest.raises(ConfigError, match="not a folder"):
        Workdir.open(tmp_path / "Estimator.INI")


def test_run_estimator_opens_the_working_directory_once(tmp_path, monkeypatch):
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    wd = tmp_path / "wd"
    new_workdir("sim", wd)
    run_simulator(wd, quiet=True, plot=False)
    calls = []
    real = sensor_files.present_sensors
    monkeypatch.setattr(sensor_files, "present_sensors",
                        lambda d: calls.append(d) or real(d))
    est = run_estimator(wd, quiet=True, plot=False)
    assert est.workdir == wd and est.summary["n_states"] == 22
    assert len(calls) == 1, calls          # data/ listed once for the sensors present
