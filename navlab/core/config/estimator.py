"""The Estimator's ini files (guide 3.6, 5.2.2, 5.3, Appendix E.2).

``estimator.ini``: interval, smoothing, reset rate, initial navigation state and the Kalman filter's
sensor models (same parameter names as the sensor simulators; the filter models each sensor error as
white noise plus a first-order Markov bias).  ``cov_matrix.ini``: the initial uncertainty used by
navlab-cov to make ``initial_P_KF_u.txt``.
"""

from __future__ import annotations

from dataclasses import dataclass

from navlab.core.config.base import IniConfig, Section

__all__ = ["EstimatorConfig", "CovMatrixConfig"]

_G = Section("General parameters")
_N = Section("Naveq initialization")
_GN = Section("Gyro continuous measurement noise, angular random walk (mn_gyro)")
_GB = Section("Gyro bias (Domg_gyro_bias)")
_AN = Section("Accelerometer continuous measurement noise (mn_acc)")
_AB = Section("Accelerometer bias (Df_acc_bias)")
_PW = Section("posm white measurement noise (w_posm_dp), in L")
_PB = Section("posm bias (Dp_posm_bias), in L")
_DW = Section("depthm white measurement noise (w_depthm)")
_DB = Section("depthm bias (Dz_depthm_bias)")
_VW = Section("DVL white measurement noise (w_DVL), in B")
_VB = Section("DVL bias (Dv_DVL_bias), in B")
_CW = Section("cmps measurement noise (w_cmps)")
_CB = Section("cmps bias (Dyaw_cmps_bias)")
_Z = Section("ZUPT (zero velocity update, guide 5.3)")


