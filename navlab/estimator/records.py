"""The named records that cross into the compiled Kalman filter (docs/architecture.md).

The compiled forward pass (:mod:`navlab.estimator.kalman_loop`), the time update
(:mod:`navlab.estimator.dynamics`) and the measurement update (:mod:`navlab.estimator.update`)
take these NamedTuples of arrays instead of long positional argument lists; numba compiles them
as structures with named fields.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Steps", "Events", "Models", "Blocks", "FilterState", "LoopOptions", "Records"]


class Steps(NamedTuple):
    """The KF steps: ``pos`` (N,) IMU index of each step (-1: before the first sample), ``t`` (N,)
    [s], ``ev_ptr`` (N+1,) the first event of each step (events sorted by step)."""

    pos: np.ndarray
    t: np.ndarray
    ev_ptr: np.ndarray


class Events(NamedTuple):
    """The measurement events, in step order (E of them): ``code`` (E,) measurement code;
    ``vals``, ``sw`` (E, MAX_VALUES) values (SI) and white-noise std; ``std_b``, ``T_b`` (E, 3)
    the bias model given with the measurement (quality files)."""

    code: np.ndarray
    vals: np.ndarray
    sw: np.ndarray
    std_b: np.ndarray
    T_b: np.ndarray


class Models(NamedTuple):
    """Per measurement code (C): ``params`` (C, MAX_PARAMS), ``offsets`` (C, MAX_READS) int64
    the first state of each block it reads, its own bias block first (-1: absent;
    :meth:`navlab.estimator.layout.StateLayout.offsets_table`), ``dims`` (C,) rows at most, ``bias_dims`` (C,), ``varies`` (C,) its
    bias model comes with each measurement, ``depth_coef`` (C,) bias std growing with depth
    (``max(z, 0) c + 1 mm``; NaN: constant), ``gate`` (C, MAXD + 1) the innovation gate: the
    largest normalised innovation squared of an event of m rows accepted (inf: no gate;
    :func:`navlab.sensors.gating.gate_thresholds`), ``prior_lin`` (C,) bool: the code's rows
    are linearised at the step's prior in every pass of an iterated update (a measurement that
    reads a calibration block: docs/estimator.md section 4; None outside the filter loop)."""

    params: np.ndarray
    offsets: np.ndarray
    dims: np.ndarray
    bias_dims: np.ndarray
    varies: np.ndarray
    depth_coef: np.ndarray
    gate: np.ndarray
    prior_lin: np.ndarray = None


class Blocks(NamedTuple):
    """The coupled state blocks (:meth:`navlab.estimator.layout.StateLayout.coupling_tables`):
    ``kinds``, ``offs``, ``params``; ``b_off`` first bias state, ``nc`` coupled states,
    ``o_gyro``/``o_acc`` the IMU bias blocks' first states, ``o_imu`` (4,) those of the gyro and
    accelerometer scale-factor and misalignment blocks (-1: absent;
    :meth:`~navlab.estimator.layout.StateLayout.imu_offsets`)."""

    kinds: np.ndarray
    offs: np.ndarray
    params: np.ndarray
    b_off: int
    nc: int
    o_gyro: int
    o_acc: int
    o_imu: np.ndarray


class FilterState(NamedTuple):
    """The filter's working arrays, carried from block to block: error estimate ``x`` (n,), the
    covariances ``P`` (posterior), ``Pp`` (prior), ``Pn`` (update), ``Phi``, scratch ``F``, ``Q``,
    ``Qd``, ``tmp`` (n, n), the bias estimates ``b_hat`` (n,; from ``b_off``), the bias model in
    force ``b_std``, ``b_T`` (n - b_off,), the IMU part of the measurement context ``imu_ctx``
    (:data:`~navlab.sensors.context.NAV_IMU`,: the mean body rate of the last interval [rad/s],
    the gyro bias estimate the navigation equations subtracted [rad/s], the interval [s]) and
    ``counter`` (1,) KF steps since the last reset, ``gate_run`` (C,) each measurement's
    rejections by the innovation gate in a row."""

    x: np.ndarray
    P: np.ndarray
    Pp: np.ndarray
    Pn: np.ndarray
    Phi: np.ndarray
    F: np.ndarray
    Q: np.ndarray
    Qd: np.ndarray
    tmp: np.ndarray
    b_hat: np.ndarray
    b_std: np.ndarray
    b_T: np.ndarray
    imu_ctx: np.ndarray
    counter: np.ndarray
    gate_run: np.ndarray


class LoopOptions(NamedTuple):
    """``n_reset`` steps per navigation reset, ``relin`` evaluate at ``c (+) x``, ``n_iter``
    update passes at most, ``iterate_tol`` (jacobian change), ``keep`` store P-, P+, Phi,
    ``gating`` some measurement has an innovation gate (``Models.gate``), ``gate_max_run`` after
    this many rejections of a measurement in a row its next event is processed (0: no limit)."""

    n_reset: int
    relin: bool
    n_iter: int
    iterate_tol: float
    keep: bool
    gating: bool
    gate_max_run: int


class Records(NamedTuple):
    """What each step records (N steps, E events): the corrected (``_u``) and computed (``_c``)
    navigation states, the bias estimates ``b_u`` and models ``bstd``/``bT`` (N, n - b_off), the
    update corrections ``Delta`` (N, n), ``n_meas``/``no_meas`` (N,), the histories ``P_u``,
    ``P_p``, ``Phi`` (N, n, n; one dummy matrix when not kept) and per event the innovation
    ``inn_nu``, standardized ``inn_std``, predicted std ``inn_sig`` (E, MAXD) and its rows
    ``inn_rows`` (E,; 0 when not processed); with gating, ``inn_rej`` (E,) the rows of an event
    the innovation gate rejected (0: not rejected; its innovation in ``inn_nu`` ... from the
    prior) and ``inn_d2`` (E,) every gated event's normalised innovation squared; ``inn_rsig``
    (E, MAXD) the measurement noise std ``sqrt(R_rr)`` of each processed row (its unit); ``nll``
    (N,) each step's term of the negative log-likelihood of the processed measurements
    (:func:`navlab.estimator.update.meas_update`; 0 without any)."""

    R_EL_u: np.ndarray
    z_u: np.ndarray
    R_LB_u: np.ndarray
    v_L_u: np.ndarray
    R_EL_c: np.ndarray
    z_c: np.ndarray
    R_LB_c: np.ndarray
    v_L_c: np.ndarray
    b_u: np.ndarray
    bstd: np.ndarray
    bT: np.ndarray
    Delta: np.ndarray
    n_meas: np.ndarray
    no_meas: np.ndarray
    P_u: np.ndarray
    P_p: np.ndarray
    Phi: np.ndarray
    inn_nu: np.ndarray
    inn_std: np.ndarray
    inn_sig: np.ndarray
    inn_rows: np.ndarray
    inn_rej: np.ndarray
    inn_d2: np.ndarray
    inn_rsig: np.ndarray
    nll: np.ndarray
