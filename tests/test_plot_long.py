"""Figures of long runs computed at the resolution drawn (navlab.plot.reduce): block by block the
figures draw exactly the points the full-rate series would give (min/max envelopes containing
every full-rate value), with the std of every sample, and interpolate the 100 Hz truth reading
only the samples they need; short runs draw exactly what they drew before."""

import matplotlib

matplotlib.use("Agg")

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from navlab.core import geo  # noqa: E402
from navlab.core.stochastic import rms  # noqa: E402
from navlab.plot import reduce  # noqa: E402
from navlab.plot.catalog import all_figures, available_numbers  # noqa: E402
from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.draw import decimate_indices  # noqa: E402
from navlab.plot.figures_errors import measurement_error, measurement_error_lines  # noqa: E402

from kf_helpers import example_workdir, set_key  # noqa: E402

SMALL = 1000        # block length that makes the 300 s test run "long" (30000 samples at 100 Hz)

#: the guide's Trajrate.m with a yaw rate of 3 deg/s: the yaw passes north every 120 s
TRAJRATE_TURNING = """function [omg_LB_B_a, v_EB_B_d_a] = Trajrate(t, h)
v_EB_B_d_a = [0,0,0]';
omg_LB_B_a_deg = [0 , 7*sin(0.17*2*pi*t) , 3 ]';
if t >= 100 & t < 110, v_EB_B_d_a = [0.21,0,0]'; end;
omg_LB_B_a=rad(omg_LB_B_a_deg);
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """300 s of the guide's sensor set at the guide's rates (IMU and truth at 100 Hz), turning,
    simulated and estimated with smoothing."""
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path_factory.mktemp("long") / "wd", trajrate=TRAJRATE_TURNING)
    for f, k, v in (("Simulator.ini", "sim_stoptime", 300), ("Simulator.ini", "h", 0.01),
                    ("Simulator.ini", "yaw_deg", 300), ("IMU_sim.ini", "h_IMU", 0.01),
                    ("DVL_sim.ini", "h_DVL", 1), ("depthm_sim.ini", "h_depthm", 1),
                    ("cmps_sim.ini", "h_cmps", 0.5), ("posm_sim.ini", "h_posm", 5)):
        set_key(wd / f, k, v)
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    return wd


def _drawn(data, numbers):
    """Every drawn line of the figures: number -> [(label, x, y), ...]."""
    out = {}
    for n in numbers:
        fig = Figure()
        all_figures()[n].draw(data, fig)
        out[n] = [(ln.get_label(), np.asarray(ln.get_xdata(), float),
                   np.asarray(ln.get_ydata(), float)) for ax in fig.axes for ln in ax.get_lines()]
        out[n] += [("text", t.get_text(), None) for t in fig.texts]
    return out


@pytest.mark.slow
def test_blocks_draw_what_the_full_rate_series_draws(run, monkeypatch):
    """The same run drawn in one piece and in blocks of 1000 samples (the path of a 24 h run):
    every figure draws the same points; legends give the same std; angles interpolated from
    the truth agree to round-off (unwrapped per pair of samples instead of over the run)."""
    whole = load_plot_data(run)
    numbers = available_numbers(whole)
    assert {1, 2, 3, 4, 5, 11, 13, 22, 31, 37, 61, 62, 63, 66} <= set(numbers)
    assert len(whole.truth.tv) == 30001 > 10 * SMALL
    ref = _drawn(whole, numbers)
    monkeypatch.setattr(reduce, "CHUNK_ROWS", SMALL)
    blocks = load_plot_data(run)
    got = _drawn(blocks, numbers)
    angle_figs = {22, 66}                            # estimate minus interpolated true angles
    for n in numbers:
        assert [g[0] for g in got[n]] == [r[0] for r in ref[n]], n
        for (lab, x, y), (_, x0, y0) in zip(got[n], ref[n]):
            if y is None:
                continue
            assert x.shape == x0.shape, (n, lab)
            if n in angle_figs:
                np.testing.assert_allclose(y, y0, rtol=0, atol=1e-12, err_msg=f"{n} {lab}")
                assert np.array_equal(x, x0)
            else:
                assert x.tobytes() == x0.tobytes() and y.tobytes() == y0.tobytes(), (n, lab)


@pytest.mark.slow
def test_imu_error_envelope_contains_every_full_rate_value(run, monkeypatch):
    """Figures 61-62 in blocks: per pixel column (decimation bucket) the drawn min and max are
    the full-rate series' min and max, every full-rate value lies between them, and the std is
    that of all 30000 samples."""
    from navlab.plot.data import bias_spec
    monkeypatch.setattr(reduce, "CHUNK_ROWS", SMALL)
    data = load_plot_data(run)
    for sensor in ("gyro", "acc"):
        scale = bias_spec(sensor).display_scale
        lines = measurement_error_lines(data, sensor, scale)
        assert not data.meas.is_loaded("IMU")              # the figure read one IMU file only
        tv, err = measurement_error(load_plot_data(run), sensor)   # the full-rate computation
        for j, env in enumerate(lines):
            y = err[:, j] * scale
            n = y.size
            b = int(np.ceil(2 * n / 2500))
            assert env.n == n == 30000 and b > 1
            assert np.array_equal(env.idx, decimate_indices(y))
            assert np.array_equal(env.y, y[env.idx]) and np.array_equal(env.x, tv[env.idx])
            for k in range(n // b):                          # every bucket
                part = y[k * b:(k + 1) * b]
                drawn = env.y[(env.idx >= k * b) & (env.idx < (k + 1) * b)]
                assert drawn.min() == part.min() and drawn.max() == part.max()
            assert env.rms == pytest.approx(rms(y), rel=1e-12)


@pytest.mark.slow
def test_truth_interpolated_from_the_samples_needed(run, monkeypatch):
    """The truth at the KF and sensor times from the bracketing samples only equals the
    interpolation of the whole history (positions and velocities bit for bit, angles to
    round-off across the yaw's passes through north)."""
    whole = load_plot_data(run)
    monkeypatch.setattr(reduce, "CHUNK_ROWS", SMALL)
    blocks = load_plot_data(run)
    assert np.ptp(np.unwrap(whole.truth.yaw)) > 4 * np.pi        # two turns and more
    for times in ("KF", "cmps", "DVL"):
        fields = ("n_E", "z", "roll", "pitch", "yaw", "v_EB_B")
        a = whole.truth.at(whole.times(times), fields)
        b = blocks.state_at("true", times, fields)
        for f in ("n_E", "z", "v_EB_B"):
            assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), (times, f)
        for f in ("roll", "pitch", "yaw"):
            d = geo.wrap_pi(getattr(a, f) - getattr(b, f))
            assert np.nanmax(np.abs(d)) < 1e-12, (times, f)


