"""The measurement update: all measurements of one KF step stacked and processed together.

:func:`stack_measurements` evaluates every measurement of the step with its own compiled model
(:mod:`navlab.sensors.context`; one per registered sensor, called through a tuple of compiled
functions) at the computed state corrected by the current error estimate, and
:func:`meas_update` applies the Joseph-form update with the Cholesky factor of S and records the
innovations, their predicted std and the standardized innovations of each measurement.
:func:`gate_events` is the innovation gate (:mod:`navlab.sensors.gating`): each event's
normalised innovation squared against its threshold, before the update; :func:`select_events`
keeps the rows of the accepted events.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab.core.errorstate import I_DV, I_EPS, apply_error_jit, left_jacobian_so3_jit
from navlab.core.linalg_jit import chol_solve_rows_jit, cholesky_lower_jit
from navlab.estimator.dynamics import sandwich
from navlab.sensors.context import NAV_N, NAV_OMG_B, NAV_R_EL, NAV_R_LB, NAV_V_L, NAV_Z

__all__ = ["stack_measurements", "gate_events", "select_events", "meas_update",
           "jacobian_change"]

jit = numba.njit(cache=True)


@jit
def stack_measurements(models, ev, e0, e1, mdl, nav, imu_ctx, x, b_hat, b_off, relin):
    """``(z, H, R, blocks)`` of the measurement events ``e0 .. e1-1`` of one KF step, stacked.

    models: the compiled model of each measurement code; ev
    (:class:`~navlab.estimator.records.Events`): the events' codes, measured values (SI) and
    white-noise std; mdl (:class:`~navlab.estimator.records.Models`): each code's parameters,
    the first state index of each block it reads (a row of the offsets table, -1 absent) and
    row count at most.  nav
    (:class:`~navlab.estimator.naveq.NavArrays`): the computed state ``R_EL``, ``z`` (1,) [m],
    ``R_LB``, ``v_EB_L`` [m/s]; imu_ctx: the IMU part of the context from
    :data:`~navlab.sensors.context.NAV_OMG_B` on (the mean body rate [rad/s], the gyro bias
    estimate used [rad/s], the interval [s]; a shorter array fills its first entries only); x (n,)
    the current error
    estimate; b_hat (n,) the bias estimates (from ``b_off``).  ``relin``: evaluate at
    ``c (+) x`` with the biases ``b_hat + x`` and return ``z + H x`` with H times the composition
    Jacobian (docs/estimator.md section 4), so that ``z - H x`` is the innovation there;
    otherwise at c (``z - H x`` the linearised innovation).  ``blocks`` (E+1,) are the row
    offsets of the events (a model that does not apply now writes no row).
    """
    codes = ev.code[e0:e1]
    vals = ev.vals[e0:e1]
    sw = ev.sw[e0:e1]
    params, offsets, dims = mdl.params, mdl.offsets, mdl.dims
    R_EL, z, R_LB, v_L = nav.R_EL, nav.z, nav.R_LB, nav.v_EB_L
    E = codes.shape[0]
    n = x.shape[0]
    mmax = 0
    for e in range(E):
        mmax += dims[codes[e]]
    zv = np.zeros(mmax)
    H = np.zeros((mmax, n))
    R = np.zeros((mmax, mmax))
    A = np.empty((3, 3))
    zc = np.empty(1)
    B = np.empty((3, 3))
    v = np.empty(3)
    b = np.empty(n)
    for i in range(3):
        for j in range(3):
            A[i, j] = R_EL[i, j]
            B[i, j] = R_LB[i, j]
        v[i] = v_L[i]
    zc[0] = z[0]
    for i in range(n):
        b[i] = b_hat[i]
    if relin:
        apply_error_jit(A, zc, B, v, x)
        for i in range(b_off, n):
            b[i] += x[i]
    ctx = np.zeros(NAV_N)
    for i in range(3):
        for j in range(3):
            ctx[NAV_R_EL + 3 * i + j] = A[i, j]
            ctx[NAV_R_LB + 3 * i + j] = B[i, j]
        ctx[NAV_V_L + i] = v[i]
    for i in range(min(imu_ctx.shape[0], NAV_N - NAV_OMG_B)):
        ctx[NAV_OMG_B + i] = imu_ctx[i]
    ctx[NAV_Z] = zc[0]
    blocks = np.zeros(E + 1, dtype=np.int64)
    r = 0
    for e in range(E):
        c = codes[e]
        r += models[c](ctx, vals[e], sw[e], params[c], offsets[c], b, zv, H, R, r)
        blocks[e + 1] = r
    m = r
    if m < mmax:
        zv, H, R = _first_rows(zv, H, R, np.int64(m))
    if relin:
        J = np.empty((3, 3))
        eps = np.empty(3)
        for i in range(3):
            eps[i] = x[I_EPS + i]
        left_jacobian_so3_jit(eps, J)
        for r in range(m):
            h0, h1, h2 = H[r, I_EPS], H[r, I_EPS + 1], H[r, I_EPS + 2]
            for j in range(3):
                H[r, I_EPS + j] = h0 * J[0, j] + h1 * J[1, j] + h2 * J[2, j]
        for r in range(m):
            s = 0.0
            for j in range(n):
                s += H[r, j] * x[j]
            zv[r] += s
    return zv, H, R, blocks


@jit
def _first_rows(zv, H, R, m):
    """Copies of the first ``m`` rows of ``zv`` (M,), ``H`` (M, n) and the leading m x m block
    of ``R`` (M, M)."""
    n = H.shape[1]
    z2 = np.empty(m)
    H2 = np.empty((m, n))
    R2 = np.empty((m, m))
    for i in range(m):
        z2[i] = zv[i]
        for j in range(n):
            H2[i, j] = H[i, j]
        for j in range(m):
            R2[i, j] = R[i, j]
    return z2, H2, R2


@jit
def _innovation_cov(H, HP, R, a0, m):
    """``(S, L)``: ``S = H P H^T + R`` of the rows ``a0 .. a0+m-1`` of H and R, ``HP`` (m, n)
    those rows of H times P; symmetrised; ``L`` its lower Cholesky factor, all NaN when S is not
    positive definite (the update then makes the state NaN and the filter stops with an error
    naming the step and its measurements, :func:`navlab.estimator.kalman.run_filter`; the
    innovation gate rejects such an event)."""
    n = H.shape[1]
    S = np.empty((m, m))
    for r in range(m):
        for q in range(m):
            s = R[a0 + r, a0 + q]
            for j in range(n):
                s += H[a0 + r, j] * HP[q, j]
            S[r, q] = s
    for r in range(m):
        for q in range(r + 1, m):
            v = 0.5 * (S[r, q] + S[q, r])
            S[r, q] = v
            S[q, r] = v
    L = np.zeros((m, m))
    if not cholesky_lower_jit(S, L, 0.0):
        _fill(L, np.nan)
    return S, L


@jit
def _fill(A, value):
    """Every entry of the 2-D array ``A`` set to ``value``."""
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            A[i, j] = value


@jit
def _standardize(L, nu, i0, out, o0):
    """``w = L^-1 nu[i0 : i0+m]`` by forward substitution into ``out[o0 : o0+m]``."""
    for r in range(L.shape[0]):
        s = nu[i0 + r]
        for q in range(r):
            s -= L[r, q] * out[o0 + q]
        out[o0 + r] = s / L[r, r]


@jit
def gate_events(x, P, z, H, R, blocks, codes, gate, keep, nu_out, std_out, sig_out, d2_out):
    """The innovation gate of the stacked events (rows ``blocks[e] .. blocks[e+1]-1`` of z, H, R;
    measurement codes ``codes`` (E,)): for each event with a finite threshold
    ``gate[code, rows]``, ``nu = z - H x``, ``S_e = H_e P H_e^T + R_e = L L^T``, the standardized
    innovation ``w = L^-1 nu`` and ``d2 = |w|^2``; ``keep[e]`` = ``d2 <= threshold`` (kept
    unchanged for events without a gate).  Fills ``nu_out``, ``std_out`` (w), ``sig_out``
    (``sqrt(S_rr)``) per row and ``d2_out`` (E,) per event (0 without a gate)."""
    n = P.shape[0]
    E = blocks.shape[0] - 1
    for e in range(E):
        a0, a1 = blocks[e], blocks[e + 1]
        m = a1 - a0
        d2_out[e] = 0.0
        if m == 0 or m >= gate.shape[1]:
            continue
        thr = gate[codes[e], m]
        if not thr < np.inf:
            continue
        nu = np.empty(m)
        HP = np.zeros((m, n))
        for r in range(m):
            s = z[a0 + r]
            for j in range(n):
                h = H[a0 + r, j]
                if h != 0.0:
                    s -= h * x[j]
                    for c in range(n):
                        HP[r, c] += h * P[c, j]
            nu[r] = s
        S, L = _innovation_cov(H, HP, R, np.int64(a0), np.int64(m))
        _standardize(L, nu, np.int64(0), std_out, np.int64(a0))
        d2 = 0.0
        for r in range(m):
            w = std_out[a0 + r]
            nu_out[a0 + r] = nu[r]
            sig_out[a0 + r] = math.sqrt(S[r, r])
            d2 += w * w
        d2_out[e] = d2
        keep[e] = d2 <= thr


@jit
def select_events(z, H, R, blocks, keep):
    """``(z, H, R, blocks)`` with only the rows of the events with ``keep[e]``; a dropped event's
    block is empty (the per-event offsets stay aligned with the events)."""
    E = blocks.shape[0] - 1
    m = 0
    for e in range(E):
        if keep[e]:
            m += blocks[e + 1] - blocks[e]
    if m == z.shape[0]:
        return z, H, R, blocks
    rows = np.empty(m, dtype=np.int64)
    nb = np.zeros(E + 1, dtype=np.int64)
    r = 0
    for e in range(E):
        if keep[e]:
            for a in range(blocks[e], blocks[e + 1]):
                rows[r] = a
                r += 1
        nb[e + 1] = r
    n = H.shape[1]
    z2 = np.empty(m)
    H2 = np.empty((m, n))
    R2 = np.empty((m, m))
    for i in range(m):
        z2[i] = z[rows[i]]
        for j in range(n):
            H2[i, j] = H[rows[i], j]
        for q in range(m):
            R2[i, q] = R[rows[i], rows[q]]
    return z2, H2, R2, nb


@jit
def meas_update(x, P_in, P_out, z, H, R, blocks, delta, nu_out, nu_std_out, nu_sig_out):
    """Joseph-form update with all stacked measurements; returns the step's term of the
    negative log-likelihood (the prediction-error decomposition, docs/tuning.md)
    ``0.5 (ln det S + nu^T S^-1 nu + m ln 2 pi)`` (NaN when S is not positive definite), fills:
    P_out, x (updated in place), delta = K nu, nu_out = z - H x_prior, nu_std_out = per-sensor
    standardized innovations ``L_s^-1 nu_s`` (L_s Cholesky of that sensor's block of S; blocks
    holds the row offsets of the sensors, len = n_sensors + 1; an empty block is skipped),
    nu_sig_out = the innovations' predicted std ``sqrt(S_rr)`` (the measurement's unit).

    ``S = H P H^T + R`` (symmetrised) ``= L L^T``; ``K^T = L^-T L^-1 (P H^T)^T`` by forward and
    back substitution; ``P+ = (I - K H) P (I - K H)^T + K R K^T`` (symmetrised).  Explicit loops
    (m is a few rows), the zeros of H skipped; the n x n sandwich skips the zeros of
    ``I - K H`` (:func:`navlab.estimator.dynamics.sandwich`)."""
    n = P_in.shape[0]
    m = z.shape[0]
    nu = np.empty(m)
    for r in range(m):
        s = z[r]
        for j in range(n):
            s -= H[r, j] * x[j]
        nu[r] = s
    HP = np.zeros((m, n))                   # H P = (P H^T)^T (P symmetric up to round-off:
    for r in range(m):                      # computed as rows of H times P, as P_in @ H.T would
        for j in range(n):                  # give for the transposed product)
            h = H[r, j]
            if h != 0.0:
                for c in range(n):
                    HP[r, c] += h * P_in[c, j]
    S, L = _innovation_cov(H, HP, R, np.int64(0), np.int64(m))
    Kt = np.empty((m, n))                   # K^T = S^-1 H P: (L L^T) K^T = HP, rows in place
    for r in range(m):
        for c in range(n):
            Kt[r, c] = HP[r, c]
    chol_solve_rows_jit(L, Kt)
    for i in range(n):
        s = 0.0
        for r in range(m):
            s += Kt[r, i] * nu[r]
        x[i] += s
        delta[i] = s
    IKH = np.zeros((n, n))                  # I - K H
    for i in range(n):
        IKH[i, i] = 1.0
        for r in range(m):
            k = Kt[r, i]
            for j in range(n):
                IKH[i, j] -= k * H[r, j]
    tmp = np.empty((n, n))
    sandwich(IKH, P_in, P_out, tmp)
    RK = np.zeros((m, n))                   # R K^T, then K R K^T = sum_r K[:, r] (R K^T)[r, :]
    for r in range(m):
        for q in range(m):
            rq = R[r, q]
            if rq != 0.0:
                for c in range(n):
                    RK[r, c] += rq * Kt[q, c]
    KRK = np.zeros((n, n))
    for i in range(n):
        for r in range(m):
            k = Kt[r, i]
            for c in range(n):
                KRK[i, c] += k * RK[r, c]
    for i in range(n):
        for j in range(n):
            P_out[i, j] += 0.5 * (KRK[i, j] + KRK[j, i])
    for r in range(m):
        nu_out[r] = nu[r]
        nu_sig_out[r] = math.sqrt(S[r, r])
    for b in range(blocks.shape[0] - 1):
        a0, a1 = blocks[b], blocks[b + 1]
        mb = a1 - a0
        if mb == 0:
            continue
        Sb = np.empty((mb, mb))
        for r in range(mb):
            for q in range(mb):
                Sb[r, q] = S[a0 + r, a0 + q]
        Lb = np.zeros((mb, mb))
        if not cholesky_lower_jit(Sb, Lb, 0.0):
            _fill(Lb, np.nan)
        _standardize(Lb, nu, np.int64(a0), nu_std_out, np.int64(a0))           # L_s w = nu_s
    w = np.empty(m)                         # the whole step's L w = nu: nu^T S^-1 nu = |w|^2
    _standardize(L, nu, np.int64(0), w, np.int64(0))
    nll = m * math.log(2.0 * math.pi)
    for r in range(m):
        nll += 2.0 * math.log(L[r, r]) + w[r] * w[r]
    return 0.5 * nll


@jit
def jacobian_change(x_new, x_lin, v_L):
    """Relative change of the measurement Jacobians when the linearisation point moves from
    ``c (+) x_lin`` to ``c (+) x_new``: the attitude columns (DVL, compass) rotate by the
    attitude change [rad], the DVL's attitude columns ``R_BL [v_L]x`` change by the velocity
    change over the speed (at least 0.1 m/s); the position terms (transport rate, tan(lat)
    over the Earth radius) are ~1e-7 per metre and are left out.

    Why a threshold of 1e-3 suffices: a relative Jacobian error eta leaks eta times the std of
    the loosest error combination (yaw times speed, ~0.03 m/s for the guide's DVL) into the
    measured one, 3e-5 m/s against the DVL's 6e-3 m/s noise."""
    de = 0.0
    dv = 0.0
    for i in range(3):
        de = max(de, abs(x_new[I_EPS + i] - x_lin[I_EPS + i]))
        dv = max(dv, abs(x_new[I_DV + i] - x_lin[I_DV + i]))
    speed = math.sqrt(v_L[0] * v_L[0] + v_L[1] * v_L[1] + v_L[2] * v_L[2])
    return max(de, dv / max(speed, 0.1))
