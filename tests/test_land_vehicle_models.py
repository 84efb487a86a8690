"""The compiled models of the GNSS velocity (velm), the non-holonomic constraint (NHC) and the
zero angular-rate update (ZARU) against their exact measurement functions, the state perturbed
with the feedback operator (as tests/test_kf_states.py does for the guide's sensors), and the
innovation gate's statistic against numpy.

Exact functions, written here independently of navlab's models:

* velm: ``v_N = R_NE v_E`` with the north-east-down frame of the (perturbed) position:
  ``R_EN = R_EL Rz(alpha)^T``, alpha from the n-vector and L x (``wander_and_tanlat`` gives the
  same angle, checked against this construction below);
* NHC: ``v_P,B = R_EB^T v_E + (omg_IB_B - R_EB^T omg_IE_E) x l``;
* ZARU: the gyro measures ``R_EB^T omg_IE_E + b`` at rest.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from navlab.core import errorstate as es
from navlab.core.earth import OMEGA_IE
from navlab.estimator.layout import StateLayout
from navlab.estimator.naveq import NavArrays
from navlab.estimator.records import Events, Models
from navlab.estimator.update import gate_events, select_events, stack_measurements
from navlab.sensors import registry
from navlab.sensors.context import MAX_PARAMS, MAX_VALUES, NAV_IMU
from test_kf_states import _R_EL, _zyx          # the independent frame constructions

SENSORS = ("posm", "depthm", "DVL", "cmps", "velm")
LAY = StateLayout.for_sensors(SENSORS)
N = LAY.n
W_IE_E = np.array([OMEGA_IE, 0.0, 0.0])          # NavLab E axes: x to the North Pole


def _state(lat=0.9, lon=0.3, wa=0.4, z=-120.0, rpy=(0.05, -0.1, 2.0), v_B=(14.0, 0.3, -0.1)):
    R_EL = _R_EL(lat, lon, wa)
    c, s = np.cos(wa), np.sin(wa)
    R_NL = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    R_LB = R_NL.T @ _zyx(rpy[2], rpy[1], rpy[0])
    return SimpleNamespace(R_EL=R_EL, z=np.array([z]), R_LB=R_LB, v_EB_L=R_LB @ np.array(v_B))


def _copy(s):
    return SimpleNamespace(R_EL=s.R_EL.copy(), z=s.z.copy(), R_LB=s.R_LB.copy(),
                           v_EB_L=s.v_EB_L.copy())


def _perturbed(s, dx):
    t = _copy(s)
    es.apply_error_jit(t.R_EL, t.z, t.R_LB, t.v_EB_L, dx)
    return t


def _R_EN_exact(R_EL):
    """The north-east-down frame at the n-vector -R_EL[:, 2] (independent construction)."""
    n = -R_EL[:, 2]
    east = np.cross([1.0, 0.0, 0.0], n)         # E x = polar axis
    east /= np.linalg.norm(east)
    north = np.cross(n, east)
    return np.column_stack([north, east, -n])


def _stack(meas, c, x, b, relin=False, imu_ctx=None, params=None):
    """update.stack_measurements (the filter's kernel, the registered compiled models) for
    [(name, values, std_w), ...] at the computed state c; ``params``: name -> model parameters."""
    ms = registry.measurements()
    code_of = {m.name: i for i, m in enumerate(ms)}
    E = len(meas)
    codes = np.array([code_of[m] for m, _, _ in meas], dtype=np.int64)
    vals = np.zeros((E, MAX_VALUES))
    sw = np.zeros((E, MAX_VALUES))
    for i, (_, v, w) in enumerate(meas):
        if v is not None:
            vals[i, :np.size(v)] = np.ravel(v)
            sw[i, :np.size(w)] = np.ravel(w)
    par = np.zeros((len(ms), MAX_PARAMS))
    for name, p in (params or {}).items():
        par[code_of[name], :len(p)] = p
    offsets = LAY.offsets_table(ms)
    dims = np.array([m.dim for m in ms], dtype=np.int64)
    mdl = Models(par, offsets, dims, np.zeros(len(ms), dtype=np.int64),
                 np.zeros(len(ms), dtype=np.bool_), np.full(len(ms), np.nan),
                 np.full((len(ms), 4), np.inf))
    nav = NavArrays(np.ascontiguousarray(c.R_EL), np.ascontiguousarray(c.z, dtype=float),
                    np.ascontiguousarray(c.R_LB), np.ascontiguousarray(c.v_EB_L), np.zeros(3),
                    np.zeros(3))
    ctx = np.zeros(NAV_IMU) if imu_ctx is None else np.asarray(imu_ctx, float)
    return stack_measurements(tuple(m.compiled_model() for m in ms),
                              Events(codes, vals, sw, np.zeros((E, 3)), np.zeros((E, 3))), 0, E,
                              mdl, nav, ctx, x, b, LAY.n_nav, relin)


def _second_order(residual_of, dx0):
    """(r1, l1, r2, l2): residual |z - H dx| and |H dx| at dx0 and dx0 / 10."""
    out = []
    for k in (1.0, 0.1):
        r, lin = residual_of(dx0 * k)
        out += [r, lin]
    return out


def _dx(rng, pos=1.0, vel=0.1, att=1e-3):
    dx = np.zeros(N)
    dx[:9] = rng.normal(size=9) * np.repeat([pos, vel, att], 3)
    return dx


# ------------------------------------------------------------------------------- velm ----
def test_wander_and_tanlat_gives_the_north_frame():
    s = _state(wa=0.7)
    alpha, _ = es.wander_and_tanlat(s.R_EL)
    c, sn = np.cos(alpha), np.sin(alpha)
    np.testing.assert_allclose(s.R_EL @ np.array([[c, sn, 0], [-sn, c, 0], [0, 0, 1.0]]),
                               _R_EN_exact(s.R_EL), atol=1e-12)


def _velm_residual(s, dx, bias=np.zeros(3)):
    t = _perturbed(s, dx)
    v_N = _R_EN_exact(t.R_EL).T @ (t.R_EL @ t.v_EB_L)
    o = LAY.offset("velm")
    b = np.zeros(N)
    dxb = dx.copy()
    dxb[o:o + 3] = bias                       # the true bias; the estimate b is zero
    z, H, R, _ = _stack([("velm", v_N + bias, [0.03, 0.03, 0.05])], s, np.zeros(N), b)
    lin = H @ dxb
    assert np.allclose(np.diag(R), [0.03 ** 2, 0.03 ** 2, 0.05 ** 2])
    assert np.array_equal(H[:, o:o + 3], np.eye(3))
    return np.abs(z - lin).max(), np.abs(lin).max()


@pytest.mark.parametrize("wa", [0.0, 0.7, -2.5])
def test_velm_H_against_the_exact_function(wa):
    s = _state(wa=wa)
    rng = np.random.default_rng(11)
    for _ in range(4):
        dx0 = _dx(rng)
        bias = rng.normal(size=3) * 0.01
        r1, l1, r2, l2 = _second_order(lambda d: _velm_residual(s, d, bias * (d[0] / dx0[0])),
                                       dx0)
        assert r1 < 5e-3 * l1 and r2 < r1 / 30 + 1e-12, (r1, l1, r2, l2)


@pytest.mark.parametrize("wa", [0.0, 0.7])
def test_velm_position_columns(wa):
    """The position error alone (300 m at 40 m/s): the N frame's rotation ``[v_N]x beta_N`` is
    the whole measurement change, ~2e-3 m/s, matched to second order (the columns are right,
    not only small)."""
    s = _state(wa=wa, v_B=(40.0, 1.0, 0.5))
    rng = np.random.default_rng(12)
    for _ in range(3):
        dx0 = np.zeros(N)
        dx0[:3] = rng.normal(size=3) * 300.0
        r1, l1, r2, l2 = _second_order(lambda d: _velm_residual(s, d), dx0)
        assert l1 > 5e-4, l1
        assert r1 < 5e-3 * l1 and r2 < r1 / 30 + 1e-13, (r1, l1, r2, l2)


def test_velm_relinearized_at_the_corrected_state():
    """Between resets: z and H at ``c (+) x``; for a noise-free measurement of ``c (+) (x + d)``
    the innovation ``z - H x`` is ``H d`` to second order."""
    c = _state(wa=0.7)
    o = LAY.offset("velm")
    rng = np.random.default_rng(13)
    x = np.zeros(N)
    x[:9] = [2.0, -1.5, 0.3, 0.1, -0.05, 0.02, 0.004, -0.003, 0.035]
    x[9:] = rng.normal(size=N - 9) * 1e-3
    b = rng.normal(size=N) * 1e-3
    d0 = _dx(rng)
    d0[9:] = rng.normal(size=N - 9) * 1e-3

    def residual(d):
        t = _perturbed(c, x + d)
        v_N = _R_EN_exact(t.R_EL).T @ (t.R_EL @ t.v_EB_L) + (b + x + d)[o:o + 3]
        z, H, _, _ = _stack([("velm", v_N, np.ones(3))], c, x, b, relin=True)
        return np.abs(z - H @ x - H @ d).max(), np.abs(H @ d).max()

    r1, l1, r2, l2 = _second_order(residual, d0)
    # 1e-8 m/s: the position angles compose additively to first order (docs/estimator.md
    # section 4: ~1e-7 rad per metre; here 2e-8 m/s at 2 m and 14 m/s)
    assert r1 < 5e-3 * l1 and r2 < r1 / 30 + 1e-8, (r1, l1, r2, l2)


# -------------------------------------------------------------------------------- NHC ----
L_NHC = np.array([-1.2, 0.3, 0.6])
DX_VERT = 1.3                              # the vertical constraint's point: 1.3 m further ahead
NHC_PAR = np.concatenate([L_NHC, [0.05, 0.08, 1.0, DX_VERT]])
OMG = np.array([0.02, -0.05, 0.4])         # a turn


def _nhc_exact(t, omg):
    """[lateral velocity at P, vertical velocity at P + DX_VERT x_B] (with a dummy 0 first)."""
    R_EB = t.R_EL @ t.R_LB
    v_B = R_EB.T @ (t.R_EL @ t.v_EB_L)
    w = omg - R_EB.T @ W_IE_E
    lat = (v_B + np.cross(w, L_NHC))[1]
    vert = (v_B + np.cross(w, L_NHC + [DX_VERT, 0.0, 0.0]))[2]
    return np.array([0.0, lat, vert])


def test_nhc_H_against_the_exact_function():
    """Rows y, z of ``v_P,B``: ``z = -v_P,B`` at the computed state; for the true state with a
    zero lateral/vertical velocity at P, ``z - H dx = 0`` to second order (H: the DVL's rows)."""
    s = _state(wa=0.7)
    rng = np.random.default_rng(21)
    imu = np.concatenate([OMG, np.zeros(3), [0.1]])
    for _ in range(4):
        dx0 = _dx(rng)

        def residual(d):
            t = _perturbed(s, d)
            z, H, R, _ = _stack([("NHC", None, None)], s, np.zeros(N), np.zeros(N),
                                imu_ctx=imu, params={"NHC": NHC_PAR})
            assert z.size == 2 and np.allclose(np.diag(R), [0.05 ** 2, 0.08 ** 2])
            # the measurement: the true v_P,B[1:] is some value y_t; z = y_t - y_c with the
            # model's "measured" value 0, so compare z + y_t(true) with H d
            y_t = _nhc_exact(t, OMG)[1:]
            return np.abs(z + y_t - H @ d).max(), np.abs(H @ d).max()

        r1, l1, r2, l2 = _second_order(residual, dx0)
        assert r1 < 5e-3 * l1 and r2 < r1 / 30 + 1e-12, (r1, l1, r2, l2)
    # z itself: minus the computed lateral and vertical velocity at P
    z, _, _, _ = _stack([("NHC", None, None)], s, np.zeros(N), np.zeros(N), imu_ctx=imu,
                        params={"NHC": NHC_PAR})
    np.testing.assert_allclose(z, -_nhc_exact(s, OMG)[1:], atol=1e-12)


def test_nhc_rows_follow_speed_and_std():
    s = _state(v_B=(0.8, 0.0, 0.0))                       # below 1 m/s: no row
    imu = np.concatenate([OMG, np.zeros(3), [0.1]])
    z, H, R, blocks = _stack([("NHC", None, None)], s, np.zeros(N), np.zeros(N), imu_ctx=imu,
                             params={"NHC": NHC_PAR})
    assert z.size == 0 and list(blocks) == [0, 0]
    s = _state()
    par = NHC_PAR.copy()
    par[4] = 0.0                                           # vertical not constrained
    z, H, R, _ = _stack([("NHC", None, None)], s, np.zeros(N), np.zeros(N), imu_ctx=imu,
                        params={"NHC": par})
    assert z.size == 1 and np.isclose(z[0], -_nhc_exact(s, OMG)[1])


# ------------------------------------------------------------------------------- ZARU ----
def test_zaru_H_against_the_exact_function():
    """At rest the gyros measure the Earth rate in B plus their bias: with the corrected mean
    rate and the bias the navigation equations subtracted in the context, ``z - H dx = 0`` to
    second order (attitude columns: the Earth rate's; gyro bias: I3), ``R = pd^2 / dt``."""
    s = _state(v_B=(0.0, 0.0, 0.0))
    o = LAY.offset("gyro")
    rng = np.random.default_rng(31)
    b = np.zeros(N)
    b[o:o + 3] = [2e-4, -1e-4, 3e-4]                      # the filter's bias estimate now
    b_used = b[o:o + 3] + [1e-6, 0.0, -2e-6]              # what the navigation equations used
    pd, dt = 4e-3, 0.1
    for _ in range(3):
        dx0 = _dx(rng, att=0.02)
        dx0[o:o + 3] = rng.normal(size=3) * 1e-3           # true bias - estimate

        def residual(d):
            t = _perturbed(s, d)
            R_EB = t.R_EL @ t.R_LB
            omg_m = R_EB.T @ W_IE_E + b[o:o + 3] + d[o:o + 3]   # the gyro, noise free
            imu = np.concatenate([omg_m - b_used, b_used, [dt]])
            z, H, R, _ = _stack([("ZARU", None, None)], s, np.zeros(N), b, imu_ctx=imu,
                                params={"ZARU": [pd, pd, pd]})
            assert np.allclose(np.diag(R), pd ** 2 / dt)
            assert np.array_equal(H[:, o:o + 3], np.eye(3))
            return np.abs(z - H @ d).max(), np.abs(H @ d).max()

        r1, l1, r2, l2 = _second_order(residual, dx0)
        assert r1 < 5e-3 * l1 and r2 < r1 / 30 + 1e-15, (r1, l1, r2, l2)
    # no interval yet (the first KF step): no row
    z, _, _, _ = _stack([("ZARU", None, None)], s, np.zeros(N), b,
                        imu_ctx=np.zeros(NAV_IMU), params={"ZARU": [pd, pd, pd]})
    assert z.size == 0


# ------------------------------------------------------------------------ the gate ----
def test_gate_statistic_and_selection_against_numpy():
    rng = np.random.default_rng(41)
    n, blocks = 12, np.array([0, 2, 3, 3, 6])              # events of 2, 1, 0 and 3 rows
    m = blocks[-1]
    A = rng.normal(size=(n, n))
    P = A @ A.T / n
    H = rng.normal(size=(m, n))
    R = np.diag(rng.uniform(0.1, 1.0, m))
    x = rng.normal(size=n) * 0.1
    z = rng.normal(size=m) * 3
    codes = np.array([0, 1, 2, 0])
    gate = np.full((3, 4), np.inf)
    gate[0, 2], gate[0, 3], gate[1, 1] = 1.0, 50.0, 1e9    # event 1: code 1, huge threshold
    keep = np.ones(4, dtype=np.bool_)
    nu, w, sig, d2 = np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(4)
    gate_events(x, P, z, H, R, blocks, codes, gate, keep, nu, w, sig, d2)
    S = H @ P @ H.T + R
    for e, (a0, a1) in enumerate(zip(blocks[:-1], blocks[1:])):
        if a1 == a0:
            assert d2[e] == 0 and keep[e]
            continue
        v = z[a0:a1] - H[a0:a1] @ x
        ref = v @ np.linalg.solve(S[a0:a1, a0:a1], v)
        np.testing.assert_allclose(d2[e], ref, rtol=1e-12)
        np.testing.assert_allclose(w[a0:a1] @ w[a0:a1], ref, rtol=1e-12)
        np.testing.assert_allclose(sig[a0:a1], np.sqrt(np.diag(S)[a0:a1]), rtol=1e-12)
        assert keep[e] == (ref <= gate[codes[e], a1 - a0])
    assert not keep[0] and keep[1]                       # 2 rows of size ~3 sigma vs 1.0
    z2, H2, R2, b2 = select_events(z, H, R, blocks, keep)
    rows = np.concatenate([np.arange(a0, a1) for e, (a0, a1)
                           in enumerate(zip(blocks[:-1], blocks[1:])) if keep[e]])
    np.testing.assert_array_equal(z2, z[rows])
    np.testing.assert_array_equal(H2, H[rows])
    np.testing.assert_array_equal(R2, R[np.ix_(rows, rows)])
    assert list(np.diff(b2)) == [(a1 - a0) if keep[e] else 0
                                 for e, (a0, a1) in enumerate(zip(blocks[:-1], blocks[1:]))]
