"""navlab-cov: the initial Kalman filter covariance ``initial_P_KF_u.txt`` (guide 3.6, C.2, E.2.2).

From ``cov_matrix.ini`` (uncertainty of the initial estimate in ``estimator.ini``) and the sensor
models of ``estimator.ini``, for the error state of :mod:`navlab.estimator.states` (order
``dp_L(3) dv_L(3) eps_L(3) gyro(3) acc(3) [posm(2)] [depthm] [DVL(3)] [cmps]``, sensor states for
the sensors present in data/):

* position: ``diag(std_dp_L^2)`` in L (north/east/down when the wander azimuth is 0) [m^2];
* attitude: ``diag(std_e_LB_L^2)`` about L [rad^2] (the e_LB_L and eps_L definitions differ by
  the position rotation rho ~ dp/R, below 1e-6 rad: ignored);
* velocity: cov_matrix.ini gives the error of v_EB_B (in B).  The filter's dv_L is the error of
  v_EB_E in L: ``dv_L = R_LB dv_B - [v_L]x eps``.  P is built for the primitive errors
  ``[dp_L, dv_B, eps_L, biases]`` and transformed with that map (``P = T P_q T^T``), so
  ``P_vv = R_LB S_B R_LB^T + [v_L]x P_ee [v_L]x^T``, ``P_ve = -[v_L]x P_ee`` and every
  correlation of eps with a bias (compass) is carried into dv_L too;
* biases: ``diag(std^2)`` of the Markov models of estimator.ini;
* ``<sensor>_was_used_for_init = 1``: the initial value came from that sensor, so its error is
  ``-(bias + noise)`` (measurement = truth + bias + noise, error = truth - computed): the
  covariance between the initial error and the bias state is ``-P_bias`` (posm: dp_xy; depthm:
  dz; DVL: dv_B, rotated into L; cmps: eps_z, exact for zero pitch), and the initial error
  variance is raised to at least ``P_bias + std_w^2`` (one measurement's error: bias plus white
  noise, estimator.ini's std_w; keeps P positive definite).  The guide's example has
  ``std_dp_L = 2 m`` with a 2 m posm bias and 1.5 m posm noise: the initial horizontal std
  becomes 2.5 m (a 2 m std made ``dp + b_posm`` exactly zero in P0, while it is the white
  noise of the measurement used: tests/test_est_montecarlo.py measures the NEES).  The
  Estimator does not process that same measurement again (navlab.estimator.inputs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.config import CovMatrixConfig, EstimatorConfig, load_config
from navlab.estimator import naveq
from navlab.estimator.inputs import DEG, bias_model, white_noise
from navlab.estimator.states import AIDING_SENSORS, StateLayout
from navlab.core.workdir import data_dir


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def make_cov_matrix(cfg: EstimatorConfig, cov: CovMatrixConfig, layout: StateLayout) -> np.ndarray:
    """The (n, n) initial covariance (module docstring) [state units squared]."""
    n = layout.n
    bstd, _ = bias_model(cfg, layout)
    Pb = bstd ** 2
    off = {g: layout.offset(g) for g in layout.bias_groups}
    nav0 = naveq.init_nav_state(cfg.Latitude_deg * DEG, cfg.Longitude_deg * DEG,
                                cfg.Wander_azimuth_deg * DEG, cfg.z, cfg.roll_deg * DEG,
                                cfg.pitch_deg * DEG, cfg.yaw_deg * DEG,
                                np.array([cfg.v_EB_B_x, cfg.v_EB_B_y, cfg.v_EB_B_z]))
    R_LB, v_L = nav0.R_LB, nav0.v_EB_L
    var_p = cov.vec("std_dp_L").astype(float) ** 2
    var_e = (cov.vec("std_e_LB_L_{}_deg") * DEG) ** 2
    S_B = np.diag(cov.vec("std_dv_EB_B") ** 2)
    use = {s: bool(getattr(cov, f"{s}_was_used_for_init")) and s in layout.sensors
           for s in AIDING_SENSORS}
    Rw = {s: white_noise(cfg, s) ** 2 for s in layout.sensors}
    if use["posm"]:
        o = off["posm"]
        var_p[0:2] = np.maximum(var_p[0:2], Pb[o - 9:o - 7] + Rw["posm"])
    if use["depthm"]:
        o = off["depthm"]
        var_p[2] = max(var_p[2], Pb[o - 9] + Rw["depthm"][0])
    if use["cmps"]:
        o = off["cmps"]
        var_e[2] = max(var_e[2], Pb[o - 9] + Rw["cmps"][0])
    if use["DVL"]:
        o = off["DVL"]
        S_B = np.diag(np.maximum(np.diag(S_B), Pb[o - 9:o - 6] + Rw["DVL"]))
    # covariance of the primitive errors [dp_L, dv_B, eps_L, biases], then dv_B -> dv_L
    Pq = np.zeros((n, n))
    Pq[0:3, 0:3] = np.diag(var_p)
    Pq[3:6, 3:6] = S_B
    Pq[6:9, 6:9] = np.diag(var_e)
    Pq[9:, 9:] = np.diag(Pb)
    if use["posm"]:
        o = off["posm"]
        for i in range(2):
            Pq[i, o + i] = Pq[o + i, i] = -Pb[o - 9 + i]
    if use["depthm"]:
        o = off["depthm"]
        Pq[2, o] = Pq[o, 2] = -Pb[o - 9]
    if use["DVL"]:
        o = off["DVL"]
        for i in range(3):
            Pq[3 + i, o + i] = Pq[o + i, 3 + i] = -Pb[o - 9 + i]
    if use["cmps"]:
        o = off["cmps"]
        Pq[8, o] = Pq[o, 8] = -Pb[o - 9]
    T = np.eye(n)                        # dv_L = R_LB dv_B - [v_L]x eps
    T[3:6, 3:6] = R_LB
    T[3:6, 6:9] = -_skew(v_L)
    P = T @ Pq @ T.T
    return 0.5 * (P + P.T)


def make_and_save_cov_matrix(workdir) -> Path:
    """Write ``initial_P_KF_u.txt`` in ``workdir`` from cov_matrix.ini + estimator.ini; returns
    its path.  The state vector has sensor states for the sensors present in data/."""
    workdir = Path(workdir)
    cfg = load_config(EstimatorConfig, workdir)
    cov = load_config(CovMatrixConfig, workdir)
    present = datafiles.present_sensors(data_dir(workdir))
    layout = StateLayout.for_sensors([s for s in AIDING_SENSORS if s in present])
    P = make_cov_matrix(cfg, cov, layout)
    return datafiles.write_covariance(workdir / datafiles.COVARIANCE_FILE, P)
