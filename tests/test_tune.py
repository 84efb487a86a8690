"""navlab-tune (docs/tuning.md): the filter's recorded likelihood against independent
computations, and the maximum-likelihood estimates against the simulator's true values."""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from kf_helpers import example_workdir, set_key
from navlab.cli import main_tune
from navlab.estimator.inputs import initial_covariance, read_inputs
from navlab.estimator.kalman import FilterOptions, run_filter
from navlab.estimator.tune import Tuner, run_tune, tune
from navlab.estimator.tune_search import hessian_ci
from navlab.estimator.update import meas_update

# the simulator's values of the three tuned parameters (the guide's example, IMU_sim.ini,
# posm_sim.ini, DVL_sim.ini) and the factors estimator.ini starts off by
TRUE = {"pd_mn_gyro": 2.91e-5, "std_w_posm_dp": 1.5, "std_w_DVL": 6e-3}
OFF = {"pd_mn_gyro": 2.5, "std_w_posm_dp": 0.5, "std_w_DVL": 3.0}
AXES = {"pd_mn_gyro": "xyz", "std_w_posm_dp": "xy", "std_w_DVL": "xyz"}


def _set_start(wd, factors):
    for name, f in factors.items():
        for a in AXES[name]:
            set_key(wd / "Estimator.ini", f"{name}_{a}", TRUE[name] * f)


@pytest.fixture(scope="module")
def sim_runs(tmp_path_factory):
    """Simulated working directories of the guide's example, 400 s, seeds 1 and 2."""
    from navlab.simulator.run import run_simulator
    out = {}
    for seed in (1, 2):
        wd = example_workdir(tmp_path_factory.mktemp(f"tune{seed}"))
        set_key(wd / "Simulator.ini", "sim_stoptime", 400)
        set_key(wd / "Simulator.ini", "random_seed", 1000 + seed)
        set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
        set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
        run_simulator(wd, quiet=True, plot=False)
        out[seed] = wd
    return out


def test_step_term_is_the_gaussian_log_density():
    """meas_update's return value is -ln N(nu; 0, H P H^T + R) (scipy) of the stacked rows."""
    rng = np.random.default_rng(3)
    for m in (1, 2, 4):
        n = 6
        A = rng.standard_normal((n, n))
        P = A @ A.T + 0.1 * np.eye(n)
        H = rng.standard_normal((m, n))
        B = rng.standard_normal((m, m))
        R = B @ B.T + 0.2 * np.eye(m)
        z = rng.standard_normal(m)
        x = rng.standard_normal(n)
        nu_ref = z - H @ x
        out = [np.empty(m) for _ in range(3)]
        nll = meas_update(x.copy(), P, np.empty((n, n)), z, H, R,
                          np.array([0, m], dtype=np.int64), np.empty(n), *out)
        ref = -multivariate_normal(mean=np.zeros(m), cov=H @ P @ H.T + R).logpdf(nu_ref)
        assert nll == pytest.approx(ref, rel=1e-12, abs=1e-12)


def test_decomposition_equals_batch_likelihood():
    """The sum of the per-step terms of a linear Gaussian filter equals the batch likelihood of
    all measurements (their joint covariance built from the state-space model)."""
    rng = np.random.default_rng(11)
    n, m, N = 3, 2, 8
    Phi = np.eye(n) + 0.2 * rng.standard_normal((n, n))
    A = rng.standard_normal((n, n))
    Q = 0.05 * A @ A.T
    H = rng.standard_normal((m, n))
    R = np.diag([0.4, 0.9])
    P0 = np.eye(n)
    zs = rng.standard_normal((N, m))
    # batch: Cov(x_i, x_j) = Phi^(i-j) Cov(x_j) for i >= j
    Cx = [P0]
    for k in range(1, N):
        Cx.append(Phi @ Cx[-1] @ Phi.T + Q)
    Sig = np.zeros((N * m, N * m))
    for i in range(N):
        for j in range(i + 1):
            Cij = np.linalg.matrix_power(Phi, i - j) @ Cx[j]
            blk = H @ Cij @ H.T + (R if i == j else 0.0)
            Sig[i * m:(i + 1) * m, j * m:(j + 1) * m] = blk
            Sig[j * m:(j + 1) * m, i * m:(i + 1) * m] = blk.T
    ref = -multivariate_normal(mean=np.zeros(N * m), cov=Sig).logpdf(zs.reshape(-1))
    x, P, total = np.zeros(n), P0.copy(), 0.0
    for k in range(N):
        if k > 0:
            x, P = Phi @ x, Phi @ P @ Phi.T + Q
        Pn = np.empty((n, n))
        out = [np.empty(m) for _ in range(3)]
        total += meas_update(x, P, Pn, zs[k], H, R, np.array([0, m], dtype=np.int64),
                             np.empty(n), *out)
        P = Pn
    assert total == pytest.approx(ref, rel=1e-10)


