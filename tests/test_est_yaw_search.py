"""Initial yaw at any speed: the estimator's bank of filters at spaced initial yaws
(navlab.estimator.alignment, docs/estimator.md section 6), on a simulated walk at 1.4 m/s
(tests/data/trajrate_walk.py) with GNSS-like position fixes and a MEMS-class IMU, started with a
150 deg initial yaw error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from land_helpers import DATA, land_workdir
from kf_helpers import truth_at
from legacy_fixtures import set_key

TRUE_YAW = 30.0
ERROR = 150.0


def _horizontal_error(est, sim, src):
    """Horizontal distance [m] of the estimate from the truth at every KF step."""
    t = np.asarray(est["KF_tv"])
    n_t = truth_at(sim, t)[0]
    n_e = np.asarray(est[f"sav_n_E_{src}"])
    ang = np.arctan2(np.linalg.norm(np.cross(n_t, n_e), axis=1), np.sum(n_t * n_e, axis=1))
    return ang * 6.371e6


def _yaw_error(est, sim, src):
    t = np.asarray(est["KF_tv"])
    i = truth_at(sim, t)[4]
    d = np.asarray(sim["yaw_north"])[i] - np.asarray(est[f"sav_yaw_{src}"])
    return np.angle(np.exp(1j * d))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """One simulated walk (240 s) shared by the tests of this module."""
    from navlab.simulator.run import run_simulator
    wd = land_workdir(tmp_path_factory.mktemp("walk"), DATA / "trajrate_walk.py", t_end=240.0,
                      speed=1.4, yaw_deg=TRUE_YAW, seed=2, scale_factors=False)
    run_simulator(wd, quiet=True, plot=False)
    set_key(wd / "estimator.ini", "yaw_deg", TRUE_YAW + ERROR)
    return wd


@pytest.mark.slow
def test_walk_with_a_150_deg_initial_yaw_error_converges(walk):
    """8 hypotheses (45 deg apart, 22.5 deg std each) over the first 60 s: the one nearest the
    true yaw (45 deg, 15 deg off) wins; the whole run from it ends with the yaw error inside 3
    sigma of its std (filter and smoother) and the horizontal position error below 1.5 m (GNSS
    fixes of 0.5 m noise and a 0.3 m bias).  Without the search the same run does not converge
    (the test can fail).  Measured: weight 0.85 at 45 deg (0.15 at 0 deg), yaw error -1.4 deg
    with a std of 0.95 deg at the end; without the search the yaw stays 119 deg off."""
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    set_key(walk / "estimator.ini", "yaw_search_hypotheses", 8)
    res = run_estimator(walk, quiet=True, plot=False)
    ys = res.summary["initial_yaw_search"]
    hyp = np.array(ys["yaw_deg"])
    nearest = hyp[np.argmin(np.abs(np.angle(np.exp(1j * np.radians(hyp - TRUE_YAW)))))]
    assert ys["best_yaw_deg"] == nearest, ys
    assert ys["std_deg"] == 22.5
    est, sim = load_results(walk), load_results(walk, "sim")
    for src in ("KF_u", "smooth"):
        e = _yaw_error(est, sim, src)
        s = np.asarray(est[f"sav_std_yaw_{src}"])
        assert abs(e[-1]) < 3 * s[-1], (src, math.degrees(e[-1]), math.degrees(s[-1]))
        assert _horizontal_error(est, sim, src)[-1] < 1.5
    # the same run without the search: the linear filter does not get there from 150 deg
    set_key(walk / "estimator.ini", "yaw_search_hypotheses", 1)
    run_estimator(walk, quiet=True, plot=False)
    est = load_results(walk)
    assert abs(math.degrees(_yaw_error(est, sim, "KF_u")[-1])) > 30


def test_log_likelihood_is_the_gaussian_density_of_the_innovations():
    """For innovations with a diagonal S, :func:`log_likelihood` equals scipy's normal log
    density summed over the rows (the prediction-error decomposition)."""
    from navlab.estimator.alignment import log_likelihood
    rng = np.random.default_rng(1)
    sig = rng.uniform(0.5, 2.0, (20, 2))
    nu = rng.normal(0, 1, (20, 2)) * sig
    innov = {"posm": (np.arange(20.0), nu, nu / sig, sig),
             "depthm": (np.zeros(0), np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1)))}
    ref = stats.norm.logpdf(nu, scale=sig).sum()
    assert log_likelihood(innov) == pytest.approx(ref, rel=1e-12)


def test_search_needs_cov_matrix_ini(tmp_path):
    """Without cov_matrix.ini the search is a user error naming the key."""
    from navlab.core.errors import ConfigError
    from navlab.estimator.alignment import search_initial_yaw
    from navlab.estimator.kalman import FilterOptions
    from types import SimpleNamespace
    with pytest.raises(ConfigError, match="cov_matrix.ini"):
        search_initial_yaw(tmp_path, SimpleNamespace(), FilterOptions(), 8, 60.0)