@settings(max_examples=80, deadline=None)
@given(n=st.integers(0, 9000), max_points=st.integers(4, 600), chunk=st.integers(1, 3000),
       seed=st.integers(0, 2 ** 31), nan_frac=st.sampled_from([0.0, 0.0, 1e-3, 0.05, 1.0]),
       inf=st.booleans())
def test_reduction_in_blocks_equals_decimating_the_whole_series(n, max_points, chunk, seed,
                                                                nan_frac, inf):
    rng = np.random.default_rng(seed)
    y = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 3)
    y[rng.random(n) < nan_frac] = np.nan
    if inf and n:
        y[rng.integers(n)] = np.inf
    x = np.cumsum(rng.random(n))
    (env,) = reduce.reduce_rows(n, lambda s0, s1: (x[s0:s1], y[s0:s1, None]), 1,
                                max_points=max_points, chunk_rows=chunk)
    idx = decimate_indices(y, max_points) if n else np.empty(0, np.int64)
    assert np.array_equal(env.idx, idx)
    assert np.array_equal(env.x, x[idx]) and np.array_equal(env.y, y[idx], equal_nan=True)
    full = rms(y) if n else np.nan
    if np.isfinite(full) and full > 0:
        assert env.rms == pytest.approx(full, rel=1e-12)
    else:
        assert (np.isnan(env.rms) and np.isnan(full)) or env.rms == full
    (one,) = reduce.reduce_rows(n, lambda s0, s1: (x[s0:s1], y[s0:s1, None]), 1,
                                max_points=max_points, chunk_rows=max(n, 1))
    assert one.rms == full or (np.isnan(one.rms) and np.isnan(full))   # one block: rms's bits


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 3000), m=st.integers(0, 2000), chunk=st.integers(1, 700),
       seed=st.integers(0, 2 ** 31))
