"""Simulator -> estimator -> export on a short run, and plot_exported_results on the exports."""

from __future__ import annotations

import re

import numpy as np
import pytest

from navlab.export.plot_exported import difference, plot_exported
from navlab.export.readers import find_exports
from navlab.core.errors import NavlabWarning
from navlab.export.run import run_export
from navlab.export.synthetic import make_synthetic_est_store
from navlab.core.results import load_results

ALL = ("txt", "sbet", "csv", "geojson", "kml", "mat")


def _set(wd, name, key, value):
    p = next(q for q in wd.iterdir() if q.name.lower() == name.lower())
    s = p.read_text()
    s2 = re.sub(rf"^(\s*{key}\s*=\s*)[^%;\n]*", rf"\g<1>{value} ", s, flags=re.M)
    assert s2 != s, key
    p.write_text(s2)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    templates = pytest.importorskip("navlab.templates")
    sim = pytest.importorskip("navlab.simulator.run")
    est = pytest.importorskip("navlab.estimator.run")
    wd = tmp_path_factory.mktemp("e2e")
    templates.new_workdir("sim", wd)
    _set(wd, "simulator.ini", "sim_stoptime", "60")
    _set(wd, "IMU_sim.ini", "h_IMU", "0.1")
    # a real date (2020-09-13): the SBET's GPS seconds of week are real GPS times (no warning)
    _set(wd, "simulator.ini", "start_time_unix", "1.6e9")
    sim.run_simulator(wd, quiet=True, plot=False)
    est.run_estimator(wd, quiet=True, plot=False)
    run_export(wd, formats=ALL, every=1.0)
    run_export(wd, formats=("txt", "sbet", "csv"), realtime=True)
    return wd


@pytest.mark.slow
def test_every_export_reads_back_as_the_smoothed_result(run):
    res = load_results(run)
    t0 = float(np.loadtxt(run / "data" / "start_time.txt"))
    t = t0 + np.asarray(res["KF_tv"])
    exports = {e.label: e for e in find_exports(run)}
    assert {"position_smooth.txt", "sbet_smooth.out", "navigation_smooth.csv",
            "track_smooth.geojson", "track_smooth.kml", "matlab.mat smooth", "matlab.mat KF_u",
            "position_realtime.txt", "sbet_realtime.out", "navigation_realtime.csv"} <= set(exports)
    for label in ("position_smooth.txt", "sbet_smooth.out", "navigation_smooth.csv",
                  "matlab.mat smooth"):
        e = exports[label]
        np.testing.assert_allclose(e.t, t, rtol=0, atol=1e-6)
        np.testing.assert_allclose(e.lat, res["sav_lat_smooth"], rtol=0, atol=1e-15)
        np.testing.assert_allclose(e.z, res["sav_z_smooth"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(e.yaw, res["sav_yaw_smooth"], rtol=0, atol=1e-13)
    e = exports["sbet_smooth.out"]
    np.testing.assert_allclose(e.std["position"][:, 0], res["sav_std_north_smooth"], rtol=1e-15)
    np.testing.assert_allclose(exports["position_realtime.txt"].z, res["sav_z_KF_u"], atol=1e-12)
    # the smoother's exported track against the simulator's truth: within 5 std (horizontal)
    truth = load_results(run, "sim")
    lat_true = np.interp(res["KF_tv"], truth["t"], truth["lat"])
    R_M = 6.36e6
    err_n = (exports["navigation_smooth.csv"].lat - lat_true) * R_M
    assert np.sqrt(np.mean(err_n ** 2)) < 5 * np.sqrt(np.mean(res["sav_std_north_smooth"][:] ** 2))


@pytest.mark.slow
def test_plot_exported_saves_figures_and_compares(run, tmp_path):
    files = plot_exported(run, compare=run, save=tmp_path, fmt="png", show=False)
    names = {p.name for p in files}
    assert {"exported_map.png", "exported_position.png", "exported_attitude.png",
            "exported_velocity.png", "exported_diff_sbet_smooth_out.png"} <= names
    assert all(p.stat().st_size > 5000 for p in files)


def test_difference_of_two_exports(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    make_synthetic_est_store(a, duration=60.0, start_time=1.6e9)
    V = make_synthetic_est_store(b, duration=60.0, start_time=1.6e9)
    from navlab.core.results import save_results
    V["sav_z_smooth"] = V["sav_z_smooth"] + 1.0          # b is 1 m deeper
    V["sav_yaw_smooth"] = V["sav_yaw_smooth"] - np.radians(359.0)   # = +1 deg, wrapped
    save_results(b, V, store="est")
    # synthetic stores record no lineage: the export says it cannot check them
    with pytest.warns(NavlabWarning, match="records no lineage"):
        run_export(a, formats=["csv"])
        run_export(b, formats=["csv"])
    d = difference(find_exports(a)[0], find_exports(b)[0])
    np.testing.assert_allclose(d["pos"][:, 2], -1.0, atol=1e-6)
    np.testing.assert_allclose(d["pos"][:, :2], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.degrees(d["att"][:, 2]), -1.0, atol=1e-9)
    np.testing.assert_allclose(d["std_pos"][:, 0],
                               np.sqrt(2) * V["sav_std_north_smooth"], rtol=1e-12)
