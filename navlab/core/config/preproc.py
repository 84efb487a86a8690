"""Preproc's ini file (guide Appendix C.1 and E.3): ``preproc.ini``.

File selection, automated user input, wild-point detection tuning (C.1.1), lever arms from the
reference point Bref to each sensor (in B: x forward, y starboard, z down), sensor misalignment,
known constant IMU errors and the models that turn the sensors' reported quality numbers into
``<sensor>_est_quality.txt`` (guide 5.2.2.2).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from navlab.core.config.base import IniConfig, Section, key_fields

__all__ = ["PreprocConfig", "dvl_preproc_keys", "preproc_config_for"]

_F = Section("File numbers")
_U = Section("Automated user input")
_W = Section("Tuning of automatic wildpoint detection (posm)")
_S = Section("Which position measurement to use")
_L = Section("Lever arms: vector from Bref to each sensor, in B (x forward, y starboard, z down)")
_M = Section("Misalignment of the sensor relative to the true B (from true to error)")
_K = Section("Known constant sensor errors (compensated by preproc)")
_H = Section("posm quality: combined DGPS-HiPAP")
_G = Section("posm quality: GPS from own receiver")
_P = Section("posm quality: position received onboard ship (ShipGPS)")
_I = Section("Import of a CSV IMU + RTKLIB solution (navlab extension: navlab-preproc --import "
             "rtklib)")
_C = Section("Sensor CSV logs (navlab extension: navlab-preproc --import csv, docs/preproc.md)")
_CSV_SENSORS = {"IMU": "IMU rates or increments", "posm": "positions (GNSS)",
                "depthm": "depth (pressure sensor)", "DVL": "DVL velocity over ground",
                "cmps": "heading (compass / attitude sensor)"}


def _csv_file_keys(sensor: str, what: str | None = None) -> tuple:
    """file, delimiter, header lines, time columns, time format, time system, time unit."""
    what = what or _CSV_SENSORS[sensor]
    return (
        _C.key("-", f"CSV log of the {what}, relative to the working directory ('' = none)",
               "path", default="", ext=True),
        _C.key("-", f"{sensor} CSV field delimiter: auto, ',', ';', tab, space, '|'", "string",
               default="auto", ext=True),
        _C.key("-", f"{sensor} CSV lines before the first data row; the last of them names the "
               "columns (0: no header, columns by number)", "count0", default=1, ext=True),
        _C.key("-", f"{sensor} CSV time column (name or 1-based number; two, e.g. 'Date, Time', "
               "are joined with a blank)", "string", default="", ext=True),
        _C.key("-", f"{sensor} CSV time format: '' a number, else a strptime format, e.g. "
               "'%Y-%m-%d %H:%M:%S.%f' (quote it: % starts a comment)", "string", default="",
               ext=True),
        _C.key("-", f"{sensor} CSV time system: utc (UNIX s), gpst (GPST calendar s), gps_sow "
               "(GPS seconds of week, csv_gps_week), relative (s after "
               "csv_relative_time_origin_unix)", "string", default="utc", ext=True),
        _C.key("-", f"{sensor} CSV unit of a numeric time: s, ms, us, ns", "string",
               default="s", ext=True))


_IMU_C = _csv_file_keys("IMU")
_posm_C = _csv_file_keys("posm")
_depthm_C = _csv_file_keys("depthm")
_cmps_C = _csv_file_keys("cmps")


def _lever(sensor: str, ex: tuple[float, float, float]) -> tuple:
    return tuple(_L.key("m", f"lever arm Bref to {sensor}, {a}", ex=e)
                 for a, e in zip(("x (forward)", "y (starboard)", "z (down)"), ex))


def _misalign(sensor: str) -> tuple:
    return tuple(_M.key("deg", f"{sensor} misalignment, {a}", ex=0)
                 for a in ("roll", "pitch", "yaw"))


_IMU_L = _lever("IMU", (-3.620, 0, 0.076))
_posm_L = _lever("posm (transducer 324, above 1000 m)", (-3.4747, -0.215, -0.3967))
_depthm_L = _lever("depthm", (-3.620, -0.145, 0.284))
_cmps_L = _lever("cmps (not relevant for an orientation sensor)", (0, 0, 0))
_cmps_M = _misalign("cmps")


def dvl_preproc_keys(name: str, lever_ex=(0.0, 0.0, 0.0), hugin: bool = False) -> dict:
    """The preproc.ini keys of the bottom-tracking DVL ``name``, declared once for every DVL:
    the first (``name = "DVL"``: ``p_Bref_BDVL_Bx`` ..., ``DVL_roll_deg`` ..., ``DVL_sf_x`` ...,
    ``csv_DVL_*``, ``DVL_water_track``) and a further one (``DVL2``: ``p_Bref_BDVL2_Bx`` ...,
    ``DVL2_roll_deg`` ..., ``DVL2_sf_x`` ..., ``csv_DVL2_*``, ``DVL2_water_track``).

    Parameters
    ----------
    name : str
        The DVL's name; its water track is ``<name>wt``.
    lever_ex : tuple of 3 float
        The lever arm's example values [m] (the keys are required, as the guide's).
    hugin : bool
        The DVL has HUGIN raw logs (``raw_DVL`` ``valid`` column; the first DVL only), named in
        the water-track key's meaning.

    Returns
    -------
    dict
        key -> dataclass field (:meth:`Section.key`), in file order: lever arm (3),
        misalignment (3), scale factor (3), the CSV column map, ``<name>_water_track``.
    """
    n = name
    lever = _lever(n, lever_ex)
    mis = _misalign(n)
    csv = _csv_file_keys(n, f"{n} velocity over ground")
    out = {f"p_Bref_B{n}_B{a}": k for a, k in zip("xyz", lever)}
    out.update({f"{n}_{a}_deg": k for a, k in zip(("roll", "pitch", "yaw"), mis)})
    out[f"{n}_sf_x"] = _M.key("-", f"{n} scale-factor error along its own x axis: it reports "
                              f"(1 + {n}_sf) times the velocity; preproc divides it out",
                              default=0.0, ext=True)
    for a in "yz":
        out[f"{n}_sf_{a}"] = _M.key("-", f"{n} scale-factor error along its own {a} axis",
                                    default=0.0, ext=True)
    out.update({f"csv_{n}_{k}": f for k, f in zip(
        ("file", "delimiter", "header_lines", "time_columns", "time_format", "time_system",
         "time_unit"), csv)})
    raw = "raw_DVL valid = 0; " if hugin else ""
    out.update({
        f"csv_{n}_columns": _C.key(
            "-", f"{n} velocity over ground x y z columns ({n} axes; misalignment {n}_*_deg)",
            "string", default="", ext=True),
        f"csv_{n}_unit": _C.key("-", f"{n} velocity (and figure-of-merit) unit: m/s, cm/s, "
                                "mm/s, knots", "string", default="m/s", ext=True),
        f"csv_{n}_status_column": _C.key(
            "-", f"{n} beam-status column, e.g. good beams or bottom lock 0/1 ('' = none)",
            "string", default="", ext=True),
        f"csv_{n}_status_min": _C.key(
            "-", f"{n} rows with status below this have no bottom lock: dropped, or water "
            f"track with {n}_water_track = 1", default=1.0, ext=True),
        f"csv_{n}_fom_column": _C.key(
            "-", f"{n} figure-of-merit column (velocity error estimate, {n} unit) ('' = none)",
            "string", default="", ext=True),
        f"csv_{n}_fom_max_mps": _C.key(
            "m/s", f"{n} rows with a figure of merit above this are dropped", "positive",
            default=0.05, ext=True),
        f"csv_{n}_max_speed_mps": _C.key(
            "m/s", f"{n} rows with a velocity component beyond this are dropped (invalid "
            "markers such as -32.768 m/s)", "positive", default=10.0, ext=True),
        f"csv_{n}_altitude_column": _C.key(
            "-", f"{n} altitude above the seabed column [m] ('' = none): rows above "
            f"csv_{n}_max_altitude_m have no bottom lock", "string", default="", ext=True),
        f"csv_{n}_max_altitude_m": _C.key(
            "m", f"the {n}'s range: rows with a larger altitude (csv_{n}_altitude_column, or "
            "from DVL_seabed_depth_file with any import) have no bottom lock", "positive",
            default=200.0, ext=True),
        f"{n}_water_track": _C.key(
            "-", f"{n} rows without bottom lock ({raw}CSV status below "
            f"csv_{n}_status_min or altitude above csv_{n}_max_altitude_m; altitude from "
            f"DVL_seabed_depth_file) are its water track, written as {n}wt (1), or dropped (0) "
            "(docs/marine.md)", "flag01", default=0, ext=True)})
    return out


_DVL = dvl_preproc_keys("DVL", (-3.355, 0, 0.456), hugin=True)


@dataclass(kw_only=True)
class PreprocConfig(IniConfig):
    """``preproc.ini``: parameters of navlab-preproc for real HUGIN data."""

    FILENAME = "preproc.ini"
    DESCRIPTION = "Parameters of navlab-preproc (guide Appendix C.1, E.3)."

    load_all_files: int = _F.key("-", "load all sequential files found for each sensor (0 or 1)",
                                 "flag01", ex=1)
    file_start_no: int = _F.key("-", "number of the first file, used if load_all_files = 0",
                                "count0", ex=9)
    file_stop_no: int = _F.key("-", "number of the last file, used if load_all_files = 0",
                               "count0", ex=10)
    use_default_sequentialfile_location: int = _F.key(
        "-", "read the sequential files from data/ (1) or from the alternative location (0)",
        "flag01", ex=1)
    alternative_sequentialfile_location: str = _F.key(
        "-", "folder of the sequential files when not the default", "path",
        ex="G:\\RecordedData\\Run20010710_2\\data\\")

    use_entire_interval_first_time: int = _U.key(
        "-", "keep the entire IMU interval after loading (1) or let the user decide (0)",
        "flag01", ex=0)
    decimate_depthm: int = _U.key("-", "decimate depthm: 0 no, 1 yes, 2 let the user decide",
                                  "flag012", ex=2)
    desired_depthm_rate: float = _U.key("Hz", "depthm rate used if decimate_depthm = 1",
                                        "positive", ex=1)
    decimate_cmps: int = _U.key("-", "decimate cmps: 0 no, 1 yes, 2 let the user decide",
                                "flag012", ex=2)
    desired_cmps_rate: float = _U.key("Hz", "cmps rate used if decimate_cmps = 1", "positive",
                                      ex=2)
    use_entire_interval_second_time: int = _U.key(
        "-", "keep the interval after the sensor plots (1) or let the user decide (0)", "flag01",
        ex=0)
    skip_wildpoint_edit: int = _U.key("-", "skip the wildpoint edit menu (0 or 1)", "flag01",
                                      ex=0)

    wp_posm_velocity_limit: float = _W.key(
        "m/s", "a position implying a faster velocity than this is a wild point", "positive",
        ex=5)
    wp_posm_n_of_consecutive_wp_limit: int = _W.key(
        "-", "most consecutive measurements rejected as wild points", "count0", ex=4)

    use_posm_from_surface_ship: int = _S.key(
        "-", "use raw_posm.txt from the surface ship (1) or HUGIN's DGPSHiPAPData files (0)",
        "flag01", ex=1)

    p_Bref_BIMU_Bx: float = _IMU_L[0]
    p_Bref_BIMU_By: float = _IMU_L[1]
    p_Bref_BIMU_Bz: float = _IMU_L[2]
    p_Bref_Bposm_Bx: float = _posm_L[0]
    p_Bref_Bposm_By: float = _posm_L[1]
    p_Bref_Bposm_Bz: float = _posm_L[2]
    p_Bref_Bdepthm_Bx: float = _depthm_L[0]
    p_Bref_Bdepthm_By: float = _depthm_L[1]
    p_Bref_Bdepthm_Bz: float = _depthm_L[2]
    p_Bref_BDVL_Bx: float = _DVL["p_Bref_BDVL_Bx"]
    p_Bref_BDVL_By: float = _DVL["p_Bref_BDVL_By"]
    p_Bref_BDVL_Bz: float = _DVL["p_Bref_BDVL_Bz"]
    p_Bref_Bcmps_Bx: float = _cmps_L[0]
    p_Bref_Bcmps_By: float = _cmps_L[1]
    p_Bref_Bcmps_Bz: float = _cmps_L[2]

    DVL_roll_deg: float = _DVL["DVL_roll_deg"]
    DVL_pitch_deg: float = _DVL["DVL_pitch_deg"]
    DVL_yaw_deg: float = _DVL["DVL_yaw_deg"]
    DVL_sf_x: float = _DVL["DVL_sf_x"]
    DVL_sf_y: float = _DVL["DVL_sf_y"]
    DVL_sf_z: float = _DVL["DVL_sf_z"]
    cmps_roll_deg: float = _cmps_M[0]
    cmps_pitch_deg: float = _cmps_M[1]
    cmps_yaw_deg: float = _cmps_M[2]

    Domg_gyro_constant_deg_pr_h_x: float = _K.key("deg/h", "constant gyro error, x", ex=0)
    Domg_gyro_constant_deg_pr_h_y: float = _K.key("deg/h", "constant gyro error, y", ex=0)
    Domg_gyro_constant_deg_pr_h_z: float = _K.key("deg/h", "constant gyro error, z", ex=0)
    Df_acc_constant_mg_x: float = _K.key("mg", "constant accelerometer error, x", ex=0)
    Df_acc_constant_mg_y: float = _K.key("mg", "constant accelerometer error, y", ex=0)
    Df_acc_constant_mg_z: float = _K.key("mg", "constant accelerometer error, z", ex=0)

    DGPS_qlty2std_fctr: float = _H.key("-", "factor on the reported DGPS_qlty", "nonneg", ex=1)
    HiPAP_qlty2std_fctr: float = _H.key("-", "factor on the reported HiPAP_qlty", "nonneg", ex=1)
    depth2std_fctr_deg: float = _H.key("deg", "horizontal position std from depth: depth * "
                                       "tan(angle)", "nonneg", ex=0.1)
    std_w_DGPS_HiPAP_fxd_x: float = _H.key("m", "fixed white noise std, L x", "std", ex=0)
    std_w_DGPS_HiPAP_fxd_y: float = _H.key("m", "fixed white noise std, L y", "std", ex=0)
    wht_part_DGPS: float = _H.key("-", "white part of DGPS_qlty", "fraction", ex=0.2)
    wht_part_HiPAP: float = _H.key("-", "white part of HiPAP_qlty", "fraction", ex=0.9)
    wht_part_depth: float = _H.key("-", "white part of the depth dependent error", "fraction",
                                   ex=0)
    std_DGPS_HiPAP_bias_fxd_x: float = _H.key("m", "fixed bias std, L x", "std", ex=1.4)
    std_DGPS_HiPAP_bias_fxd_y: float = _H.key("m", "fixed bias std, L y", "std", ex=1.4)
    col_part_DGPS: float = _H.key("-", "colored part of DGPS_qlty (usually 0: avoids jumps)",
                                  "fraction", ex=0)
    col_part_HiPAP: float = _H.key("-", "colored part of HiPAP_qlty (usually 0: avoids jumps)",
                                   "fraction", ex=0)
    col_part_depth: float = _H.key("-", "colored part of the depth dependent error", "fraction",
                                   ex=1)
    T_Dp_DGPS_HiPAP_bias_x: float = _H.key("s", "bias time constant, L x", "T", ex=120)
    T_Dp_DGPS_HiPAP_bias_y: float = _H.key("s", "bias time constant, L y", "T", ex=120)

    GPS_qlty2std_fctr: float = _G.key("-", "factor on the reported GPS_qlty", "nonneg", ex=1)
    std_w_GPS_fxd_x: float = _G.key("m", "fixed white noise std, L x", "std", ex=0)
    std_w_GPS_fxd_y: float = _G.key("m", "fixed white noise std, L y", "std", ex=0)
    wht_part_GPS: float = _G.key("-", "white part of GPS_qlty", "fraction", ex=0.2)
    std_GPS_bias_fxd_x: float = _G.key("m", "fixed bias std, L x", "std", ex=0)
    std_GPS_bias_fxd_y: float = _G.key("m", "fixed bias std, L y", "std", ex=0)
    col_part_GPS: float = _G.key("-", "colored part of GPS_qlty", "fraction", ex=0.8)
    T_Dp_GPS_bias_x: float = _G.key("s", "bias time constant, L x", "T", ex=60)
    T_Dp_GPS_bias_y: float = _G.key("s", "bias time constant, L y", "T", ex=60)

    ShipGPS_qlty2std_fctr: float = _P.key("-", "factor on the reported ShipGPS_qlty", "nonneg",
                                          ex=0)
    std_w_ShipGPS_fxd_x: float = _P.key("m", "fixed white noise std, L x", "std", ex=1.0)
    std_w_ShipGPS_fxd_y: float = _P.key("m", "fixed white noise std, L y", "std", ex=1.0)
    wht_part_ShipGPS: float = _P.key("-", "white part of ShipGPS_qlty", "fraction", ex=0.0)
    std_ShipGPS_bias_fxd_x: float = _P.key("m", "fixed bias std, L x", "std", ex=5.0)
    std_ShipGPS_bias_fxd_y: float = _P.key("m", "fixed bias std, L y", "std", ex=5.0)
    col_part_ShipGPS: float = _P.key("-", "colored part of ShipGPS_qlty", "fraction", ex=0.0)
    T_Dp_ShipGPS_bias_x: float = _P.key("s", "bias time constant, L x", "T", ex=60)
    T_Dp_ShipGPS_bias_y: float = _P.key("s", "bias time constant, L y", "T", ex=60)

    # --- navlab extensions for `navlab-preproc --import rtklib` (navlab/preproc/importer.py).
    # Mounting: R_BS = zyx2R(IMU_yaw, IMU_pitch, IMU_roll) @ zyx2R(IMU_orientation_yaw, _pitch,
    # _roll): the nominal orientation of the sensor axes S in B, then the residual misalignment
    # about the body axes; f_B = R_BS f_S.
    IMU_orientation_roll_deg: float = _I.key(
        "deg", "nominal orientation of the IMU's axes S in B, roll (zyx angles from B to S)",
        default=0.0, ext=True)
    IMU_orientation_pitch_deg: float = _I.key(
        "deg", "nominal orientation of the IMU's axes S in B, pitch", default=0.0, ext=True)
    IMU_orientation_yaw_deg: float = _I.key(
        "deg", "nominal orientation of the IMU's axes S in B, yaw", default=0.0, ext=True)
    IMU_roll_deg: float = _I.key(
        "deg", "residual IMU misalignment about B x, applied after the orientation",
        default=0.0, ext=True)
    IMU_pitch_deg: float = _I.key("deg", "residual IMU misalignment about B y", default=0.0,
                                  ext=True)
    IMU_yaw_deg: float = _I.key("deg", "residual IMU misalignment about B z", default=0.0,
                                ext=True)
    IMU_time_lag_s: float = _I.key(
        "s", "IMU time stamps lag the true time by this: true time = stamp - lag",
        default=0.0, ext=True)
    IMU_gyro_bias_from_static: int = _I.key(
        "-", "remove the mean gyro rate of the first zero-velocity interval (minus the Earth "
        "rate) from all gyro samples (0 or 1)", "flag01", default=0, ext=True)
    rtk_max_Q: int = _I.key(
        "-", "keep RTKLIB epochs with quality flag Q <= this (1 fix, 2 float, 5 single; 0 keeps "
        "all)", "count0", default=0, ext=True)
    ZUPT_detect_speed_mps: float = _I.key(
        "m/s", "write ZUPT_intervals.txt where the GNSS speed stays below this (0: no "
        "detection)", "nonneg", default=0.0, ext=True)
    ZUPT_min_duration_s: float = _I.key(
        "s", "shortest zero-velocity interval written", "nonneg", default=3.0, ext=True)
    ZUPT_margin_s: float = _I.key(
        "s", "each detected interval is shortened by this at both ends", "nonneg",
        default=0.5, ext=True)
    yaw_init_speed_mps: float = _I.key(
        "m/s", "the suggested initial yaw is the GNSS course at the first epoch faster than this "
        "(vn/ve columns, else position differences)", "positive", default=1.0, ext=True)
    rtk_velocity: int = _I.key(
        "-", "write the .pos velocity columns (vn ve vu, std sdvn sdve sdvu) as GNSS velocity "
        "measurements velm, moved to the IMU (0 or 1); --import csv: the csv_posm velocity "
        "columns", "flag01", default=0, ext=True)
    GNSS_vel_lag_s: float = _I.key(
        "s", "the .pos velocity lags its positions by this: velm time = epoch - lag (the import "
        "logs the lag that fits the position differences best)", default=0.0, ext=True)
    GNSS_vel_qlty2std_fctr: float = _I.key(
        "-", "factor on the .pos velocity stds sdvn sdve sdvu (velm_est_quality.txt)", "nonneg",
        default=1.0, ext=True)
    std_w_GNSS_vel_fxd: float = _I.key(
        "m/s", "fixed velocity white-noise std added in quadrature (velm_est_quality.txt)",
        "std", default=0.0, ext=True)
    std_w_GNSS_vel_per_speed: float = _I.key(
        "-", "velocity white-noise std added in quadrature: this times the GNSS speed of the "
        "epoch (errors that grow with the motion; velm_est_quality.txt)", "nonneg", default=0.0,
        ext=True)
    std_w_GNSS_pos_per_speed_s: float = _I.key(
        "s", "posm white-noise std added in quadrature: this times the GNSS speed of the epoch "
        "(posm_est_quality.txt; --import rtklib)", "nonneg", default=0.0, ext=True)
    std_w_GNSS_height_fxd: float = _I.key(
        "m", "depthm white-noise std of the GNSS height (with std_w_GNSS_height_per_speed_s: "
        "written as depthm_est_quality.txt, which then overrides estimator.ini's std_w_depthm; "
        "both 0: no file; --import rtklib)", "std", default=0.0, ext=True)
    std_w_GNSS_height_per_speed_s: float = _I.key(
        "s", "depthm white-noise std added in quadrature: this times the GNSS speed of the epoch "
        "(depthm_est_quality.txt; --import rtklib)", "nonneg", default=0.0, ext=True)

    # --- navlab extensions for `navlab-preproc --import csv` (navlab/preproc/csv_logs.py): a
    # column map per sensor.  Columns are names (matched ignoring case and blanks at the ends) or
    # 1-based numbers; several columns are separated by commas, or by blanks when there is no
    # comma.  Mounting, lag, lever arms, quality, ZUPT detection: the keys above.
    csv_IMU_file: str = _IMU_C[0]
    csv_IMU_delimiter: str = _IMU_C[1]
    csv_IMU_header_lines: int = _IMU_C[2]
    csv_IMU_time_columns: str = _IMU_C[3]
    csv_IMU_time_format: str = _IMU_C[4]
    csv_IMU_time_system: str = _IMU_C[5]
    csv_IMU_time_unit: str = _IMU_C[6]
    csv_IMU_gyro_columns: str = _C.key(
        "-", "IMU gyro x y z columns (sensor axes S)", "string", default="", ext=True)
    csv_IMU_gyro_unit: str = _C.key(
        "-", "IMU gyro unit: rad/s, deg/s, deg/h (rates at the time stamp) or rad, deg "
        "(increments over the interval ending at the stamp)", "string", default="rad/s",
        ext=True)
    csv_IMU_acc_columns: str = _C.key(
        "-", "IMU accelerometer x y z columns (sensor axes S)", "string", default="", ext=True)
    csv_IMU_acc_unit: str = _C.key(
        "-", "IMU accelerometer unit: m/s^2, g, mg (specific force) or m/s (increments); "
        "increments need increment gyros too", "string", default="m/s^2", ext=True)
    csv_posm_file: str = _posm_C[0]
    csv_posm_delimiter: str = _posm_C[1]
    csv_posm_header_lines: int = _posm_C[2]
    csv_posm_time_columns: str = _posm_C[3]
    csv_posm_time_format: str = _posm_C[4]
    csv_posm_time_system: str = _posm_C[5]
    csv_posm_time_unit: str = _posm_C[6]
    csv_posm_columns: str = _C.key(
        "-", "posm latitude, longitude columns (WGS-84, at the posm lever-arm point)", "string",
        default="", ext=True)
    csv_posm_unit: str = _C.key("-", "posm latitude/longitude unit: deg or rad", "string",
                                default="deg", ext=True)
    csv_posm_std_column: str = _C.key(
        "-", "posm column with a horizontal std [m] per fix, used as GPS_qlty with the own-GPS "
        "quality keys ('' = none: no posm_est_quality.txt, estimator.ini's model is used)",
        "string", default="", ext=True)
    csv_posm_height_column: str = _C.key(
        "-", "posm ellipsoidal height column [m, up]: depthm = -height when there is no depthm "
        "log (set the depthm lever arm to the antenna)", "string", default="", ext=True)
    csv_posm_velocity_columns: str = _C.key(
        "-", "posm north, east velocity columns [m/s] for the course and the ZUPT detection "
        "('' = from position differences)", "string", default="", ext=True)
    csv_posm_vertical_velocity_column: str = _C.key(
        "-", "posm vertical velocity column [m/s]: with the north, east columns and "
        "rtk_velocity = 1 the GNSS velocity is written as velm ('' = none)", "string",
        default="", ext=True)
    csv_posm_vertical_velocity_up: int = _C.key(
        "-", "the vertical velocity column counts up (RTKLIB's vu); 0: down (0 or 1)",
        "flag01", default=1, ext=True)
    csv_posm_velocity_std_columns: str = _C.key(
        "-", "posm north, east, vertical velocity std columns [m/s] for velm_est_quality.txt, "
        "with GNSS_vel_qlty2std_fctr and std_w_GNSS_vel_fxd ('' = none: estimator.ini's velm "
        "model is used)", "string", default="", ext=True)
    csv_depthm_file: str = _depthm_C[0]
    csv_depthm_delimiter: str = _depthm_C[1]
    csv_depthm_header_lines: int = _depthm_C[2]
    csv_depthm_time_columns: str = _depthm_C[3]
    csv_depthm_time_format: str = _depthm_C[4]
    csv_depthm_time_system: str = _depthm_C[5]
    csv_depthm_time_unit: str = _depthm_C[6]
    csv_depthm_column: str = _C.key("-", "depthm depth column [m]", "string", default="",
                                    ext=True)
    csv_depthm_positive_up: int = _C.key(
        "-", "the depth column counts up (a height or altitude: z = -value) (0 or 1)", "flag01",
        default=0, ext=True)
    csv_DVL_file: str = _DVL["csv_DVL_file"]
    csv_DVL_delimiter: str = _DVL["csv_DVL_delimiter"]
    csv_DVL_header_lines: int = _DVL["csv_DVL_header_lines"]
    csv_DVL_time_columns: str = _DVL["csv_DVL_time_columns"]
    csv_DVL_time_format: str = _DVL["csv_DVL_time_format"]
    csv_DVL_time_system: str = _DVL["csv_DVL_time_system"]
    csv_DVL_time_unit: str = _DVL["csv_DVL_time_unit"]
    csv_DVL_columns: str = _DVL["csv_DVL_columns"]
    csv_DVL_unit: str = _DVL["csv_DVL_unit"]
    csv_DVL_status_column: str = _DVL["csv_DVL_status_column"]
    csv_DVL_status_min: float = _DVL["csv_DVL_status_min"]
    csv_DVL_fom_column: str = _DVL["csv_DVL_fom_column"]
    csv_DVL_fom_max_mps: float = _DVL["csv_DVL_fom_max_mps"]
    csv_DVL_max_speed_mps: float = _DVL["csv_DVL_max_speed_mps"]
    csv_DVL_altitude_column: str = _DVL["csv_DVL_altitude_column"]
    csv_DVL_max_altitude_m: float = _DVL["csv_DVL_max_altitude_m"]
    DVL_water_track: int = _DVL["DVL_water_track"]
    DVL_seabed_depth_file: str = _C.key(
        "-", "seabed depth file, relative to the working directory ('' = none): rows 't depth' "
        "[s in the logs' time system, m positive down]; a DVL row whose altitude (seabed depth "
        "minus the depth sensor's depth, both interpolated) is above csv_DVL_max_altitude_m "
        "has no bottom lock (HUGIN and CSV logs; docs/marine.md)", "path", default="", ext=True)
    csv_cmps_file: str = _cmps_C[0]
    csv_cmps_delimiter: str = _cmps_C[1]
    csv_cmps_header_lines: int = _cmps_C[2]
    csv_cmps_time_columns: str = _cmps_C[3]
    csv_cmps_time_format: str = _cmps_C[4]
    csv_cmps_time_system: str = _cmps_C[5]
    csv_cmps_time_unit: str = _cmps_C[6]
    csv_cmps_column: str = _C.key("-", "cmps heading column (from north, clockwise)", "string",
                                  default="", ext=True)
    csv_cmps_roll_column: str = _C.key(
        "-", "cmps roll column ('' = 0: lever arms then use the heading only)", "string",
        default="", ext=True)
    csv_cmps_pitch_column: str = _C.key("-", "cmps pitch column ('' = 0)", "string",
                                        default="", ext=True)
    csv_cmps_unit: str = _C.key("-", "cmps angle unit: deg or rad", "string", default="deg",
                                ext=True)
    csv_gps_week: int = _C.key("-", "GPS week of gps_sow times (week rollovers inside a file "
                               "are followed)", "count0", default=0, ext=True)
    csv_gps_leap_seconds: float = _C.key(
        "s", "GPST - UTC, used when the logs mix utc and gpst times", default=18.0, ext=True)
    csv_relative_time_origin_unix: float = _C.key(
        "s", "UNIX time (UTC) of relative time 0", default=0.0, ext=True)

    def cross_check(self) -> None:
        if self.load_all_files == 0 and self.file_stop_no < self.file_start_no:
            raise self.error("file_stop_no", f"file_stop_no = {self.file_stop_no} is before "
                             f"file_start_no = {self.file_start_no}")


def preproc_config_for(names) -> type[PreprocConfig]:
    """The preproc.ini class of a vehicle with the further DVLs ``names`` (``("DVL2",)``):
    :class:`PreprocConfig` with each one's :func:`dvl_preproc_keys` after its own keys (its
    lever arm required, example 0); :class:`PreprocConfig` itself without.

    Parameters
    ----------
    names : iterable of str
        The further DVLs' names, in order.

    Returns
    -------
    type
        A keyword-only dataclass derived from :class:`PreprocConfig` (same file, checks and
        cross-check).
    """
    names = tuple(names)
    if not names:
        return PreprocConfig
    fields = []
    for n in names:
        for key, typ, f in key_fields(**dvl_preproc_keys(n)):
            kw = {"metadata": f.metadata}
            if f.default is not dataclasses.MISSING:
                kw["default"] = f.default
            fields.append((key, typ, dataclasses.field(**kw)))
    return dataclasses.make_dataclass(
        "PreprocConfig", fields, bases=(PreprocConfig,), kw_only=True,
        namespace={"__doc__": PreprocConfig.__doc__.rstrip(".") + f" (further DVLs: "
                   f"{', '.join(names)})."})
