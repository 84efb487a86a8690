"""The compiled forward pass of the Kalman filter: a block of KF steps in one numba call.

:func:`run_steps` runs KF steps ``s0 .. s1-1`` (navigation equations, time update, measurement
update with iteration, feedback, records) without returning to Python; the driver
(:func:`navlab.estimator.kalman.run_filter`) calls it block by block, so a progress bar moves and
Ctrl-C is answered between blocks.  Everything it needs crosses the compiled boundary as a few
named records (:mod:`navlab.estimator.records`: ``Steps``, ``Events``, ``Models``, ``Blocks``,
``FilterState``, ``LoopOptions``, ``Records``) and the two tuples of compiled
functions (the measurement models of :mod:`navlab.sensors.context`, the state blocks' fill
functions of :mod:`navlab.estimator.blocks`).

Its heavy callees (the navigation equations, the time update, the measurement stacking, gate,
selection and update: :data:`LOOP_CALLEES`) are called through first-class function values too,
``kern`` (:func:`loop_functions`): each is compiled on its own with one explicit signature
(:func:`loop_signatures`, derived from the types of the records) and :func:`run_steps` calls it
by address, so numba neither links it into run_steps' module nor optimises it again there, and
run_steps compiles without them (navlab-warmup compiles the three parts side by side).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types

from navlab.core.errorstate import apply_error_jit
from navlab.core.kernels import expm_skew_jit
from navlab.estimator.blocks import (LIN_F_L, LIN_N, LIN_R_EL, LIN_R_F, LIN_R_LB, LIN_R_W, LIN_V,
                                     LIN_Z)
from navlab.estimator.dynamics import time_update
from navlab.estimator.naveq import (N_SUMS, N_SUMS_IMU, SUM_DT, SUM_DTHETA, SUM_R_F, SUM_R_LB,
                                    SUM_R_W, SUM_U_L, _nav_kernel, no_compensation_jit,
                                    no_record, no_record_jit)
from navlab.estimator.records import (Blocks, Events, FilterState, LoopOptions, Models, Records,
                                      Steps)
from navlab.estimator.update import (gate_events, jacobian_change, meas_update, select_events,
                                    stack_measurements)

__all__ = ["Steps", "Events", "Models", "Blocks", "FilterState", "LoopOptions", "Records",
           "run_steps", "LOOP_CALLEES", "loop_signatures", "loop_functions", "loop_type",
           "loop_arg_types"]     # the records are navlab.estimator.records', re-exported

#: run_steps' callees called by address (module docstring), in the order of ``kern``
LOOP_CALLEES = ("nav", "time", "stack", "gate", "select", "update")
K_NAV, K_TIME, K_STACK, K_GATE, K_SELECT, K_UPDATE = range(len(LOOP_CALLEES))
_CALLEE = {"nav": _nav_kernel, "time": time_update, "stack": stack_measurements,
           "gate": gate_events, "select": select_events, "update": meas_update}
_V = types.float64[::1]
_M = types.float64[:, ::1]
_IV = types.int64[::1]
_BV = types.bool_[::1]
_STACKED = types.Tuple((_V, _M, _M, _IV))      # (z, H, R, blocks) of the stacked events


def _field(t, name):
    """The numba type of the field ``name`` of the NamedTuple type ``t``."""
    return t.types[t.fields.index(name)]


def _row(t):
    """The numba type of ``a[i]`` for an array ``a`` of type ``t``."""
    return t.copy(ndim=t.ndim - 1, layout="C" if t.layout == "C" else "A")


def loop_signatures(t_models, t_fns, t_imu, t_nav, t_steps, t_ev, t_mdl, t_blk, t_st, t_opt,
                    t_rec) -> dict:
    """The signature of each of :data:`LOOP_CALLEES` as :func:`run_steps` calls it, from the
    numba types of its arguments (:func:`loop_arg_types`): {name: numba signature}."""
    f8 = types.float64
    i_pos = _field(t_steps, "pos").dtype
    i_ev = _field(t_steps, "ev_ptr").dtype
    t_t = _field(t_steps, "t").dtype
    x, Pp = _field(t_st, "x"), _field(t_st, "Pp")
    return {
        "nav": types.none(t_nav, t_imu, i_pos, i_pos, t_t, _V, _V, types.float64[:, :, ::1],
                          numba.typeof(no_record()), _V),
        "time": types.none(_V, t_fns, t_blk, t_st, t_t),
        "stack": _STACKED(t_models, t_ev, i_ev, i_ev, t_mdl, t_nav, _field(t_st, "imu_ctx"), _V,
                          _field(t_st, "b_hat"), _field(t_blk, "b_off"), _field(t_opt, "relin")),
        "gate": types.none(_V, Pp, _V, _M, _M, _IV, _field(t_ev, "code"), _field(t_mdl, "gate"),
                           _BV, _V, _V, _V, _V),
        "select": _STACKED(_V, _M, _M, _IV, _BV),
        "update": f8(x, Pp, _field(t_st, "Pn"), _V, _M, _M, _IV, _row(_field(t_rec, "Delta")),
                     _V, _V, _V),
    }


def loop_arg_types(models, fns, imu, nav, steps, ev, mdl, blk, st, opt, rec) -> tuple:
    """The numba types of :func:`run_steps`' record arguments, in :func:`loop_signatures`'
    order; ``models`` and ``fns`` as their compiled tuples are typed (whatever they hold)."""
    from navlab.estimator.blocks import BLOCK_SIG
    from navlab.sensors.context import MODEL_SIG
    typeof = numba.typeof
    return (types.UniTuple(types.FunctionType(MODEL_SIG), len(models)),
            types.UniTuple(types.FunctionType(BLOCK_SIG), len(fns)),
            typeof(imu), typeof(nav), typeof(steps), typeof(ev), typeof(mdl), typeof(blk),
            typeof(st), typeof(opt), typeof(rec))


_COMPILED: dict = {}


def loop_functions(sigs: dict, names=LOOP_CALLEES) -> tuple:
    """``kern`` of :func:`run_steps`: for each of :data:`LOOP_CALLEES` a 1-tuple holding it
    compiled with its signature in ``sigs`` (:func:`loop_signatures`; numba, cached on disk,
    once per process).  Only those in ``names`` are compiled (the warm-up's parts); the others
    are None."""
    out = []
    for name in LOOP_CALLEES:
        if name not in names:
            out.append(None)
            continue
        key = (name, sigs[name])
        fn = _COMPILED.get(key)
        if fn is None:
            disp = _CALLEE[name]
            opts = {k: v for k, v in disp.targetoptions.items() if k != "nopython"}
            fn = _COMPILED[key] = numba.njit(sigs[name], cache=True, **opts)(disp.py_func)
        out.append((fn,))
    return tuple(out)


def loop_type(sigs: dict):
    """The numba type of ``kern`` (:func:`loop_functions`) for the signatures ``sigs``."""
    return types.Tuple(tuple(types.UniTuple(types.FunctionType(sigs[n]), 1)
                             for n in LOOP_CALLEES))


@numba.njit(cache=True)
def _copy1(src, dst):
    """``dst[i] = src[i]`` for the entries of the 1-D ``dst``."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@numba.njit(cache=True)
def _copy2(src, dst):
    """``dst[i, j] = src[i, j]`` for the entries of the 2-D ``dst``."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@numba.njit(cache=True)
def _finite_state(nav, st):
    """True when the navigation state, the error estimate and the covariance diagonal are finite."""
    t = 0.0                       # the error estimate's sum, in order (not x.sum(): one
    for i in range(st.x.shape[0]):    # numpy implementation fewer to compile)
        t += st.x[i]
    s = nav.z[0] + t
    for i in range(3):
        s += nav.v_EB_L[i]
        for j in range(3):
            s += nav.R_EL[i, j] + nav.R_LB[i, j]
    for i in range(st.P.shape[0]):
        s += st.P[i, i]
    return math.isfinite(s)


@numba.njit(cache=True)
def imu_compensation(b_hat, o_imu, comp):
    """The navigation equations' correction of the IMU increments from the scale-factor and
    misalignment estimates in ``b_hat`` (blocks at ``o_imu`` = [gyro_sf, acc_sf, gyro_mis,
    acc_mis], -1 absent): ``comp[i] = exp([e_hat]x) diag(1 + sf_hat)^-1`` for the gyro (i = 0)
    and the accelerometer (i = 1), the exact inverse of the simulator's ``diag(1 + sf) R_SB``
    with ``R_SB = exp([e]x)^T`` (docs/estimator.md section 2)."""
    R = np.empty((3, 3))
    e = np.zeros(3)
    for i in range(2):
        o_sf, o_mis = o_imu[i], o_imu[2 + i]
        for a in range(3):
            e[a] = b_hat[o_mis + a] if o_mis >= 0 else 0.0
        expm_skew_jit(e, R)
        for c in range(3):
            d = 1.0 / (1.0 + b_hat[o_sf + c]) if o_sf >= 0 else 1.0
            for a in range(3):
                comp[i, a, c] = R[a, c] * d


@numba.njit(cache=True)
def _prior_rows(prior_lin, codes, blocks0, z0, H0, blocks, zv, H):
    """In an iterated pass, the rows (``zv``, ``H``) of each event whose code has
    ``prior_lin`` set are replaced by the first pass's (``z0``, ``H0``: linearised at the
    step's prior), so that their innovation stays ``z - h(prior)`` (records.Models); an event
    whose row count changed between the passes keeps the new rows."""
    for i in range(codes.shape[0]):
        if not prior_lin[codes[i]]:
            continue
        a0, a1, p0 = blocks[i], blocks[i + 1], blocks0[i]
        if blocks0[i + 1] - p0 != a1 - a0:
            continue
        for r in range(a1 - a0):
            zv[a0 + r] = z0[p0 + r]
            for j in range(H.shape[1]):
                H[a0 + r, j] = H0[p0 + r, j]


@numba.njit(cache=True)
def run_steps(s0, s1, models, fns, kern, imu, nav, steps, ev, mdl, blk, st, opt, rec):
    """Run KF steps ``s0 .. s1-1`` (module docstring; the step is the one of the guide's Figure
    2.3, docs/estimator.md section 4); ``kern`` its callees (:func:`loop_functions`).  Returns
    ``s1``, or the first step after which the state is no longer finite (the driver stops there
    with an error)."""
    nav_kernel, time_upd = kern[K_NAV][0], kern[K_TIME][0]
    stack, gate, select, update = (kern[K_STACK][0], kern[K_GATE][0], kern[K_SELECT][0],
                                   kern[K_UPDATE][0])
    R_EL, z, R_LB, v = nav.R_EL, nav.z, nav.R_LB, nav.v_EB_L
    x, P, Pp, Pn, b_hat, b_std, b_T = st.x, st.P, st.Pp, st.Pn, st.b_hat, st.b_std, st.b_T
    n = P.shape[0]
    b_off = blk.b_off
    C = mdl.offsets.shape[0]
    empty = no_record_jit()
    lin = np.zeros(LIN_N)
    v0 = np.empty(3)
    b_gyro = np.empty(3)
    b_acc = np.empty(3)
    x_prior = np.empty(n)
    x_lin = np.empty(n)
    R1 = np.empty((3, 3))
    z1 = np.empty(1)
    B1 = np.empty((3, 3))
    v1 = np.empty(3)
    imu_states = False                         # scale-factor or misalignment blocks
    for i in range(blk.o_imu.shape[0]):
        imu_states = imu_states or blk.o_imu[i] >= 0
    comp = np.zeros((2, 3, 3)) if imu_states else no_compensation_jit()
    n_sums = N_SUMS_IMU if imu_states else N_SUMS
    for s in range(s0, s1):
        e0, e1 = steps.ev_ptr[s], steps.ev_ptr[s + 1]
        # the bias models given with this step's measurements (guide 5.2.2), then those that
        # grow with depth
        for e in range(e0, e1):
            c = ev.code[e]
            if mdl.varies[c]:
                o = mdl.offsets[c, 0] - b_off
                for i in range(mdl.bias_dims[c]):
                    b_std[o + i] = ev.std_b[e, i]
                    b_T[o + i] = ev.T_b[e, i]
        for c in range(C):
            coef = mdl.depth_coef[c]
            if coef == coef and mdl.offsets[c, 0] >= 0:
                o = mdl.offsets[c, 0] - b_off
                val = max(z[0], 0.0) * coef + 1e-3
                for i in range(mdl.bias_dims[c]):
                    b_std[o + i] = val
        # navigation equations and time update up to this step
        if s == 0:
            _copy2(P, Pp)
            for i in range(n):
                for j in range(n):
                    st.Phi[i, j] = 1.0 if i == j else 0.0
        else:
            k0 = steps.pos[s - 1] + 1
            k1 = steps.pos[s] + 1
            _copy1(v, v0)
            sums = np.zeros(n_sums)
            if imu_states:
                imu_compensation(b_hat, blk.o_imu, comp)
            for i in range(3):
                b_gyro[i] = b_hat[blk.o_gyro + i]
                b_acc[i] = b_hat[blk.o_acc + i]
            nav_kernel(nav, imu, k0, k1, steps.t[s - 1], b_gyro, b_acc, comp, empty, sums)
            dt_sum = sums[SUM_DT]
            for i in range(3):
                for j in range(3):
                    lin[LIN_R_EL + 3 * i + j] = R_EL[i, j]
                    lin[LIN_R_LB + 3 * i + j] = (sums[SUM_R_LB + 3 * i + j] / dt_sum
                                                 if dt_sum > 0 else R_LB[i, j])
                lin[LIN_V + i] = 0.5 * (v0[i] + v[i])
                lin[LIN_F_L + i] = sums[SUM_U_L + i] / dt_sum if dt_sum > 0 else 0.0
                st.imu_ctx[i] = sums[SUM_DTHETA + i] / dt_sum if dt_sum > 0 else 0.0
                st.imu_ctx[3 + i] = b_gyro[i]
            st.imu_ctx[6] = dt_sum
            lin[LIN_Z] = z[0]
            if imu_states:
                for i in range(27):
                    lin[LIN_R_W + i] = sums[SUM_R_W + i] / dt_sum if dt_sum > 0 else 0.0
                    lin[LIN_R_F + i] = sums[SUM_R_F + i] / dt_sum if dt_sum > 0 else 0.0
            time_upd(lin, fns, blk, st, steps.t[s] - steps.t[s - 1])
        _copy1(b_std, rec.bstd[s])
        _copy1(b_T, rec.bT[s])
        if opt.keep:
            _copy2(Pp, rec.P_p[s])
            _copy2(st.Phi, rec.Phi[s])
        _copy2(R_EL, rec.R_EL_c[s])
        rec.z_c[s] = z[0]
        _copy2(R_LB, rec.R_LB_c[s])
        _copy1(v, rec.v_L_c[s])
        # measurement update, iterated when it moves the linearisation point
        used = 0
        if e1 > e0:
            _copy1(x, x_prior)
            _copy1(x, x_lin)
            nu = np.empty(0)
            nu_std = np.empty(0)
            nu_sig = np.empty(0)
            blocks = np.zeros(e1 - e0 + 1, dtype=np.int64)
            keep = np.ones(e1 - e0, dtype=np.bool_)
            for it in range(max(1, opt.n_iter)):
                zv, Hm, Rm, blocks = stack(models, ev, e0, e1, mdl, nav, st.imu_ctx, x_lin,
                                           b_hat, b_off, opt.relin)
                if it == 0:
                    z0, H0, blocks0 = zv.copy(), Hm.copy(), blocks.copy()
                else:
                    _prior_rows(mdl.prior_lin, ev.code[e0:e1], blocks0, z0, H0, blocks, zv, Hm)
                if opt.gating:
                    # the gate decides once, on the innovations at the prior (first pass); the
                    # iterated passes process the same accepted events
                    if it == 0:
                        mg = zv.size
                        g_nu = np.zeros(mg)
                        g_std = np.zeros(mg)
                        g_sig = np.zeros(mg)
                        g_d2 = np.zeros(e1 - e0)
                        gate(x_prior, Pp, zv, Hm, Rm, blocks, ev.code[e0:e1], mdl.gate,
                                    keep, g_nu, g_std, g_sig, g_d2)
                        # after gate_max_run rejections of a measurement in a row the next one
                        # is taken anyway: the filter has lost it, not the sensor
                        for i in range(e1 - e0):
                            c = ev.code[e0 + i]
                            if g_d2[i] == 0.0 and keep[i]:
                                continue            # no gate, or no rows
                            if keep[i]:
                                st.gate_run[c] = 0
                            elif opt.gate_max_run > 0 and st.gate_run[c] >= opt.gate_max_run:
                                keep[i] = True
                                st.gate_run[c] = 0
                            else:
                                st.gate_run[c] += 1
                        for i in range(e1 - e0):
                            rec.inn_d2[e0 + i] = g_d2[i]
                            if not keep[i]:
                                a0, a1 = blocks[i], blocks[i + 1]
                                rec.inn_rej[e0 + i] = a1 - a0
                                for r in range(a1 - a0):
                                    rec.inn_nu[e0 + i, r] = g_nu[a0 + r]
                                    rec.inn_std[e0 + i, r] = g_std[a0 + r]
                                    rec.inn_sig[e0 + i, r] = g_sig[a0 + r]
                    zv, Hm, Rm, blocks = select(zv, Hm, Rm, blocks, keep)
                _copy1(x_prior, x)
                m = zv.size
                nu = np.empty(m)
                nu_std = np.empty(m)
                nu_sig = np.empty(m)
                if m > 0:           # the last pass's likelihood term is the one kept
                    rec.nll[s] = update(x, Pp, Pn, zv, Hm, Rm, blocks, rec.Delta[s], nu, nu_std,
                                        nu_sig)
                else:
                    rec.nll[s] = 0.0
                    _copy2(Pp, Pn)
                if not opt.relin or jacobian_change(x, x_lin, v) <= opt.iterate_tol:
                    break
                _copy1(x, x_lin)
            _copy2(Pn, P)
            for i in range(e1 - e0):
                a0, a1 = blocks[i], blocks[i + 1]
                rec.inn_rows[e0 + i] = a1 - a0
                if a1 > a0:
                    used += 1
                for r in range(a1 - a0):
                    rec.inn_nu[e0 + i, r] = nu[a0 + r]
                    rec.inn_std[e0 + i, r] = nu_std[a0 + r]
                    rec.inn_sig[e0 + i, r] = nu_sig[a0 + r]
                    rec.inn_rsig[e0 + i, r] = math.sqrt(max(Rm[a0 + r, a0 + r], 0.0))
            rec.n_meas[s] = used
        else:
            _copy2(Pp, P)
        rec.no_meas[s] = s > 0 and used == 0
        # feedback: the biases at every step, the navigation state every n_reset steps
        st.counter[0] += 1
        reset = st.counter[0] >= opt.n_reset
        if reset:
            st.counter[0] = 0
        for i in range(b_off, n):
            b_hat[i] += x[i]
            x[i] = 0.0
        if opt.keep:
            _copy2(P, rec.P_u[s])
        for i in range(b_off, n):
            rec.b_u[s, i - b_off] = b_hat[i]
        _copy2(R_EL, R1)
        z1[0] = z[0]
        _copy2(R_LB, B1)
        _copy1(v, v1)
        apply_error_jit(R1, z1, B1, v1, x)
        _copy2(R1, rec.R_EL_u[s])
        rec.z_u[s] = z1[0]
        _copy2(B1, rec.R_LB_u[s])
        _copy1(v1, rec.v_L_u[s])
        if reset:
            _copy2(R1, R_EL)
            z[0] = z1[0]
            _copy2(B1, R_LB)
            _copy1(v1, v)
            for i in range(b_off):
                x[i] = 0.0
        if not _finite_state(nav, st):
            return s
    return s1
