"""A new aiding sensor is one definition plus one registration line (docs/architecture.md).

The toy speed-over-ground sensor of tests/toy_sensor.py is registered here and nothing else of
navlab is changed: navlab-new writes its ini file and keys, the simulator simulates it, the
estimator gives it a bias state and processes it with its compiled model, and the plot menu draws
its bias, quality-control, true-error and innovation figures.  Its toy environment block (a
horizontal wind, a state block of its own) is registered the same way: simulated from its own
keys and axes, estimated when estimator.ini switches it on, drawn by its own figures.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from navlab.core.results import load_results  # noqa: E402
from navlab.estimator.run import run_estimator  # noqa: E402
from navlab.plot.menu import run_plot  # noqa: E402
from navlab.sensors import configs, registry  # noqa: E402
from navlab.simulator.run import run_simulator  # noqa: E402
from navlab.templates import new_workdir  # noqa: E402
from toy_sensor import SOG, WIND  # noqa: E402


def _set(path, key, value):
    text = path.read_text()
    lines = [f"{key} = {value}" if ln.split("=")[0].strip() == key else ln
             for ln in text.splitlines()]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.slow
def test_toy_sensor_is_simulated_estimated_and_plotted(tmp_path):
    base = tmp_path / "without"
    new_workdir("sim", base)
    run_simulator(base, quiet=True, plot=False)
    with registry.registered_block(WIND), registry.registered(SOG):   # the registration lines
        wd = tmp_path / "with"
        new_workdir("sim", wd)
        assert (wd / "sog_sim.ini").is_file()
        assert "std_w_sog" in (wd / "estimator.ini").read_text()
        assert "sog_available" in (wd / "simulator.ini").read_text()
        _set(wd / "simulator.ini", "simulate_wind", 1)
        _set(wd / "estimator.ini", "estimate_wind", 1)
        sim = run_simulator(wd, quiet=True, plot=False)
        assert sim.counts["sog"] == 241                  # 0..240 s at 1 Hz
        assert sim.blocks["wind"].values.shape == (241, 2)
        # the other sensors' random streams are unchanged by the new sensor
        for name in ("IMU_tv.txt", "sav_delta_theta_gyro_m.txt", "sav_n_E_posm_m.txt",
                     "sav_v_EB_B_DVL_m.txt"):
            assert (wd / "data" / name).read_bytes() == (base / "data" / name).read_bytes()
        est = run_estimator(wd, quiet=True, plot=False)
        s = est.summary
        assert "sog" in s["sensors_used"] and s["n_states"] == 25     # + sog bias + wind
        assert s["n_measurements_used"]["sog"] >= 230    # all but the slow start
        rms = s["innovation_rms_standardized"]["sog"][0]
        assert 0.7 < rms < 1.3, rms                       # the model fits the simulated sensor
        store = load_results(wd)
        simstore = load_results(wd, store="sim")
        b = np.asarray(store["sav_Dv_sog_bias_smooth"])
        b_std = np.asarray(store["sav_std_Dv_sog_bias_smooth"])
        kf_t = np.asarray(store["KF_tv"])
        b_true = np.interp(kf_t, np.asarray(simstore["sog_tv"]),
                           np.asarray(simstore["sav_Dv_sog_bias"]))
        assert np.mean(np.abs(b - b_true) <= 3 * b_std) > 0.95
        # the wind: a random constant, recovered within the std the smoother claims (NEES of
        # the two components over the run in the chi-square(2) 99.9 % bound), that std below
        # its prior of 0.1 m/s (the speed changes from 2 to 4 m/s and the track turns).  The
        # prior is small against the speed on purpose: with 0.5 m/s the cross-track part enters
        # |v - w| to second order by up to 0.5^2 / (2 * 2 m/s) = 0.06 m/s, three times the
        # 0.02 m/s noise, and the linearised filter is over-confident (measured over seeds
        # 1-8: final error 6-17 std on six of eight); with 0.1 m/s that term is 2.5e-3 m/s and
        # seeds 1-10 end within 2.9 std
        w_true = np.asarray(simstore["sav_wind"])[0]
        assert np.allclose(np.asarray(simstore["sav_wind"]), w_true)
        w = np.asarray(store["sav_wind_smooth"])
        w_std = np.asarray(store["sav_std_wind_smooth"])
        nees = np.sum(((w - w_true) / w_std) ** 2, axis=1)
        assert np.mean(nees) < 13.8, (np.mean(nees), w[-1], w_true, w_std[-1])
        assert np.all(np.abs(w - w_true) <= 4 * w_std)
        assert w_std[-1].min() < 0.02 and w_std[-1].max() <= 0.1, w_std[-1]   # east seen
        files = run_plot(wd, save=tmp_path / "figs", all_figures=True)
        names = {p.name for p in files}
        for f in ("fig101_bias_sog.png", "fig102_bias_err_sog.png", "fig103_QC_sog.png",
                  "fig104_true_err_sog.png", "fig105_innov_sog.png", "fig106_bias_wind.png",
                  "fig107_bias_err_wind.png"):
            assert f in names, f
        assert "sog" in configs.estimator_config().__dataclass_fields__["std_w_sog"].name
        # residual() gets the sensor's sim config; one returning None leaves the true-error
        # figure with the simulated bias part only (no crash)
        import matplotlib.figure
        from navlab.plot.catalog import get
        from navlab.plot.data import load_plot_data
        seen = []

        def no_residual(values, state, cfg=None):
            seen.append(type(cfg).__name__)
            return None
        SOG.residual = no_residual
        try:
            fig = matplotlib.figure.Figure()
            get(104).draw(load_plot_data(wd), fig)
        finally:
            del SOG.residual
        assert seen == ["SogSimConfig"] and len(fig.axes) == 1
    # unregistered again: navlab is as before
    assert "sog" not in registry.aiding_names()
    assert "std_w_sog" not in configs.estimator_config().__dataclass_fields__
    assert "wind" not in {b.group for b in registry.state_blocks()}
    assert "simulate_wind" not in configs.simulator_config().__dataclass_fields__
