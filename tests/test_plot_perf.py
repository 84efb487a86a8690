"""Long runs: a 5 h run (truth and IMU at 10 Hz, KF at 1 Hz) draws any figure in under 2 s, and
the numbers in the legends come from the full data, not the decimated lines."""

import matplotlib

matplotlib.use("Agg")

import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.registry import available_numbers, load_all  # noqa: E402
from navlab.plot.synthetic import make_synthetic_workdir  # noqa: E402
from navlab.stochastic import rms  # noqa: E402


@pytest.mark.slow
def test_five_hour_run_draws_every_figure_fast(tmp_path):
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=5 * 3600.0, h=0.1)
    data = load_plot_data(syn.workdir)
    times = {}
    for n in available_numbers(data):
        spec = load_all()[n]
        t0 = time.perf_counter()
        fig = Figure(figsize=spec.size)
        spec.draw(data, fig)
        fig.savefig(tmp_path / spec.file_name("png"), dpi=100)
        times[n] = time.perf_counter() - t0
    assert len(times) >= 40
    slow = {n: round(t, 2) for n, t in times.items() if t > 2.0}
    assert not slow, slow


def test_legend_std_uses_all_samples(tmp_path):
    syn = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=3000.0, h=0.1)
    data = load_plot_data(syn.workdir)
    fig = Figure()
    load_all()[57].draw(data, fig)  # QC DVL: 3000 KF steps > the drawn points per line
    b = np.asarray(data.est["sav_Dv_DVL_bias_smooth"])[:, 0]
    line = next(ln for ln in fig.axes[0].get_lines() if "bias estimate" in ln.get_label())
    assert len(line.get_xdata()) < len(b)  # decimated drawing ...
    assert f"std {rms(b):.3g} m/s" in line.get_label()  # ... full-data number
