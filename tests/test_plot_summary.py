"""Numerical summary (guide 4.2.1, C.2.1.2): a bias is bold red exactly when its std > 3 x model."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from navlab.core.datafiles import write_matrix  # noqa: E402
from navlab.plot.data import PlotData, load_plot_data  # noqa: E402
from navlab.plot import catalog  # noqa: E402
from navlab.plot.figures_summary import bias_rows  # noqa: E402


def fig_summary_aiding(d, fig):
    """Figure 46 as the catalog has it (made from the sensor registry)."""
    catalog.get(46).draw(d, fig)
from navlab.plot.synthetic import MODELS, make_synthetic_workdir  # noqa: E402

MODEL = 3e-3  # std_Dv_DVL_bias_* in MODELS, m/s


def _dvl_data(factors, src="smooth"):
    """PlotData whose DVL bias estimate has RMS factors[j] * model on axis j (exactly)."""
    rng = np.random.default_rng(7)
    n = 500
    x = rng.normal(size=(n, 3))
    x = x / np.sqrt(np.mean(x ** 2, axis=0)) * np.asarray(factors) * MODEL
    d = PlotData(workdir=None, models=dict(MODELS))
    d.est = {"KF_tv": np.arange(n, dtype=float), f"sav_n_E_{src}": np.tile([0.0, 0.0, -1.0], (n, 1)),
             f"sav_Dv_DVL_bias_{src}": x}
    return d


@pytest.mark.parametrize("factors, alarms", [
    ((2.9, 3.1, 1.0), (False, True, False)),
    ((2.999, 3.001, 10.0), (False, True, True)),
    ((0.0, 0.5, 2.0), (False, False, False)),
])
def test_red_exactly_above_three_times_model(factors, alarms):
    rows = bias_rows(_dvl_data(factors), "DVL")
    assert [r.axis for r in rows] == ["x", "y", "z"]
    np.testing.assert_allclose([r.std for r in rows], np.asarray(factors) * MODEL, rtol=1e-9)
    assert [r.model for r in rows] == [MODEL] * 3
    assert tuple(r.alarm for r in rows) == alarms


def _red_bold_texts(fig):
    return [t.get_text().strip() for t in fig.texts
            if matplotlib.colors.same_color(t.get_color(), "red") and t.get_fontweight() == "bold"]


def test_rendered_summary_colours_only_the_alarms():
    d = _dvl_data((2.9, 3.1, 5.0))
    fig = Figure()
    fig_summary_aiding(d, fig)
    red = _red_bold_texts(fig)
    assert sorted(red) == sorted([f"{3.1 * MODEL:.3g}", f"{5.0 * MODEL:.3g}"])


def test_synthetic_run_red_for_dvl_only(tmp_path):
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=120.0, dvl_bias_rms=0.02)
    d = load_plot_data(syn.workdir)
    for sensor in ("gyro", "acc", "posm", "depthm", "cmps"):
        assert not any(r.alarm for r in bias_rows(d, sensor)), sensor
    dvl = bias_rows(d, "DVL")
    assert len(dvl) == 6 and all(r.alarm for r in dvl)  # KF_u and smooth, 3 axes
    fig = Figure()
    fig_summary_aiding(d, fig)
    assert len(_red_bold_texts(fig)) == 6


def test_varying_model_is_never_red(tmp_path):
    """As the estimator saves a per-measurement bias model (DVL_est_quality.txt with bias
    columns): meta ``"varying"`` and the history ``sav_model_std_Dv_DVL_bias`` on KF_tv."""
    from navlab.core.results import load_results, save_results
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=60.0, dvl_bias_rms=0.02)
    est = load_results(syn.workdir, "est")
    variables = {k: np.asarray(est[k]) for k in est}
    n = len(variables["KF_tv"])
    hist = np.full((n, 3), 3e-3)
    hist[n // 2:] = 0.05  # the bias model changes half way
    variables["sav_model_std_Dv_DVL_bias"] = hist
    meta = dict(est.meta)
    meta["models"] = dict(meta["models"], Dv_DVL_bias={"std": "varying", "T": "varying"},
                          std_w_DVL="varying")
    save_results(syn.workdir, variables, meta=meta, store="est")
    d = load_plot_data(syn.workdir)
    rows = bias_rows(d, "DVL")
    assert len(rows) == 6 and all(r.varying and r.model is None and not r.alarm for r in rows)
    fig = Figure()
    fig_summary_aiding(d, fig)
    texts = [t.get_text() for t in fig.texts]
    assert sum("varying" in t for t in texts) == 4  # white noise + 3 bias axes
    assert _red_bold_texts(fig) == []
    # the QC model follows the estimator's history step by step
    tv = np.asarray(d.est["KF_tv"])
    m = d.bias_model_history("DVL", tv)
    np.testing.assert_array_equal(m, hist)


def test_est_quality_file_without_meta_is_varying(tmp_path):
    """Without the estimator's meta (ini fallback) a quality file with bias columns is varying and
    its rows give the QC model, held from one measurement to the next."""
    d = _dvl_data((1, 1, 1))
    d.workdir = tmp_path
    n = 500
    d.meas["DVL"] = type("S", (), {"tv": np.arange(n, dtype=float)})()
    q = np.tile([6e-3, 6e-3, 6e-3, 3e-3, 3e-3, 3e-3], (n, 1))
    q[250:, 3:] = 0.05
    write_matrix(tmp_path / "DVL_est_quality.txt", q)
    d.varying = {"DVL": 6}
    assert d.is_varying("DVL") and d.bias_model("DVL") is None
    m = d.bias_model_history("DVL", np.array([10.0, 249.5, 250.0, 499.0]))
    np.testing.assert_array_equal(m[:, 0], [3e-3, 3e-3, 0.05, 0.05])


def test_depth_dependent_posm_bias_is_varying():
    d = _dvl_data((1, 1, 1))
    d.models["std_posm_bias_is_depth_dependent"] = 1
    d.est["sav_Dp_posm_bias_smooth"] = np.ones((500, 2)) * 100.0
    d.est["sav_z_smooth"] = np.full(500, 1000.0)
    rows = bias_rows(d, "posm")
    assert rows and all(r.varying and not r.alarm for r in rows)
    m = d.bias_model_history("posm", np.asarray(d.est["KF_tv"]))
    np.testing.assert_allclose(m, 1000.0 * np.tan(np.deg2rad(0.3)))
