"""Vehicle profiles of ``navlab-new real --vehicle NAME``: template values that fit the vehicle.

The template ini files hold the guide's example values, which are a HUGIN AUV's (a tactical-grade
IMU, DVL, pressure depth, compass, DGPS at the surface).  A profile changes only the keys where
another vehicle needs another value, each with the reason written into the file as its comment, so
a user sees what was chosen and why.  Values that belong to one installation (lever arms, mounting,
time lags, the initial position) are never guessed: the comments of those keys say how to measure
them.  Every profile's keys and values are checked against the ini dataclasses when a working
directory is made (:func:`profile_items`), and by tests/test_templates.py.

The land profiles (``car``, ``walker``) carry the rtk-drive and walk examples' choices for a
consumer MEMS IMU with a GNSS receiver (docs/real-data.md gives the measurements behind them),
except the walk's IMU noise and bias values, which navlab-tune estimated on that walk alone: the
walker starts from the datasheet's and tunes its own (docs/tutorial-own-data.md);
``ship`` a surface vessel with GNSS, a gyrocompass and a tactical-grade IMU; ``auv`` is the guide's
HUGIN example as it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Setting", "VehicleProfile", "VEHICLES", "DEFAULT_VEHICLE", "vehicle"]


@dataclass(frozen=True)
class Setting:
    """A template value and why this vehicle has it (the comment written after the value)."""
    value: Any
    why: str


@dataclass(frozen=True)
class VehicleProfile:
    """A vehicle's template values: ``files`` maps an ini file name (estimator.ini, preproc.ini,
    cov_matrix.ini) to ``{key: Setting}``; ``summary`` is printed and heads every file."""
    name: str
    summary: str
    files: dict[str, dict[str, Setting]] = field(default_factory=dict)


def _xyz(prefix: str, value, why: str, axes: str = "xyz") -> dict[str, Setting]:
    return {f"{prefix}{a}": Setting(value, why) for a in axes}


_MEMS_IMU = {
    **_xyz("pd_mn_gyro_", 6.63e-5, "a consumer MEMS gyro's angle random walk, 0.0038 deg/s/sqrt(Hz) "
           "(TDK ICM45686 datasheet); put your IMU's (docs/noise-parameters.md, navlab-allan)"),
    **_xyz("std_Domg_gyro_bias_", 1.45e-3, "300 deg/h: a consumer MEMS gyro's in-run bias change "
           "(temperature, g-sensitivity), as the rtk-drive example"),
    **_xyz("T_Domg_gyro_bias_", 60.0, "MEMS bias wanders within a minute"),
    **_xyz("pd_mn_acc_", 6.86e-4, "70 ug/sqrt(Hz): a consumer MEMS accelerometer's velocity random "
           "walk (TDK ICM45686 datasheet); put your IMU's"),
    **_xyz("std_Df_acc_bias_", 0.05, "5 mg: a MEMS accelerometer's in-run bias with misalignment"),
    **_xyz("T_Df_acc_bias_", 60.0, "MEMS bias wanders within a minute"),
    "n_of_k_KF_per_reset": Setting(1, "MEMS errors grow fast: feed the estimate back at every KF "
                                   "step"),
    "max_KF_interval_s": Setting(0.1, "a land vehicle turns within seconds: a KF step at least "
                                 "every 0.1 s keeps the error model linear"),
    "use_ZARU": Setting(1, "at a stop the gyros see only their bias (a MEMS gyro cannot see the "
                        "Earth rate): zero angular-rate updates in the ZUPT intervals"),
    "pd_w_ZARU": Setting(8e-4, "rad/sqrt(s): the gyro noise plus engine or hand vibration at rest"),
    **{f"innov_gate_{s}_pct": Setting(99.9999, "real GNSS and land-vehicle constraints have "
                                      "outliers: reject beyond the 99.9999 % chi-square quantile")
       for s in ("posm", "depthm", "velm", "ZUPT", "ZARU", "NHC")},
    "innov_gate_max_in_row": Setting(4, "after 4 rejections in a row take the next one anyway "
                                     "(the filter, not the sensor, may be off)"),
}

#: the guide's lever arms are HUGIN's (metres): another vehicle starts from zero, to be measured
_LEVER_ARMS = {f"p_Bref_B{part}_B{a}": Setting(0.0, "m: MEASURE it on your vehicle (x forward, "
                                               "y right, z down from the reference point)")
               for part in ("IMU", "posm", "depthm", "DVL") for a in "xyz"}

_GNSS_IMPORT = {
    **_LEVER_ARMS,
    **_xyz("std_w_GPS_fxd_", 0.02, "m: added in quadrature to the receiver's per-epoch std, which "
           "leaves out multipath and the antenna phase centre (the rtk-drive example)", "xy"),
    "wht_part_GPS": Setting(1.0, "the receiver's per-epoch std is taken as white noise"),
    **_xyz("std_GPS_bias_fxd_", 0.02, "m: a slowly varying GNSS error (multipath)", "xy"),
    "col_part_GPS": Setting(0.0, "no part of the per-epoch std is a bias"),
    "use_entire_interval_first_time": Setting(1, "an imported log is used whole (no interactive "
                                              "interval choice)"),
    "use_entire_interval_second_time": Setting(1, "likewise after the figures"),
    "skip_wildpoint_edit": Setting(1, "no interactive wild-point editing: the innovation gates "
                                   "reject outliers"),
    "IMU_gyro_bias_from_static": Setting(1, "MEMS gyros cannot gyrocompass: the mean rate of the "
                                         "static start is their bias (the start must be static)"),
    "rtk_max_Q": Setting(2, "RTKLIB solutions: keep fixes (Q 1) and floats (Q 2), not single "
                         "points"),
    "rtk_velocity": Setting(1, "use the receiver's Doppler velocity (velm) where the log has it"),
    "ZUPT_detect_speed_mps": Setting(0.05, "m/s: GNSS speed below this for ZUPT_min_duration_s "
                                     "is a stop (ZUPT intervals)"),
}

_LAND_COV = {
    "std_e_LB_L_x_deg": Setting(0.5, "deg: MEMS levelling at the static start"),
    "std_e_LB_L_y_deg": Setting(0.5, "deg: MEMS levelling at the static start"),
    "std_e_LB_L_z_deg": Setting(5.0, "deg: the initial yaw comes from the GNSS course "
                                "(data/initial_yaw.txt), not from the gyros"),
    **_xyz("std_dv_EB_B_", 0.05, "m/s: the run starts at rest"),
    "DVL_was_used_for_init": Setting(0, "no DVL on this vehicle"),
    "cmps_was_used_for_init": Setting(0, "no compass: the yaw is the GNSS course's"),
}

_CAR = VehicleProfile(
    "car", "a car or another wheeled vehicle: consumer MEMS IMU, GNSS receiver (RTKLIB or CSV "
    "import), non-holonomic constraint, stops as ZUPT/ZARU (the rtk-drive example's tuning)",
    {"estimator.ini": {
        **_MEMS_IMU,
        "use_NHC": Setting(1, "a wheeled vehicle does not slide sideways or jump: no lateral and "
                           "vertical velocity at the rear axle"),
        "NHC_rate_hz": Setting(1, "Hz: the constraint's own errors (slip, camber, bumps) are "
                               "correlated: applied once a second, not at every KF step"),
        **_xyz("p_BIMU_BNHC_B", 0.0, "m: MEASURE the IMU-to-rear-axle-centre lever arm (x forward, "
               "y right, z down); 0 puts the constraint at the IMU"),
        "NHC_vertical_dx_m": Setting(1.3, "m: no vertical velocity half a passenger car's "
                                     "wheelbase ahead of the rear axle; put your vehicle's"),
    }, "preproc.ini": {**_GNSS_IMPORT, "yaw_init_speed_mps": Setting(
        3.0, "m/s: the GNSS course of a car is reliable above walking speed"),
        "wp_posm_velocity_limit": Setting(70.0, "m/s: a position implying more than a car's "
                                          "top speed from its neighbours is a wild point")},
        "cov_matrix.ini": dict(_LAND_COV)})

_WALKER = VehicleProfile(
    "walker", "a person walking with a handheld or worn IMU and a GNSS receiver: consumer MEMS "
    "IMU (datasheet values: tune them on your own data, docs/tuning.md; the walk example's "
    "are tuned on its own), stops as ZUPT/ZARU, NO non-holonomic constraint",
    {"estimator.ini": {
        **_MEMS_IMU,
        "use_NHC": Setting(0, "a person is not a wheeled vehicle: with the car's constraint the "
                           "walk example's smoothed outage errors at 15/30/60 s grow from "
                           "0.18/0.53/3.72 m to 1.44/2.70/3.18 m and the real-time error is "
                           "2.5-3.5 times its own std (docs/real-data.md)"),
    }, "preproc.ini": dict(_GNSS_IMPORT), "cov_matrix.ini": dict(_LAND_COV)})

_SHIP = VehicleProfile(
    "ship", "a surface vessel: GNSS positions (height as depthm), a gyrocompass or GNSS compass "
    "(cmps), a tactical-grade IMU, no DVL; never stops, slides sideways (no ZUPT, no NHC)",
    {"estimator.ini": {
        "std_w_cmps_deg": Setting(0.1, "deg: a marine gyrocompass's short-term noise"),
        "std_Dyaw_cmps_bias_deg": Setting(0.5, "deg: its settle-point and speed/latitude error "
                                          "(IMO: 0.75 deg sec(latitude))"),
        "T_Dyaw_cmps_bias": Setting(3600.0, "s: the settle-point error changes slowly"),
        "std_w_depthm": Setting(3.0, "m: GNSS height as depth (a standard receiver; RTK: a few "
                                "cm); the import's per-epoch std overrides it"),
        "std_Dz_depthm_bias": Setting(2.0, "m: GNSS height bias (atmosphere, multipath)"),
        "T_Dz_depthm_bias": Setting(60.0, "s"),
        **{f"innov_gate_{s}_pct": Setting(99.9999, "real GNSS and compass data have outliers")
           for s in ("posm", "depthm", "cmps", "velm")},
        "innov_gate_max_in_row": Setting(4, "after 4 rejections in a row take the next one "
                                         "anyway"),
    }, "preproc.ini": {
        **_LEVER_ARMS,
        "wp_posm_velocity_limit": Setting(15.0, "m/s: a position implying more than 15 m/s "
                                          "(29 kn) from its neighbours is a wild point"),
        "rtk_velocity": Setting(1, "use the receiver's Doppler velocity (velm) where the log "
                                "has it"),
    }, "cov_matrix.ini": {
        "std_e_LB_L_z_deg": Setting(1.0, "deg: the gyrocompass gives the initial yaw"),
        "DVL_was_used_for_init": Setting(0, "no DVL on a surface vessel"),
    }})

_AUV = VehicleProfile(
    "auv", "an AUV: the guide's HUGIN example as it is (tactical-grade IMU, DVL bottom track, "
    "pressure depth, compass, DGPS/HiPAP positions)")

#: every profile by name, in the order of ``navlab-new real --vehicle``'s choices
VEHICLES: dict[str, VehicleProfile] = {p.name: p for p in (_CAR, _WALKER, _AUV, _SHIP)}
#: the profile of ``navlab-new real`` without ``--vehicle`` (the guide's example)
DEFAULT_VEHICLE = "auv"


def vehicle(name: str) -> VehicleProfile:
    """The profile called ``name`` (a ConfigError naming the choices for another name)."""
    from navlab.core.errors import ConfigError
    try:
        return VEHICLES[name]
    except KeyError:
        raise ConfigError(f"unknown vehicle {name!r}; choose one of {', '.join(VEHICLES)}",
                          key="--vehicle") from None
