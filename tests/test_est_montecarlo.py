"""Monte Carlo consistency of the Kalman filter and the smoother against the simulator, for every
error state (navigation, IMU biases and the aiding-sensor biases).

Scenario: the guide's example (pitch oscillation, all sensors) shortened to 30 s, without scale
factors (the estimator models IMU and DVL errors as bias + white noise, so the test is exact),
with every aiding sensor every 0.4 s (the guide's compass rate; posm too) so that at every KF
step (76 steps) the simulator has the true value of every bias state: the true aiding-sensor biases are the simulator's
(``sav_Dp_posm_bias`` ... of data/results/sim; the seeds run in memory, see
``test_in_memory_run_equals_the_files``).  Each seed: the simulator's truth and sensor errors, an
initial navigation error, the filter and the smoother.

Statistics (chi-square and binomial, not our code):

* NEES per step, averaged over the M seeds (ANEES): M * ANEES ~ chi2(M * dof) when the filter is
  consistent, so it lies inside the two-sided 95 % bounds at ~95 % of the steps; required at
  >= 80 % of the steps and for the mean over the steps, for the 9 navigation states, the 13 bias
  states and all 22 together.
* 3-sigma coverage >= 99 % for each of the 22 states, filter and smoother.  A state that is
  hardly observable in 30 s (some biases, the posm-bias / position split) keeps its initial draw,
  so its error is nearly constant in time and its coverage is the fraction of seeds whose draw is
  inside 3 sigma: the seeds, not the steps, are the independent samples.  In that least
  favourable case the number of seeds outside is K ~ Binomial(M, 0.0027) and the test fails when
  K > 0.01 M: P = 1.4e-3 per state for M = 600 (scipy.stats.binom.sf(6, 600, 0.0027)), below
  0.06 for all 44 state/source pairs even if all were unobservable and independent (they are
  not: most are observable and average over time).  Measured: every state >= 0.9957 (filter
  and smoother); ANEES 8.92 / 12.84 / 21.88 (filter), 8.90 / 12.83 / 21.98 (smoother).  With the
  24 seeds of the first version the same probability was 0.06 per state, which is why 99 %
  could not be asked then.
* The smoother lowers the RMS error of horizontal position, depth and attitude, and its std is
  never above the filter's.

Initial yaw: the consistency test uses 0.3 deg; the guide's cov_matrix.ini has 2 deg, tested
separately (``test_guide_initial_yaw_2_deg``, the guide's n_of_k_KF_per_reset = 5).  It
used to be over-confident in the yaw / compass-bias split ((e/s)^2 of eps_z, dv_L_x and the
compass bias 1.75, coverage 0.978): (1) F's specific force was the block-mean body force
rotated by the mean of the start and end attitudes, with a spurious horizontal part during
the pitch oscillation (now the L-frame integral from the navigation kernel); (2) z and H were
evaluated at the computed state although the error estimate is not zero between resets (now at
the corrected state), and the single update pass linearised at the prior, whose velocity is
off by ~0.1 m/s at the start (now iterated once).  Measured now: filter ANEES 8.92 / 13.02 /
22.07, coverage >= 0.9947 at 2 deg; 8.92 / 12.84 / 21.88 (filter), 8.90 / 12.83 / 21.98
(smoother), coverage >= 0.9957 at 0.3 deg.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from kf_helpers import bias_truth, example_workdir, set_key, sim_data, sim_store, truth_at

T_END = 30.0
N_SEEDS = 600
H_SENSOR = 0.4         # every aiding sensor, s: the guide's compass rate = its KF rate
TEMPLATE_TRAJRATE = Path(__file__).parents[1] / "navlab" / "templates" / "trajrate.py"


def _setup(tmp_path, yaw_std_deg=0.3, used_for_init=0, h_sensor=H_SENSOR):
    wd = example_workdir(tmp_path / "mc")
    shutil.copy(TEMPLATE_TRAJRATE, wd / "trajrate.py")     # the guide's trajectory, faster
    for k in ("x", "y", "z"):
        set_key(wd / "IMU_sim.ini", f"std_Domg_gyro_sf_{k}", 0)
        set_key(wd / "IMU_sim.ini", f"std_Df_acc_sf_{k}", 0)
        set_key(wd / "DVL_sim.ini", f"std_Dv_DVL_sf_{k}", 0)
    set_key(wd / "Simulator.ini", "sim_stoptime", T_END)
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Simulator.ini", "save_sim_data_to_files", 0)
    for s in ("posm", "depthm", "DVL", "cmps"):
        set_key(wd / f"{s}_sim.ini", f"h_{s}", h_sensor)
        set_key(wd / "cov_matrix.ini", f"{s}_was_used_for_init", used_for_init)
    set_key(wd / "cov_matrix.ini", "std_e_LB_L_z_deg", yaw_std_deg)
    return wd


def _initial_state(inp, cov, P0, data, rng, from_sensors):
    """Computed initial state: the truth with an error drawn from P0 (navigation part), or
    (from_sensors) position, depth, yaw and v_EB_B = the first measurements of posm, depthm,
    cmps and DVL (their error is -(bias + white noise), as navlab-cov assumes), roll and pitch
    with errors drawn from cov_matrix.ini."""
    from navlab.estimator import naveq
    from navlab.core.errorstate import apply_error_jit
    from navlab.core.nvector import n_E2lat_long
    nav0 = inp.nav0()                     # = the simulator's initial truth
    if not from_sensors:
        dx0 = np.zeros(inp.layout.n)
        dx0[:9] = np.linalg.cholesky(P0[:9, :9]) @ rng.standard_normal(9)
        apply_error_jit(nav0.R_EL, nav0.z, nav0.R_LB, nav0.v_EB_L, -dx0)  # computed = true - dx0
        return nav0
    c, D = inp.cfg, math.pi / 180
    lat, lon = n_E2lat_long(data["posm"].values["sav_n_E_posm_m"][0])
    dr, dp = rng.standard_normal(2) * np.array([cov.std_e_LB_L_x_deg, cov.std_e_LB_L_y_deg]) * D
    return naveq.init_nav_state(float(lat), float(lon), c.Wander_azimuth_deg * D,
                                float(data["depthm"].values["sav_z_depthm_m"][0]),
                                c.roll_deg * D - dr, c.pitch_deg * D - dp,
                                float(data["cmps"].values["sav_yaw_north_cmps_m"][0]),
                                np.asarray(data["DVL"].values["sav_v_EB_B_DVL_m"][0]))


def _one_run(wd, seed, rng, from_sensors=False, smooth_too=True):
    """One seed: true errors e (K, n) and covariances P (K, n, n) of the filter and smoother."""
    from navlab.core.config import load_config
    from navlab.sensors.configs import CovMatrixConfig
    from navlab.estimator.covariance import make_cov_matrix
    from navlab.estimator.inputs import read_inputs
    from navlab.estimator.kalman import FilterOptions, run_filter
    from navlab.estimator.smoother import smooth
    from navlab.core.errorstate import nav_error_many
    from navlab.simulator.run import run_simulator

    from navlab.core.workdir import find_file_ci
    set_key(find_file_ci(wd, "simulator.ini"), "random_seed", seed)
    res = run_simulator(wd, quiet=True, plot=False)
    data = sim_data(res, wd / "data")
    inp = read_inputs(wd, data)
    cov = load_config(CovMatrixConfig, wd)
    P0 = make_cov_matrix(inp.cfg, cov, inp.layout)
    nav0 = _initial_state(inp, cov, P0, data, rng, from_sensors)
    fr = run_filter(inp, nav0, P0, FilterOptions(n_reset=int(inp.cfg.n_of_k_KF_per_reset)))
    sim = sim_store(res)
    t = fr.schedule.t
    n_t, z_t, R_EB_t, v_E_t, _ = truth_at(sim, t)
    b_true = bias_truth(sim, inp.layout, t)
    srcs = {"KF": (fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, fr.b_u, np.array(fr.P_u))}
    if smooth_too:
        sm = smooth(fr, overwrite=False)
        srcs["smooth"] = (sm["R_EL"], sm["z"], sm["R_LB"], sm["v_L"], sm["b"], np.array(sm["P"]))
    out = {}
    for src, (R_EL, z, R_LB, v_L, b, P) in srcs.items():
        e = np.hstack([nav_error_many(R_EL, z, R_LB, v_L, n_t, z_t, R_EB_t, v_E_t), b_true - b])
        out[src] = (e, P)
    fr.close()
    return t, out, inp


def _nees(E, P, sl):
    e = E[..., sl]
    return np.einsum("mki,mki->mk", e, np.linalg.solve(P[..., sl, sl], e[..., None])[..., 0])


def _stack(runs, src):
    return (np.stack([r[1][src][0] for r in runs]), np.stack([r[1][src][1] for r in runs]))


@pytest.mark.slow
def test_monte_carlo_consistency(tmp_path):
    wd = _setup(tmp_path)
    rng = np.random.default_rng(20240613)
    runs = [_one_run(wd, 100 + s, rng) for s in range(N_SEEDS)]
    n = runs[0][2].layout.n
    assert n == 22
    M = N_SEEDS
    for src in ("KF", "smooth"):
        E, P = _stack(runs, src)
        for sl in (slice(0, 9), slice(9, n), slice(0, n)):
            a = _nees(E, P, sl).mean(axis=0)                    # ANEES per step
            dof = sl.stop - sl.start
            lo, hi = stats.chi2.ppf([0.025, 0.975], dof * M) / M
            inside = np.mean((a >= lo) & (a <= hi))
            assert inside >= 0.80, (src, dof, inside, a.mean(), lo, hi)
            assert lo <= a.mean() <= hi, (src, dof, a.mean(), lo, hi)
        std = np.sqrt(np.einsum("mkii->mki", P))
        cover = np.mean(np.abs(E) <= 3 * std, axis=(0, 1))
        assert cover.min() >= 0.99, (src, np.round(cover, 4))      # every state
    # smoothing: lower RMS error for position and attitude, std never larger
    Ek, Pk = _stack(runs, "KF")
    Es, Ps = _stack(runs, "smooth")
    rms = lambda x: np.sqrt(np.mean(x ** 2, axis=(0, 1)))
    for sl in (slice(0, 2), slice(2, 3), slice(6, 9)):
        assert np.all(rms(Es[..., sl]) < rms(Ek[..., sl])), (sl, rms(Es[..., sl]), rms(Ek[..., sl]))
    sk = np.sqrt(np.einsum("mkii->mki", Pk))
    ss = np.sqrt(np.einsum("mkii->mki", Ps))
    assert np.all(ss <= sk * (1 + 1e-9) + 1e-15)


@pytest.mark.slow
def test_initial_values_from_the_sensors(tmp_path):
    """``<sensor>_was_used_for_init = 1`` for all four sensors: the initial position, depth, yaw
    and v_EB_B are the first measurements (their errors contain the sensor biases), cov_matrix.ini
    asks for nothing more (stds 0: navlab-cov raises them to bias + white noise), and the
    estimator does not process those first measurements again.  The NEES of all 22 states at the
    start (P0 itself: the initial-correlation path) and after the first update must be inside
    the two-sided 95 % chi-square bounds, and so must the NEES of all 22 states over the run;
    300 seeds.  Measured: ANEES 21.96 at t = 0 and 21.91 at 0.4 s (bounds 21.26-22.76,
    22 states); processing the first measurements again gave 29.2 and 26.3, and navlab-cov's
    former ``max(std^2, P_bias)`` made P0 singular (dp + b_posm exactly 0)."""
    wd = _setup(tmp_path, yaw_std_deg=0, used_for_init=1)
    for k in ("x", "y", "z"):
        set_key(wd / "cov_matrix.ini", f"std_dp_L_{k}", 0)
        set_key(wd / "cov_matrix.ini", f"std_dv_EB_B_{k}", 0)
    M = 300
    rng = np.random.default_rng(7)
    runs = [_one_run(wd, 5000 + s, rng, from_sensors=True, smooth_too=False) for s in range(M)]
    t, _, inp = runs[0]
    assert inp.used_for_init == {"posm": 1, "depthm": 1, "DVL": 1, "cmps": 1}
    E, P = _stack(runs, "KF")
    n = inp.layout.n
    a = _nees(E, P, slice(0, n)).mean(axis=0)
    lo, hi = stats.chi2.ppf([0.025, 0.975], n * M) / M
    # P0 itself (step 0: the first measurements are not processed) and the first update (1 s)
    assert np.all((a[:2] >= lo) & (a[:2] <= hi)), (np.round(a[:4], 2), lo, hi)
    # the whole run, all 22 states (the yaw group dv_L_x, eps_z, compass bias included: with a
    # 0.9 deg initial yaw error it was over-confident before the fixes of
    # test_guide_initial_yaw_2_deg)
    a = _nees(E, P, slice(0, n)).mean(axis=0)
    assert np.mean((a >= lo) & (a <= hi)) >= 0.80 and lo <= a.mean() <= hi, \
        (np.round(a, 2), lo, hi)
    # the pairs the correlation couples: initial error + bias = -(white noise) only
    for nav, bias in ((slice(0, 2), inp.layout.slices["posm"]),
                      (slice(2, 3), inp.layout.slices["depthm"]),
                      (slice(8, 9), inp.layout.slices["cmps"])):
        s = E[:, 0, nav] + E[:, 0, bias]
        var = np.array([P[0, 0, nav, nav] + P[0, 0, bias, bias] + 2 * P[0, 0, nav, bias]])
        ratio = np.mean(s ** 2, axis=0) / np.diag(var.reshape(s.shape[1], s.shape[1]))
        assert np.all((ratio > 0.8) & (ratio < 1.2)), (nav, ratio)


@pytest.mark.slow
def test_guide_initial_yaw_2_deg(tmp_path):
    """The guide's cov_matrix.ini (2 deg initial yaw std) with the guide's n_of_k_KF_per_reset
    (5), 600 seeds: the filter's ANEES of the 9 navigation, 13 bias and all 22 states inside
    the two-sided 95 % chi-square bounds at >= 80 % of the steps and on average, 3-sigma
    coverage >= 99 % for every state (filter and smoother), the smoother's ANEES inside the
    bounds on average.  Here the yaw / compass-bias split is only weakly observable (the
    compass measures their sum to 0.01 deg) and the initial errors are large enough for
    linearisation errors to matter.  Measured: filter ANEES 8.92 / 13.02 / 22.07 (all steps
    inside), coverage >= 0.9947; smoother ANEES 9.01 / 13.13 / 22.38, coverage >= 0.9933.
    Before the fixes (F's specific force from the block-mean body force, z and H at the
    uncorrected computed state, one update pass): (e/s)^2 of eps_z, dv_L_x and the compass
    bias 1.75, coverage 0.978; with the L-frame force only 1.73; with z and H at the corrected
    state too 1.31 (0.990); with the second update pass 0.98."""
    wd = _setup(tmp_path, yaw_std_deg=2.0)
    rng = np.random.default_rng(11)
    M = N_SEEDS
    runs = [_one_run(wd, 9000 + s, rng) for s in range(M)]
    n = runs[0][2].layout.n
    assert runs[0][2].cfg.n_of_k_KF_per_reset == 5          # the guide's Estimator.ini
    for src in ("KF", "smooth"):
        E, P = _stack(runs, src)
        for sl in (slice(0, 9), slice(9, n), slice(0, n)):
            a = _nees(E, P, sl).mean(axis=0)
            dof = sl.stop - sl.start
            lo, hi = stats.chi2.ppf([0.025, 0.975], dof * M) / M
            assert lo <= a.mean() <= hi, (src, dof, a.mean(), lo, hi)
            if src == "KF":
                inside = np.mean((a >= lo) & (a <= hi))
                assert inside >= 0.80, (src, dof, inside, a.mean(), lo, hi)
        std = np.sqrt(np.einsum("mkii->mki", P))
        cover = np.mean(np.abs(E) <= 3 * std, axis=(0, 1))
        assert cover.min() >= 0.99, (src, np.round(cover, 4))


def test_in_memory_run_equals_the_files(tmp_path):
    """The Monte Carlo seeds run in memory: the estimator inputs from the simulator's result
    equal those read back from data/, and the truth used equals data/results/sim."""
    from navlab.estimator.inputs import read_inputs
    from navlab.core.results import load_results
    from navlab.simulator.run import run_simulator
    wd = _setup(tmp_path)
    set_key(wd / "Simulator.ini", "save_sim_data_to_files", 1)
    res = run_simulator(wd, quiet=True, plot=False)
    a = read_inputs(wd, sim_data(res, wd / "data"))
    b = read_inputs(wd)
    for name in ("imu_tv", "dtheta", "dv"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.layout == b.layout and a.t_start == b.t_start
    for s in b.series:
        for f in ("tv", "values", "std_w", "std_b", "T_b"):
            np.testing.assert_array_equal(getattr(a.series[s], f), getattr(b.series[s], f))
    stored = load_results(wd, "sim")
    for name, value in sim_store(res).items():
        np.testing.assert_array_equal(np.asarray(stored[name]), value, err_msg=name)


#: the IMU-state Monte Carlo: seeds, car run length [s], IMU/simulator step [s], misalignment std
N_SEEDS_IMU = 200
T_CAR = 120.0
H_CAR = 0.05
MIS_CAR_DEG = 0.2


def _coverage_floor(M, alpha=1e-3):
    """Least 3-sigma coverage of a state over M seeds that a consistent filter falls below with
    probability < alpha even when the state is unobservable (its error is the seed's initial
    draw, so the seeds are the independent samples): ``1 - k/M``, ``k`` the binomial
    ``(M, 0.0027)`` quantile (scipy.stats.binom.isf)."""
    return 1.0 - stats.binom.isf(alpha, M, 2 * stats.norm.sf(3.0)) / M


@pytest.mark.slow
def test_monte_carlo_imu_scale_factor_and_misalignment_states(tmp_path):
    """The larger state: the car of tests/data/trajrate_car.py (120 s: standing, accelerating,
    two turns, braking) with GNSS-like posm and depthm at 1 Hz (the KF steps, so the truth of
    every bias state is known at every step), a MEMS-class IMU with 5000 ppm scale factors and
    0.2 deg triad misalignments, simulated and estimated with the same random-constant models:
    30 states (9 navigation, 6 IMU biases, 6 scale factors, 6 misalignments, 3 aiding biases),
    200 seeds.  The ANEES of the 9 navigation states, the 12 new states, the 21 bias states and
    all 30 inside the two-sided 95 % chi-square bounds of the seed count (``M * ANEES ~
    chi2(M dof)``: ``scipy.stats.chi2.ppf([0.025, 0.975], dof M) / M``) on average over the steps
    and at >= 80 % of the steps, filter and smoother; the 3-sigma coverage of every state above
    :func:`_coverage_floor` (0.98 for 200 seeds: an unobservable state, e.g. the x and y gyro
    scale factors of a car on level ground, fails with probability < 1e-3).  The true values of
    the new states are the simulator's constant draws.  Measured (200 seeds): filter ANEES
    9.00 / 11.68 / 20.60 / 29.56, smoother 8.91 / 11.66 / 20.57 / 29.71 (bounds 8.42-9.60,
    11.33-12.69, 20.11-21.91, 28.94-31.08), every step inside; coverage >= 0.98."""
    from land_helpers import land_workdir
    from navlab.core.workdir import find_file_ci
    wd = land_workdir(tmp_path / "car", t_end=T_CAR, misalign_deg=MIS_CAR_DEG)
    for name, key in (("simulator.ini", "h"), ("IMU_sim.ini", "h_IMU")):
        set_key(find_file_ci(wd, name), key, H_CAR)
    set_key(find_file_ci(wd, "simulator.ini"), "save_sim_data_to_files", 0)
    rng = np.random.default_rng(5)
    M = N_SEEDS_IMU
    runs = [_one_run(wd, 100 + s, rng) for s in range(M)]
    lay = runs[0][2].layout
    n = lay.n
    assert n == 30 and lay.names[15:18] == ("Domg_gyro_sf_x", "Domg_gyro_sf_y", "Domg_gyro_sf_z")
    new = slice(15, 27)
    assert [b.coupling for b in lay.blocks if b.start in range(15, 27)] == \
        ["rate_sf", "force_sf", "rate_mis", "force_mis"]
    floor = _coverage_floor(M)
    for src in ("KF", "smooth"):
        E, P = _stack(runs, src)
        for sl in (slice(0, 9), new, slice(9, n), slice(0, n)):
            a = _nees(E, P, sl).mean(axis=0)
            dof = sl.stop - sl.start
            lo, hi = stats.chi2.ppf([0.025, 0.975], dof * M) / M
            inside = np.mean((a >= lo) & (a <= hi))
            assert lo <= a.mean() <= hi, (src, dof, a.mean(), lo, hi)
            assert inside >= 0.80, (src, dof, inside, a.mean(), lo, hi)
        std = np.sqrt(np.einsum("mkii->mki", P))
        cover = np.mean(np.abs(E) <= 3 * std, axis=(0, 1))
        assert cover.min() >= floor, (src, floor, dict(zip(lay.names, np.round(cover, 4))))
    # the observable new states are estimated: gyro z (turns), accelerometer x (accelerating)
    std = np.sqrt(np.einsum("mkii->mki", _stack(runs, "KF")[1]))
    ratio = std[:, -1, new] / std[:, 0, new]
    for name in ("Domg_gyro_sf_z", "Df_acc_sf_x"):
        assert np.median(ratio[:, lay.names.index(name) - 15]) < 0.7, (name, np.median(ratio, 0))
