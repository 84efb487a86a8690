"""navlab-batch's scores against the estimator test suite's own Monte Carlo computation.

The batch computes the true errors from the *saved* results (Euler angles, n-vector, wander
azimuth) and the NEES from the saved covariance blocks ``sav_P_pos/att_<src>``;
tests/test_est_montecarlo.py computes them from the filter's in-memory state and full P.  Both
must give the same NEES at every step, for the filter and the smoother.
"""

from __future__ import annotations

import numpy as np
import pytest

from batch_helpers import base_workdir, set_ini
from kf_helpers import truth_at
from test_est_montecarlo import _nees


def _in_memory(wd):
    """NEES of dp (0:3) and eps (6:9) per step as test_est_montecarlo computes them."""
    from navlab.estimator.inputs import initial_covariance, read_inputs
    from navlab.estimator.kalman import FilterOptions, run_filter
    from navlab.estimator.smoother import smooth
    from navlab.core.errorstate import DP, EPS, nav_error_many
    from navlab.core.results import load_results
    inp = read_inputs(wd)
    P0, _ = initial_covariance(wd, inp)
    fr = run_filter(inp, inp.nav0(), P0, FilterOptions(
        n_reset=int(inp.cfg.n_of_k_KF_per_reset),
        max_KF_interval_s=float(inp.cfg.max_KF_interval_s), intervals=inp.intervals))
    n_t, z_t, R_EB_t, v_E_t, _ = truth_at(load_results(wd, "sim"), fr.schedule.t)
    sm = smooth(fr, overwrite=False)
    out = {}
    for src, (R_EL, z, R_LB, v_L, P) in {
            "KF_u": (fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, np.array(fr.P_u)),
            "smooth": (sm["R_EL"], sm["z"], sm["R_LB"], sm["v_L"], np.array(sm["P"]))}.items():
        e = nav_error_many(R_EL, z, R_LB, v_L, n_t, z_t, R_EB_t, v_E_t)
        out[src] = (_nees(e[None], P[None], DP)[0], _nees(e[None], P[None], EPS)[0], e)
    fr.close()
    return out


@pytest.mark.parametrize("drawn", [False, True])
def test_nees_equals_the_monte_carlo_test(tmp_path, drawn):
    from navlab.batch.metrics import nees, run_errors, score
    from navlab.batch.rundir import draw_initial_error
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    wd = base_workdir(tmp_path / "w", stop=60)
    set_ini(wd / "simulator.ini", skip_simulation_plot=1)
    run_simulator(wd, quiet=True, plot=False)
    if drawn:                          # a non-zero initial error exercises the whole NEES
        from navlab.sensors import registry
        for s in registry.aiding_sensors():
            set_ini(wd / "cov_matrix.ini", **{f"{s.name}_was_used_for_init": 0})
        dx0 = draw_initial_error(wd, seed=3)
        assert np.all(np.abs(dx0[[0, 1, 8]]) > 0)
    run_estimator(wd, quiet=True, plot=False)
    ref = _in_memory(wd)
    for src in ("KF_u", "smooth"):
        err = run_errors(wd, src)
        n_pos, n_att, e = ref[src]
        # saved n-vectors carry ~1e-9 m of rounding (1e-16 of the Earth radius)
        np.testing.assert_allclose(err.e[:, 0:3], e[:, 0:3], rtol=0, atol=1e-8)
        np.testing.assert_allclose(err.e[:, 3:6], e[:, 3:6], rtol=0, atol=1e-9)
        np.testing.assert_allclose(err.e[:, 6:9], e[:, 6:9], rtol=0, atol=1e-12)
        np.testing.assert_allclose(nees(err.e[:, 0:3], err.P_pos), n_pos, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(nees(err.e[:, 6:9], err.P_att), n_att, rtol=1e-6, atol=1e-6)
        s = score(err)
        assert s["nees_pos"] == pytest.approx(np.mean(n_pos), rel=1e-6)
        assert s["nees_att"] == pytest.approx(np.mean(n_att), rel=1e-6)
        assert s["nees_pos"] > 0 and s["nees_att"] > 0
        # the horizontal error and its predicted std, independently from the n-vectors
        assert s["h_rms_m"] == pytest.approx(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))


def test_scores_of_a_known_error_history():
    """score() on a hand-made history: RMS, 95th percentile, final value, RMS std, NEES."""
    from navlab.batch.metrics import METRIC_NAMES, RunErrors, score
    N = 101
    t = np.linspace(0, 100, N)
    e = np.zeros((N, 9))
    e[:, 0], e[:, 1] = 3.0, 4.0                  # |dp_xy| = 5 m
    e[:, 6:9] = 1e-3
    h = np.hypot(e[:, 0], e[:, 1])
    lin = np.linspace(0, 1, N)
    abs_err = {"h": h, "depth": lin, "roll": np.full(N, np.radians(0.5)),
               "pitch": np.zeros(N), "yaw": np.zeros(N), "vel": np.ones(N)}
    std = {q: np.full(N, 2.0) for q in abs_err}
    P_pos = np.broadcast_to(np.diag([25.0 / 2, 25.0 / 2, 1.0]), (N, 3, 3)).copy()
    P_att = np.broadcast_to(np.eye(3) * 1e-6, (N, 3, 3)).copy()
    s = score(RunErrors(t, e, abs_err, std, P_pos, P_att))
    assert list(s) == list(METRIC_NAMES)
    assert s["h_rms_m"] == pytest.approx(5.0) and s["h_final_m"] == pytest.approx(5.0)
    assert s["depth_p95_m"] == pytest.approx(0.95) and s["depth_final_m"] == 1.0
    assert s["depth_rms_m"] == pytest.approx(np.sqrt(np.mean(lin ** 2)))
    assert s["roll_rms_deg"] == pytest.approx(0.5)
    assert s["h_std_mean_m"] == 2.0
    assert s["nees_pos"] == pytest.approx(9 / 12.5 + 16 / 12.5)
    assert s["nees_att"] == pytest.approx(3.0)
    w = score(RunErrors(t, e, abs_err, std, P_pos, P_att), (50, 60))
    assert w["depth_final_m"] == pytest.approx(0.6)
    empty = score(RunErrors(t, e, abs_err, std, P_pos, P_att), (200, 300))
    assert all(np.isnan(v) for v in empty.values())


def test_anees_bounds_are_the_chi_square_quantiles():
    from scipy import stats
    from navlab.batch.metrics import anees_bounds
    lo, hi = anees_bounds(10)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, 30) / 10)
    assert hi == pytest.approx(stats.chi2.ppf(0.975, 30) / 10)
    assert lo < 3 < hi
