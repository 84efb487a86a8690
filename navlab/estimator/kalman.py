"""Error-state Kalman filter with feedback (guide 2.5, Figure 2.3).

The navigation equations (naveq.propagate) integrate the IMU between KF steps; at each KF step the
error covariance is propagated with the exact discretisation of the error dynamics
(:func:`navlab.estimator.states.discretize`), every measurement mapped to this step is processed
together (Joseph form, Cholesky of S), the sensor-bias estimates are fed back at once (the IMU
biases correct the next IMU block) and the navigation error estimate is fed back into the
navigation equations every ``n_reset`` KF steps.

Linearisation (docs/estimator.md section 4): F uses the L-frame specific force and attitude
integrated over the interval by the navigation kernel.  Between resets the error estimate x is
not zero, so each measurement is evaluated at the computed state corrected by x (innovation
``y - h(c (+) x)``, H there times the composition Jacobian), as an extended filter with
delayed reset must; all measurements of a step in one compiled kernel
(:func:`navlab.estimator.measurements.stack_measurements_jit`).  The update is iterated once
when the first pass moved the linearisation point enough to change H by more than
``iterate_tol`` (z and H again at the first pass's posterior, the update redone from the prior:
an iterated EKF): with the guide's 2 deg initial yaw std a single pass is over-confident in the
yaw / compass-bias split (Monte Carlo, tests/test_est_montecarlo.py::test_guide_initial_yaw_2_deg).

KF step times are IMU sample times: each measurement is processed at the IMU sample time nearest
its own time (timing error at most half an IMU step); a KF step without measurement is inserted
when no measurement arrives for longer than ``max_KF_interval_s``.  ZUPT: inside each interval of
ZUPT_intervals.txt a zero-velocity measurement is processed at every KF step, and KF steps are
added at ``zupt_rate_hz`` (1 Hz) so a ZUPT is applied at least that often.

Storage for the smoother (reference section 6): P-, P+ and Phi per KF step in preallocated float64
arrays, memory-mapped temporary files when larger than ``memmap_limit_bytes``.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.estimator import naveq
from navlab.estimator.naveq import N_SUMS, _nav_kernel
from navlab.core.kernels import chol_solve_rows_jit, cholesky_lower_jit
from navlab.estimator.measurements import (DIMS, gather_events, jacobian_change,
                                           stack_measurements_jit)
from navlab.estimator.states import (StateLayout, apply_error_jit, build_F_Q, discretize,
                                     sandwich)

jit = numba.njit(cache=True)


@dataclass
class FilterOptions:
    """KF options (estimator.ini keys in brackets)."""
    n_reset: int = 1                    # [n_of_k_KF_per_reset]
    max_KF_interval_s: float = 1.0      # [max_KF_interval_s]
    std_w_ZUPT: float = 0.01            # [std_w_ZUPT] m/s
    zupt_rate_hz: float = 1.0
    zupt_intervals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    memmap_limit_bytes: float = 300e6
    keep_history: bool = True           # store P-, P+, Phi for the smoother
    relinearize: bool = True            # z, H at the computed state corrected by x (module doc)
    n_iter: int = 2                     # at most this many update passes (1: extended KF)
    iterate_tol: float = 1e-3           # another pass only if the last one changed H by more
                                        # (relative, measurements.jacobian_change)


@dataclass
class Schedule:
    """KF steps: ``pos`` (N,) IMU index of each step (-1 = before the first sample), ``t`` (N,)
    times [s]; events sorted by step: ``ev_step``, ``ev_sensor`` (index into ``sensors``),
    ``ev_row``; ``ev_ptr`` (N+1,) CSR offsets; ``ignored`` per sensor (outside the interval)."""
    pos: np.ndarray
    t: np.ndarray
    sensors: tuple
    ev_step: np.ndarray
    ev_sensor: np.ndarray
    ev_row: np.ndarray
    ev_ptr: np.ndarray
    ignored: dict


@dataclass
class FilterResult:
    """Everything recorded per KF step (N steps); see docs/results.md for the saved names."""
    layout: StateLayout
    schedule: Schedule
    R_EL_u: np.ndarray
    z_u: np.ndarray
    R_LB_u: np.ndarray
    v_L_u: np.ndarray
    b_u: np.ndarray          # (N, n-9) bias estimates after the update
    R_EL_c: np.ndarray       # naveq solution at the step (before the reset)
    z_c: np.ndarray
    R_LB_c: np.ndarray
    v_L_c: np.ndarray
    P_u: np.ndarray          # (N, n, n) posterior covariance
    P_p: np.ndarray          # (N, n, n) prior covariance (P_p[0] = P0)
    Phi: np.ndarray          # (N, n, n) transition from step k-1 to k (Phi[0] = I)
    Delta: np.ndarray        # (N, n) update correction K nu at each step
    n_meas: np.ndarray       # (N,) number of measurements (scalar rows count once per sensor)
    no_meas: np.ndarray      # (N,) bool: propagated without any measurement
    innov: dict              # sensor -> (t (M,), innovation (M, d), standardized (M, d))
    bias_std_model: np.ndarray  # (N, n-9) bias model std used in the interval ending at the step
    bias_T_model: np.ndarray
    temp_files: list = field(default_factory=list)

    def close(self):
        """Delete memory-mapped temporary files, if any (the history arrays then go too)."""
        if not self.temp_files:
            return
        for name in ("P_u", "P_p", "Phi"):
            setattr(self, name, None)
        for p in self.temp_files:
            try:
                os.unlink(p)
            except OSError:
                pass
        self.temp_files = []


def _nearest(cand_t, t):
    """Index of the nearest candidate time (cand_t increasing) for each t."""
    j = np.searchsorted(cand_t, t)
    j = np.clip(j, 1, len(cand_t) - 1)
    left = cand_t[j - 1]
    right = cand_t[j]
    return np.where(np.abs(t - left) <= np.abs(right - t), j - 1, j)


def make_schedule(imu_tv, k_start, k_stop, t_start, series: dict, opts: FilterOptions) -> Schedule:
    """KF steps and the measurement events of each (module docstring).

    imu_tv (N_imu,) s; the state is valid at t_start (IMU index k_start, -1 before the first
    sample); samples k_start+1 .. k_stop are used.  series: sensor -> SensorSeries.
    """
    cand_pos = np.arange(k_start, k_stop + 1)
    cand_t = np.concatenate([[t_start], imu_tv[k_start + 1:k_stop + 1]])
    h = float(np.median(np.diff(imu_tv))) if len(imu_tv) > 1 else 1.0
    lo, hi = cand_t[0] - 0.5 * h, cand_t[-1] + 0.5 * h
    sensors = tuple(series)
    ev_cand, ev_sensor, ev_row, ignored = [], [], [], {}
    for i, s in enumerate(sensors):
        t = series[s].tv
        ok = (t >= lo) & (t <= hi)
        ignored[s] = int((~ok).sum())
        rows = np.flatnonzero(ok)
        ev_cand.append(_nearest(cand_t, t[rows]))
        ev_sensor.append(np.full(rows.size, i))
        ev_row.append(rows)
    steps = [c for c in ev_cand]
    zi = np.asarray(opts.zupt_intervals, dtype=float).reshape(-1, 2)
    for t0, t1 in zi:
        tz = np.arange(t0, t1 + 1e-9, 1.0 / opts.zupt_rate_hz)
        tz = tz[(tz >= lo) & (tz <= hi)]
        if tz.size:
            steps.append(_nearest(cand_t, tz))
    steps.append(np.array([0]))
    sel = np.unique(np.concatenate(steps)) if steps else np.array([0])
    # fill gaps longer than max_KF_interval_s (also from the last step to the end)
    tmax = float(opts.max_KF_interval_s)
    sel_t = cand_t[sel]
    has_end = sel[-1] == cand_t.size - 1
    targets = np.concatenate([sel_t, [] if has_end else [cand_t[-1]]])
    extra = []
    for i in range(targets.size - 1):
        a, b = targets[i], targets[i + 1]
        gap = b - a
        if gap > tmax * (1 + 1e-9):
            m = int(math.ceil(gap / tmax - 1e-9))
            last = m + 1 if (i == targets.size - 2 and not has_end) else m
            extra.append(_nearest(cand_t, a + gap * np.arange(1, last) / m))
    if extra:
        sel = np.unique(np.concatenate([sel] + extra))
    pos = cand_pos[sel]
    t = cand_t[sel]
    # events -> steps
    if ev_cand:
        ec = np.concatenate(ev_cand)
        es = np.concatenate(ev_sensor).astype(np.int64)
        er = np.concatenate(ev_row).astype(np.int64)
    else:
        ec = es = er = np.zeros(0, dtype=np.int64)
    step_of = np.searchsorted(sel, ec)
    # ZUPT events: every step inside an interval
    zs = np.zeros(t.size, dtype=bool)
    for t0, t1 in zi:
        zs |= (t >= t0) & (t <= t1)
    zsteps = np.flatnonzero(zs)
    if zsteps.size:
        sensors = sensors + ("ZUPT",)
        step_of = np.concatenate([step_of, zsteps])
        es = np.concatenate([es, np.full(zsteps.size, len(sensors) - 1)])
        er = np.concatenate([er, np.zeros(zsteps.size, dtype=np.int64)])
    order = np.lexsort((er, es, step_of))
    step_of, es, er = step_of[order], es[order], er[order]
    ptr = np.searchsorted(step_of, np.arange(t.size + 1))
    return Schedule(pos, t, sensors, step_of, es, er, ptr, ignored)


def _alloc(shape, limit, temp_files):
    nbytes = 8 * int(np.prod(shape))
    if nbytes <= limit:
        return np.empty(shape)
    fd, path = tempfile.mkstemp(prefix="navlab_kf_", suffix=".dat")
    os.close(fd)
    temp_files.append(path)
    return np.memmap(path, dtype=np.float64, mode="w+", shape=shape)


@jit
def time_update(R_EL, z, R_LB_a, v_a, f_L_a, pd_g, pd_a, b_std, b_T, dt, x, P, Phi, P_p, b_hat,
                F, Q, Qd, tmp):
    """Covariance/error propagation over dt [s]: F, Q (:func:`states.build_F_Q`) at the block's
    time-average attitude ``R_LB_a``, mean velocity ``v_a`` [m/s, L] and time-average L-frame
    specific force ``f_L_a`` [m/s^2], position R_EL, z at the end; exact
    discretisation, ``x <- Phi x``, ``P_p = Phi P Phi^T + Qd``; the bias estimates decay with
    their Markov coefficient (``b_hat <- a b_hat``), consistent with the error-state model."""
    build_F_Q(R_EL, z, R_LB_a, v_a, f_L_a, pd_g, pd_a, 9, b_std, b_T, F, Q)
    n = P.shape[0]
    # the aiding-sensor bias states (15..n-1) are independent scalar Markov processes (no
    # coupling in F): exact scalar discretisation for them, the series for the 15 coupled states
    nc = 15
    Phi[:, :] = 0.0
    Qd[:, :] = 0.0
    Pc = np.empty((nc, nc))
    Qc = np.empty((nc, nc))
    discretize(F[:nc, :nc].copy(), Q[:nc, :nc].copy(), dt, Pc, Qc)
    Phi[:nc, :nc] = Pc
    Qd[:nc, :nc] = Qc
    for i in range(nc, n):
        f = F[i, i]
        a = math.exp(f * dt)
        Phi[i, i] = a
        Qd[i, i] = Q[i, i] * dt if f == 0.0 else Q[i, i] * (a * a - 1.0) / (2.0 * f)
    xn = Phi @ x
    x[:] = xn
    sandwich(Phi, P, P_p, tmp)
    for i in range(n):
        for j in range(n):
            P_p[i, j] += Qd[i, j]
    for i in range(9, n):
        b_hat[i] *= Phi[i, i]


@jit
def meas_update(x, P_in, P_out, z, H, R, blocks, delta, nu_out, nu_std_out):
    """Joseph-form update with all stacked measurements; returns nothing, fills:
    P_out, x (updated in place), delta = K nu, nu_out = z - H x_prior, nu_std_out = per-sensor
    standardized innovations ``L_s^-1 nu_s`` (L_s Cholesky of that sensor's block of S; blocks
    holds the row offsets of the sensors, len = n_sensors + 1).

    ``S = H P H^T + R`` (symmetrised) ``= L L^T``; ``K^T = L^-T L^-1 (P H^T)^T`` by forward and
    back substitution; ``P+ = (I - K H) P (I - K H)^T + K R K^T`` (symmetrised).  Explicit loops
    (m is a few rows), the zeros of H skipped; the n x n sandwich through BLAS."""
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
    S = np.empty((m, m))
    for r in range(m):
        for q in range(m):
            s = R[r, q]
            for j in range(n):
                s += H[r, j] * HP[q, j]
            S[r, q] = s
    for r in range(m):
        for q in range(r + 1, m):
            v = 0.5 * (S[r, q] + S[q, r])
            S[r, q] = v
            S[q, r] = v
    L = np.zeros((m, m))
    if not cholesky_lower_jit(S, L, 0.0):
        L[:, :] = np.linalg.cholesky(S)     # raises numpy's LinAlgError like before
    Kt = HP.copy()                          # K^T = S^-1 H P: (L L^T) K^T = HP, rows in place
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
    nu_out[:] = nu
    for b in range(blocks.shape[0] - 1):
        a0, a1 = blocks[b], blocks[b + 1]
        mb = a1 - a0
        Sb = S[a0:a1, a0:a1].copy()
        Lb = np.zeros((mb, mb))
        if not cholesky_lower_jit(Sb, Lb, 0.0):
            Lb[:, :] = np.linalg.cholesky(Sb)
        for r in range(mb):                 # L_s w = nu_s
            s = nu[a0 + r]
            for q in range(r):
                s -= Lb[r, q] * nu_std_out[a0 + q]
            nu_std_out[a0 + r] = s / Lb[r, r]


@jit
def _prior_step(s, R_EL, z, R_LB, v, dth_l, dv_l, dtheta, dv, tv, k0, k1, t_prev, t_now,
                pd_g, pd_a, b_std, b_T, x, P, Phi, Pp, b_hat, F, Q, Qd, tmp, keep, P_p_h, Phi_h,
                bstd_rec, bT_rec, R_EL_c, z_c, R_LB_c, v_c):
    """KF step s up to the measurements: for s > 0 the navigation equations over IMU samples
    k0..k1-1 (naveq's kernel, the bias estimates b_hat[9:15] subtracted) and the time update
    over ``t_now - t_prev`` [s] linearised at the block's time-average attitude, mean velocity
    and time-average specific force in L (both integrals accumulated per IMU sample by the
    kernel: ``sums[7:10]``, ``sums[10:19]``); for s = 0 ``Pp = P``, ``Phi = I``.  Then the
    records of step s: bias models, P-, Phi (when ``keep``) and the computed navigation state
    (``_c``)."""
    n = P.shape[0]
    if s == 0:
        Pp[:, :] = P
        for i in range(n):
            for j in range(n):
                Phi[i, j] = 1.0 if i == j else 0.0
    else:
        v0 = v.copy()
        sums = np.zeros(N_SUMS)
        _nav_kernel(R_EL, z, R_LB, v, dth_l, dv_l, dtheta, dv, tv, k0, k1, t_prev,
                    b_hat[9:12].copy(), b_hat[12:15].copy(), 0, np.empty((0, 3, 3)),
                    np.empty(0), np.empty((0, 3, 3)), np.empty((0, 3)), np.empty(0), sums)
        f_L = np.zeros(3)
        R_LB_a = np.zeros((3, 3))
        if sums[6] > 0:
            for i in range(3):
                f_L[i] = sums[7 + i] / sums[6]
                for j in range(3):
                    R_LB_a[i, j] = sums[10 + 3 * i + j] / sums[6]
        else:
            R_LB_a[:, :] = R_LB
        time_update(R_EL, z[0], R_LB_a, 0.5 * (v0 + v), f_L, pd_g, pd_a, b_std, b_T,
                    t_now - t_prev, x, P, Phi, Pp, b_hat, F, Q, Qd, tmp)
    bstd_rec[s] = b_std
    bT_rec[s] = b_T
    if keep:
        P_p_h[s] = Pp
        Phi_h[s] = Phi
    R_EL_c[s] = R_EL
    z_c[s] = z[0]
    R_LB_c[s] = R_LB
    v_c[s] = v


@jit
def _finish_step(s, x, P, b_hat, R_EL, z, R_LB, v, keep, P_u_h, b_u, R_EL_u, z_u, R_LB_u, v_u,
                 reset):
    """End of KF step s: bias feedback (``b_hat[9:] += x[9:]``, ``x[9:] = 0``), the records
    (P+ when ``keep``, biases, the corrected navigation state ``_u``) and, when ``reset``, the
    navigation feedback into the computed state (``x[:9] = 0``)."""
    n = x.shape[0]
    for i in range(9, n):
        b_hat[i] += x[i]
        x[i] = 0.0
    if keep:
        P_u_h[s] = P
    b_u[s] = b_hat[9:]
    R1 = R_EL.copy()
    z1 = z.copy()
    B1 = R_LB.copy()
    v1 = v.copy()
    apply_error_jit(R1, z1, B1, v1, x)
    R_EL_u[s] = R1
    z_u[s] = z1[0]
    R_LB_u[s] = B1
    v_u[s] = v1
    if reset:
        R_EL[:, :] = R1
        z[:] = z1
        R_LB[:, :] = B1
        v[:] = v1
        for i in range(9):
            x[i] = 0.0


def run_filter(imu_tv, dtheta, dv, k_start, k_stop, t_start, nav0, P0, layout: StateLayout,
               pd_gyro, pd_acc, bias_std, bias_T, series: dict, opts: FilterOptions,
               b0=None, progress=None) -> FilterResult:
    """Run the KF with feedback over IMU samples k_start+1 .. k_stop.

    imu_tv (N,), dtheta/dv (N,3): IMU data (naveq convention).  nav0: NavState valid at t_start.
    P0 (n, n) initial covariance.  pd_gyro/pd_acc (3,): white-noise power densities.
    bias_std/bias_T (n-9,): default (ini) bias model of every bias state.  series: aiding
    sensor -> SensorSeries (per-row models override the defaults).  b0: initial bias estimates
    (n-9,), zero by default.
    """
    n = layout.n
    nb = n - 9
    sch = make_schedule(imu_tv, k_start, k_stop, t_start, series, opts)
    N = sch.t.size
    temp = []
    lim = opts.memmap_limit_bytes / 3
    if opts.keep_history:
        P_u = _alloc((N, n, n), lim, temp)
        P_p = _alloc((N, n, n), lim, temp)
        Phi_h = _alloc((N, n, n), lim, temp)
    else:
        P_u = P_p = Phi_h = None
    Delta = np.zeros((N, n))
    rec = {k: np.empty((N, 3, 3)) for k in ("R_EL_u", "R_LB_u", "R_EL_c", "R_LB_c")}
    rec.update({k: np.empty((N, 3)) for k in ("v_L_u", "v_L_c")})
    rec.update({k: np.empty(N) for k in ("z_u", "z_c")})
    b_u = np.empty((N, nb))
    bstd_rec = np.empty((N, nb))
    bT_rec = np.empty((N, nb))
    n_meas = np.zeros(N, dtype=np.int64)
    no_meas = np.zeros(N, dtype=bool)
    # innovation storage per sensor
    counts = {s: 0 for s in sch.sensors}
    for i, s in enumerate(sch.sensors):
        counts[s] = int((sch.ev_sensor == i).sum())
    inn = {s: (np.empty(counts[s]), np.empty((counts[s], DIMS[s])), np.empty((counts[s], DIMS[s])))
           for s in sch.sensors}
    inn_i = {s: 0 for s in sch.sensors}

    state = nav0.copy()
    naveq.propagate(state, dtheta, dv, imu_tv, 0, 0, np.zeros(3), np.zeros(3))  # normalise arrays
    x = np.zeros(n)
    P = np.array(P0, dtype=float).copy()
    b_hat = np.zeros(n)
    if b0 is not None:
        b_hat[9:] = b0
    b_std = np.array(bias_std, dtype=float).copy()
    b_T = np.array(bias_T, dtype=float).copy()
    pd_g = np.asarray(pd_gyro, dtype=float)
    pd_a = np.asarray(pd_acc, dtype=float)
    F = np.zeros((n, n)); Q = np.zeros((n, n)); Qd = np.zeros((n, n)); tmp = np.zeros((n, n))
    Phi = np.eye(n)
    Pp = np.zeros((n, n))
    Pn = np.zeros((n, n))
    depth_ang = series["posm"].depth_dependent_angle if "posm" in series else None
    o_posm = layout.offset("posm") - 9
    dtheta = np.ascontiguousarray(dtheta, dtype=float)
    dv = np.ascontiguousarray(dv, dtype=float)
    imu_tv = np.ascontiguousarray(imu_tv, dtype=float)
    steps_since_reset = 0
    ev_code, ev_vals, ev_sw, ev_off = gather_events(sch, series, layout)
    relin = bool(opts.relinearize)
    keep = bool(opts.keep_history)
    dummy = np.zeros((1, n, n))
    P_u_h, P_p_h, Phi_hh = (P_u, P_p, Phi_h) if keep else (dummy, dummy, dummy)
    R_EL_c, z_c, R_LB_c, v_c = rec["R_EL_c"], rec["z_c"], rec["R_LB_c"], rec["v_L_c"]
    R_EL_u, z_u, R_LB_u, v_u = rec["R_EL_u"], rec["z_u"], rec["R_LB_u"], rec["v_L_u"]
    for s in range(N):
        e0, e1 = sch.ev_ptr[s], sch.ev_ptr[s + 1]
        # per-measurement bias models (guide 5.2.2) for the sensors measured at this step
        for e in range(e0, e1):
            sname = sch.sensors[sch.ev_sensor[e]]
            if sname != "ZUPT" and series[sname].quality_varies:
                ser = series[sname]
                sl = layout.slices[sname]
                b_std[sl.start - 9:sl.stop - 9] = ser.std_b[sch.ev_row[e]]
                b_T[sl.start - 9:sl.stop - 9] = ser.T_b[sch.ev_row[e]]
        if depth_ang is not None:
            b_std[o_posm:o_posm + 2] = max(state.z[0], 0.0) * math.tan(depth_ang) + 1e-3
        k0 = sch.pos[s - 1] + 1 if s > 0 else 0
        k1 = sch.pos[s] + 1 if s > 0 else 0
        _prior_step(s, state.R_EL, state.z, state.R_LB, state.v_EB_L, state.dtheta_l, state.dv_l,
                    dtheta, dv, imu_tv, k0, k1, sch.t[s - 1] if s > 0 else 0.0, sch.t[s],
                    pd_g, pd_a, b_std, b_T, x, P, Phi, Pp, b_hat, F, Q, Qd, tmp, keep, P_p_h,
                    Phi_hh, bstd_rec, bT_rec, R_EL_c, z_c, R_LB_c, v_c)
        if e1 > e0:
            x_prior = x.copy()
            x_lin = x_prior
            for _ in range(max(1, opts.n_iter)):
                zv, Hm, Rm, blocks = stack_measurements_jit(
                    ev_code[e0:e1], ev_vals[e0:e1], ev_sw[e0:e1], ev_off, state.R_EL, state.z,
                    state.R_LB, state.v_EB_L, x_lin, b_hat, relin, opts.std_w_ZUPT)
                x[:] = x_prior
                m = zv.size
                nu = np.empty(m)
                nu_std = np.empty(m)
                meas_update(x, Pp, Pn, zv, Hm, Rm, blocks, Delta[s], nu, nu_std)
                if not relin or jacobian_change(x, x_lin, state.v_EB_L) <= opts.iterate_tol:
                    break
                x_lin = x.copy()
            P[:, :] = Pn
            for i in range(e1 - e0):
                sname = sch.sensors[sch.ev_sensor[e0 + i]]
                row = sch.ev_row[e0 + i]
                j = inn_i[sname]
                tt = series[sname].tv[row] if sname != "ZUPT" else sch.t[s]
                inn[sname][0][j] = tt
                inn[sname][1][j] = nu[blocks[i]:blocks[i + 1]]
                inn[sname][2][j] = nu_std[blocks[i]:blocks[i + 1]]
                inn_i[sname] = j + 1
            n_meas[s] = e1 - e0
        else:
            P[:, :] = Pp
            no_meas[s] = s > 0
        steps_since_reset += 1
        reset = steps_since_reset >= opts.n_reset
        if reset:
            steps_since_reset = 0
        _finish_step(s, x, P, b_hat, state.R_EL, state.z, state.R_LB, state.v_EB_L, keep, P_u_h,
                     b_u, R_EL_u, z_u, R_LB_u, v_u, reset)
        if progress is not None and s % 1000 == 0:
            progress(s, N)
    return FilterResult(layout, sch, rec["R_EL_u"], rec["z_u"], rec["R_LB_u"], rec["v_L_u"], b_u,
                        rec["R_EL_c"], rec["z_c"], rec["R_LB_c"], rec["v_L_c"], P_u, P_p, Phi_h,
                        Delta, n_meas, no_meas, inn, bstd_rec, bT_rec, temp)
