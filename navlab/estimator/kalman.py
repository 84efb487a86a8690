"""Error-state Kalman filter with feedback (guide 2.5, Figure 2.3).

The navigation equations (naveq.propagate) integrate the IMU between KF steps; at each KF step the
error covariance is propagated with the exact discretisation of the error dynamics
(:func:`navlab.estimator.dynamics.discretize`), every measurement mapped to this step is processed
together (Joseph form, Cholesky of S), the sensor-bias estimates are fed back at once (the IMU
biases correct the next IMU block) and the navigation error estimate is fed back into the
navigation equations every ``n_reset`` KF steps.

Linearisation (docs/estimator.md section 4): F uses the L-frame specific force and attitude
integrated over the interval by the navigation kernel.  Between resets the error estimate x is
not zero, so each measurement is evaluated at the computed state corrected by x (innovation
``y - h(c (+) x)``, H there times the composition Jacobian), as an extended filter with
delayed reset must; all measurements of a step in one compiled kernel
(:func:`navlab.estimator.update.stack_measurements`), each by its sensor's compiled model
(:mod:`navlab.sensors`).  The update is iterated once
when the first pass moved the linearisation point enough to change H by more than
``iterate_tol`` (z and H again at the first pass's posterior, the update redone from the prior:
an iterated EKF): with the guide's 2 deg initial yaw std a single pass is over-confident in the
yaw / compass-bias split (Monte Carlo, tests/test_est_montecarlo.py::test_guide_initial_yaw_2_deg).

KF step times are IMU sample times: each measurement is processed at the IMU sample time nearest
its own time (timing error at most half an IMU step); a KF step without measurement is inserted
when no measurement arrives for longer than ``max_KF_interval_s``.  Interval pseudo-measurements
(ZUPT: ZUPT_intervals.txt): inside each interval the measurement is processed at every KF step
(with a rate, ``interval_rates``, at the first step in each 1/rate interval only), and KF steps
are added at ``interval_rate_hz`` (1 Hz) so it is applied at least that often.
Continuous pseudo-measurements (the NHC): processed at every KF step, or, with a rate, on a grid
of that rate from the start (KF steps added there) and at those steps only; a model may write no
row (the NHC below its speed threshold).

Innovation gating (:mod:`navlab.sensors.gating`, docs/estimator.md section 4): with a gate
key set, each event of that measurement is tested on its innovation at the prior before the
update (:func:`navlab.estimator.update.gate_events`); a rejected event is not processed in any
pass of the iterated update and is recorded (``FilterResult.rejected``).  After
``innov_gate_max_in_row`` rejections of a measurement in a row its next event is processed
whatever its innovation (the filter, not the sensor, has lost track: no lockout).

The steps run in compiled blocks (:func:`navlab.estimator.kalman_loop.run_steps`) of
``block_steps`` steps; between blocks the progress bar moves and Ctrl-C is answered.  A state that
stops being finite ends the run with an error naming the time and the measurements there.

Storage for the smoother (reference section 6): P-, P+ and Phi per KF step in preallocated float64
arrays, memory-mapped temporary files when larger than ``memmap_limit_bytes``
(:class:`navlab.estimator.history.History`; the pages of each finished block are released).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.core.errors import NavlabError
from navlab.estimator import kalman_loop as K
from navlab.estimator import records as RC
from navlab.estimator.blocks import coupling_functions
from navlab.estimator.history import History
from navlab.estimator.layout import StateLayout
from navlab.estimator.naveq import ImuArrays, NavState, normalize_state
from navlab.sensors import registry
from navlab.sensors.context import MAX_PARAMS, MAX_VALUES, NAV_IMU
from navlab.sensors.decimation import decimation_mask
from navlab.sensors.gating import gate_max_run, gate_thresholds

__all__ = ["FilterOptions", "Schedule", "FilterResult", "make_schedule", "run_filter"]


@dataclass
class FilterOptions:
    """KF options (estimator.ini keys in brackets)."""
    n_reset: int = 1                    # [n_of_k_KF_per_reset]
    max_KF_interval_s: float = 1.0      # [max_KF_interval_s]
    interval_rate_hz: float = 1.0       # interval pseudo-measurements at least this often
    intervals: dict = field(default_factory=dict)   # pseudo-measurement name -> (M, 2) [s]
    interval_rates: dict = field(default_factory=dict)  # interval pseudo-measurement -> rate
                                                        # [Hz] (absent: at every KF step inside)
    continuous: dict = field(default_factory=dict)  # continuous pseudo-measurement -> rate [Hz]
                                                    # (0: at every KF step)
    memmap_limit_bytes: float = 300e6   # [max_memory_MB] 1e6: the history above it on disk
    keep_history: bool = True           # store P-, P+, Phi for the smoother
    relinearize: bool = True            # z, H at the computed state corrected by x (module doc)
    n_iter: int = 2                     # at most this many update passes (1: extended KF)
    iterate_tol: float = 1e-3           # another pass only if the last one changed H by more
                                        # (relative, update.jacobian_change)
    block_steps: int = 2000             # KF steps per compiled block (progress, Ctrl-C)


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
    """Everything recorded per KF step (N steps); see docs/results.md for the saved names.

    ``b_u`` (N, n - 9) bias estimates after the update; ``_c`` the navigation equations' state at
    the step (before the reset), ``_u`` corrected; ``P_u``/``P_p``/``Phi`` (N, n, n) posterior,
    prior (``P_p[0] = P0``) and transition from step k-1 (``Phi[0] = I``), None without history;
    ``Delta`` (N, n) the update correction ``K nu``; ``n_meas`` (N,) measurements processed;
    ``no_meas`` (N,) propagated without any; ``innov``: measurement -> (t (M,), innovation (M, d),
    standardized (M, d), predicted std sqrt(S_rr) (M, d), measurement noise std sqrt(R_rr)
    (M, d)); ``bias_std_model``/``bias_T_model`` (N, n - 9)
    the bias model used in the interval ending at the step; ``rejected``: measurement with an
    innovation gate -> (t (K,), innovation (K, d), standardized (K, d), predicted std (K, d),
    normalised innovation squared (K,)) of the K events the gate rejected (at the prior);
    ``nll`` (N,) each step's term ``0.5 (ln det S + nu^T S^-1 nu + m ln 2 pi)`` of the negative
    log-likelihood of the measurements it processed (0 without any; the gate's rejected events
    are not in it; docs/tuning.md)."""
    layout: StateLayout
    schedule: Schedule
    R_EL_u: np.ndarray
    z_u: np.ndarray
    R_LB_u: np.ndarray
    v_L_u: np.ndarray
    b_u: np.ndarray
    R_EL_c: np.ndarray
    z_c: np.ndarray
    R_LB_c: np.ndarray
    v_L_c: np.ndarray
    P_u: np.ndarray | None
    P_p: np.ndarray | None
    Phi: np.ndarray | None
    Delta: np.ndarray
    n_meas: np.ndarray
    no_meas: np.ndarray
    innov: dict
    bias_std_model: np.ndarray
    bias_T_model: np.ndarray
    rejected: dict = field(default_factory=dict)
    nll: np.ndarray | None = None
    temp_files: list = field(default_factory=list)
    history: History | None = None

    def close(self):
        """Delete memory-mapped temporary files, if any (the history arrays then go too)."""
        if self.history is not None and self.history.temp_files:
            for name in ("P_u", "P_p", "Phi"):
                setattr(self, name, None)
            self.history.close()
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

    Parameters
    ----------
    imu_tv : (N_imu,) ndarray
        IMU sample times [s].
    k_start : int
        IMU index at which the state is valid (-1: before the first sample).
    k_stop : int
        Last IMU index used (samples ``k_start+1 .. k_stop``).
    t_start : float
        Time of the initial state [s].
    series : dict
        Aiding sensor -> :class:`~navlab.estimator.inputs.SensorSeries` (its ``tv`` [s]).
    opts : FilterOptions
        ``max_KF_interval_s``, ``intervals`` and ``interval_rate_hz`` are used.

    Returns
    -------
    Schedule
        The KF steps (IMU index and time [s] of each) and every measurement event mapped to
        the step at the IMU sample time nearest its own (CSR by step); measurements outside
        the interval (by more than half an IMU step) are counted in ``ignored``.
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
    intervals = {name: np.asarray(iv, dtype=float).reshape(-1, 2)
                 for name, iv in opts.intervals.items()}
    for zi in intervals.values():
        for t0, t1 in zi:
            tz = np.arange(t0, t1 + 1e-9, 1.0 / opts.interval_rate_hz)
            tz = tz[(tz >= lo) & (tz <= hi)]
            if tz.size:
                steps.append(_nearest(cand_t, tz))
    grids = {}                  # continuous pseudo-measurements with a rate: their grid steps
    for name, rate in opts.continuous.items():
        if rate > 0:
            grids[name] = np.unique(_nearest(cand_t, np.arange(cand_t[0], cand_t[-1] + 1e-9,
                                                               1.0 / rate)))
            steps.append(grids[name])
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
    # interval pseudo-measurement events: every step inside an interval
    for name, zi in intervals.items():
        zs = np.zeros(t.size, dtype=bool)
        for t0, t1 in zi:
            zs |= (t >= t0) & (t <= t1)
        zsteps = np.flatnonzero(zs)
        rate = float(opts.interval_rates.get(name, 0.0))
        if rate > 0 and zsteps.size:
            zsteps = zsteps[decimation_mask(t[zsteps], rate)]
        if zsteps.size:
            sensors = sensors + (name,)
            step_of = np.concatenate([step_of, zsteps])
            es = np.concatenate([es, np.full(zsteps.size, len(sensors) - 1)])
            er = np.concatenate([er, np.zeros(zsteps.size, dtype=np.int64)])
    # continuous pseudo-measurement events: every step, or the steps of its grid
    for name in opts.continuous:
        csteps = np.searchsorted(sel, grids[name]) if name in grids else np.arange(t.size)
        sensors = sensors + (name,)
        step_of = np.concatenate([step_of, csteps])
        es = np.concatenate([es, np.full(csteps.size, len(sensors) - 1)])
        er = np.concatenate([er, np.zeros(csteps.size, dtype=np.int64)])
    order = np.lexsort((er, es, step_of))
    step_of, es, er = step_of[order], es[order], er[order]
    ptr = np.searchsorted(step_of, np.arange(t.size + 1))
    return Schedule(pos, t, sensors, step_of, es, er, ptr, ignored)


def _events(sch: Schedule, series: dict, codes: dict):
    """The measurement events of ``sch`` as :class:`~navlab.estimator.records.Events` and
    their times (E,) [s]: values, white-noise std and bias model of the measurement rows (SI,
    zero padded), the pseudo-measurements' at their step times."""
    E = sch.ev_step.size
    code = np.empty(E, dtype=np.int64)
    vals = np.zeros((E, MAX_VALUES))
    sw = np.zeros((E, MAX_VALUES))
    std_b = np.zeros((E, 3))
    T_b = np.zeros((E, 3))
    t = sch.t[sch.ev_step].astype(float)
    for i, name in enumerate(sch.sensors):
        sel = np.flatnonzero(sch.ev_sensor == i)
        code[sel] = codes[name]
        ser = series.get(name)
        if ser is None:
            continue
        rows = sch.ev_row[sel]
        n = len(ser.tv)
        for dst, src in ((vals, ser.values), (sw, ser.std_w), (std_b, ser.std_b), (T_b, ser.T_b)):
            a = np.asarray(src, dtype=float).reshape(n, -1)
            dst[sel, :a.shape[1]] = a[rows]
        t[sel] = ser.tv[rows]
    return RC.Events(code, vals, sw, std_b, T_b), t


