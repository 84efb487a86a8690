"""Monte Carlo consistency of the Kalman filter and the smoother against the simulator.

Scenario: the guide's example (pitch oscillation, all sensors) shortened to 60 s, without scale
factors (the estimator models IMU and DVL errors as bias + white noise, so the test is exact).
Each seed: the simulator's truth and sensor errors, an initial navigation error drawn from the
initial covariance, the filter and the smoother.  Checks (chi-square statistics, not our code):
average NEES inside two-sided 95 % bounds, 3-sigma coverage >= 99 %, smoothing improves RMS and
never increases the std.
"""

from __future__ import annotations


import numpy as np
import pytest
from scipy import stats

from kf_helpers import LEGACY, example_workdir, imu_bias_truth, set_key, truth_at

N_SEEDS = 24
T_END = 60.0


def _setup(tmp_path):
    wd = example_workdir(tmp_path / "mc")
    for k in ("x", "y", "z"):
        set_key(wd / "IMU_sim.ini", f"std_Domg_gyro_sf_{k}", 0)
        set_key(wd / "IMU_sim.ini", f"std_Df_acc_sf_{k}", 0)
        set_key(wd / "DVL_sim.ini", f"std_Dv_DVL_sf_{k}", 0)
    set_key(wd / "Simulator.ini", "sim_stoptime", T_END)
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    for s in ("posm", "depthm", "DVL", "cmps"):
        set_key(wd / "cov_matrix.ini", f"{s}_was_used_for_init", 0)
    return wd


def _one_run(wd, seed, rng):
    from navlab.results import load_results
    from navlab.simulator.run import run_simulator
    from navlab.config import CovMatrixConfig, load_config
    from navlab.estimator.covariance import make_cov_matrix
    from navlab.estimator.inputs import read_inputs
    from navlab.estimator.kalman import FilterOptions, run_filter
    from navlab.estimator.smoother import smooth
    from navlab.estimator.states import apply_error_jit, nav_error_many

    set_key(wd / "Simulator.ini", "random_seed", seed)
    run_simulator(wd, quiet=True, plot=False)
    inp = read_inputs(wd)
    cov = load_config(CovMatrixConfig, wd)
    P0 = make_cov_matrix(inp.cfg, cov, inp.layout)
    nav0 = inp.nav0()                     # = the simulator's initial truth
    dx0 = np.zeros(inp.layout.n)
    dx0[:9] = np.linalg.cholesky(P0[:9, :9] + 1e-30 * np.eye(9)) @ rng.standard_normal(9)
    apply_error_jit(nav0.R_EL, nav0.z, nav0.R_LB, nav0.v_EB_L, -dx0)  # computed = true (-) dx0
    opts = FilterOptions(n_reset=int(inp.cfg.n_of_k_KF_per_reset))
    fr = run_filter(inp.imu_tv, inp.dtheta, inp.dv, inp.k_start, inp.k_stop, inp.t_start, nav0,
                    P0, inp.layout, inp.pd_gyro, inp.pd_acc, inp.bias_std, inp.bias_T,
                    inp.series, opts)
    P_f = np.array(fr.P_u)
    sm = smooth(fr, overwrite=False)
    sim = load_results(wd, "sim")
    t = fr.schedule.t
    n_t, z_t, R_EB_t, v_E_t, _ = truth_at(sim, t)
    bg, ba = imu_bias_truth(sim, t)
    out = {}
    for src, (R_EL, z, R_LB, v_L, b, P) in {
            "KF": (fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, fr.b_u, P_f),
            "smooth": (sm["R_EL"], sm["z"], sm["R_LB"], sm["v_L"], sm["b"], np.asarray(sm["P"]))}.items():
        e_nav = nav_error_many(R_EL, z, R_LB, v_L, n_t, z_t, R_EB_t, v_E_t)
        e_imu = np.hstack([bg - b[:, 0:3], ba - b[:, 3:6]])
        e = np.hstack([e_nav, e_imu])                      # 15 states, every KF step
        P15 = P[:, :15, :15]
        nees_nav = np.einsum("ni,ni->n", e_nav, np.linalg.solve(P[:, :9, :9], e_nav[..., None])[..., 0])
        nees_b = np.einsum("ni,ni->n", e_imu, np.linalg.solve(P[:, 9:15, 9:15], e_imu[..., None])[..., 0])
        std = np.sqrt(np.einsum("nii->ni", P15))
        # aiding-sensor biases at the steps of their own measurements (truth known there)
        aid_e, aid_s = [], []
        for s in inp.layout.sensors:
            tv = np.asarray(sim[f"{s}_tv"])
            name = {"posm": "sav_Dp_posm_bias", "depthm": "sav_Dz_depthm_bias",
                    "DVL": "sav_Dv_DVL_bias", "cmps": "sav_Dyaw_cmps_bias"}[s]
            tb = np.asarray(sim[name]).reshape(tv.size, -1)
            k = np.clip(np.searchsorted(t, tv - 1e-9), 0, t.size - 1)
            ok = np.abs(t[k] - tv) < 0.051
            sl = inp.layout.slices[s]
            aid_e.append((tb[ok] - b[k[ok], sl.start - 9:sl.stop - 9]).ravel())
            aid_s.append(np.sqrt(np.einsum("nii->ni", P[k[ok]][:, sl, sl])).ravel())
        out[src] = {"e": e, "std": std, "nees_nav": nees_nav, "nees_b": nees_b,
                    "aid_e": np.concatenate(aid_e), "aid_s": np.concatenate(aid_s)}
    fr.close()
    return out


