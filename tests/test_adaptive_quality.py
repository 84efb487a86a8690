"""The adaptive white-noise std from a run's own innovations (navlab/estimator/adaptive.py)
against the simulator's DVL noise: a stretch simulated 8 times noisier than the rest is found,
the rest keeps estimator.ini's std, and the second run's NIS is near 1 where the first's was
far above it."""

from __future__ import annotations

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key
from navlab.core.errors import NavlabError
from navlab.core.results import load_results
from navlab.estimator.adaptive import innovation_quality
from navlab.estimator.run import run_estimator

NOISY = (100.0, 200.0)      # s: the DVL's white noise 0.048 m/s there, 6e-3 m/s elsewhere
STD_NOISY = 0.048


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path_factory.mktemp("adaptive"))
    set_key(wd / "Simulator.ini", "sim_stoptime", 300)
    set_key(wd / "Simulator.ini", "random_seed", 1234)
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    s = STD_NOISY
    (wd / "DVL_sim_quality_intervals.txt").write_text(
        f"{NOISY[0]} {NOISY[1]} {s} {s} {s} 3e-3 3e-3 3e-3 600 600 600\n")
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    return wd


def test_finds_the_noisy_stretch_and_brings_nis_near_one(noisy_run):
    wd = noisy_run
    first = load_results(wd).meta["consistency"]["measurements"]["DVL"]
    assert first["verdict"].startswith("too optimistic")
    std = innovation_quality(wd, "DVL", half_s=10.0)
    tv = np.loadtxt(wd / "data" / "DVL_tv.txt")
    assert std.shape == (tv.size, 3)
    np.testing.assert_allclose(np.loadtxt(wd / "DVL_est_quality.txt"), std, rtol=1e-12)
    inside = (tv > NOISY[0] + 10) & (tv < NOISY[1] - 10)
    outside = (tv < NOISY[0] - 10) | (tv > NOISY[1] + 10)
    med_in = np.median(std[inside], axis=0)
    assert np.all((med_in > 0.6 * STD_NOISY) & (med_in < 1.4 * STD_NOISY)), med_in
    assert np.all(std >= 6e-3 - 1e-12)                    # never below estimator.ini's
    assert np.median(std[outside]) < 1.5 * 6e-3
    run_estimator(wd, quiet=True, plot=False)
    second = load_results(wd).meta["consistency"]["measurements"]["DVL"]
    # one pass overshoots a little (the first run's H P H' is that of a too small R): NIS/d
    # from 18.6 to 0.73 on this seed
    assert first["nis_ratio"] > 5
    assert 0.5 < second["nis_ratio"] < 1.5, second
    assert not second["verdict"].startswith("too optimistic")
    # a further pass starts from the file's stds and stays near them
    again = innovation_quality(wd, "DVL", half_s=10.0)
    assert np.median(again[inside]) == pytest.approx(np.median(std[inside]), rel=0.3)


def test_bad_calls(noisy_run, tmp_path):
    with pytest.raises(NavlabError, match="> 0"):
        innovation_quality(noisy_run, "DVL", half_s=0)
    empty = example_workdir(tmp_path / "empty")
    with pytest.raises(NavlabError):
        innovation_quality(empty, "DVL")


def test_the_command_runs_twice_keeps_an_old_quality_file_and_names_a_bad_sensor(
        noisy_run, tmp_path, capsys):
    import shutil
    from navlab.cli import main_est
    wd = tmp_path / "wd"
    shutil.copytree(noisy_run, wd)
    old = wd / "DVL_est_quality.txt"
    tv = np.loadtxt(wd / "data" / "DVL_tv.txt")
    np.savetxt(old, np.full((tv.size, 3), 7e-3))          # a user's own file: kept as .bak
    before = old.read_bytes()
    assert main_est(["-C", str(wd), "--adaptive-R", "DVL", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "DVL: R from the first run's innovations (+-10 s)" in out
    assert (wd / "DVL_est_quality.txt.bak").read_bytes() == before
    std = np.loadtxt(old)
    assert std.shape == (tv.size, 3) and np.all(std >= 6e-3 - 1e-12)   # estimator.ini's
    inside = (tv > NOISY[0] + 10) & (tv < NOISY[1] - 10)
    assert np.median(std[inside]) > 0.6 * STD_NOISY
    second = load_results(wd).meta["consistency"]["measurements"]["DVL"]
    assert not second["verdict"].startswith("too optimistic")
    assert main_est(["-C", str(wd), "--adaptive-R", "DVLX", "--no-plot", "-q"]) == 2
    assert "no aiding sensor 'DVLX'" in capsys.readouterr().err


def test_a_quality_files_bias_columns_are_kept(noisy_run, tmp_path):
    import shutil
    wd = tmp_path / "wd"
    shutil.copytree(noisy_run, wd)
    n = np.loadtxt(wd / "data" / "DVL_tv.txt").size
    bias = np.column_stack([np.full((n, 3), 6e-3), np.full((n, 3), 2.5e-3),
                            np.full((n, 3), 450.0)])
    np.savetxt(wd / "DVL_est_quality.txt", bias)
    std = innovation_quality(wd, "DVL", half_s=10.0)
    out = np.loadtxt(wd / "DVL_est_quality.txt")
    assert out.shape == (n, 9)
    np.testing.assert_allclose(out[:, :3], std, rtol=1e-15)
    np.testing.assert_array_equal(out[:, 3:], bias[:, 3:])    # bias std and T as they were
    (wd / "DVL_est_quality.txt").write_text("0.006 0.006\n")  # one row, two columns
    with pytest.raises(NavlabError, match="rows"):
        innovation_quality(wd, "DVL", half_s=10.0)