def _models(layout: StateLayout, series: dict, cfg, maxd: int, used=None):
    """:class:`~navlab.estimator.records.Models` of every registered measurement (code order)
    and the compiled models; ``maxd`` the most rows of a measurement.  Only the models of the
    codes in ``used`` (all when None) are loaded; the others' places hold one of those (never
    called: no event has their code), which saves loading unused models from numba's cache."""
    ms = registry.measurements()
    C = len(ms)
    params = np.zeros((C, MAX_PARAMS))
    offsets = layout.offsets_table(ms)
    dims = np.zeros(C, dtype=np.int64)
    bias_dims = np.zeros(C, dtype=np.int64)
    varies = np.zeros(C, dtype=np.bool_)
    depth = np.full(C, np.nan)
    for c, m in enumerate(ms):
        p = np.asarray(m.params(cfg), dtype=float) if cfg is not None else np.zeros(0)
        params[c, :p.size] = p
        dims[c] = m.dim
        if offsets[c, 0] >= 0:
            bias_dims[c] = layout.block(m.read_blocks[0]).size
        ser = series.get(m.name)
        if ser is not None:
            varies[c] = bool(ser.quality_varies)
            if ser.bias_depth_coef is not None:
                depth[c] = float(ser.bias_depth_coef)
    gate = gate_thresholds(cfg, ms, maxd)
    # a measurement read through calibration blocks (a scale factor times a velocity) keeps the
    # prior's linearisation in the iterated passes: at the posterior, H's scale-factor column
    # holds the velocity already pulled towards this measurement's noise, and the
    # Gauss-Newton step biases the factor (docs/estimator.md section 4)
    calib = {b.group for b in registry.state_blocks() if b.kind == "calibration"}
    prior_lin = np.array([any(g in calib and layout.offset(g) >= 0 for g in m.read_blocks[1:])
                          for m in ms], dtype=np.bool_)
    need = set(range(C)) if used is None else {int(c) for c in used}
    fill = ms[min(need)].compiled_model() if need else ms[0].compiled_model()
    return RC.Models(params, offsets, dims, bias_dims, varies, depth, gate, prior_lin), \
        tuple(m.compiled_model() if c in need else fill for c, m in enumerate(ms))