def test_recorded_nll_of_single_row_steps(sim_runs):
    """At the KF steps where only the compass (one row) is processed, the recorded term is
    0.5 (ln sig^2 + w^2 + ln 2 pi) of its recorded innovation; every step with measurements
    has a finite term, the others 0."""
    wd = sim_runs[1]
    inp = read_inputs(wd)
    if inp.cfg.initial_P_KF_from_file and inp.cfg.auto_create_cov_matrix:
        from navlab.estimator.covariance import make_and_save_cov_matrix
        make_and_save_cov_matrix(wd)            # as navlab-est does first
    P0, _ = initial_covariance(wd, inp)
    fr = run_filter(inp, inp.nav0(), P0, FilterOptions(
        n_reset=int(inp.cfg.n_of_k_KF_per_reset), keep_history=False))
    sch = fr.schedule
    assert np.all(np.isfinite(fr.nll)) and np.all(fr.nll[fr.n_meas == 0] == 0.0)
    t, _, w, sig = fr.innov["cmps"][:4]
    ic = sch.sensors.index("cmps")
    steps = sch.ev_step[sch.ev_sensor == ic]
    alone = (fr.n_meas[steps] == 1) & (np.diff(sch.ev_ptr)[steps] == 1)
    assert alone.sum() > 100
    ref = 0.5 * (np.log(sig[alone, 0] ** 2) + w[alone, 0] ** 2 + math.log(2 * math.pi))
    np.testing.assert_allclose(fr.nll[steps[alone]], ref, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_recovers_simulated_values(sim_runs, tmp_path, seed):
    """Started off by factors 2-3, the estimates of the gyro noise, the position-fix std and the
    DVL std lie within their 95 % intervals of the simulated values, nearer than the start."""
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[seed], wd)
    _set_start(wd, OFF)
    res = tune(wd, list(TRUE), max_evals=80)
    assert res.after.nll < res.before.nll
    for p, s, ci in zip(res.params, res.scale, res.ci):
        truth = TRUE[p.name]
        start = p.start[0]
        est = start * s
        assert start * ci[0] <= truth <= start * ci[1], (p.name, est, start * ci)
        assert abs(math.log(est / truth)) < abs(math.log(start / truth))
    for s, v in res.after.nis.items():      # the fitted model's innovations are consistent
        assert 0.7 < v < 1.4, (s, v)


def test_intervals_shrink_with_run_length(sim_runs):
    """The Hessian's intervals at the true values: a 400 s run determines every parameter
    better than its first 150 s."""
    wd = sim_runs[1]
    widths = []
    for window in ((0.0, 150.0), None):
        tu = Tuner(wd, list(TRUE), window=window)
        f0 = tu.evaluate(np.zeros(3)).nll
        _, ci = hessian_ci(tu, np.zeros(3), f0)
        assert np.all(np.isfinite(ci))
        widths.append(np.log(ci[:, 1] / ci[:, 0]))
    assert np.all(widths[1] < 0.9 * widths[0]), widths


def test_cli_write_changes_only_the_values(sim_runs, tmp_path):
    """--write: the tuned keys' value texts change, every other byte of estimator.ini stays, the
    old file is estimator.ini.bak; the estimates load back."""
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[2], wd)
    _set_start(wd, {"std_w_DVL": 3.0})
    path = wd / "Estimator.ini"
    old = path.read_bytes()
    assert main_tune(["-C", str(wd), "-q", "--max-evals", "30", "--write", "std_w_DVL"]) == 0
    new = path.read_bytes()
    assert (wd / "Estimator.ini.bak").read_bytes() == old
    old_l, new_l = old.splitlines(keepends=True), new.splitlines(keepends=True)
    assert len(old_l) == len(new_l)
    changed = [(a, b) for a, b in zip(old_l, new_l) if a != b]
    assert [a.split(b"=")[0].strip() for a, _ in changed] == [b"std_w_DVL_x", b"std_w_DVL_y",
                                                                 b"std_w_DVL_z"]
    for a, b in changed:                    # only the number between '=' and the comment
        assert a.split(b"%")[1:] == b.split(b"%")[1:]
    cfg = read_inputs(wd).cfg
    assert 4e-3 < cfg.std_w_DVL_x < 8e-3 and cfg.std_w_DVL_x == cfg.std_w_DVL_z


