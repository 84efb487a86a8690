"""navlab-tune over several runs at once (navlab/estimator/tune_joint.py): the joint -ln L is
the sum of the runs', so two copies of one run give that run's estimate with a Hessian twice
as large (intervals narrower by sqrt(2) in ln), and different start values are refused."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from kf_helpers import example_workdir, set_key
from navlab.core.errors import ConfigError
from navlab.estimator.tune import Tuner, tune
from navlab.estimator.tune_joint import JointTuner, tune_joint

NAMES = ["std_w_DVL"]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The guide's example simulated for 150 s (seed 1003), estimator.ini's DVL std 3x the
    simulator's 6 mm/s, and a copy of it; a third run with another seed."""
    from navlab.simulator.run import run_simulator
    out = []
    for seed in (1003, 1004):
        wd = example_workdir(tmp_path_factory.mktemp(f"joint{seed}"))
        set_key(wd / "Simulator.ini", "sim_stoptime", 150)
        set_key(wd / "Simulator.ini", "random_seed", seed)
        set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
        set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
        for a in "xyz":
            set_key(wd / "Estimator.ini", f"std_w_DVL_{a}", 0.018)
        run_simulator(wd, quiet=True, plot=False)
        out.append(wd)
    copy = out[0].parent / "copy"
    shutil.copytree(out[0], copy)
    return out[0], copy, out[1]


def test_joint_likelihood_is_the_sum(two_runs):
    a, b, c = two_runs
    one = Tuner(a, NAMES).evaluate(np.zeros(1))
    other = Tuner(c, NAMES).evaluate(np.zeros(1))
    jt = JointTuner([a, b, c], NAMES)
    joint = jt.evaluate(np.zeros(1))
    assert joint.nll == pytest.approx(2 * one.nll + other.nll, rel=1e-12)
    assert joint.rows["DVL"] == 2 * one.rows["DVL"] + other.rows["DVL"]
    w = np.array([2 * one.rows["DVL"], other.rows["DVL"]])
    assert joint.nis["DVL"] == pytest.approx(
        (w[0] * one.nis["DVL"] + w[1] * other.nis["DVL"]) / w.sum(), rel=1e-12)
    assert len(jt.last) == 3 and jt.n_evals == 3


def test_two_copies_give_the_same_estimate_and_narrower_intervals(two_runs):
    a, b, _ = two_runs
    single = tune(a, NAMES, max_evals=40)
    joint, parts = tune_joint([a, b], NAMES, max_evals=40)
    assert joint.scale[0] == pytest.approx(single.scale[0], rel=2e-3)
    assert 0.004 < 0.018 * joint.scale[0] < 0.008          # near the simulated 6 mm/s
    half = [np.log(r.ci[0, 1] / r.ci[0, 0]) / 2 for r in (single, joint)]
    assert half[1] / half[0] == pytest.approx(1 / math.sqrt(2), rel=0.05)
    assert len(parts) == 2
    for before, after in parts:
        assert before.nis["DVL"] < 0.3 and 0.7 < after.nis["DVL"] < 1.4
        assert before.verdicts["DVL"] == "too pessimistic"


def test_different_start_values_are_refused(two_runs, tmp_path):
    a, _, _ = two_runs
    other = tmp_path / "other"
    shutil.copytree(a, other)
    set_key(other / "Estimator.ini", "std_w_DVL_x", 0.02)
    with pytest.raises(ConfigError, match="start values"):
        JointTuner([a, other], NAMES)
    with pytest.raises(ConfigError, match="at least one"):
        JointTuner([], NAMES)