@dataclass(kw_only=True)
class EstimatorConfig(IniConfig):
    """``estimator.ini``: general Estimator parameters, initial state and KF sensor models."""

    FILENAME = "estimator.ini"
    DESCRIPTION = ("Estimator parameters, read by navlab-est, navlab-cov and navlab-init "
                   "(guide 3.6, E.2.1).")

    use_entire_IMU_interval: int = _G.key(
        "-", "use the entire IMU interval (1) or est_starttime/stoptime_desired (0)", "flag01",
        ex=1)
    est_starttime_desired: float = _G.key(
        "s", "desired start time (nearest IMU step), used if use_entire_IMU_interval = 0", ex=45)
    est_stoptime_desired: float = _G.key(
        "s", "desired stop time (nearest IMU step), used if use_entire_IMU_interval = 0", ex=200)
    make_smoothed_estimates: int = _G.key("-", "make smoothed (RTS) estimates (0 or 1)", "flag01",
                                          ex=1)
    n_of_k_KF_per_reset: int = _G.key(
        "-", "number of Kalman filter steps per reset of the navigation equations", "count", ex=5)
    naveq_only: int = _G.key("-", "run only the navigation equations, no estimation (0 or 1)",
                             "flag01", ex=0)
    auto_create_cov_matrix: int = _G.key(
        "-", "make initial_P_KF_u.txt from cov_matrix.ini before estimating (0 or 1)", "flag01",
        ex=1)
    initial_P_KF_from_file: int = _G.key(
        "-", "read the initial covariance from initial_P_KF_u.txt (1) or assume a perfect "
        "initialization (0)", "flag01", ex=1)
    skip_estimation_plot: int = _G.key("-", "skip the plot menu at the end (0 or 1)", "flag01",
                                       ex=0)
    save_est_data_to_files: int = _G.key(
        "-", "also save all estimation results as txt files (0 or 1)", "flag01", ex=0)
    max_KF_interval_s: float = _G.key(
        "s", "longest time the Kalman filter goes without a step (it then predicts without "
        "measurements)", "positive", default=1.0, ext=True)

    Latitude_deg: float = _N.key("deg", "initial latitude", "latitude", ex=60)
    Longitude_deg: float = _N.key("deg", "initial longitude", ex=10)
    Wander_azimuth_deg: float = _N.key("deg", "initial wander azimuth angle", ex=0)
    z: float = _N.key("m", "initial depth (z = p_LB_L_z), positive below sea level", ex=50)
    roll_deg: float = _N.key("deg", "initial roll", ex=0)
    pitch_deg: float = _N.key("deg", "initial pitch", ex=0)
    yaw_deg: float = _N.key("deg", "initial yaw", ex=90)
    v_EB_B_x: float = _N.key("m/s", "initial velocity v_EB_B, x (forward)", ex=2)
    v_EB_B_y: float = _N.key("m/s", "initial velocity v_EB_B, y (starboard)", ex=0)
    v_EB_B_z: float = _N.key("m/s", "initial velocity v_EB_B, z (down)", ex=0)

    pd_mn_gyro_x: float = _GN.key("rad/sqrt(s)", "gyro x noise power density", "std", ex=2.91e-5)
    pd_mn_gyro_y: float = _GN.key("rad/sqrt(s)", "gyro y noise power density", "std", ex=2.91e-5)
    pd_mn_gyro_z: float = _GN.key("rad/sqrt(s)", "gyro z noise power density", "std", ex=2.91e-5)
    std_Domg_gyro_bias_x: float = _GB.key("rad/s", "gyro x bias std", "std", ex=4.85e-6)
    std_Domg_gyro_bias_y: float = _GB.key("rad/s", "gyro y bias std", "std", ex=4.85e-6)
    std_Domg_gyro_bias_z: float = _GB.key("rad/s", "gyro z bias std", "std", ex=4.85e-6)
    T_Domg_gyro_bias_x: float = _GB.key("s", "gyro x bias time constant", "T", ex=600)
    T_Domg_gyro_bias_y: float = _GB.key("s", "gyro y bias time constant", "T", ex=600)
    T_Domg_gyro_bias_z: float = _GB.key("s", "gyro z bias time constant", "T", ex=600)
    pd_mn_acc_x: float = _AN.key("m/s^(3/2)", "accelerometer x noise power density", "std",
                                 ex=9.81e-5)
    pd_mn_acc_y: float = _AN.key("m/s^(3/2)", "accelerometer y noise power density", "std",
                                 ex=9.81e-5)
    pd_mn_acc_z: float = _AN.key("m/s^(3/2)", "accelerometer z noise power density", "std",
                                 ex=9.81e-5)
    std_Df_acc_bias_x: float = _AB.key("m/s^2", "accelerometer x bias std (incl. misalignment)",
                                       "std", ex=1.1e-2)
    std_Df_acc_bias_y: float = _AB.key("m/s^2", "accelerometer y bias std (incl. misalignment)",
                                       "std", ex=1.1e-2)
    std_Df_acc_bias_z: float = _AB.key("m/s^2", "accelerometer z bias std (incl. misalignment)",
                                       "std", ex=1.1e-2)
    T_Df_acc_bias_x: float = _AB.key("s", "accelerometer x bias time constant", "T", ex=600)
    T_Df_acc_bias_y: float = _AB.key("s", "accelerometer y bias time constant", "T", ex=600)
    T_Df_acc_bias_z: float = _AB.key("s", "accelerometer z bias time constant", "T", ex=600)

    std_w_posm_dp_x: float = _PW.key("m", "white noise std, L x", "std", ex=1.5)
    std_w_posm_dp_y: float = _PW.key("m", "white noise std, L y", "std", ex=1.5)
    std_posm_bias_is_depth_dependent: int = _PB.key(
        "-", "bias std grows with depth (acoustic positioning, HPR/HiPAP) (0 or 1)", "flag01",
        ex=0)
    std_Dp_posm_bias_angle_deg: float = _PB.key(
        "deg", "angular bias uncertainty, used if depth dependent", "std", ex=0.3)
    std_Dp_posm_bias_x: float = _PB.key("m", "bias std, L x, used if not depth dependent", "std",
                                        ex=2)
    std_Dp_posm_bias_y: float = _PB.key("m", "bias std, L y, used if not depth dependent", "std",
                                        ex=2)
    T_Dp_posm_bias_x: float = _PB.key("s", "bias time constant, L x", "T", ex=60)
    T_Dp_posm_bias_y: float = _PB.key("s", "bias time constant, L y", "T", ex=60)

    std_w_depthm: float = _DW.key("m", "white noise std", "std", ex=0.02)
    std_Dz_depthm_bias: float = _DB.key("m", "bias std", "std", ex=0.15)
    T_Dz_depthm_bias: float = _DB.key("s", "bias time constant", "T", ex=100)

    std_w_DVL_x: float = _VW.key("m/s", "white noise std, x", "std", ex=6e-3)
    std_w_DVL_y: float = _VW.key("m/s", "white noise std, y", "std", ex=6e-3)
    std_w_DVL_z: float = _VW.key("m/s", "white noise std, z", "std", ex=6e-3)
    std_Dv_DVL_bias_x: float = _VB.key("m/s", "bias std, x", "std", ex=3e-3)
    std_Dv_DVL_bias_y: float = _VB.key("m/s", "bias std, y", "std", ex=3e-3)
    std_Dv_DVL_bias_z: float = _VB.key("m/s", "bias std, z", "std", ex=3e-3)
    T_Dv_DVL_bias_x: float = _VB.key("s", "bias time constant, x", "T", ex=800)
    T_Dv_DVL_bias_y: float = _VB.key("s", "bias time constant, y", "T", ex=800)
    T_Dv_DVL_bias_z: float = _VB.key("s", "bias time constant, z", "T", ex=800)

    std_w_cmps_deg: float = _CW.key("deg", "white noise std", "std", ex=0.01)
    std_Dyaw_cmps_bias_deg: float = _CB.key("deg", "bias std (specification 0.7 deg * sec(lat))",
                                            "std", ex=0.9)
    T_Dyaw_cmps_bias: float = _CB.key("s", "bias time constant", "T", ex=600)

    std_w_ZUPT: float = _Z.key("m/s", "ZUPT measurement noise std (velocity relative to E)",
                               "std", default=0.01, ext=True)

    def cross_check(self) -> None:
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


