"""navlab-demo (the README's first command): the guide's example with 90 s without posm and DVL;
the summary shows the smoother bridging the gap, both errors with their predicted std."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.core import datafiles as D


@pytest.mark.slow
def test_demo_shows_the_smoother_bridging_the_gap(tmp_path):
    import os

    from navlab.demo import DEMO_GAP, run_demo
    from navlab.warmup import cache_misses
    wd = tmp_path / "navlab-demo"
    before = cache_misses()
    s = run_demo(wd, quiet=True)
    compiled = {k: n for k, n in cache_misses().items() if n != before.get(k, 0)}
    if os.environ.get("NAVLAB_TEST_WARMED") == "1":
        # this session's warm-up filled an empty numba cache (pytest -n, tests/conftest.py, as
        # in CI): the demo then compiles nothing (navlab.warmup compiles what a real run uses)
        assert compiled == {}
    # the demo's directory: the template plus the posm and DVL gap (guide 5.1.2 tv_desired files)
    for sensor in ("posm", "DVL"):
        tv = D.read_tv(wd / "data" / f"{sensor}_tv.txt")
        assert not np.any((tv > DEMO_GAP[0]) & (tv < DEMO_GAP[1])) and tv[-1] == 240.0
        assert (wd / f"{sensor}_tv_desired.txt").is_file()
    assert s["gap"] == DEMO_GAP
    kf, sm, kf_gap, sm_gap = s["KF"], s["smooth"], s["KF_gap"], s["smooth_gap"]
    # measured (seed 1977 of the template): whole run KF 6.98 m (std 5.88), smoothed 1.77 (2.12);
    # in the gap KF 10.74 (8.95), smoothed 1.71 (1.99)
    assert sm_gap.rms < kf_gap.rms / 3 and sm.rms < kf.rms
    assert sm_gap.std < kf_gap.std / 3                 # the estimator predicts the same
    # each error is of the size its own std predicts: one run of a 2-D error, RMS over
    # correlated steps, so a factor 3 either way (measured ratios 0.83-1.20)
    for e in (kf, sm, kf_gap, sm_gap):
        assert e.n > 100 and e.std / 3 < e.rms < 3 * e.std, e
    assert [p.name for p in s["exported"]] == ["position_smooth.txt", "attitude_smooth.txt",
                                               "velocity_smooth.txt"]
    assert len(s["figures"]) > 10 and all(p.is_file() for p in s["figures"])
    log = (wd / "demo_log.txt").read_text()
    last = log.rstrip().splitlines()[-1]
    assert last.startswith("the smoother bridged the 90 s without posm and DVL: ")
    assert f"{sm_gap.rms:.2f} m against {kf_gap.rms:.2f} m in real time" in last
    # run again in the same directory: reused as it is, the same result
    again = run_demo(wd, quiet=True)
    assert again["smooth_gap"] == sm_gap and again["KF"] == kf
    # navlab-demo's cold path compiles the filter from this process and children forked from
    # it (warmup.compile_forked) at the types of this directory: here the cache is warm
    from navlab.warmup import FORKED_TASKS, compile_forked
    before = cache_misses()
    compile_forked(wd, FORKED_TASKS)
    if os.environ.get("NAVLAB_TEST_WARMED") == "1":
        assert {k: n for k, n in cache_misses().items() if n != before.get(k, 0)} == {}


def test_sensor_gaps():
    from navlab.demo import sensor_gaps
    tv = np.r_[np.arange(0, 81, 5.0), np.arange(170, 241, 5.0), 300.0]
    assert sensor_gaps(tv) == [(80.0, 170.0), (240.0, 300.0)]
    assert sensor_gaps(np.arange(0, 100, 5.0)) == [] and sensor_gaps([1.0, 2.0]) == []
