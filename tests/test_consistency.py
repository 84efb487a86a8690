"""The consistency verdict of navlab-est (navlab/estimator/consistency.py, docs/consistency.md).

On the guide's example (simulator and estimator with the same noise models, the initial error
drawn from the estimator's P0 as navlab-batch's ``initial_error = drawn``) every measurement is
called consistent; with one sensor's R shrunk 4x in estimator.ini only (std / 2) it is called too
optimistic and the suggested R factor is near 4; with R inflated 4x, too pessimistic with a
factor below 1.  On the walk with the car's NHC switched on, NHC is named.  The statistics
themselves are checked on draws we know the distribution of."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key
from navlab.estimator import consistency as C

SENSORS = ("posm", "depthm", "DVL", "cmps")


# ---------------------------------------------------------------- the statistics alone ----
def test_white_unit_innovations_are_consistent():
    """N(0, I) innovations at 1 Hz: NIS/d near 1 inside its band, lag-1 inside 3.29/sqrt(N),
    most windows in their band, and the R factor of innovations whose S is all R is 1 when
    their variance is S (4 when it is 4 S, up to the chi-square spread of 2000 draws)."""
    rng = np.random.default_rng(3)
    t = np.arange(2000.0)
    w = rng.standard_normal((t.size, 2))
    sig = np.full_like(w, 0.5)
    rec = (t, 0.5 * w, w, sig, sig)                     # S = R: no state uncertainty
    m = C.assess_measurement("posm", rec)
    assert m.verdict == "consistent", m.line()
    assert m.ratio_band[0] < m.nis_ratio < m.ratio_band[1]
    assert np.all(np.abs(m.lag1) < C.WHITE_Z / math.sqrt(t.size))
    assert m.share_in_band > 0.85 and m.n_windows == t.size - 60
    assert np.allclose(m.r_factor, 1.0, atol=0.1)
    big = C.assess_measurement("posm", (t, w, 2 * w, sig, sig))       # innovations 2x S
    assert big.verdict == "too optimistic" and np.allclose(big.r_factor, 4.0, rtol=0.1)
    small = C.assess_measurement("posm", (t, 0.25 * w, 0.5 * w, sig, sig))
    assert small.verdict == "too pessimistic" and np.allclose(small.r_factor, 0.25, rtol=0.1)


def test_correlated_innovations_are_not_white():
    """An AR(1) sequence with rho 0.8 and unit variance: "not white" although its NIS/d is 1."""
    rng = np.random.default_rng(4)
    n, rho = 3000, 0.8
    e = rng.standard_normal(n) * math.sqrt(1 - rho ** 2)
    x = np.empty(n)
    x[0] = rng.standard_normal()
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    m = C.assess_measurement("depthm", (np.arange(n) * 0.1, x[:, None], x[:, None],
                                        np.ones((n, 1)), np.ones((n, 1))))
    assert m.verdict == "not white" and abs(m.lag1[0] - rho) < 0.05
    assert m.n_eff == pytest.approx(n * (1 - m.lag1[0]) / (1 + m.lag1[0]))


def test_windowed_nis_bands_are_chi_square():
    """The window of n events of d rows: band = chi2 quantiles of n d over n d; a run shorter
    than the window is one window."""
    from scipy import stats
    t = np.arange(0.0, 10.0, 0.5)
    nis = np.full(t.size, 2.0)
    tw, r, lo, hi = C.windowed_nis(t, nis, 2, window_s=4.0)
    assert tw[0] == 4.0 and np.allclose(r, 1.0)
    n = 8                                          # (0, 4] holds 8 events of 0.5 s
    assert lo[0] == pytest.approx(stats.chi2.ppf(0.025, 2 * n) / (2 * n))
    assert hi[0] == pytest.approx(stats.chi2.ppf(0.975, 2 * n) / (2 * n))
    tw, r, lo, hi = C.windowed_nis(t, nis, 2, window_s=100.0)
    assert tw.size == 1 and tw[0] == t[-1]


# ------------------------------------------------------------------- the guide's example ----
@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The guide's example simulated once (seed 1), its initial error drawn from P0."""
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path_factory.mktemp("cons") / "wd")
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    set_key(wd / "Simulator.ini", "random_seed", 1)
    for s in SENSORS:
        set_key(wd / "cov_matrix.ini", f"{s}_was_used_for_init", 0)
    run_simulator(wd, quiet=True, plot=False)
    from navlab.batch.rundir import draw_initial_error
    draw_initial_error(wd, 1)
    return wd


