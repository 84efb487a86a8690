"""Long missions in bounded memory (issue 15): the simulator in pieces and the estimator's
disk-backed history give the results of the whole run in memory, and time grows linearly."""

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from navlab.core.results import load_results
from navlab.simulator import sensors as S
from navlab.simulator.run import run_simulator
from navlab.simulator.stream import piece_steps

from kf_helpers import set_key
from test_sim_run import make_workdir


def _files_equal(a: Path, b: Path) -> None:
    names = sorted(p.name for p in (a / "data").glob("*.txt"))
    assert names == sorted(p.name for p in (b / "data").glob("*.txt"))
    for n in names:
        assert (a / "data" / n).read_bytes() == (b / "data" / n).read_bytes(), n


def _stores_equal(a: Path, b: Path, store: str, rtol: float = 0.0) -> int:
    ra, rb = load_results(a, store), load_results(b, store)
    assert set(ra) == set(rb)
    for k in ra:
        x, y = np.asarray(ra[k]), np.asarray(rb[k])
        assert x.shape == y.shape, k
        if rtol == 0.0:
            assert np.array_equal(x, y), k
        else:
            np.testing.assert_allclose(y, x, rtol=rtol, atol=0, err_msg=k)
    return len(ra)


@pytest.fixture(scope="module")
def sims(tmp_path_factory):
    """The same 60 s run (IMU every 5 simulator steps) at once and in 11 pieces of 275 steps."""
    root = tmp_path_factory.mktemp("long")
    whole = make_workdir(root / "whole", stop=60, h=0.02, h_IMU=0.1)
    parts = make_workdir(root / "parts", stop=60, h=0.02, h_IMU=0.1)
    budget = 2.0                          # max_memory_MB giving pieces of 275 steps
    assert piece_steps(budget, 5) == 275
    with open(parts / "simulator.ini", "a") as fh:
        fh.write(f"max_memory_MB = {budget!r}\n")
    rw = run_simulator(whole, quiet=True, plot=False)
    rp = run_simulator(parts, quiet=True, plot=False)
    return whole, parts, rw, rp


def test_pieces_give_the_files_and_store_of_the_whole_run(sims):
    """Bit for bit: every data file and every store variable (the trajectory continued across
    pieces, the IMU sums over 5 steps, the random streams in the whole run's order)."""
    whole, parts, rw, rp = sims
    _files_equal(whole, parts)
    assert _stores_equal(whole, parts, "sim") > 40
    assert rw.counts == rp.counts


def test_run_not_kept_in_memory_maps_its_truth_from_the_store(sims):
    """A run not kept in memory (the CLI's) returns the store's truth (memory-mapped)."""
    whole, parts, rw, rp = sims
    assert rp.truth.delta_theta is None and rw.truth.delta_theta is not None
    for f in ("t", "R_EL", "R_LB", "z", "v_EB_B", "lat", "yaw_north"):
        assert np.array_equal(np.asarray(getattr(rp.truth, f)), getattr(rw.truth, f)), f
    assert np.array_equal(rp.sensors["IMU"].errors.sav_Df_acc_bias,
                          rw.sensors["IMU"].errors.sav_Df_acc_bias)


def test_imu_stream_in_pieces_draws_the_whole_runs_numbers():
    """IMUStream over pieces of 1, 7 and 992 samples == simulate_imu at once (same seed)."""
    p = S.IMUParams(*(np.full(3, v) for v in (1e-5, 2e-6, 300.0, 1e-4, 1e-3, 1e-6,
                                              1e-4, 1e-3, 200.0, 2e-4, 1e-3, 1e-4)))
    M = 1000
    tv = 0.01 * np.arange(1, M + 1)
    rng = np.random.default_rng(5)
    dth, dv = rng.standard_normal((M, 3)) * 1e-3, rng.standard_normal((M, 3)) * 1e-2
    a_th, a_v, err = S.simulate_imu(tv, dth, dv, 0.01, p, np.random.default_rng(42))
    st = S.IMUStream(M, 0.01, p, np.random.default_rng(42))
    out = [st.piece(tv[i:j], dth[i:j], dv[i:j]) for i, j in ((0, 1), (1, 8), (8, M))]
    assert np.array_equal(np.concatenate([o.dth_m for o in out]), a_th)
    assert np.array_equal(np.concatenate([o.dv_m for o in out]), a_v)
    assert np.array_equal(np.concatenate([o.b_a for o in out]), err.sav_Df_acc_bias)
    with pytest.raises(ValueError):
        st.piece(tv[:1], dth[:1], dv[:1])          # more samples than the run has


