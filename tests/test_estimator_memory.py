"""The estimator's memory on a history kept on disk (issue 15): whatever the mission's length,
the process holds about one block of KF steps of P-, P+ and Phi (the filter's forward pass,
the smoother's backward pass, the std histories and the covariance blocks of the outputs)."""

import functools
import os

import numpy as np
import pytest

from navlab.estimator import history, outputs, smoother
from navlab.estimator import run as est_run
from navlab.estimator.kalman import FilterOptions
from navlab.simulator.run import run_simulator
from navlab.templates import new_workdir

from kf_helpers import set_key

BLOCK = 100                     # KF steps per block of every pass in these tests
#: resident bytes per mapped file beyond the block touched (pages the kernel maps around a
#: fault that the release's margin has not yet dropped); measured: 1.38 MB in all for the three
#: files at BLOCK = 100 (three blocks are 1.18 MB)
KERNEL_SLACK = 1 << 20


def _resident_bytes(paths) -> int:
    """Resident bytes of this process's mappings of the files ``paths`` (/proc/self/smaps)."""
    want = {os.path.realpath(p) for p in paths}
    total, inside = 0, False
    with open("/proc/self/smaps") as fh:
        for line in fh:
            head = line.split()
            if head and "-" in head[0] and len(head) >= 5 and ":" in head[3]:
                inside = len(head) >= 6 and os.path.realpath(head[5]) in want
            elif inside and line.startswith("Rss:"):
                total += int(head[1]) * 1024
    return total


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The template working directory, 20 min of it (4800 KF steps), simulated once."""
    wd = tmp_path_factory.mktemp("mem") / "wd"
    new_workdir("sim", wd)
    set_key(wd / "simulator.ini", "sim_stoptime", 1200)
    run_simulator(wd, quiet=True, plot=False)
    return wd


@pytest.mark.slow
def test_history_on_disk_is_resident_one_block_at_a_time(simulated, monkeypatch):
    """max_memory_MB tiny, blocks of BLOCK steps: before every release of a block, the resident
    part of the three history files is at most three blocks plus what the kernel maps beyond a
    block on its own (KERNEL_SLACK per file: fault-around, read-ahead, large page-cache
    folios), not the history (13 times that here): the bound comes from the block size,
    not from the number of KF steps."""
    set_key(simulated / "estimator.ini", "max_memory_MB", 0.01)
    monkeypatch.setattr(outputs, "STD_BLOCK", BLOCK)
    monkeypatch.setattr(smoother, "BLOCK_STEPS", BLOCK)
    monkeypatch.setattr(est_run, "FilterOptions", functools.partial(FilterOptions,
                                                                    block_steps=BLOCK))
    seen = []
    release = history.History.release

    def watched(self, s0, s1):
        seen.append((_resident_bytes(self.temp_files), s1 - s0))
        release(self, s0, s1)

    monkeypatch.setattr(history.History, "release", watched)
    r = est_run.run_estimator(simulated, quiet=True, plot=False)
    hist = r.filter.history
    N, n, _ = hist.shape
    assert hist.on_disk and not hist.temp_files and N > 15 * BLOCK
    row = n * n * 8
    whole = 3 * N * row
    bound = 3 * ((BLOCK + 2) * row + KERNEL_SLACK)
    assert len(seen) > 4 * N // BLOCK     # forward, backward, two std and two cov passes
    assert max(b for b, _ in seen) <= bound < whole / 8, (max(seen), bound, whole)
    assert max(b for b, _ in seen) > 0    # the measurement sees the mapping


def test_cov_blocks_in_blocks_equal_the_whole_copy(monkeypatch):
    """cov_block_vars in blocks (with a release callback) gives the slices of P exactly."""
    rng = np.random.default_rng(3)
    P = rng.standard_normal((23, 12, 12))
    monkeypatch.setattr(outputs, "STD_BLOCK", 5)
    calls = []
    V, U = {}, {}
    outputs.cov_block_vars("x", P, V, U, release=lambda a, b: calls.append((a, b)))
    assert np.array_equal(V["sav_P_pos_x"], P[:, 0:3, 0:3])
    assert np.array_equal(V["sav_P_att_x"], P[:, 6:9, 6:9])
    assert calls == [(0, 5), (5, 10), (10, 15), (15, 20), (20, 23)]
    assert U == {"sav_P_pos_x": "m^2", "sav_P_att_x": "rad^2"}