def _estimate(example, tmp_path, **keys):
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    wd = tmp_path / "wd"
    shutil.copytree(example, wd)
    shutil.rmtree(wd / "data" / "results" / "est", ignore_errors=True)
    for k, v in keys.items():
        set_key(wd / "Estimator.ini", k, v)
    r = run_estimator(wd, quiet=True, plot=False)
    return wd, r, load_results(wd)


def test_true_models_are_consistent(example, tmp_path):
    """Measured (seed 1): posm NIS/d 0.73 (95 % of the windows in band), depthm 1.00 (100 %),
    DVL 1.05 (100 %), cmps 0.98 (100 %); NEES of the smoothed position 96 % of the steps in the
    chi2(3) band.  The lines are in estimator_log.txt, the record in the store's meta, the
    figure's histories in the store, figure 93 draws them."""
    wd, r, est = _estimate(example, tmp_path)
    meta = est.meta["consistency"]
    for s in SENSORS:
        rec = meta["measurements"][s]
        assert rec["verdict"] == "consistent", (s, rec)
        assert rec["share_in_band"] >= C.SHARE_MIN
        assert len(est[f"sav_nis_window_{s}"]) == len(est[f"{s}_nis_window_tv"]) > 10
        assert np.all(np.asarray(est[f"sav_innov_rsigma_{s}"]) > 0)
    assert np.allclose(np.asarray(est["sav_innov_rsigma_DVL"]), 6e-3)       # std_w_DVL
    log = (wd / "estimator_log.txt").read_text()
    assert sum(ln.startswith("consistency ") for ln in log.splitlines()) >= len(SENSORS)
    assert "consistency NEES smooth: position consistent" in log
    assert meta["nees"]["smooth"]["pos"]["share_in_band"] > 0.8
    assert np.asarray(est["sav_nees_pos_smooth"]).shape == np.asarray(est["KF_tv"]).shape
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from navlab.plot import catalog
    from navlab.plot.data import load_plot_data
    data = load_plot_data(wd)
    fig = Figure()
    catalog.get(93).draw(data, fig)
    assert len(fig.axes) == len(SENSORS) + 2                          # + NEES KF_u, smooth
    assert fig.axes[0].texts[0].get_text() == "posm: consistent"


#: sensor -> its white-noise keys and the simulator's std (estimator.ini units)
WHITE = {"posm": (("std_w_posm_dp_x", "std_w_posm_dp_y"), 1.5),
         "DVL": (("std_w_DVL_x", "std_w_DVL_y", "std_w_DVL_z"), 6e-3),
         "depthm": (("std_w_depthm",), 0.02)}


@pytest.mark.parametrize("sensor,std_factor", [("posm", 0.5), ("DVL", 0.5), ("depthm", 0.5),
                                                ("posm", 2.0), ("DVL", 2.0)])
def test_wrong_R_is_named_with_a_factor(example, tmp_path, sensor, std_factor):
    """R shrunk 4x (std / 2) in estimator.ini only: too optimistic, R factor (right: 4)
    measured 2.44 (posm, 49 events), 4.88 (DVL), 3.67 (depthm); R inflated 4x: too
    pessimistic, factor (right: 0.25) 0.098 (posm), 0.145 (DVL).  The tolerance is what
    benchmarks/consistency_cases.py measured over 10 seeds (docs/consistency.md): within a
    factor 2 of the right one for R / 4 (2.38 - 5.14), 3.2 for R x 4 (0.078 - 0.36), always
    between its two bounding estimates.  The compass stays consistent; the suggestion names
    the keys."""
    keys, std = WHITE[sensor]
    _, r, est = _estimate(example, tmp_path, **{k: std * std_factor for k in keys})
    meas = est.meta["consistency"]["measurements"]
    m = meas[sensor]
    right = 1.0 / std_factor ** 2
    if std_factor < 1:
        assert m["verdict"] == "too optimistic", m
        assert right / 2 < m["r_factor_mean"] < 2 * right, m["r_factor_mean"]
    else:
        assert m["verdict"] == "too pessimistic", m
        assert right / 3.2 < m["r_factor_mean"] < 2 * right, m["r_factor_mean"]
    assert m["r_factor_lo"] < m["r_factor_mean"] < m["r_factor_hi"]
    assert set(m["suggested"]) == set(keys)
    for k in keys:
        s = m["suggested"][k]
        assert s["value"] == pytest.approx(std * std_factor)
        assert (s["suggested"] > s["value"]) == (std_factor < 1)
    assert all(meas[o]["verdict"] == "consistent" for o in ("cmps",) if o != sensor)
    assert any(f"consistency {sensor}: too" in w and "suggested" in w for w in r.warnings)


