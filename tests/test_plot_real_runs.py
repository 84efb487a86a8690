"""The plot menu on real runs of the simulator and the estimator (guide example, 100 s at
h_IMU = 0.1): every figure that should have data has it, renders, and its numbers agree with
what we compute independently from the stores."""

import matplotlib

matplotlib.use("Agg")

import shutil  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from kf_helpers import example_workdir, set_key  # noqa: E402
from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.figures_summary import bias_rows  # noqa: E402
from navlab.plot.catalog import all_figures, available_numbers  # noqa: E402

pytestmark = pytest.mark.slow

GUIDE_FIGS = {1, 2, 3, 4, 11, 21, 23, 25, 45, 46, 53, 54, 55, 56, 57, 58}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    base = tmp_path_factory.mktemp("plot_real")
    wd = example_workdir(base / "sim_est")
    set_key(wd / "Simulator.ini", "sim_stoptime", 100)
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    run_simulator(wd, quiet=True, plot=False)
    sim_only = base / "sim_only"
    shutil.copytree(wd, sim_only)
    run_estimator(wd, quiet=True, plot=False)
    real = base / "real"  # the estimate without the simulator's truth
    shutil.copytree(wd, real)
    shutil.rmtree(real / "data" / "results" / "sim")
    for f in ("true_position.txt", "true_attitude.txt", "true_velocity.txt"):
        (real / "data" / f).unlink()
    nav = base / "naveq_only"
    shutil.copytree(sim_only, nav)
    set_key(nav / "Estimator.ini", "naveq_only", 1)
    run_estimator(nav, quiet=True, plot=False)
    return {"sim": sim_only, "sim+est": wd, "real": real, "naveq_only": nav}


@pytest.mark.parametrize("kind", ["sim", "sim+est", "real", "naveq_only"])
def test_real_runs_render(runs, kind):
    data = load_plot_data(runs[kind])
    assert data.kind == kind
    avail = set(available_numbers(data))
    if kind == "sim+est":
        assert GUIDE_FIGS | {22, 24, 26, 13, 47, 31, 35, 37, 41, 63, 65, 71, 73} <= avail
    if kind == "real":
        assert GUIDE_FIGS <= avail and not avail & {22, 24, 26, 37, 41, 63, 65}
    if kind == "sim":
        assert {1, 2, 3, 4, 5, 11, 45, 46, 48, 63, 64, 65, 66} <= avail and 21 not in avail
    if kind == "naveq_only":
        assert {1, 13, 45} <= avail and 21 not in avail
    for n in sorted(avail):
        spec = all_figures()[n]
        fig = Figure(figsize=spec.size)
        spec.draw(data, fig)
        fig.canvas.draw()


def test_true_sensor_error_matches_simulated_parts(runs):
    """DVL measured minus true = bias + constant + scale factor x v + white noise (simulator)."""
    from navlab.plot.figures_errors import measurement_error
    from navlab.core.results import load_results
    data = load_plot_data(runs["sim"])
    sim = load_results(runs["sim"], "sim")
    tv, err = measurement_error(data, "DVL")
    np.testing.assert_array_equal(tv, np.asarray(sim["DVL_tv"]))
    parts = (np.asarray(sim["sav_Dv_DVL_bias"]) + np.asarray(sim["Dv_DVL_const"])
             + np.asarray(sim["sav_w_DVL"]))
    resid = err - parts
    # what is left is the scale factor / misalignment part: small against the noise itself
    assert np.sqrt(np.mean(resid ** 2)) < 0.1 * np.sqrt(np.mean(err ** 2)) + 1e-3


def test_summary_numbers_are_rms_of_the_store(runs):
    from navlab.core.results import load_results
    data = load_plot_data(runs["sim+est"])
    est = load_results(runs["sim+est"], "est")
    rows = {(r.axis, r.src): r for r in bias_rows(data, "DVL")}
    b = np.asarray(est["sav_Dv_DVL_bias_smooth"])
    np.testing.assert_allclose(rows[("x", "smooth")].std, np.sqrt(np.mean(b[:, 0] ** 2)), rtol=1e-12)
    assert rows[("x", "smooth")].model == pytest.approx(3e-3)  # Estimator.ini std_Dv_DVL_bias_x