def test_failed_run_replaces_no_file(sims, tmp_path):
    """A trajectory function failing in a late piece: the old data/ and store stay as they were."""
    whole = sims[0]
    wd = tmp_path / "w"
    shutil.copytree(whole, wd)
    before = {p.name: p.read_bytes() for p in (wd / "data").glob("*.txt")}
    (wd / "trajrate.py").write_text(
        "def trajrate(t, h):\n    if t > 50: raise ValueError('late')\n"
        "    return [0, 0, 0], [0, 0, 0]\n")
    with open(wd / "simulator.ini", "a") as fh:
        fh.write("max_memory_MB = 0.3\n")
    from navlab.core.errors import NavlabError
    with pytest.raises(NavlabError, match="late"):
        run_simulator(wd, quiet=True, plot=False)
    after = {p.name: p.read_bytes() for p in (wd / "data").glob("*.txt")}
    assert after == before
    assert not list((wd / "data").glob(".*.tmp"))
    _stores_equal(whole, wd, "sim")


@pytest.mark.slow
def test_estimator_history_on_disk_gives_the_in_memory_results(sims, tmp_path):
    """max_memory_MB tiny: P-, P+, Phi in temporary files (pages released block by block); every
    estimator result equal to the in-memory run's (1e-9 relative; in fact bit for bit)."""
    from navlab.estimator.run import run_estimator
    from navlab.templates import new_workdir
    runs = {}
    for name, budget in (("mem", None), ("disk", 0.01)):
        wd = tmp_path / name
        new_workdir("sim", wd)
        if budget is not None:
            set_key(wd / "estimator.ini", "max_memory_MB", budget)
        run_simulator(wd, quiet=True, plot=False)
        r = run_estimator(wd, quiet=True, plot=False)
        runs[name] = (wd, r)
    assert runs["disk"][1].filter.history.on_disk and not runs["mem"][1].filter.history.on_disk
    assert not runs["disk"][1].filter.history.temp_files          # deleted after the run
    assert _stores_equal(runs["mem"][0], runs["disk"][0], "est", rtol=1e-9) > 50
    _stores_equal(runs["mem"][0], runs["disk"][0], "est")


def _best_cpu(fn, repeat=3) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


@pytest.mark.slow
def test_time_grows_linearly_with_the_mission(tmp_path):
    """Twice the mission (same pieces) takes less than 2.3 times the CPU time: simulator (pieces
    of 1000 steps) and filter + smoother (blocks of the history on disk)."""
    from navlab.estimator.inputs import read_inputs, initial_covariance
    from navlab.estimator.kalman import FilterOptions, run_filter
    from navlab.estimator.covariance import make_and_save_cov_matrix
    from navlab.estimator.smoother import smooth
    from navlab.templates import new_workdir
    wds = {}
    for stop in (200, 400):
        wd = tmp_path / f"s{stop}"
        new_workdir("sim", wd)
        for f, k, v in (("simulator.ini", "sim_stoptime", stop), ("simulator.ini", "h", 0.02),
                        ("IMU_sim.ini", "h_IMU", 0.02),
                        ("simulator.ini", "max_memory_MB", 7.2)):   # pieces of 1000 steps
            set_key(wd / f, k, v)
        run_simulator(wd, quiet=True, plot=False)          # warm (numba cache)
        make_and_save_cov_matrix(wd)
        wds[stop] = wd
    sim = {s: _best_cpu(lambda: run_simulator(wd, quiet=True, plot=False, keep=False))
           for s, wd in wds.items()}
    assert sim[400] < 2.3 * sim[200], sim

    def est(wd):
        inp = read_inputs(wd)
        P0, _ = initial_covariance(wd, inp)
        fr = run_filter(inp, inp.nav0(), P0, FilterOptions(memmap_limit_bytes=1e4))
        smooth(fr)
        fr.close()
    kf = {s: _best_cpu(lambda: est(wd)) for s, wd in wds.items()}
    assert kf[400] < 2.3 * kf[200], kf
