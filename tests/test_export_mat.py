"""matlab.mat holds the D.2 measurements and the simulator's truth as well as the est store, in
NavLab's column-per-time layout, so the guide's C.2.2 snippet n_E2long_lat(sav_n_E_posm_m(:,1))
works; IMU/truth histories above the size limit are left out with a warning."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D
from navlab.core.errors import NavlabWarning
from navlab.export.mat import MAT_MAX_SAMPLES, mat_variables
from navlab.export.run import run_export
from navlab.plot.synthetic import make_synthetic_workdir

nvector = pytest.importorskip("nvector")
R_Ee = nvector.E_rotation("E")  # NavLab axes: x to the North Pole


@pytest.fixture(scope="module")
def wd(tmp_path_factory):
    d = make_synthetic_workdir(tmp_path_factory.mktemp("mat") / "w", "sim+est", duration=120.0,
                               h=0.1, kf_dt=1.0).workdir
    D.write_start_time(d / "data", 1.7e9)
    # start_time.txt changed after the estimate was made: the lineage check would refuse
    with pytest.warns(NavlabWarning, match="computed from other data"):
        run_export(d, formats=["mat"], stale=True)
    return d


def test_guide_snippet_first_posm_measurement(wd):
    m = scipy.io.loadmat(wd / "matlab.mat")
    posm = sensor_files.read_sensor(wd / "data", "posm")
    n = posm.tv.size
    assert m["sav_n_E_posm_m"].shape == (3, n) and m["posm_tv"].shape == (1, n)
    np.testing.assert_array_equal(m["sav_n_E_posm_m"][:, 0], posm.values["sav_n_E_posm_m"][0])
    # [long_posm, lat_posm] = n_E2long_lat(sav_n_E_posm_m(:,1)) with the nvector package
    lat, lon = nvector.n_E2lat_lon(m["sav_n_E_posm_m"][:, :1], R_Ee=R_Ee)
    lat0, lon0 = nvector.n_E2lat_lon(posm.values["sav_n_E_posm_m"][:1].T, R_Ee=R_Ee)
    assert float(lat[0]) == float(lat0[0]) and float(lon[0]) == float(lon0[0])
    assert float(m["start_time"][0, 0]) == 1.7e9


def test_every_D2_array_and_the_sim_store(wd):
    m = scipy.io.loadmat(wd / "matlab.mat")
    for sensor in sensor_files.present_sensors(wd / "data"):
        s = sensor_files.read_sensor(wd / "data", sensor)
        tv_name = sensor_files.registry.get(sensor).files[0][:-4]
        np.testing.assert_array_equal(m[tv_name], s.tv.reshape(1, -1))
        for name, a in s.values.items():
            np.testing.assert_array_equal(m[name], a.reshape(len(s.tv), -1).T)
    assert m["sav_delta_theta_gyro_m"].shape == (3, 1200)
    from navlab.core.results import load_results
    sim = load_results(wd, store="sim")
    for name in ("t", "n_EB_E", "z", "yaw_north", "sav_Dv_DVL_bias", "sav_Domg_gyro_bias"):
        a = np.asarray(sim[name])
        np.testing.assert_array_equal(m[name], a.reshape(1, -1) if a.ndim == 1 else a.T)
    assert "IMU_tv_sim" not in m and "posm_tv_sim" not in m  # same time vectors: written once
    est = load_results(wd)
    assert set(est) <= set(m)


def test_size_limit_leaves_out_the_long_histories(wd):
    with pytest.warns(NavlabWarning, match="size limit") as rec:
        v = mat_variables(wd, max_samples=1000)           # IMU and truth: 1200/1201 samples
    text = str(rec[0].message)
    for name in ("IMU_tv", "sav_delta_theta_gyro_m", "sav_delta_v_acc_m", "n_EB_E",
                 "sav_Domg_gyro_bias", "t"):
        assert name not in v, name
    assert "IMU_tv (1200 samples)" in text and "n_EB_E (1201 samples)" in text
    assert v["sav_n_E_posm_m"].shape == (3, 120)
    assert v["sav_n_E_naveq_c"].shape == (3, 1200)                # the est store is written whole
    assert MAT_MAX_SAMPLES == 1_000_000


def test_interval_cuts_measurements_and_sim_histories(wd):
    v = mat_variables(wd, interval=(30.0, 60.0))
    posm = sensor_files.read_sensor(wd / "data", "posm")
    inside = (posm.tv >= 30.0) & (posm.tv <= 60.0)
    np.testing.assert_array_equal(v["posm_tv"].ravel(), posm.tv[inside])
    np.testing.assert_array_equal(v["sav_n_E_posm_m"], posm.values["sav_n_E_posm_m"][inside].T)
    assert v["t"].ravel()[0] == 30.0 and v["t"].ravel()[-1] == 60.0
    assert v["n_EB_E"].shape == (3, v["t"].size)
    assert v["sav_Dv_DVL_bias"].shape == (3, int(inside.sum()))
    assert v["sav_delta_v_acc_m"].shape[1] == v["IMU_tv"].size == 301


def test_streamed_file_replaces_the_old_one_only_when_complete(wd, monkeypatch):
    """matlab.mat is streamed into a temporary one variable at a time: a failure half-way leaves
    the old file as it was and no temporary behind."""
    from navlab.export import mat
    path = wd / "matlab.mat"
    before = path.read_bytes()
    calls = []
    real = scipy.io.savemat

    def failing(fh, mdict, **kw):
        calls.append(next(iter(mdict)))
        if len(calls) == 3:
            raise OSError("disk full")
        return real(fh, mdict, **kw)
    monkeypatch.setattr(mat.scipy.io, "savemat", failing)
    with pytest.raises(OSError, match="disk full"):
        mat.write_mat(wd)
    assert path.read_bytes() == before
    assert not list(wd.glob(".matlab.mat.*"))
    monkeypatch.setattr(mat.scipy.io, "savemat", real)
    mat.write_mat(wd)
    m = scipy.io.loadmat(path)
    assert sorted(k for k in m if not k.startswith("__")) == sorted(mat_variables(wd))
