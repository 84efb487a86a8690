"""The Estimator's ini files (guide 3.6, 5.2.2, 5.3, Appendix E.2): their general keys, in parts.

``estimator.ini`` is assembled by :mod:`navlab.sensors.configs`: :data:`EST_HEAD` (interval,
smoothing, reset rate, files, the initial navigation state), then the IMU's model keys and every
registered sensor's (white noise plus a first-order Markov bias, the same parameter names as the
sensor simulators), each defined with its sensor in navlab/sensors/.  ``cov_matrix.ini`` (the
initial uncertainty used by navlab-cov to make ``initial_P_KF_u.txt``) is :data:`COV_HEAD` plus one
``<sensor>_was_used_for_init`` key per aiding sensor.
"""

from __future__ import annotations

from navlab.core.config.base import KeyFields, Section, key_fields
from navlab.core.config.simulator import DEFAULT_MAX_MEMORY_MB
from navlab.core.config.initial import initial_state_keys

__all__ = ["EST_HEAD", "est_cross_check", "COV_HEAD", "was_used_for_init_key"]

_G = Section("General parameters")

EST_HEAD: KeyFields = key_fields(
    use_entire_IMU_interval=_G.key(
        "-", "use the entire IMU interval (1) or est_starttime/stoptime_desired (0)", "flag01",
        ex=1),
    est_starttime_desired=_G.key(
        "s", "desired start time (nearest IMU step), used if use_entire_IMU_interval = 0", ex=45),
    est_stoptime_desired=_G.key(
        "s", "desired stop time (nearest IMU step), used if use_entire_IMU_interval = 0", ex=200),
    make_smoothed_estimates=_G.key("-", "make smoothed (RTS) estimates (0 or 1)", "flag01",
        ex=1),
    n_of_k_KF_per_reset=_G.key(
        "-", "number of Kalman filter steps per reset of the navigation equations", "count", ex=5),
    naveq_only=_G.key("-", "run only the navigation equations, no estimation (0 or 1)",
        "flag01", ex=0),
    auto_create_cov_matrix=_G.key(
        "-", "make initial_P_KF_u.txt from cov_matrix.ini before estimating (0 or 1)", "flag01",
        ex=1),
    initial_P_KF_from_file=_G.key(
        "-", "read the initial covariance from initial_P_KF_u.txt (1) or assume a perfect "
        "initialization (0)", "flag01", ex=1),
    skip_estimation_plot=_G.key("-", "skip the plot menu at the end (0 or 1)", "flag01",
        ex=0),
    save_est_data_to_files=_G.key(
        "-", "also save all estimation results as txt files (0 or 1)", "flag01", ex=0),
    max_KF_interval_s=_G.key(
        "s", "longest time the Kalman filter goes without a step (it then predicts without "
        "measurements)", "positive", default=1.0, ext=True),
    max_memory_MB=_G.key(
        "MB", "memory the filter's history for the smoother may take; beyond it the history "
        "is kept in a temporary file (docs/performance.md)", "positive",
        default=DEFAULT_MAX_MEMORY_MB, ext=True),
    yaw_search_hypotheses=_G.key(
        "-", "initial yaw search: number of filters at initial yaws spaced 360/n deg from "
        "yaw_deg, the most likely kept (1: off; docs/estimator.md section 6)", "count",
        default=1, ext=True),
    yaw_search_window_s=_G.key(
        "s", "initial yaw search: length of the filters' run from the start", "positive",
        default=60.0, ext=True),
) + initial_state_keys("Naveq initialization")


def est_cross_check(self) -> None:
    """estimator.ini: a chosen interval must not be empty."""
    if self.use_entire_IMU_interval == 0 and \
            not self.est_stoptime_desired > self.est_starttime_desired:
        raise self.error("est_stoptime_desired",
                         f"est_stoptime_desired = {self.est_stoptime_desired:g} s must be "
                         f"later than est_starttime_desired = "
                         f"{self.est_starttime_desired:g} s")


_A = Section("Initial naveq uncertainty: attitude (e_LB_L)")
_V = Section("Initial naveq uncertainty: velocity (dv_EB_B)")
_P = Section("Initial naveq uncertainty: position (dp_L)")
_C = Section("Correlations: aiding sensors used for the initial estimate")

COV_HEAD: KeyFields = key_fields(
    std_e_LB_L_x_deg=_A.key("deg", "initial attitude std about L x (roll when yaw and "
        "pitch are 0)", "std", ex=0.2),
    std_e_LB_L_y_deg=_A.key("deg", "initial attitude std about L y (pitch when yaw and "
        "roll are 0)", "std", ex=0.2),
    std_e_LB_L_z_deg=_A.key("deg", "initial attitude std about L z (yaw/heading when "
        "roll and pitch are 0)", "std", ex=2),
    std_dv_EB_B_x=_V.key("m/s", "initial velocity std, fore-aft", "std", ex=0.1),
    std_dv_EB_B_y=_V.key("m/s", "initial velocity std, starboard-port", "std", ex=0.1),
    std_dv_EB_B_z=_V.key("m/s", "initial velocity std, down-up", "std", ex=0.1),
    std_dp_L_x=_P.key("m", "initial position std, north (L x)", "std", ex=2),
    std_dp_L_y=_P.key("m", "initial position std, east (L y)", "std", ex=2),
    std_dp_L_z=_P.key("m", "initial position std, down (L z)", "std", ex=0.3),
)


def was_used_for_init_key(sensor: str, meaning: str, optional: bool = False) -> KeyFields:
    """The ``<sensor>_was_used_for_init`` key of cov_matrix.ini (required, guide E.2.2).

    Parameters
    ----------
    sensor : str
        The aiding sensor's name (``posm``, ``depthm``, ``DVL``, ``cmps``, ...).
    meaning : str
        The key's meaning (templates and docs), from the sensor's definition.
    optional : bool
        A navlab extension's sensor: the key may be absent (default and template value 0), so
        working directories written before the sensor existed still load.

    Returns
    -------
    KeyFields
        The one flag key (0 or 1) in the section "Correlations: aiding sensors used for the
        initial estimate".
    """
    if optional:
        return key_fields(**{f"{sensor}_was_used_for_init": _C.key("-", meaning, "flag01", ex=0,
                                                                   default=0, ext=True)})
    return key_fields(**{f"{sensor}_was_used_for_init": _C.key("-", meaning, "flag01", ex=1)})
