"""Position wild points (guide C.1.1): statuses, the consecutive limit, the guide's example and
detection statistics."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.preproc import wildpoints as WP


def _track(n, dt=1.0, speed=2.0, heading_deg=135.0):
    t = np.arange(n) * dt
    h = np.deg2rad(heading_deg)
    ne = np.column_stack([np.cos(h), np.sin(h)]) * (speed * t)[:, None]
    return t, ne


def test_guide_example_wild_point_after_long_gap():
    """C.1.1: a wild point after a long gap, then good points.  Forward: the wild point is
    accepted, four good points are rejected, the fifth accepted because of the limit; backward
    finds the wild point.  The decision removes only the wild point."""
    t, ne = _track(40)
    t[20:] += 60.0                          # 60 s without positions before row 20
    ne[20:] += 2.0 * 60.0 * np.array([np.cos(np.deg2rad(135)), np.sin(np.deg2rad(135))])
    ne[20] += (30.0, 20.0)                  # the wild point, 36 m off
    res = WP.detect_wildpoints(t, ne, limit=5.0, n_limit=4)
    assert res.forward[20] == 0.0
    assert res.forward[21:25].tolist() == [2.0] * 4
    assert res.forward[25] == 0.3
    assert res.backward[20] == 1.8
    assert np.count_nonzero(res.backward) == 1
    assert res.total[20] == 1.8 and res.total[21:25].tolist() == [2.0] * 4
    assert np.flatnonzero(res.wild).tolist() == [20]


def test_status_values_and_single_wild_point():
    t, ne = _track(30)
    ne[10] += (0.0, 40.0)
    res = WP.detect_wildpoints(t, ne, 5.0, 4)
    assert res.forward[10] == 2.0 and res.backward[10] == 1.8 and res.total[10] == 3.8
    assert np.count_nonzero(res.total) == 1
    assert np.flatnonzero(res.wild).tolist() == [10]


def test_consecutive_limit_avoids_being_stuck_outside_the_truth():
    """A real jump of the track (e.g. a new reference): after n_limit rejections the next point
    is accepted (0.3) and the track continues from there."""
    t, ne = _track(30)
    ne[10:] += (100.0, 0.0)
    fwd = WP.velocity_pass(t, ne, 5.0, 3, WP.FORWARD_STATUS)
    assert fwd[10:13].tolist() == [2.0] * 3 and fwd[13] == 0.3 and not fwd[14:].any()
    bwd = WP.velocity_pass(t, ne, 5.0, 3, WP.BACKWARD_STATUS, backward=True)
    assert bwd[7:10].tolist() == [1.8] * 3 and bwd[6] == 0.2


def test_limit_zero_consecutive_never_rejects():
    t, ne = _track(10)
    ne[5] += (50.0, 0.0)
    fwd = WP.velocity_pass(t, ne, 5.0, 0, WP.FORWARD_STATUS)
    assert fwd[5] == 0.3 and fwd[6] == 0.3


def test_detection_statistics_recall_and_false_alarms():
    """Noisy 1 Hz fixes (1 m white noise) of a 2 m/s vehicle, 3 % wild points with 25 m std per
    axis: recall >= 95 % and false alarms <= 1 % (the issue's acceptance figures), measured over
    20000 fixes."""
    rng = np.random.default_rng(7)
    n = 20000
    t = np.arange(n, dtype=float)
    heading = np.cumsum(rng.normal(0, 0.02, n))
    v = 2.0 * np.column_stack([np.cos(heading), np.sin(heading)])
    ne = np.cumsum(v, axis=0) + rng.normal(0, 1.0, (n, 2))
    wild = rng.random(n) < 0.03
    ne[wild] += rng.normal(0, 25.0, (wild.sum(), 2))
    res = WP.detect_wildpoints(t, ne, 5.0, 4)
    recall = (res.wild & wild).sum() / wild.sum()
    false_alarm = (res.wild & ~wild).sum() / (~wild).sum()
    # the misses are the wild points too small to tell from a fast good point
    missed = wild & ~res.wild
    size = np.hypot(*(ne[missed] - (np.cumsum(v, axis=0)[missed])).T)
    assert recall >= 0.95, recall
    assert false_alarm <= 0.01, false_alarm
    assert np.median(size) < 10.0


def test_poor_quality():
    src = np.array([1, 1, 1, 1, 1, 2, 1])
    q1 = np.array([0.3, 0.3, 0.3, 0.3, 0.3, 5.0, 0.3])
    q2 = np.array([1.0, 1.1, 0.9, 3.5, 1.0, 0.0, -1.0])
    assert WP.poor_quality(src, q1, q2).tolist() == [False, False, False, True, False, False,
                                                     True]


def test_local_north_east_matches_nvector_package():
    nv = pytest.importorskip("nvector")
    from navlab.core.nvector import lat_long2n_E
    lat = np.deg2rad([60.0, 60.001, 59.999])
    lon = np.deg2rad([10.0, 10.002, 9.997])
    ne = WP.local_north_east(lat_long2n_E(lat, lon))
    frame = nv.FrameE(a=6378137.0, f=1 / 298.257223563)
    a = frame.GeoPoint(latitude=60.0, longitude=10.0, degrees=True)
    for k in (1, 2):
        b = frame.GeoPoint(latitude=np.rad2deg(lat[k]), longitude=np.rad2deg(lon[k]), degrees=True)
        p = a.delta_to(b).pvector.ravel() if hasattr(a, "delta_to") else None
        if p is None:
            pytest.skip("nvector package without delta_to")
        np.testing.assert_allclose(ne[k], p[:2], atol=1e-6)
