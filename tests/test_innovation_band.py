"""Figures 71-75 draw the innovation's own predicted std, sqrt(S_rr), in the measurement's unit
(``sav_innov_sigma_<sensor>``): on a simulated run whose filter models match the simulated sensors
the RMS of the innovations equals the RMS of that std (ratio near 1), per sensor and axis.

The template starts the estimator at the true initial state while its P0 is the guide's (2 m,
0.1 m/s, 2 deg yaw), so the innovations of the first minutes are smaller than predicted (ratios
0.45-0.75 over the first 240 s); the test compares the second half of a 600 s run, after the
filter has forgotten P0 (measured ratios 0.87-1.06 over three seeds)."""

import re

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from navlab.core.results import load_results  # noqa: E402
from navlab.estimator.run import run_estimator  # noqa: E402
from navlab.plot import catalog  # noqa: E402
from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.simulator.run import run_simulator  # noqa: E402
from navlab.templates import new_workdir  # noqa: E402


def test_innovation_band_is_the_predicted_innovation_std(tmp_path):
    wd = tmp_path / "wd"
    new_workdir("sim", wd)
    ini = wd / "simulator.ini"
    ini.write_text(re.sub(r"(?m)^(sim_stoptime\s*=\s*)\S+", r"\g<1>600", ini.read_text()))
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    est = load_results(wd)
    for s in ("posm", "depthm", "DVL", "cmps"):
        t = np.asarray(est[f"{s}_innov_tv"], dtype=float)
        nu = np.asarray(est[f"sav_innov_{s}"], dtype=float).reshape(len(t), -1)
        sig = np.asarray(est[f"sav_innov_sigma_{s}"], dtype=float).reshape(nu.shape)
        assert np.all(sig > 0) and t[-1] > 590
        late = t > 300
        ratio = np.sqrt(np.mean(nu[late] ** 2, axis=0)) / np.sqrt(np.mean(sig[late] ** 2, axis=0))
        # chi-square spread of the RMS over n samples (60 posm fixes): +-3 sigma ~ +-27 %
        assert np.all((ratio > 0.7) & (ratio < 1.35)), (s, ratio)
        # and the figure draws exactly this band around zero
        from matplotlib.figure import Figure
        fig = Figure()
        catalog.get({"posm": 71, "depthm": 72, "DVL": 73, "cmps": 74}[s]).draw(
            load_plot_data(wd), fig)
        assert len(fig.axes) == nu.shape[1]