@pytest.mark.slow
def test_monte_carlo_consistency(tmp_path):
    if not LEGACY.is_dir():
        pytest.skip("shared/legacy-ini is absent")
    wd = _setup(tmp_path)
    rng = np.random.default_rng(20240613)
    runs = [_one_run(wd, 100 + s, rng) for s in range(N_SEEDS)]
    M = N_SEEDS
    for src in ("KF", "smooth"):
        nn = np.mean([r[src]["nees_nav"] for r in runs], axis=0)      # ANEES per step
        nb = np.mean([r[src]["nees_b"] for r in runs], axis=0)
        for a, dof in ((nn, 9), (nb, 6)):
            lo, hi = stats.chi2.ppf([0.025, 0.975], dof * M) / M
            inside = np.mean((a[1:] >= lo) & (a[1:] <= hi))
            # per step the ANEES is inside the 95 % bounds ~95 % of the time; also on average
            assert inside >= 0.80, (src, dof, inside, a.mean())
            assert lo <= a[1:].mean() <= hi, (src, dof, a.mean(), lo, hi)
        e = np.concatenate([r[src]["e"][1:] for r in runs])
        s = np.concatenate([r[src]["std"][1:] for r in runs])
        cover = np.mean(np.abs(e) <= 3 * s, axis=0)
        # navigation states: >= 99 % per state; IMU biases: a bias that is hardly observable in
        # 60 s keeps its initial (stationary) draw, so its coverage is the fraction of seeds
        # with |b0| < 3 sigma: one 3.5-sigma draw in 24 seeds gives 0.958.  Per bias state we
        # require 95 %, and 99 % over all states pooled.
        assert cover[:9].min() >= 0.99, (src, cover)
        assert cover[9:].min() >= 0.95, (src, cover)
        assert np.mean(np.abs(e) <= 3 * s) >= 0.99, (src, cover)
        ae = np.concatenate([r[src]["aid_e"] for r in runs])
        as_ = np.concatenate([r[src]["aid_s"] for r in runs])
        assert np.mean(np.abs(ae) <= 3 * as_) >= 0.99
    # smoothing: lower RMS error for position and attitude, std never larger
    ek = np.concatenate([r["KF"]["e"] for r in runs])
    es = np.concatenate([r["smooth"]["e"] for r in runs])
    rms = lambda x: np.sqrt(np.mean(x ** 2, axis=0))
    for sl in (slice(0, 2), slice(2, 3), slice(6, 9)):
        assert np.all(rms(es[:, sl]) < rms(ek[:, sl])), (sl, rms(es[:, sl]), rms(ek[:, sl]))
    for r in runs:
        assert np.all(r["smooth"]["std"] <= r["KF"]["std"] * (1 + 1e-9) + 1e-15)