# ------------------------------------------------------------------ the walk with the NHC ----
@pytest.mark.slow
def test_the_car_nhc_on_a_walker_is_named(tmp_path):
    """examples/walk with the rtk-drive example's NHC (0.07 m/s at 1 Hz): the NHC's innovations are
    4.7 times their predicted variance (NIS/d measured 4.66, 0 % of the windows in band), so
    NHC is not "consistent" and the suggestion raises std_w_NHC_y (0.07 -> 0.20 m/s measured);
    the run still ends normally (exit 0), but with the warning line."""
    from pathlib import Path
    from car_helpers import set_keys
    from navlab.core.results import load_results
    from navlab.estimator.init import get_sensor_values_for_init
    from navlab.estimator.run import run_estimator
    from navlab.preproc import importer as IM
    walk = Path(__file__).parents[1] / "examples" / "walk"
    wd = tmp_path / "walk"
    wd.mkdir()
    for n in ("preproc.ini", "estimator.ini", "cov_matrix.ini"):
        shutil.copy(walk / n, wd / n)
    IM.run_import(wd, walk / "imu_1730.csv.gz", walk / "gnss_1730_sf.pos.gz", quiet=True)
    get_sensor_values_for_init(wd, write=True)
    set_keys(wd / "estimator.ini", use_NHC=1, std_w_NHC_y=0.07, std_w_NHC_z=0.07, NHC_rate_hz=1)
    r = run_estimator(wd, quiet=True, plot=False)
    m = load_results(wd).meta["consistency"]["measurements"]["NHC"]
    assert m["verdict"] in ("too optimistic", "not white"), m
    assert m["nis_ratio"] > 2.5 and m["share_in_band"] < C.SHARE_MIN
    assert m["suggested"]["std_w_NHC_y"]["suggested"] > 2 * m["suggested"]["std_w_NHC_y"]["value"]
    assert any(w.startswith("consistency NHC: ") for w in r.warnings)
    assert "NIS/d" in (wd / "estimator_log.txt").read_text()


# ----------------------------------------------------------------------- navlab-batch ----
def test_study_tables_have_the_consistency_columns(tmp_path):
    """A two-run study of the template: per run and measurement the mean NIS / d, the share
    of windows in band and the verdict (study_results.csv); per case their means and the number
    of seeds called consistent (study_summary.csv)."""
    from batch_helpers import base_workdir
    from navlab.batch.runner import run_study
    from navlab.batch.tables import read_csv
    study = ("vary DVL_sim.ini:std_w_DVL_x = 6e-3\nlink DVL_sim.ini:std_w_DVL_x = "
             "estimator.ini:std_w_DVL_x\nseeds = 2\n")
    base = base_workdir(tmp_path / "study", stop=30.0, study=study)
    res = run_study(base / "study.ini", jobs=1, quiet=True)
    assert res.n_failed == 0
    rows = read_csv(res.results_csv)
    summ = read_csv(res.summary_csv)
    for s in ("posm", "DVL"):
        for r in rows:
            assert float(r[f"nis_ratio_{s}"]) > 0 and 0 <= float(r[f"nis_share_{s}"]) <= 1
            assert r[f"verdict_{s}"] in ("consistent", "too optimistic", "too pessimistic",
                                         "not white", "too few events")
        mean = sum(float(r[f"nis_ratio_{s}"]) for r in rows) / len(rows)
        assert float(summ[0][f"nis_ratio_{s}"]) == pytest.approx(mean)
        assert int(summ[0][f"n_consistent_{s}"]) == sum(r[f"verdict_{s}"] == "consistent"
                                                        for r in rows)


def test_nees_in_blocks_is_navlab_batch_s(example, tmp_path, monkeypatch):
    """The NEES computed in blocks of KF steps (here 7) is the one of the whole run, and the
    same numbers as navlab-batch's (core.trueerrors.run_errors + nees); its mean is the
    record's."""
    from navlab.batch.metrics import nees, run_errors
    from navlab.core.results import load_results
    from navlab.estimator import nees as N
    from navlab.core.errorstate import DP
    wd, _, est = _estimate(example, tmp_path)
    sim = load_results(wd, "sim")
    whole = N.nees_of_run(est, sim, "smooth", wd / "data")
    monkeypatch.setattr(N, "NEES_BLOCK", 7)
    blocks = N.nees_of_run(est, sim, "smooth", wd / "data")
    err = run_errors(wd, "smooth")
    ref = nees(err.e[1:, DP], err.P_pos[1:])
    for q in ("pos", "att"):
        assert np.array_equal(whole.values[q], blocks.values[q], equal_nan=True)
    assert np.allclose(whole.values["pos"][1:], ref, rtol=1e-9)
    assert whole.ratio["pos"] == pytest.approx(
        est.meta["consistency"]["nees"]["smooth"]["pos"]["nees_ratio"])
