"""A simulated car (tests/car_helpers.py: tests/data/car/trajrate.py, MEMS IMU, GNSS position,
height and velocity at 1 Hz): the GNSS-velocity model is consistent, the non-holonomic
constraint bounds a 60 s GNSS outage, the zero angular-rate update makes the gyro bias
observable at a stop, the innovation gate removes injected wild points and nothing else, and
the new sensors' figures are in the plot menu.

Measured (seeds 1-3, window 130-190 s: straight legs, two 90 deg turns at 15 m/s): real-time
horizontal RMS without / with the NHC 36.8 / 0.99, 3.78 / 2.06, 12.2 / 0.76 m.  Gate (seed 1,
ten posm fixes moved 3-8 m): real-time RMS clean 0.0351 m, ungated 1.30 m (max 9.4 m), gated
0.0352 m with exactly the ten rejected (d2 >= 3.5e4); the clean run gated at 99.99 % on posm,
depthm, velm and ZUPT: none rejected.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import car_helpers as C  # noqa: E402
import kf_helpers as K  # noqa: E402
from navlab.core import nvector  # noqa: E402
from navlab.sensors import files as sensor_files  # noqa: E402

OUTAGE = (130.0, 190.0)
NHC_KEYS = {"use_NHC": 1, "std_w_NHC_y": 0.02, "std_w_NHC_z": 0.02, "NHC_rate_hz": 1}


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The car simulated with seed 1 and estimated with GNSS all the way."""
    wd = C.make_car(tmp_path_factory.mktemp("car") / "base", seed=1)
    return wd, C.estimate(wd)


def _rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def test_gnss_velocity_model_is_consistent(base):
    wd, (s, res, sim) = base
    assert s["n_measurements_used"]["velm"] == 281                 # 0 .. 280 s at 1 Hz
    rms = s["innovation_rms_standardized"]["velm"]
    assert all(0.85 < r < 1.15 for r in rms), rms                  # measured 1.03 1.07 1.03
    # the bias estimate against the simulated bias: inside 3 sigma
    tv = np.asarray(res["KF_tv"])
    b_true = np.asarray(sim["sav_Dv_velm_bias"])
    b_true = np.column_stack([np.interp(tv, np.asarray(sim["velm_tv"]), b_true[:, j])
                              for j in range(3)])
    e = np.asarray(res["sav_Dv_velm_bias_smooth"]) - b_true
    assert np.mean(np.abs(e) <= 3 * np.asarray(res["sav_std_Dv_velm_bias_smooth"])) > 0.97
    # and the whole run stays at centimetres against the truth
    t, h = C.horizontal_error(res, sim)
    assert _rms(h) < 0.06                                          # measured 0.035 m


@pytest.mark.slow
def test_nhc_bounds_a_60_s_gnss_outage(tmp_path):
    """Three seeds, GNSS out for 60 s in the moving part: the real-time horizontal error with
    the NHC is below the one without for every seed and 5 times smaller over all (measured
    16x), and consistent with its own std there (error / std between 0.3 and 2 over all)."""
    without, with_, ratio = [], [], []
    for seed in (1, 2, 3):
        wd = C.make_car(tmp_path / f"s{seed}", seed=seed)
        assert C.blank(wd, [OUTAGE]) == {"posm": 61, "depthm": 61, "velm": 61}
        errs = {}
        for nhc in (0, 1):
            s, res, sim = C.estimate(wd, **{**NHC_KEYS, "use_NHC": nhc})
            t, h = C.horizontal_error(res, sim)
            m = (t >= OUTAGE[0]) & (t <= OUTAGE[1])
            errs[nhc] = h[m]
            if nhc:
                assert s["n_measurements_used"]["NHC"] > 200          # moving, at 1 Hz
                std = np.hypot(np.asarray(res["sav_std_north_KF_u"]),
                               np.asarray(res["sav_std_east_KF_u"]))[m]
                ratio.append(_rms(h[m]) / _rms(std))
        assert _rms(errs[1]) < _rms(errs[0]), (seed, _rms(errs[1]), _rms(errs[0]))
        without.append(_rms(errs[0]))
        with_.append(_rms(errs[1]))
    assert _rms(with_) < _rms(without) / 5, (with_, without)
    assert 0.3 < _rms(ratio) < 2.0, ratio


