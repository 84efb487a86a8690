"""GPS time, leap seconds and the SBET body rates/accelerations against published and analytic values."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from navlab.core.earth import omg_IE_E
from navlab.export import gpstime as G
from navlab.export.sbet import body_rates_and_accelerations
from navlab.export.solution import Solution, every_s_indices
from navlab.core.nvector import lat_long2n_E, n_E2R_EN, n_EB_E2p_EB_E, n_E2lat_long, p_EB_E2n_EB_E
from navlab.core.rotation import R2zyx, zyx2R


def unix(s):
    return dt.datetime.fromisoformat(s).replace(tzinfo=dt.timezone.utc).timestamp()


def test_leap_seconds_published_values():
    # GPS - UTC: 0 at the GPS epoch, 13 s in 2000, 17 s during 2016, 18 s from 2017-01-01
    assert G.leap_seconds_utc(unix("1980-01-06T00:00:00")) == 0
    assert G.leap_seconds_utc(unix("2000-06-01T00:00:00")) == 13
    assert G.leap_seconds_utc(unix("2016-12-31T23:59:59")) == 17
    assert G.leap_seconds_utc(unix("2017-01-01T00:00:00")) == 18
    assert len(G.LEAP_SECONDS) == 18


def test_gps_week_rollover_2019():
    # the second GPS week-number rollover: week 2048 began at 2019-04-06 23:59:42 UTC
    g = G.to_gps_seconds(unix("2019-04-06T23:59:42"))
    week, sow = G.gps_week_and_seconds(g)
    assert week == 2048 and sow == 0.0
    assert G.gps_seconds_to_unix_utc(g) == unix("2019-04-06T23:59:42")


def test_gpst_input_and_round_trips():
    t_utc = unix("2023-03-01T12:00:00") + np.array([0.0, 0.125, 3600.5])
    t_gpst = t_utc + 18.0                      # GPST calendar seconds (RTKLIB style)
    np.testing.assert_array_equal(G.to_unix_utc(t_gpst, "gpst"), t_utc)
    np.testing.assert_array_equal(G.to_gps_seconds(t_gpst, "gpst"), G.to_gps_seconds(t_utc, "utc"))
    np.testing.assert_allclose(G.parse_iso_utc(G.iso_utc(t_utc)), t_utc, atol=5e-7, rtol=0)
    assert G.iso_utc([unix("2023-03-01T12:00:00.5")])[0] == "2023-03-01T12:00:00.500000Z"


def test_leap_table_warning():
    with pytest.warns(UserWarning, match="leap-second table"):
        G.check_leap_table([unix("2027-06-01T00:00:00")])


def _solution(t, lat, long, z, roll, pitch, yaw, v_B):
    n = len(t)
    return Solution("smooth", t, t + 1e9, 1e9, lat, long, z, roll, pitch, yaw, v_B, np.zeros(n))


def test_rates_of_a_vehicle_turning_on_the_spot():
    t = np.arange(0.0, 20.0, 0.25)
    r = np.radians(5.0)                        # 5 deg/s yaw rate, level
    n = t.size
    lat, long = np.full(n, np.radians(60.0)), np.full(n, np.radians(5.0))
    yaw = np.mod(r * t + np.pi, 2 * np.pi) - np.pi      # wraps through +-pi
    sol = _solution(t, lat, long, np.zeros(n), np.zeros(n), np.zeros(n), yaw, np.zeros((n, 3)))
    a, w = body_rates_and_accelerations(sol)
    R_EB = n_E2R_EN(lat_long2n_E(lat, long)) @ zyx2R(yaw, 0.0, 0.0)
    expect = np.einsum("nji,j->ni", R_EB, omg_IE_E) + np.array([0.0, 0.0, r])
    # earth rate seen from a yawing body is curved: second-order differences, h = 0.25 s
    np.testing.assert_allclose(w[1:-1], expect[1:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_acceleration_of_a_straight_line_in_E_is_zero_and_of_a_constant_push_is_known():
    t = np.arange(0.0, 60.0, 0.5)
    n0 = lat_long2n_E(np.radians(45.0), np.radians(20.0))
    p0 = n_EB_E2p_EB_E(n0, 0.0)
    R_EN0 = n_E2R_EN(n0)
    v_N0 = np.array([10.0, 5.0, 0.0])
    acc_N0 = np.array([0.2, 0.0, 0.0])
    p = p0 + np.outer(t, R_EN0 @ v_N0) + 0.5 * np.outer(t ** 2, R_EN0 @ acc_N0)
    v_E = (R_EN0 @ v_N0) + np.outer(t, R_EN0 @ acc_N0)
    n_E, z = p_EB_E2n_EB_E(p)
    lat, long = n_E2lat_long(n_E)
    R_EN = n_E2R_EN(n_E)
    R_NB = zyx2R(np.radians(30.0), np.radians(2.0), np.radians(-1.0))   # fixed in N
    R_EB = R_EN @ R_NB
    yaw, pitch, roll = R2zyx(R_NB)
    v_B = np.einsum("nji,nj->ni", R_EB, v_E)
    N = t.size
    sol = _solution(t, lat, long, z, np.full(N, roll), np.full(N, pitch), np.full(N, yaw), v_B)
    a, _ = body_rates_and_accelerations(sol)
    expect = np.einsum("nji,j->ni", R_EB, R_EN0 @ acc_N0)   # R_BE a_E
    np.testing.assert_allclose(a, expect, rtol=0, atol=1e-9)


def test_decimation_bins():
    t = np.arange(0.0, 10.0, 0.3)
    idx = every_s_indices(t, 1.0)
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert np.all(np.floor(t[idx[1:-1]]) == np.arange(1, 10))
    np.testing.assert_array_equal(every_s_indices(t, None), np.arange(t.size))
