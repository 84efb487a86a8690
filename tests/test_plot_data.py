"""Plot data layer: geometry against the nvector package, interpolation, decimation, errors."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from navlab.core import geo  # noqa: E402
from navlab.plot.data import PlotData, State  # noqa: E402
from navlab.plot.draw import decimate_indices  # noqa: E402
from navlab.plot.figures_errors import estimation_error  # noqa: E402

nv = pytest.importorskip("nvector")
R_Ee = nv.E_rotation("E")  # NavLab axes: x to the North Pole


def _nv_n_E(lat_deg, lon_deg):
    return nv.lat_lon2n_E(np.deg2rad(lat_deg), np.deg2rad(lon_deg), R_Ee=R_Ee)


def test_M_frame_matches_nvector_package():
    # M origin on the surface below A (lat 1, lon 2); B at lat 4, lon 5, depth 6 m
    p_ref = nv.n_EA_E_and_n_EB_E2p_AB_N(_nv_n_E(1, 2), _nv_n_E(4, 5), 0.0, 6.0,
                                        R_Ee=R_Ee).ravel()  # north, east, down at A
    n_A = geo.lat_long2n_E(np.deg2rad(1), np.deg2rad(2))
    n_B = geo.lat_long2n_E(np.deg2rad(4), np.deg2rad(5))[None, :]
    p = geo.n_E2M(n_B, np.array([6.0]), n_A)[0]
    np.testing.assert_allclose(p, p_ref, atol=1e-6)


def test_interp_angle_through_north():
    a = np.deg2rad([359.0, 1.0])
    mid = geo.interp_angle([0.5], [0.0, 1.0], a)
    assert abs(mid[0]) < 1e-12
    assert np.isnan(geo.interp([2.0], [0.0, 1.0], np.array([1.0, 2.0])))[0]


def test_decimation_keeps_envelope_and_spike():
    rng = np.random.default_rng(3)
    y = rng.normal(size=1_000_000)
    y[123_457] = 50.0  # a wild point
    idx = decimate_indices(y, 4000)
    assert len(idx) <= 4000 + 10
    assert np.all(np.diff(idx) > 0)
    assert 123_457 in idx
    assert y[idx].max() == y.max() and y[idx].min() == y.min()
    assert idx[0] == 0 and idx[-1] == len(y) - 1


def _displaced_data(dn, de, dyaw, dv_B):
    """Truth and a 'KF_u' estimate displaced by known amounts, built with the nvector package."""
    t = np.linspace(0.0, 10.0, 11)
    lat, lon = 60.0 + 1e-4 * t, 10.0 + 2e-4 * t
    n_true = geo.lat_long2n_E(np.deg2rad(lat), np.deg2rad(lon))
    z = np.full(t.shape, 50.0)
    n_est = []
    for la, lo in zip(lat, lon):
        n_A = _nv_n_E(la, lo)
        p_AB_E = nv.n_E2R_EN(n_A, R_Ee=R_Ee) @ np.array([[dn], [de], [0.0]])
        n_B, _z = nv.n_EA_E_and_p_AB_E2n_EB_E(n_A, p_AB_E, 50.0, R_Ee=R_Ee)
        n_est.append(n_B.ravel())
    n_est = np.array(n_est)
    roll, pitch, yaw = np.full(11, 0.1), np.full(11, -0.05), np.full(11, np.pi / 2)
    v = np.tile([2.0, 0.0, 0.0], (11, 1))
    truth = State(t, n_true, z, roll, pitch, yaw, v)
    d = PlotData(workdir=None, truth=truth)
    d.est = {"KF_tv": t, "sav_n_E_KF_u": n_est, "sav_z_KF_u": z, "sav_roll_KF_u": roll,
             "sav_pitch_KF_u": pitch, "sav_yaw_KF_u": yaw + dyaw, "sav_v_EB_B_KF_u": v + dv_B}
    return d


def test_estimation_errors_against_known_displacement():
    d = _displaced_data(dn=10.0, de=-4.0, dyaw=0.01, dv_B=np.array([0.1, 0.0, 0.0]))
    pos = estimation_error(d, "pos", "KF_u")
    np.testing.assert_allclose(pos[:, 0], 10.0, atol=2e-3)
    np.testing.assert_allclose(pos[:, 1], -4.0, atol=2e-3)
    att = estimation_error(d, "att", "KF_u")
    np.testing.assert_allclose(att, np.tile([0.0, 0.0, 0.01], (11, 1)), atol=1e-12)
    vel = estimation_error(d, "vel", "KF_u")
    np.testing.assert_allclose(vel, np.tile([0.1, 0.0, 0.0], (11, 1)), atol=1e-12)


def test_yaw_error_wraps_through_north():
    d = _displaced_data(dn=0.0, de=0.0, dyaw=0.0, dv_B=np.zeros(3))
    d.truth.yaw = np.full(11, np.deg2rad(359.0))
    d.est["sav_yaw_KF_u"] = np.full(11, np.deg2rad(1.0))
    att = estimation_error(d, "att", "KF_u")
    np.testing.assert_allclose(att[:, 2], np.deg2rad(2.0), atol=1e-12)


def test_p_AB_N_many_points_and_pole_match_nvector_package():
    rng = np.random.default_rng(5)
    lat, lon = rng.uniform(-89.9, 89.9, (2, 50)), rng.uniform(-180, 180, (2, 50))
    z_A, z_B = rng.uniform(-100, 4000, 50), rng.uniform(-100, 4000, 50)
    n_A = _nv_n_E(lat[0], lon[0]).T
    n_B = _nv_n_E(lat[1], lon[1]).T
    n_A[0] = [1.0, 0.0, 0.0]  # A at the North Pole (nvector's R_EN convention there: N_y = E_y)
    ref = np.array([nv.n_EA_E_and_n_EB_E2p_AB_N(n_A[i][:, None], n_B[i][:, None], z_A[i], z_B[i],
                                                R_Ee=R_Ee).ravel() for i in range(50)])
    np.testing.assert_allclose(geo.p_AB_N(n_A, n_B, z_A, z_B), ref, rtol=0, atol=1e-6)


def test_interpolator_matches_numpy_and_is_exact_at_samples():
    rng = np.random.default_rng(6)
    t = np.cumsum(rng.uniform(0.01, 1.0, 400))
    y = rng.normal(size=(400, 3))
    tq = np.concatenate([np.sort(rng.uniform(t[0] - 1, t[-1] + 1, 700)), rng.uniform(0, t[-1], 50)])
    ref = np.column_stack([np.interp(tq, t, y[:, j]) for j in range(3)])
    ref[(tq < t[0]) | (tq > t[-1])] = np.nan
    out = geo.interp(tq, t, y)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)  # NaN in the same places
    assert np.array_equal(geo.interp(t, t, y), y)  # exactly the samples at the sample times
    assert np.array_equal(geo.interp(t, t, y[:, 0]), y[:, 0])


def test_decimation_keeps_line_breaks():
    y = np.mod(np.linspace(0.0, 3600.0, 1_000_001), 360.0)
    y[1:][np.abs(np.diff(y)) > 180] = np.nan  # yaw_for_plot's breaks at the wrap
    idx = decimate_indices(y, 2500)
    assert np.isnan(y).sum() == 10 and set(np.flatnonzero(np.isnan(y))) <= set(idx)