def test_zaru_makes_the_gyro_bias_observable_at_a_stop(base, tmp_path):
    """The first stop (1-19 s): with the ZUPT alone the z gyro bias (heading drift) is not
    observable at rest (its std stays at the model's 50 deg/h); with the ZARU its std falls to
    the steady state of the Markov model against the gyro noise, sqrt(2/T) std pd = 7.5 deg/h,
    and the estimate is within 3 sigma of the simulated bias on every axis."""
    src, (s0, res0, sim) = base
    wd = C.copy_workdir(src, tmp_path / "zaru")
    s1, res1, _ = C.estimate(wd, use_ZARU=1)
    assert s1["n_measurements_used"]["ZARU"] == s1["n_measurements_used"]["ZUPT"]
    assert all(0.8 < r < 1.2 for r in s1["innovation_rms_standardized"]["ZARU"])
    t = np.asarray(res1["KF_tv"])
    k = int(np.argmin(np.abs(t - 19.0)))
    b_true, _ = K.imu_bias_truth(sim, t[k:k + 1])
    std0 = np.asarray(res0["sav_std_Domg_gyro_bias_KF_u"])[k]
    std1 = np.asarray(res1["sav_std_Domg_gyro_bias_KF_u"])[k]
    e1 = np.asarray(res1["sav_Domg_gyro_bias_KF_u"])[k] - b_true[0]
    model = C.IMU_MODEL["std_Domg_gyro_bias"]
    steady = model * C.IMU_MODEL["pd_mn_gyro"] * math.sqrt(2 / C.IMU_MODEL["T_Domg_gyro_bias"])
    assert std0[2] > 0.95 * model                      # unobservable without the ZARU
    assert std1[2] < 0.25 * std0[2]
    assert abs(std1[2] / math.sqrt(steady) - 1) < 0.2  # sqrt of the steady-state variance
    assert np.all(np.abs(e1) < 3 * std1), (e1, std1)


def _wild(wd, rows, offset_m):
    """Move the posm fixes of ``rows`` by ``offset_m`` metres north-east (exact n-vectors)."""
    d = wd / "data"
    sd = sensor_files.read_sensor(d, "posm")
    n = np.array(sd.values["sav_n_E_posm_m"], float)
    lat, lon = nvector.n_E2lat_long(n[rows])
    dlat = np.ravel(offset_m) / 6.37e6
    n[rows] = np.asarray(nvector.lat_long2n_E(lat + dlat, lon + dlat / np.cos(lat)))
    sensor_files.write_sensor(d, "posm", sd.tv, sav_n_E_posm_m=n)
    return sd.tv[rows]


@pytest.mark.slow
def test_innovation_gate_rejects_injected_wild_points(base, tmp_path):
    """Ten posm fixes moved by 3-8 m (150-400 sigma): without a gate the real-time error grows to
    metres; with the gate at 99.99 % exactly those ten are rejected and the error is that of
    the clean run; on the clean run the gate rejects essentially nothing."""
    src, (s_clean, res_clean, sim) = base
    _, h_clean = C.horizontal_error(res_clean, sim)
    rng = np.random.default_rng(5)
    rows = np.sort(rng.choice(np.arange(30, 270), 10, replace=False))
    wild = C.copy_workdir(src, tmp_path / "wild")
    t_wild = _wild(wild, rows, rng.uniform(3, 8, size=10))
    s, res, _ = C.estimate(wild)
    _, h_ungated = C.horizontal_error(res, sim)
    assert "n_measurements_rejected" not in s                 # no gate: NavLab behaviour
    s, res, _ = C.estimate(wild, innov_gate_posm_pct=99.99, innov_gate_velm_pct=99.99,
                           innov_gate_depthm_pct=99.99)
    _, h_gated = C.horizontal_error(res, sim)
    assert s["n_measurements_rejected"] == {"posm": 10, "depthm": 0, "velm": 0}
    np.testing.assert_allclose(np.asarray(res["posm_innov_rejected_tv"]), t_wild)
    assert np.all(np.asarray(res["sav_innov_d2_rejected_posm"]) > 18.4)   # chi2(2) 99.99 %
    assert s["n_measurements_used"]["posm"] == 281 - 10
    assert _rms(h_ungated) > 10 * _rms(h_clean)
    assert _rms(h_gated) < 1.2 * _rms(h_clean), (_rms(h_gated), _rms(h_clean))
    # the clean run with the gate on: 1e-4 of ~1400 events expected to be rejected
    clean = C.copy_workdir(src, tmp_path / "clean")
    keys = {f"innov_gate_{m}_pct": 99.99 for m in ("posm", "depthm", "velm", "ZUPT")}
    s, res, _ = C.estimate(clean, **keys)
    assert sum(s["n_measurements_rejected"].values()) <= 2, s["n_measurements_rejected"]


@pytest.mark.slow
def test_new_figures_in_the_plot_menu(base, tmp_path):
    """velm's bias (43), bias error (44), QC (59), true error (67) and innovations (76), the NHC
    (77) and ZARU (78) innovations are drawn; the rejected points marked in 71 and 55."""
    from navlab.plot.menu import run_plot
    src, _ = base
    wd = C.copy_workdir(src, tmp_path / "figs")
    _wild(wd, np.array([100]), np.array([5.0]))
    C.estimate(wd, use_ZARU=1, innov_gate_posm_pct=99.99, **NHC_KEYS)
    files = {p.name for p in run_plot(wd, save=tmp_path / "png", all_figures=True)}
    for f in ("fig43_bias_velm.png", "fig44_bias_err_velm.png", "fig59_QC_velm.png",
              "fig67_true_err_velm.png", "fig76_innov_velm.png", "fig77_innov_NHC.png",
              "fig78_innov_ZARU.png", "fig71_innov_posm.png", "fig55_QC_posm.png"):
        assert f in files, f