def run_filter(inp, nav0: NavState, P0, opts: FilterOptions, b0=None,
               progress=None) -> FilterResult:
    """Run the KF with feedback over IMU samples ``inp.k_start+1 .. inp.k_stop`` (guide 2.5).

    Parameters
    ----------
    inp : navlab.estimator.inputs.EstimatorInputs
        Or any object with its fields: ``imu_tv`` (N_imu,) [s]; ``dtheta``, ``dv`` (N_imu, 3)
        the IMU increments in B, integrals of ``omg_IB_B`` [rad] and ``f_IB_B`` [m/s] over
        ``(imu_tv[k-1], imu_tv[k]]`` (:func:`navlab.estimator.naveq.propagate`); ``k_start``
        (-1: before the first sample), ``k_stop`` (IMU indices); ``t_start`` [s]; ``layout``
        (:class:`~navlab.estimator.layout.StateLayout`, n states); ``pd_gyro``, ``pd_acc`` (3,)
        white-noise power densities [rad/sqrt(s), m/s^(3/2)]; ``pd_acc_per_speed`` (float,
        optional, 0 if absent) the accelerometer density per m/s of speed [m/s^(3/2) per m/s],
        added in quadrature; ``bias_std``, ``bias_T``
        (n - 9,) the default (ini) bias model of every bias state [state units, s];
        ``series`` (measurement -> :class:`~navlab.estimator.inputs.SensorSeries`: times [s],
        values, white-noise std and per-row bias models, SI); ``cfg`` (estimator.ini: the
        models' parameters; optional).
    nav0 : navlab.estimator.naveq.NavState
        The computed navigation state valid at ``t_start`` (not changed).
    P0 : (n, n) array_like
        Initial covariance of the error state (units of the states squared: m, m/s, rad, then
        the bias states').
    opts : FilterOptions
        Reset rate, longest KF interval, interval pseudo-measurements, history storage,
        relinearisation and iteration, block size.
    b0 : (n - 9,) array_like, optional
        Initial bias estimates [state units]; zero by default.
    progress : callable, optional
        ``progress(step, N)``, called after each compiled block of KF steps.

    Returns
    -------
    FilterResult
        Per KF step (N of them): the corrected (``_u``) and computed (``_c``) navigation states
        ``R_EL`` (N, 3, 3), ``z`` (N,) [m], ``R_LB`` (N, 3, 3), ``v_L`` (N, 3) [m/s, v_EB_L];
        the bias estimates ``b_u`` (N, n - 9); ``P_u``, ``P_p``, ``Phi`` (N, n, n) (None
        without ``opts.keep_history``); ``Delta`` (N, n); the innovations per measurement;
        built by keyword (docs/results.md for what is saved).

    Raises
    ------
    navlab.core.errors.NavlabError
        The filter state stops being finite, naming the KF step, its time [s] and the
        measurements processed there.
    """
    layout = inp.layout
    n = layout.n
    b_off = layout.n_nav
    nb = n - b_off
    series = inp.series
    sch = make_schedule(inp.imu_tv, inp.k_start, inp.k_stop, inp.t_start, series, opts)
    N = sch.t.size
    keep = bool(opts.keep_history)
    hist = History(N, n, opts.memmap_limit_bytes) if keep else None
    if keep:
        P_u, P_p, Phi_h = hist.P_u, hist.P_p, hist.Phi
    else:
        P_u = P_p = Phi_h = np.zeros((1, n, n))
    codes = {m.name: c for c, m in enumerate(registry.measurements())}
    ev, ev_t = _events(sch, series, codes)
    maxd = int(max([m.dim for m in registry.measurements()] + [1]))
    mdl, models = _models(layout, series, getattr(inp, "cfg", None), maxd, np.unique(ev.code))
    E = ev.code.size
    gated = tuple(m.name for c, m in enumerate(registry.measurements())
                  if np.isfinite(mdl.gate[c]).any())
    rec = RC.Records(
        R_EL_u=np.empty((N, 3, 3)), z_u=np.empty(N), R_LB_u=np.empty((N, 3, 3)),
        v_L_u=np.empty((N, 3)), R_EL_c=np.empty((N, 3, 3)), z_c=np.empty(N),
        R_LB_c=np.empty((N, 3, 3)), v_L_c=np.empty((N, 3)), b_u=np.empty((N, nb)),
        bstd=np.empty((N, nb)), bT=np.empty((N, nb)), Delta=np.zeros((N, n)),
        n_meas=np.zeros(N, dtype=np.int64), no_meas=np.zeros(N, dtype=np.bool_),
        P_u=P_u, P_p=P_p, Phi=Phi_h, inn_nu=np.zeros((E, maxd)), inn_std=np.zeros((E, maxd)),
        inn_sig=np.zeros((E, maxd)), inn_rows=np.zeros(E, dtype=np.int64),
        inn_rej=np.zeros(E, dtype=np.int64), inn_d2=np.zeros(E), inn_rsig=np.zeros((E, maxd)),
        nll=np.zeros(N))

    state = nav0.copy()
    normalize_state(state)           # the loop's arrays (not propagate: no kernel compiled)
    b_hat = np.zeros(n)
    if b0 is not None:
        b_hat[b_off:] = b0
    st = RC.FilterState(
        x=np.zeros(n), P=np.array(P0, dtype=float).copy(), Pp=np.zeros((n, n)),
        Pn=np.zeros((n, n)), Phi=np.eye(n), F=np.zeros((n, n)), Q=np.zeros((n, n)),
        Qd=np.zeros((n, n)), tmp=np.zeros((n, n)), b_hat=b_hat,
        b_std=np.array(inp.bias_std, dtype=float).copy(),
        b_T=np.array(inp.bias_T, dtype=float).copy(), imu_ctx=np.zeros(NAV_IMU),
        counter=np.zeros(1, dtype=np.int64),
        gate_run=np.zeros(len(registry.measurements()), dtype=np.int64))
    kinds, offs, bpar = layout.coupling_tables(
        {"nav": np.concatenate([np.asarray(inp.pd_gyro, dtype=float),
                                np.asarray(inp.pd_acc, dtype=float),
                                [float(getattr(inp, "pd_acc_per_speed", 0.0))]])})
    blk = RC.Blocks(kinds, offs, bpar, b_off, layout.n_coupled, layout.coupling_offset("rate"),
                   layout.coupling_offset("force"), layout.imu_offsets())
    opt = RC.LoopOptions(int(opts.n_reset), bool(opts.relinearize), int(opts.n_iter),
                        float(opts.iterate_tol), keep, bool(gated),
                        int(gate_max_run(getattr(inp, "cfg", None))))
    imu = ImuArrays(np.ascontiguousarray(inp.imu_tv, dtype=float),
                    np.ascontiguousarray(inp.dtheta, dtype=float),
                    np.ascontiguousarray(inp.dv, dtype=float))
    steps = RC.Steps(np.ascontiguousarray(sch.pos, dtype=np.int64), np.asarray(sch.t, dtype=float),
                    np.ascontiguousarray(sch.ev_ptr, dtype=np.int64))
    fns = coupling_functions(np.unique(kinds))
    nav = state.arrays()
    with warnings.catch_warnings():     # numba's first-class functions: "experimental"
        warnings.simplefilter("ignore", numba.NumbaExperimentalFeatureWarning)
        kern = K.loop_functions(K.loop_signatures(*K.loop_arg_types(
            models, fns, imu, nav, steps, ev, mdl, blk, st, opt, rec)))
    block = max(1, int(opts.block_steps))
    s = 0
    while s < N:
        s1 = min(N, s + block)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", numba.NumbaExperimentalFeatureWarning)
            done = K.run_steps(s, s1, models, fns, kern, imu, nav, steps, ev, mdl, blk, st, opt,
                               rec)
        if done < s1:
            _diverged(sch, done, ev, ev_t)
        if hist is not None:
            hist.release(s, s1)
        s = s1
        if progress is not None:
            progress(s, N)
    innov = {}
    for i, name in enumerate(sch.sensors):
        sel = np.flatnonzero((sch.ev_sensor == i) & (rec.inn_rows > 0))
        d = registry.get(name).dim
        innov[name] = (ev_t[sel], rec.inn_nu[sel, :d].copy(), rec.inn_std[sel, :d].copy(),
                       rec.inn_sig[sel, :d].copy(), rec.inn_rsig[sel, :d].copy())
    rejected = {}
    for i, name in enumerate(sch.sensors):
        if name not in gated:
            continue
        sel = np.flatnonzero((sch.ev_sensor == i) & (rec.inn_rej > 0))
        d = registry.get(name).dim
        rejected[name] = (ev_t[sel], rec.inn_nu[sel, :d].copy(), rec.inn_std[sel, :d].copy(),
                          rec.inn_sig[sel, :d].copy(), rec.inn_d2[sel].copy())
    return FilterResult(
        layout=layout, schedule=sch, R_EL_u=rec.R_EL_u, z_u=rec.z_u, R_LB_u=rec.R_LB_u,
        v_L_u=rec.v_L_u, b_u=rec.b_u, R_EL_c=rec.R_EL_c, z_c=rec.z_c, R_LB_c=rec.R_LB_c,
        v_L_c=rec.v_L_c, P_u=P_u if keep else None, P_p=P_p if keep else None,
        Phi=Phi_h if keep else None, Delta=rec.Delta, n_meas=rec.n_meas, no_meas=rec.no_meas,
        innov=innov, bias_std_model=rec.bstd, bias_T_model=rec.bT, rejected=rejected,
        nll=rec.nll,
        temp_files=list(hist.temp_files) if hist is not None else [], history=hist)


def _diverged(sch: Schedule, s: int, ev, ev_t) -> None:
    """Stop with the time and the measurements of the step after which the state stopped being
    finite (NaN or infinite: a bad input value that passed the checks, or a divergence)."""
    e0, e1 = sch.ev_ptr[s], sch.ev_ptr[s + 1]
    names = sorted({sch.sensors[sch.ev_sensor[e]] for e in range(e0, e1)})
    what = (f"after processing {', '.join(names)} measured at t = "
            + ", ".join(f"{float(t):.6g}" for t in ev_t[e0:e1][:4]) + " s") if names else \
        "in the time update (IMU data)"
    raise NavlabError(f"the Kalman filter state is no longer finite at KF step {s} "
                      f"(t = {float(sch.t[s]):.6g} s) {what}: check these measurements and the "
                      "IMU data around that time")