@pytest.mark.parametrize("names, words", [
    (["no_such_key"], "not an estimator.ini key"),
    (["n_of_k_KF_per_reset"], "not a noise parameter"),
    (["std_w_DVL", "std_w_DVL_x"], "named twice"),
])
def test_cli_bad_names(sim_runs, capsys, names, words):
    assert main_tune(["-C", str(sim_runs[1])] + names) == 2
    err = capsys.readouterr().err
    assert err.startswith("navlab-tune: error:") and words in err and err.count("\n") == 1


def test_quality_file_key_is_refused(sim_runs, tmp_path):
    """A sensor whose white noise comes from <sensor>_est_quality.txt: its ini key is not used,
    so tuning it is an error naming the file."""
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[1], wd)
    from navlab.sensors import registry
    n = np.loadtxt(wd / "data" / registry.get("DVL").tv_file).size
    np.savetxt(wd / "DVL_est_quality.txt", np.full((n, 3), 6e-3))
    with pytest.raises(Exception, match="DVL_est_quality.txt"):
        Tuner(wd, ["std_w_DVL"])


def test_run_tune_table(sim_runs):
    """The table names every parameter, -ln L before/after and each sensor's NIS row."""
    res, text = run_tune(sim_runs[1], ["std_w_posm_dp"], max_evals=20, quiet=True)
    assert "std_w_posm_dp" in text and "-ln L" in text and "NIS/d posm" in text
    assert res.n_evals <= 1 + 20 + 1 + 2
    # the consistency verdict of each measurement before and after, in the table too
    assert set(res.before.verdicts) == set(res.after.verdicts) >= {"posm"}
    verdicts = {"consistent", "too optimistic", "too pessimistic", "not white"}
    assert set(res.after.verdicts.values()) <= verdicts
    assert "verdict posm" in text and res.after.verdicts["posm"] in text


def test_ctrl_c_writes_nothing(sim_runs, tmp_path, monkeypatch, capsys):
    """Ctrl-C during the search: exit 130, estimator.ini untouched, no backup made."""
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[1], wd)
    old = (wd / "Estimator.ini").read_bytes()
    calls = []
    real = Tuner.evaluate

    def evaluate(self, theta, verdict=False):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, theta, verdict)
    monkeypatch.setattr(Tuner, "evaluate", evaluate)
    assert main_tune(["-C", str(wd), "--write", "std_w_DVL"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert (wd / "Estimator.ini").read_bytes() == old
    assert not (wd / "Estimator.ini.bak").exists()


def test_gate_frozen_after_the_first_pass(sim_runs, tmp_path):
    """--gate freeze: the posm fixes a 90 % gate rejects at the start values are left out of the
    tuning passes (exactly those of a gated filter run), the gates are then off; --gate off
    keeps every fix."""
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[1], wd)
    set_key(wd / "Estimator.ini", "innov_gate_posm_pct", 90)
    frozen = Tuner(wd, ["std_w_posm_dp"])
    off = Tuner(wd, ["std_w_posm_dp"], gate="off")
    inp = off.inputs(dataclasses.replace(off.base.cfg, innov_gate_posm_pct=90.0))
    fr = run_filter(inp, inp.nav0(), off._P0(inp.cfg, inp), off.opts)
    rejected = fr.rejected["posm"][0]
    assert 3 <= rejected.size < 40
    n_all = off.base.series["posm"].tv.size
    kept = frozen.base.series["posm"].tv
    assert kept.size == n_all - rejected.size and not np.isin(rejected, kept).any()
    assert any(f"the {rejected.size} measurement(s)" in n for n in frozen.notes)
    assert frozen.base.cfg.innov_gate_posm_pct == 0 and off.base.cfg.innov_gate_posm_pct == 0
    ev = frozen.evaluate(np.zeros(1))
    assert ev.rows["posm"] == 2 * kept.size


def test_write_appends_a_key_the_file_lacks(sim_runs, tmp_path):
    """A tuned key with a default that the (2003) estimator.ini does not hold is appended in the
    file's line ends; the keys it holds change in place; the file loads with both values."""
    from types import SimpleNamespace
    from navlab.estimator.tune import write_estimates
    wd = tmp_path / "wd"
    shutil.copytree(sim_runs[1], wd)
    path = wd / "Estimator.ini"
    assert b"std_w_ZUPT" not in path.read_bytes()
    res = SimpleNamespace(estimates=lambda: {"std_w_ZUPT": 0.0042, "std_w_DVL_y": 0.0071})
    write_estimates(wd, res)
    new = path.read_bytes()
    assert new.endswith(b"std_w_ZUPT = 0.0042   % (navlab-tune)\r\n") and new.count(b"\n") == \
        new.count(b"\r\n")
    cfg = read_inputs(wd).cfg
    assert cfg.std_w_ZUPT == 0.0042 and cfg.std_w_DVL_y == 0.0071
