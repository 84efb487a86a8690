"""Long runs at the guide's rates: a 5 h run (truth and IMU at 100 Hz, KF at 4 Hz) opens and draws
every figure; the numbers in the legends come from the full data, not the decimated lines; large
files are read only when a figure needs them.  How fast (the issue's "any figure in under 2 s")
is measured by benchmarks/bench_plot.py (docs/performance.md), not asserted here: a timed test
fails on a loaded machine and proves nothing on a fast one."""

import matplotlib

matplotlib.use("Agg")

import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.catalog import all_figures, available_numbers  # noqa: E402
from navlab.plot.synthetic import make_synthetic_workdir  # noqa: E402
from navlab.core.stochastic import rms  # noqa: E402

def _draw(spec, data, path):
    t0 = time.perf_counter()
    fig = Figure(figsize=spec.size)
    spec.draw(data, fig)
    fig.savefig(path, dpi=100)
    return time.perf_counter() - t0


@pytest.mark.slow
def test_five_hour_run_at_guide_rates_draws_every_figure(tmp_path):
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=5 * 3600.0, h=0.01,
                                 kf_dt=0.25)
    t0 = time.perf_counter()
    data = load_plot_data(syn.workdir)
    t_load = time.perf_counter() - t0
    assert len(data.state("naveq_c").tv) == 5 * 3600 * 100      # 100 Hz navigation equations
    assert len(data.times("KF")) == 5 * 3600 * 4                  # 4 Hz Kalman filter
    seconds = {}
    for n in available_numbers(data):
        spec = all_figures()[n]
        path = tmp_path / spec.file_name("png")
        seconds[n] = _draw(spec, data, path)
        assert path.stat().st_size > 10_000, n                 # a drawn figure, not an empty one
    report = "  ".join(f"{n}:{t:.2f}" for n, t in seconds.items())
    print(f"\nload_plot_data {t_load:.2f} s; draw + save [s] (informative only)\n{report}")
    assert len(seconds) >= 40


def test_legend_std_uses_all_samples(tmp_path):
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=3000.0, h=0.1)
    data = load_plot_data(syn.workdir)
    fig = Figure()
    all_figures()[57].draw(data, fig)  # QC DVL: 3000 KF steps > the drawn points per line
    b = np.asarray(data.est["sav_Dv_DVL_bias_smooth"])[:, 0]
    line = next(ln for ln in fig.axes[0].get_lines() if "bias estimate" in ln.get_label())
    assert len(line.get_xdata()) < len(b)  # decimated drawing ...
    assert f"std {rms(b):.3g} m/s" in line.get_label()  # ... full-data number


def test_naveq_drift_legend_uses_all_samples(tmp_path):
    """Figure 13 at 100 Hz: the drawn line is decimated, the legend's std is that of every sample
    of naveq minus truth (computed here independently with the nvector formulas of the core)."""
    from navlab.core.nvector import n_EA_E_and_n_EB_E2p_AB_N
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=600.0, h=0.01)
    data = load_plot_data(syn.workdir)
    fig = Figure()
    all_figures()[13].draw(data, fig)
    nav, tru = data.state("naveq_c"), data.truth
    k = np.searchsorted(tru.tv, nav.tv)       # naveq epochs are truth epochs
    assert np.array_equal(tru.tv[k], nav.tv)
    d = n_EA_E_and_n_EB_E2p_AB_N(tru.n_E[k], nav.n_E, tru.z[k], nav.z)
    line = fig.axes[0].get_lines()[0]
    assert len(line.get_xdata()) < len(nav.tv) == 60000
    assert f"std {rms(d[:, 0]):.3g} m" in line.get_label()


def test_loading_is_lazy(tmp_path):
    """Opening a working directory and listing its figures parses no IMU file; the summary's IMU
    count reads only the IMU time vector; the truth comes memory-mapped from the sim store."""
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=200.0, h=0.1)
    data = load_plot_data(syn.workdir)
    assert list(data.meas) == ["IMU", "posm", "depthm", "DVL", "cmps"]
    available_numbers(data)
    assert not any(data.meas.is_loaded(s) for s in data.meas)
    all_figures()[45].draw(data, Figure())
    assert not data.meas.is_loaded("IMU") and data.meas_count("IMU") == 2000
    assert isinstance(data.truth.n_E.base, np.memmap) or isinstance(data.truth.n_E, np.memmap)


def test_truth_from_files_equals_truth_from_store(tmp_path):
    """Without the truth in the sim store the truth files are parsed: same State either way, and
    the same numbers in the figures."""
    a = make_synthetic_workdir(tmp_path / "a", "sim+est", duration=120.0, h=0.1)
    b = make_synthetic_workdir(tmp_path / "b", "sim+est", duration=120.0, h=0.1,
                               truth_in_store=False)
    da, db = load_plot_data(a.workdir), load_plot_data(b.workdir)
    assert da.truth_source.sim is not None and db.truth_source.sim is None
    for f in ("tv", "z", "roll", "pitch", "yaw", "v_EB_B"):
        np.testing.assert_array_equal(getattr(da.truth, f), getattr(db.truth, f))
    np.testing.assert_allclose(da.truth.n_E, db.truth.n_E, rtol=0, atol=1e-15)
    from navlab.plot.figures_errors import estimation_error
    np.testing.assert_allclose(estimation_error(da, "pos", "smooth"),
                               estimation_error(db, "pos", "smooth"), atol=1e-6)
