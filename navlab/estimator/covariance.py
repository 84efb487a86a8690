"""navlab-cov: the initial Kalman filter covariance ``initial_P_KF_u.txt`` (guide 3.6, C.2, E.2.2).

From ``cov_matrix.ini`` (uncertainty of the initial estimate in ``estimator.ini``) and the sensor
models of ``estimator.ini``, for the error state of :mod:`navlab.estimator.layout` (order
``dp_L(3) dv_L(3) eps_L(3) gyro(3) acc(3)`` then each aiding sensor's bias block, for the sensors
present in data/):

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
  covariance between the initial error and the bias state is ``-P_bias`` in the initial-error
  coordinates the sensor initialises (its definition's ``init_rows`` in ``[dp_L, dv_B, eps_L]``:
  posm dp_xy; depthm dz; DVL dv_B, rotated into L; cmps eps_z, exact for zero pitch; the
  sensor's ``init_map`` ``A`` when its axes differ: the error is ``-A (bias + noise)``, velm's
  ``A = R_BN`` at the initial attitude), and the
  initial error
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
from navlab.core.errorstate import DV, EPS, N_NAV, wander_and_tanlat
from navlab.core.rotation import rpy_north_and_wa2R_LB, skew
from navlab.estimator.inputs import bias_model, initial_nav_state
from navlab.estimator.layout import StateLayout
from navlab.sensors import configs, files as sensor_files, registry

__all__ = ["make_cov_matrix", "make_and_save_cov_matrix"]

_DEG = np.pi / 180.0


def make_cov_matrix(cfg, cov, layout: StateLayout) -> np.ndarray:
    """The (n, n) initial covariance (module docstring) [state units squared] from estimator.ini
    ``cfg`` and cov_matrix.ini ``cov``."""
    n = layout.n
    bstd, _ = bias_model(cfg, layout)
    Pb = bstd ** 2
    nav0 = initial_nav_state(cfg)
    R_LB, v_L = nav0.R_LB, nav0.v_EB_L
    # variances of the primitive initial errors [dp_L, dv_B, eps_L]
    var = np.concatenate([cov.vec("std_dp_L").astype(float) ** 2, cov.vec("std_dv_EB_B") ** 2,
                          (cov.vec("std_e_LB_L_{}_deg") * _DEG) ** 2])
    used = [s for s in registry.aiding_sensors()
            if s.name in layout.sensors and getattr(cov, f"{s.name}_was_used_for_init")]
    alpha, _ = wander_and_tanlat(np.ascontiguousarray(nav0.R_EL))
    R_NB = np.asarray(rpy_north_and_wa2R_LB(0.0, 0.0, alpha, 0.0)) @ R_LB
    maps = {s.name: s.init_map(R_NB) for s in used}     # error = -A (bias + noise)
    for s in used:
        b = layout.bias_slice(s.name)
        Rw = s.white_std(cfg) ** 2
        A = maps[s.name]
        for i, r in enumerate(s.init_rows):
            var[r] = max(var[r], sum(A[i, k] ** 2 * (Pb[b.start + k] + Rw[k])
                                     for k in range(A.shape[1])))
    # covariance of the primitive errors [dp_L, dv_B, eps_L, biases], then dv_B -> dv_L
    Pq = np.zeros((n, n))
    Pq[:N_NAV, :N_NAV] = np.diag(var)
    Pq[N_NAV:, N_NAV:] = np.diag(Pb)
    for s in used:
        b = layout.bias_slice(s.name)
        o = layout.offset(s.name)
        A = maps[s.name]
        for i, r in enumerate(s.init_rows):
            for k in range(A.shape[1]):
                if A[i, k] != 0.0:
                    Pq[r, o + k] = Pq[o + k, r] = -A[i, k] * Pb[b.start + k]
    T = np.eye(n)                        # dv_L = R_LB dv_B - [v_L]x eps
    T[DV, DV] = R_LB
    T[DV, EPS] = -skew(v_L)
    P = T @ Pq @ T.T
    return 0.5 * (P + P.T)


def make_and_save_cov_matrix(workdir) -> Path:
    """Write ``initial_P_KF_u.txt`` in ``workdir`` from cov_matrix.ini + estimator.ini; returns
    its path.  The state vector has sensor states for the sensors present in data/."""
    cfg = configs.load_estimator_config(workdir)
    cov = configs.load_cov_matrix_config(workdir)
    present = sensor_files.present_in(workdir)
    layout = StateLayout.for_sensors(present, cfg)
    P = make_cov_matrix(cfg, cov, layout)
    return datafiles.write_covariance(Path(workdir) / datafiles.COVARIANCE_FILE, P)