def test_sparse_interpolation_equals_the_interpolator(tmp_path_factory, n, m, chunk, seed):
    """Bracket (the bracketing samples of a memory-mapped history, block by block) gives
    geo.Interpolator's numbers bit for bit: queries at sample times, between them, outside."""
    rng = np.random.default_rng(seed)
    tv = np.cumsum(rng.random(n) + 1e-3)
    y = rng.standard_normal((n, 3))
    folder = tmp_path_factory.mktemp("mm")
    np.save(folder / "tv.npy", tv)
    np.save(folder / "y.npy", y)
    tv_m = np.load(folder / "tv.npy", mmap_mode="r").view(np.ndarray)
    y_m = np.load(folder / "y.npy", mmap_mode="r").view(np.ndarray)
    q = np.sort(np.concatenate([rng.uniform(tv[0] - 1, tv[-1] + 1, m),
                                tv[rng.integers(0, n, m // 3 + 1)], [tv[0], tv[-1]]]))
    bracket = reduce.Bracket(q, tv_m, chunk_rows=chunk)
    assert all(np.ptp(idx) <= chunk + 1 for idx, *_ in bracket.blocks)
    got = bracket(lambda idx: reduce.take_rows(y_m, idx))
    want = geo.Interpolator(q, tv)(y)
    assert got.tobytes() == want.tobytes()
    ang = rng.uniform(-np.pi, np.pi, n) + np.cumsum(rng.normal(0, 0.5, n))
    a = geo.wrap_pi(bracket(lambda idx: ang[idx], angle=True))
    b = geo.wrap_pi(geo.Interpolator(q, tv)(np.unwrap(ang)))
    assert np.nanmax(np.abs(geo.wrap_pi(a - b)), initial=0.0) < 1e-12
    assert np.array_equal(np.isnan(a), np.isnan(b))


def _rss_file_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("RssFile:"):
            return int(line.split()[1])
    raise AssertionError("no RssFile in /proc/self/status")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_blocks_of_a_memory_mapped_store_leave_the_process(tmp_path):
    """Reading a 64 MB memory-mapped history block by block does not keep it in the process:
    read_rows hands the pages of each block back (they stay in the file)."""
    a = np.arange(8 << 20, dtype=float)
    np.save(tmp_path / "a.npy", a)
    m = np.load(tmp_path / "a.npy", mmap_mode="r").view(np.ndarray)
    before = _rss_file_kb()
    total = 0.0
    for s0, s1 in reduce.row_blocks(len(m), 1 << 18):
        total += reduce.read_rows(m, s0, s1).sum()
    assert total == a.sum()
    assert _rss_file_kb() - before < 16 << 10                     # < 16 MB of the 64 MB
    m.sum()                                                        # touched as a whole ...
    assert _rss_file_kb() - before > 48 << 10
    reduce.release_rows(m, 0, len(m))                              # ... and handed back
    assert _rss_file_kb() - before < 16 << 10
    assert m[12345] == 12345.0                                     # nothing lost
