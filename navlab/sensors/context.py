"""The compiled boundary of a measurement model: its signature and the named offsets of its inputs.

Every measurement model (one per :class:`navlab.sensors.base.Measurement`) is a numba-compatible
function with the signature :data:`MODEL_SIG`::

    rows = model(ctx, val, sw, par, offs, b, zv, H, R, r0)

* ``ctx`` (:data:`NAV_N`,): the navigation state the measurement is evaluated at (the computed
  state corrected by the current error estimate), packed at the offsets below: ``R_EL`` (row
  major) at :data:`NAV_R_EL`, depth ``z`` [m] at :data:`NAV_Z`, ``R_LB`` at :data:`NAV_R_LB`,
  ``v_EB_L`` [m/s] at :data:`NAV_V_L`, the mean body angular rate ``omg_IB_B`` over the last KF
  interval [rad/s] at :data:`NAV_OMG_B` (the gyro increments corrected by the bias estimate the
  navigation equations subtracted), that gyro bias estimate [rad/s, B] at :data:`NAV_B_GYRO`
  and the interval's length [s] at :data:`NAV_DT` (0 at the first KF step);
* ``val``, ``sw`` (:data:`MAX_VALUES`,): the measured values (SI, as the sensor's
  ``read_values`` gives them) and the white-noise std of each component, zero padded;
* ``par``: the model's constant parameters (``Measurement.params``), zero padded;
* ``offs`` (:data:`MAX_READS`,) int64: the first state index of each block the measurement
  reads (``Measurement.read_blocks``, in that order: its own bias block first), -1 for a block
  absent from the state (its sensor not present, or switched off in estimator.ini) and for the
  unused places; ``b`` (n,): the bias estimates, indexed like the error state;
* ``zv`` (m,), ``H`` (m, n), ``R`` (m, m): the model writes its rows from ``r0`` on: ``zv`` the
  measurement minus its prediction, ``H`` the Jacobian with respect to the error state
  (:mod:`navlab.core.errorstate`), ``R`` its white-noise covariance;
* returns the number of rows written (0 when the measurement does not apply now, e.g. a
  constraint valid only while moving).

The filter calls the models of every registered measurement through a tuple of compiled
functions (numba first-class functions, all of this one signature), so a new sensor is one more
definition and no change of the filter.
"""

from __future__ import annotations

import numba
from numba import types

__all__ = ["NAV_R_EL", "NAV_Z", "NAV_R_LB", "NAV_V_L", "NAV_OMG_B", "NAV_B_GYRO", "NAV_DT",
           "NAV_IMU", "NAV_N", "MAX_VALUES", "MAX_PARAMS", "MAX_READS", "MODEL_SIG", "compile_model"]

NAV_R_EL = 0
NAV_Z = 9
NAV_R_LB = 10
NAV_V_L = 19
NAV_OMG_B = 22
NAV_B_GYRO = 25
NAV_DT = 28
NAV_N = 29
#: the IMU part of the context (``omg_B``, ``b_gyro``, ``dt``: 7 values from NAV_OMG_B on), as
#: the filter keeps it (:class:`navlab.estimator.records.FilterState` ``imu_ctx``)
NAV_IMU = NAV_N - NAV_OMG_B

#: width of the padded value and white-noise rows, and of a model's parameter row (6: the DVL's
#: three values and, on navlab-calib's second pass, the three components of the velocity its
#: calibration columns are linearised at, navlab.sensors.dvl)
MAX_VALUES = 6
MAX_PARAMS = 8
#: the most state blocks one measurement reads (the width of the filter's offsets table)
MAX_READS = 4

_V = types.float64[::1]
_M = types.float64[:, ::1]
_I = types.int64[::1]
#: ``rows = model(ctx, val, sw, par, offs, b, zv, H, R, r0)`` (module docstring)
MODEL_SIG = types.int64(_V, _V, _V, _V, _I, _V, _V, _M, _M, types.int64)

_COMPILED: dict = {}


def compile_model(func):
    """``func`` compiled with :data:`MODEL_SIG` (numba, cached on disk), once per process."""
    fn = _COMPILED.get(func)
    if fn is None:
        fn = _COMPILED[func] = numba.njit(MODEL_SIG, cache=True, error_model="numpy")(func)
    return fn