@dataclass(kw_only=True)
class CovMatrixConfig(IniConfig):
    """``cov_matrix.ini``: uncertainty of the initial estimate of estimator.ini (for navlab-cov)."""

    FILENAME = "cov_matrix.ini"
    DESCRIPTION = ("Values for the initial Kalman filter covariance matrix, read by navlab-cov "
                   "(guide 3.6, E.2.2).\nMake sure estimator.ini has the correct values first.")

    std_e_LB_L_x_deg: float = _A.key("deg", "initial attitude std about L x (roll when yaw and "
                                     "pitch are 0)", "std", ex=0.2)
    std_e_LB_L_y_deg: float = _A.key("deg", "initial attitude std about L y (pitch when yaw and "
                                     "roll are 0)", "std", ex=0.2)
    std_e_LB_L_z_deg: float = _A.key("deg", "initial attitude std about L z (yaw/heading when "
                                     "roll and pitch are 0)", "std", ex=2)
    std_dv_EB_B_x: float = _V.key("m/s", "initial velocity std, fore-aft", "std", ex=0.1)
    std_dv_EB_B_y: float = _V.key("m/s", "initial velocity std, starboard-port", "std", ex=0.1)
    std_dv_EB_B_z: float = _V.key("m/s", "initial velocity std, down-up", "std", ex=0.1)
    std_dp_L_x: float = _P.key("m", "initial position std, north (L x)", "std", ex=2)
    std_dp_L_y: float = _P.key("m", "initial position std, east (L y)", "std", ex=2)
    std_dp_L_z: float = _P.key("m", "initial position std, down (L z)", "std", ex=0.3)
    posm_was_used_for_init: int = _C.key("-", "posm gave the initial position (0 or 1)", "flag01",
                                         ex=1)
    depthm_was_used_for_init: int = _C.key("-", "depthm gave the initial depth (0 or 1)",
                                           "flag01", ex=1)
    DVL_was_used_for_init: int = _C.key("-", "DVL gave the initial velocity (0 or 1)", "flag01",
                                        ex=1)
    cmps_was_used_for_init: int = _C.key("-", "cmps gave the initial heading (0 or 1)", "flag01",
                                         ex=1)
