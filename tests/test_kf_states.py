"""Error-state model: discretisation vs scipy Van Loan, F vs numerical error propagation, and
every registered sensor's compiled measurement model (the one the filter runs) against the exact
measurement functions perturbed with the feedback operator."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg

from navlab.core import errorstate as es
from navlab.core.errorstate import yaw_pitch_north
from navlab.estimator import dynamics as dyn
from navlab.estimator.blocks import LIN_N, coupling_functions
from navlab.estimator.layout import StateLayout
from navlab.estimator.naveq import NavArrays
from navlab.estimator.records import Events, Models
from navlab.estimator.update import stack_measurements
from navlab.sensors import registry
from navlab.sensors.context import MAX_PARAMS, MAX_VALUES

ALL = ("posm", "depthm", "DVL", "cmps")


def _build_F_Q(lay, R_EL, z, R_LB, v_L, f_L, pd_g, pd_a, b_std, b_T, F, Q):
    """F and Q of the state blocks at the linearisation point (estimator.dynamics.build_F_Q)."""
    lin = np.zeros(LIN_N)
    lin[0:9] = R_EL.ravel()
    lin[9] = z
    lin[10:19] = R_LB.ravel()
    lin[19:22] = v_L
    lin[22:25] = f_L
    kinds, offs, par = lay.coupling_tables({"nav": np.concatenate([pd_g, pd_a])})
    dyn.build_F_Q(lin, coupling_functions(), kinds, offs, par, lay.n_nav, b_std, b_T, F, Q)


def _stack(lay, meas, c, x, b, relin, std_zupt=0.01):
    """update.stack_measurements (the filter's kernel, every sensor's compiled model) for
    [(sensor, values, std_w), ...] at the computed state c."""
    ms = registry.measurements()
    code_of = {m.name: i for i, m in enumerate(ms)}
    codes = np.array([code_of[s] for s, _, _ in meas], dtype=np.int64)
    vals = np.zeros((len(meas), MAX_VALUES))
    sw = np.zeros((len(meas), MAX_VALUES))
    for i, (_, v, w) in enumerate(meas):
        if v is not None:
            vals[i, :np.size(v)] = np.ravel(v)
            sw[i, :np.size(w)] = np.ravel(w)
    params = np.zeros((len(ms), MAX_PARAMS))
    params[code_of["ZUPT"], 0] = std_zupt
    offsets = lay.offsets_table(ms)
    dims = np.array([m.dim for m in ms], dtype=np.int64)
    models = tuple(m.compiled_model() for m in ms)
    E = len(meas)
    ev = Events(codes, vals, sw, np.zeros((E, 3)), np.zeros((E, 3)))
    mdl = Models(params, offsets, dims, np.zeros(len(ms), dtype=np.int64),
                 np.zeros(len(ms), dtype=np.bool_), np.full(len(ms), np.nan),
                 np.full((len(ms), 4), np.inf))
    nav = NavArrays(np.ascontiguousarray(c.R_EL), np.ascontiguousarray(c.z, dtype=float),
                    np.ascontiguousarray(c.R_LB), np.ascontiguousarray(c.v_EB_L), np.zeros(3),
                    np.zeros(3))
    return stack_measurements(models, ev, 0, E, mdl, nav, np.zeros(3), x, b, lay.n_nav, relin)


def _measurement(sensor, lay, state, b, vals=None, std_w=None, std_zupt=0.01):
    """``(z, H, R)`` of one measurement at the computed state (relin off)."""
    d = registry.get(sensor).dim
    w = np.ones(d) if std_w is None else std_w
    zv, H, R, _ = _stack(lay, [(sensor, vals, w)], state, np.zeros(lay.n), b, False, std_zupt)
    return zv, H, R


def _R_EL(lat, lon, wa):
    # R_EL = R_EN Rz(wa) with NavLab axes (reference section 2), written out independently
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    n = np.array([sl, cl * so, -cl * co])
    Ny = np.array([0.0, co, so])        # unit(e1 x n)
    Nz = -n
    Nx = np.cross(Ny, Nz)
    R_EN = np.column_stack([Nx, Ny, Nz])
    c, s = np.cos(wa), np.sin(wa)
    return R_EN @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _zyx(y, p, r):
    cz, sz, cy, sy, cx, sx = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    return np.array([[cz * cy, -sz * cx + cz * sy * sx, sz * sx + cz * sy * cx],
                     [sz * cy, cz * cx + sz * sy * sx, -cz * sx + sz * sy * cx],
                     [-sy, cy * sx, cy * cx]])


def _state(lat=0.9, lon=0.3, wa=0.4, z=120.0, rpy=(0.1, -0.2, 2.0), v_B=(2.0, 0.3, -0.1)):
    R_EL = _R_EL(lat, lon, wa)
    c, s = np.cos(wa), np.sin(wa)
    R_NL = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    R_LB = R_NL.T @ _zyx(rpy[2], rpy[1], rpy[0])
    v_L = R_LB @ np.array(v_B)
    return SimpleNamespace(R_EL=R_EL, z=np.array([z]), R_LB=R_LB, v_EB_L=v_L)


def _van_loan(F, Q, dt):
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -F * dt
    M[:n, n:] = Q * dt
    M[n:, n:] = F.T * dt
    E = scipy.linalg.expm(M)
    Phi = E[n:, n:].T
    return Phi, Phi @ E[:n, n:]


@pytest.mark.parametrize("dt", [0.01, 0.5, 1.0, 7.0])
def test_discretize_equals_van_loan(dt):
    lay = StateLayout.for_sensors(ALL)
    assert lay.n == 22
    s = _state()
    F = np.zeros((22, 22))
    Q = np.zeros((22, 22))
    nb = 22 - 9
    _build_F_Q(lay, s.R_EL, s.z[0], s.R_LB, s.v_EB_L, s.R_LB @ np.array([0.3, -0.2, -9.7]),
               np.full(3, 2.91e-5), np.full(3, 9.81e-5), np.linspace(1e-5, 2.0, nb),
               np.linspace(60, 900, nb), F, Q)
    Phi = np.zeros((22, 22))
    Qd = np.zeros((22, 22))
    dyn.discretize(F, Q, dt, Phi, Qd)
    Phi_r, Qd_r = _van_loan(F, Q, dt)
    assert np.abs(Phi - Phi_r).max() <= 1e-11 * np.abs(Phi_r).max()
    # compare each element relative to the geometric mean of its diagonal entries
    scale = np.sqrt(np.outer(np.diag(Qd_r), np.diag(Qd_r)))
    assert np.abs(Qd - Qd_r).max() / scale.max() < 1e-10
    assert np.all(np.abs(Qd - Qd_r) <= 1e-6 * scale + 1e-300)
    # Markov states exact (reference section 5): a = exp(-dt/T), q = std^2 (1 - a^2)
    k = 21
    a = np.exp(-dt / 900.0)
    assert Phi[k, k] == pytest.approx(a, rel=1e-13)
    assert Qd[k, k] == pytest.approx(2.0 ** 2 * (1 - a * a), rel=1e-11)


def test_F_matches_numerical_error_propagation():
    """Propagate a true and a computed state with the exact (continuous) E-frame mechanisation
    for a short time with a small initial error; the error growth matches Phi dx0."""
    from navlab.core.kernels import normal_gravity_jit
    s = _state(z=50.0)
    f_B = np.array([0.2, -0.1, -9.81])
    omg_B = np.array([0.01, -0.02, 0.03])
    OM = np.array([7.292115e-5, 0, 0])

    def p_E(n, z):   # exact ECEF (Gade eq. 22), NavLab axes
        a, f = 6378137.0, 1 / 298.257223563
        b = a * (1 - f)
        den = np.sqrt(n[0] ** 2 + (n[1] ** 2 + n[2] ** 2) / (1 - f) ** 2)
        return b / den * np.array([n[0], n[1] / (1 - f) ** 2, n[2] / (1 - f) ** 2]) - n * z

    def deriv(R_EB, p, v_E, R_EL, z):
        n = -R_EL[:, 2]
        g = R_EL @ np.array([0, 0, normal_gravity_jit(n[0] ** 2, z)])
        S = lambda w: np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        dR = R_EB @ S(omg_B) - S(OM) @ R_EB
        dv = R_EB @ f_B + g - 2 * np.cross(OM, v_E)
        return dR, v_E, dv

    def run(R_EL, z, R_LB, v_L, T=2.0, h=1e-3):
        # integrate in E with RK-free small steps: position via ECEF, then back to (R_EL, z)
        R_EB = R_EL @ R_LB
        p = p_E(-R_EL[:, 2], z)
        v_E = R_EL @ v_L
        from navlab.core.kernels import expm_skew_jit
        f_L_int = np.zeros(3)          # time integrals of R_LB(t) f_B and R_LB(t) (midpoint)
        R_LB_int = np.zeros((3, 3))
        for _ in range(int(round(T / h))):
            # midpoint integration
            dR, dp_, dv = deriv(R_EB, p, v_E, R_EL, z)
            R_EB_m = R_EB + 0.5 * h * dR
            v_m = v_E + 0.5 * h * dv
            R_LB_int += h * (R_EL.T @ R_EB_m)
            f_L_int += h * (R_EL.T @ R_EB_m @ f_B)
            _, _, dv2 = deriv(R_EB_m, p, v_m, R_EL, z)
            Rw = np.zeros((3, 3))
            expm_skew_jit(omg_B * h, Rw)
            Ro = np.zeros((3, 3))
            expm_skew_jit(-OM * h, Ro)
            R_EB = Ro @ R_EB @ Rw
            p = p + h * v_m
            v_E = v_E + h * dv2
            # keep R_EL/z consistent with p (for gravity): small-step update via n-vector
            n_new, z = _p2n(p)
            R_EL = _reorient(R_EL, n_new)
        return R_EB, p, v_E, R_EL, z, f_L_int / T, R_LB_int / T

    dx0 = np.zeros(22)
    dx0[:9] = [3.0, -2.0, 0.5, 0.05, -0.03, 0.02, 1e-3, -2e-3, 3e-3]
    tru = [a.copy() for a in (s.R_EL, s.z, s.R_LB, s.v_EB_L)]
    es.apply_error_jit(tru[0], tru[1], tru[2], tru[3], dx0)
    T = 2.0
    Rc = run(s.R_EL, s.z[0], s.R_LB, s.v_EB_L, T)
    Rt = run(tru[0], tru[1][0], tru[2], tru[3], T)
    # true error at T in the error-state definitions
    R_LB_c = Rc[3].T @ Rc[0]
    v_L_c = Rc[3].T @ Rc[2]
    err = es.nav_error_many(Rc[3][None], np.array([Rc[4]]), R_LB_c[None], v_L_c[None],
                            -Rt[3][:, 2][None], np.array([Rt[4]]), Rt[0][None], Rt[2][None])[0]
    lay = StateLayout.for_sensors(ALL)
    F = np.zeros((22, 22))
    Q = np.zeros((22, 22))
    # linearise at the time-average attitude and L-frame specific force of the computed run
    # (what the navigation kernel accumulates), the mean velocity
    f_L_avg, R_LB_avg = Rc[5], Rc[6]
    _build_F_Q(lay, s.R_EL, s.z[0], R_LB_avg, 0.5 * (s.v_EB_L + v_L_c), f_L_avg, np.zeros(3),
               np.zeros(3), np.ones(13), np.full(13, 1e20), F, Q)
    Phi = np.zeros((22, 22))
    Qd = np.zeros((22, 22))
    dyn.discretize(F, Q, T, Phi, Qd)
    pred = (Phi @ dx0)[:9]
    # first-order agreement: the residual is of second order in the errors
    assert np.abs(err[0:3] - pred[0:3]).max() < 2e-3, (err, pred)
    assert np.abs(err[3:6] - pred[3:6]).max() < 2e-4, (err, pred)
    assert np.abs(err[6:9] - pred[6:9]).max() < 2e-6, (err, pred)
    # and the error really changed (the test is not trivial)
    assert np.abs(err[3:6] - dx0[3:6]).max() > 0.01


def _p2n(p):
    # exact ECEF -> n-vector (Gade eq. 23, reference section 2)
    a, f = 6378137.0, 1 / 298.257223563
    e2 = 2 * f - f * f
    Ryz2 = p[1] ** 2 + p[2] ** 2
    pp = Ryz2 / a ** 2
    q = (1 - e2) / a ** 2 * p[0] ** 2
    r = (pp + q - e2 ** 2) / 6
    s = e2 ** 2 * pp * q / (4 * r ** 3)
    t = np.cbrt(1 + s + np.sqrt(s * (2 + s)))
    u = r * (1 + t + 1 / t)
    v = np.sqrt(u ** 2 + e2 ** 2 * q)
    w = e2 * (u + v - q) / (2 * v)
    k = np.sqrt(u + v + w ** 2) - w
    d = k * np.sqrt(Ryz2) / (k + e2)
    height = (k + e2 - 1) / k * np.sqrt(d ** 2 + p[0] ** 2)
    n = np.array([p[0], k / (k + e2) * p[1], k / (k + e2) * p[2]])
    return n / np.linalg.norm(n), -height


def _reorient(R_EL, n_new):
    # smallest rotation taking -R_EL[:,2] to n_new, applied to R_EL
    n_old = -R_EL[:, 2]
    ax = np.cross(n_old, n_new)
    s = np.linalg.norm(ax)
    if s < 1e-18:
        return R_EL
    ang = np.arctan2(s, n_old @ n_new)
    from navlab.core.kernels import expm_skew_jit
    Rr = np.zeros((3, 3))
    expm_skew_jit(ax / s * ang, Rr)
    return Rr @ R_EL


def _exact_meas(sensor, s):
    if sensor == "depthm":
        return np.array([s.z[0]])
    if sensor == "DVL":
        return s.R_LB.T @ s.v_EB_L
    if sensor == "cmps":
        return np.array([yaw_pitch_north(s.R_EL, s.R_LB)[0]])
    if sensor == "ZUPT":
        return -s.v_EB_L


@pytest.mark.parametrize("sensor", ["posm", "depthm", "DVL", "cmps", "ZUPT"])
@pytest.mark.parametrize("wa", [0.0, 0.7])
def test_measurement_H_against_exact_functions(sensor, wa):
    lay = StateLayout.for_sensors(ALL)
    s = _state(wa=wa)
    rng = np.random.default_rng(3)
    b = np.zeros(22)
    for trial in range(4):
        dx0 = np.zeros(22)
        dx0[:9] = rng.normal(size=9) * np.array([1, 1, 1, .1, .1, .1, 1e-3, 1e-3, 1e-3])
        res = []
        for scale_dx in (1.0, 0.1):
            dx = dx0 * scale_dx
            t = SimpleNamespace(R_EL=s.R_EL.copy(), z=s.z.copy(), R_LB=s.R_LB.copy(),
                                v_EB_L=s.v_EB_L.copy())
            es.apply_error_jit(t.R_EL, t.z, t.R_LB, t.v_EB_L, dx)
            # a measurement of the true state (no noise, no bias) gives z ~= H dx
            d = registry.get(sensor).dim
            if sensor == "posm":
                vals = (-t.R_EL[:, 2])[None]
            elif sensor == "ZUPT":
                vals = None
            else:
                vals = _exact_meas(sensor, t)[None]
                if sensor == "cmps":
                    vals = np.mod(vals, 2 * np.pi)
            z, H, R = _measurement(sensor, lay, s, b, None if vals is None else vals[0])
            if sensor == "ZUPT":
                # ZUPT: z = -v_c is the innovation of a zero velocity; H dx = dv
                assert np.allclose(H @ dx, dx[3:6])
                break
            lin = H @ dx
            res.append((np.abs(z - lin).max(), np.abs(lin).max()))
        if sensor == "ZUPT":
            continue
        (r1, l1), (r2, l2) = res
        # first order: relative residual small, and second order (falls ~100x for dx/10)
        assert r1 < 5e-3 * l1, (sensor, res)
        assert r2 < r1 / 30 + 1e-8, (sensor, res)  # 1e-8: round-off of n-vectors in metres
        # the bias columns: a bias in the measurement adds to z
        o = lay.offset(sensor)
        assert np.allclose(H[:, o:o + d], np.eye(d))


def test_left_jacobian_so3_against_finite_differences():
    """``exp([phi + d]x) = exp([J d]x) exp([phi]x)`` to first order in d (J = left Jacobian):
    the residual falls with d^2."""
    from scipy.spatial.transform import Rotation
    phi = np.array([0.01, -0.02, 0.035])
    J = np.zeros((3, 3))
    es.left_jacobian_so3_jit(phi, J)
    rng = np.random.default_rng(5)
    for eps in (1e-4, 1e-5):
        d = rng.normal(size=3) * eps
        lhs = Rotation.from_rotvec(phi + d) * Rotation.from_rotvec(phi).inv()
        r = np.abs(lhs.as_rotvec() - J @ d).max()
        assert r < 0.1 * eps ** 2 * 100, (eps, r)
    assert np.abs(J - np.eye(3)).max() > 0.01           # not trivially the identity here


def test_stack_of_several_equals_each_alone():
    """All measurements of a step in one call give, block by block, exactly the z, H, R of each
    measurement evaluated alone (the blocks the H tests above check), and R is diagonal."""
    lay = StateLayout.for_sensors(ALL)
    s = _state(wa=0.7)
    rng = np.random.default_rng(2)
    b = rng.normal(size=22) * 1e-3
    t = SimpleNamespace(R_EL=s.R_EL.copy(), z=s.z.copy(), R_LB=s.R_LB.copy(),
                        v_EB_L=s.v_EB_L.copy())
    es.apply_error_jit(t.R_EL, t.z, t.R_LB, t.v_EB_L, rng.normal(size=9) * 1e-2)
    meas = [("posm", -t.R_EL[:, 2], [1.5, 1.2]), ("depthm", [t.z[0] + 0.1], [0.02]),
            ("DVL", _exact_meas("DVL", t), [6e-3, 5e-3, 4e-3]),
            ("cmps", np.mod(_exact_meas("cmps", t), 2 * np.pi), [1e-4]), ("ZUPT", None, None)]
    zv, H, R, blocks = _stack(lay, meas, s, np.zeros(22), b, False, 0.02)
    for i, (sensor, v, w) in enumerate(meas):
        z1, H1, R1 = _measurement(sensor, lay, s, b, v, None if w is None else np.asarray(w),
                                  0.02)
        sl = slice(blocks[i], blocks[i + 1])
        np.testing.assert_allclose(zv[sl], z1, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(H[sl], H1)
        np.testing.assert_array_equal(R[sl, sl], R1)
    assert np.count_nonzero(R - np.diag(np.diag(R))) == 0


@pytest.mark.parametrize("sensor", ["posm", "depthm", "DVL", "cmps"])
def test_relinearized_measurement_at_the_corrected_state(sensor):
    """Delayed reset (x nonzero between resets, docs/estimator.md section 4): z and H evaluated
    at the computed state c corrected by x.  For a noise-free measurement of the state
    ``c (+) (x + d)`` with the biases ``b + x_b + d_b``, the innovation ``z - H x`` equals
    ``H d`` to second order in d, with x as large as before the first reset (2 m, 0.1 m/s,
    2 deg).  Without the composition Jacobian (H of c (+) x alone) the attitude columns are
    wrong to first order (|x_eps| / 2 ~ 2 %): checked for the DVL and the compass."""
    lay = StateLayout.for_sensors(ALL)
    s = _state(wa=0.7)
    c = SimpleNamespace(R_EL=s.R_EL, z=s.z, R_LB=s.R_LB, v_EB_L=s.v_EB_L,
                        dtheta_l=np.zeros(3), dv_l=np.zeros(3))
    o = lay.offset(sensor)
    dm = registry.get(sensor).dim
    rng = np.random.default_rng(8)
    x = np.zeros(22)
    x[:9] = [2.0, -1.5, 0.3, 0.1, -0.05, 0.02, 0.004, -0.003, 0.035]
    x[9:] = rng.normal(size=13) * 1e-3          # the bias part, as after a first update pass
    b = rng.normal(size=22) * 1e-3              # current bias estimates (entries 9.. used)
    d0 = np.zeros(22)
    d0[:9] = rng.normal(size=9) * np.array([1, 1, 1, .1, .1, .1, 1e-3, 1e-3, 1e-3])
    d0[9:] = rng.normal(size=13) * 1e-3
    if sensor == "posm":                        # an n-vector measurement: posm bias zero
        x[o:o + 2] = b[o:o + 2] = d0[o:o + 2] = 0.0
    def innovation(d):
        t = SimpleNamespace(R_EL=c.R_EL.copy(), z=c.z.copy(), R_LB=c.R_LB.copy(),
                            v_EB_L=c.v_EB_L.copy())
        es.apply_error_jit(t.R_EL, t.z, t.R_LB, t.v_EB_L, x + d)
        if sensor == "posm":
            vals = -t.R_EL[:, 2]
        else:
            vals = _exact_meas(sensor, t) + (b + x + d)[o:o + dm]
        zv, H, R, _ = _stack(lay, [(sensor, vals, np.ones(dm))], c, x, b, True)
        return zv - H @ x, H

    res = []
    for scale in (1.0, 0.1):
        nu, H = innovation(d0 * scale)
        res.append((np.abs(nu - H @ (d0 * scale)).max(), np.abs(H @ (d0 * scale)).max()))
    (r1, l1), (r2, l2) = res
    assert r1 < 5e-3 * l1, (sensor, res)
    assert r2 < r1 / 30 + 1e-8, (sensor, res)      # second order
    if sensor in ("DVL", "cmps"):                  # an attitude perturbation alone
        d = np.zeros(22)
        d[6:9] = [1e-4, -2e-4, 1.5e-4]
        nu, H = innovation(d)
        J = np.zeros((3, 3))
        es.left_jacobian_so3_jit(x[6:9].copy(), J)
        H0 = H.copy()
        H0[:, 6:9] = H[:, 6:9] @ np.linalg.inv(J)
        r, r0 = np.abs(nu - H @ d).max(), np.abs(nu - H0 @ d).max()
        assert r0 > 10 * r, (sensor, r, r0)
