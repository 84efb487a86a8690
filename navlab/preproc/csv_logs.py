"""``navlab-preproc --import csv``: CSV logs of any sensor into the guide's preproc.

Every sensor log named in preproc.ini (``csv_<sensor>_file``) is read through its column map
(navlab.preproc.csv_table) and turned into the rows of that sensor's raw-log layout
(docs/raw-logs.md); then the ordinary preproc runs on them (navlab.preproc.run: interval,
decimation, lever arms and misalignment, position quality, wild points, figures, one atomic
output).  What happens here, per sensor (docs/preproc.md "CSV logs"):

* **IMU** (required): gyro rad/s, deg/s, deg/h or increments rad, deg; accelerometer m/s^2, g,
  mg or increments m/s (both rates or both increments).  True time = stamp - ``IMU_time_lag_s``.
  Axes into B with ``R_BS`` of ``IMU_orientation_*`` and ``IMU_roll/pitch/yaw_deg`` (as
  ``--import rtklib``, navlab.preproc.importer.mounting_R_BS); rates become trapezoid increments
  over ``(t_{k-1}, t_k]``; increments are rotated as they are (each over the interval ending at
  its stamp).  ``IMU_gyro_bias_from_static = 1`` removes the mean gyro rate of the first
  zero-velocity interval minus the Earth rate in B.
* **posm**: latitude/longitude become own-GPS rows (source 2) whose ``GPS_qlty`` is the std
  column (the own-GPS quality keys of preproc.ini make ``posm_est_quality.txt``); without a std
  column no quality file is written (estimator.ini's posm model is used).  The velocity columns,
  or central differences of the positions, give the speed for the ZUPT detection
  (``ZUPT_detect_speed_mps``), the course for the lever arms when there is no compass (yaw =
  course above 1 m/s, as ``--import rtklib``) and the suggested initial yaw (the course at the
  first epoch faster than ``yaw_init_speed_mps`` minus the gyro heading change since the start,
  when there is no compass).  A height column gives depthm ``z = -height`` when there is no depth
  log.
* **depthm**: depth, or a height/altitude with ``csv_depthm_positive_up = 1``.
* **DVL**: velocity in the DVL's axes (m/s, cm/s, mm/s, knots); a row is **dropped** (counted in
  the log per reason) when its status is below ``csv_DVL_status_min`` or its altitude
  (``csv_DVL_altitude_column``) above ``csv_DVL_max_altitude_m`` (no bottom lock: with
  ``DVL_water_track = 1`` the row is the DVL's water track instead, written as ``DVLwt``
  with the DVL's lever arm and misalignment), its figure of merit above
  ``csv_DVL_fom_max_mps`` or a component beyond ``csv_DVL_max_speed_mps`` (invalid markers such as
  -32768 mm/s).  The rows kept get estimator.ini's DVL model: navlab's choice, because a DVL's
  figure of merit (the error velocity of the beams) measures the beams' disagreement in one ping,
  not the std of the white noise plus Markov bias the estimator models, so per-row stds from it
  would not be calibrated.  A further DVL a working directory declares (``sensors.ini``
  ``further_DVLs = DVL2``, navlab.sensors.instances) is read the same way through its own keys
  (``csv_DVL2_*``, ``DVL2_water_track``: its water track ``DVL2wt``) and compensated with its
  own lever arm, misalignment and scale factor (``p_Bref_BDVL2_B*``, ``DVL2_*_deg``,
  ``DVL2_sf_*``).
* **cmps**: heading, optionally roll and pitch (deg or rad; used for the lever arms as the guide's
  compass, misalignment ``cmps_*_deg``).

Times: all logs are converted to one time system, GPST calendar seconds when the IMU log counts
GPST or GPS seconds of week (``data/start_time.txt`` then needs ``navlab-export --time-system
gpst``), else UNIX UTC (``csv_gps_leap_seconds`` between them).  Rows out of order and repeated
time stamps are handled by navlab.preproc.rawlogs.order_rows, as for HUGIN's logs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from navlab.core.errors import DataFileError
from navlab.preproc import importer as IM
from navlab.preproc.csv_table import CsvLog, out_time_system, read_csv_log
from navlab.preproc.imu_csv import G0
from navlab.preproc.merge import MergedLog, _clean
from navlab.preproc.rawlogs import RAW_FORMATS, RawTable, empty_table
from navlab.core.rotation import zyx2R
from navlab.sensors.instances import bottom_track_dvls

__all__ = ["CsvImport", "load_csv_logs", "course_attitude", "csv_outputs", "GYRO_UNITS", "ACC_UNITS",
           "SPEED_UNITS", "ANGLE_UNITS"]

_DEG = math.pi / 180.0
#: unit -> (factor to SI, True for increments)
GYRO_UNITS = {"rad/s": (1.0, False), "deg/s": (_DEG, False), "deg/h": (_DEG / 3600, False),
              "rad": (1.0, True), "deg": (_DEG, True)}
ACC_UNITS = {"m/s^2": (1.0, False), "m/s2": (1.0, False), "g": (G0, False),
             "mg": (1e-3 * G0, False), "m/s": (1.0, True)}
SPEED_UNITS = {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3, "knots": 1852.0 / 3600.0,
               "kn": 1852.0 / 3600.0}
ANGLE_UNITS = {"deg": 1.0, "rad": 180.0 / math.pi}     # to degrees


@dataclass
class CsvImport:
    """The logs of a CSV import and what preproc needs besides them.

    logs: {IMU, depthm, DVL (and every further DVL by its name), cmps, posm: MergedLog} (origin
    'csv'); time_system 'utc' or
    'gpst'; base: the whole second the times below count from; zupt (M, 2) [s after base];
    posm_v_NEU (K, 3) [m/s] per row of logs['posm']; posm_quality: a std column was given;
    roll, pitch [rad] of the first zero-velocity interval (0 without); lat [rad] (median of posm,
    else 0); gyro_bias (3,) [rad/s, B] removed; velocity_3d: posm_v_NEU has a vertical column
    (else 0 or from height differences); posm_sd_v (K, 3) [m/s] its stds or None."""
    logs: dict
    time_system: str
    base: int
    zupt: np.ndarray
    posm_v_NEU: np.ndarray
    posm_quality: bool
    roll: float = 0.0
    pitch: float = 0.0
    lat: float = 0.0
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity_3d: bool = False
    posm_sd_v: np.ndarray | None = None


def _unit(cfg, key: str, table: dict):
    u = getattr(cfg, key).strip().lower().replace(" ", "")
    if u not in table:
        raise cfg.error(key, f"unknown unit {getattr(cfg, key)!r}; one of {', '.join(table)}")
    return table[u]


def _table(key: str, log: CsvLog, t: np.ndarray, base: int, values: np.ndarray) -> RawTable:
    """A raw-log table of layout ``key`` with times t [s after base] (the CSV lines as text,
    prefixed by a time token for navlab.preproc.rawlogs.order_rows)."""
    whole = np.floor(t)
    return RawTable(RAW_FORMATS[key], whole.astype(np.int64) + int(base), t - whole,
                    np.asarray(values, float).reshape(len(t), -1),
                    np.zeros(len(t), np.int64), np.asarray(log.line, np.int64),
                    ["csv " + s for s in log.text], [str(log.path)])


def _merged(key: str, raw_key: str, log: CsvLog, base: int, values) -> MergedLog:
    table, issues = _clean(key, _table(raw_key, log, log.t_after(base), base, values),
                           list(log.issues))
    return MergedLog(key, table, [log.path], issues, "csv")


def _none(key: str, raw_key: str) -> MergedLog:
    return MergedLog(key, empty_table(RAW_FORMATS[raw_key]))


def _aligned(log: CsvLog, table: RawTable, arr: np.ndarray) -> np.ndarray:
    """Rows of ``arr`` (per row of ``log``) for the rows ``table`` kept after cleaning."""
    return np.asarray(arr)[np.searchsorted(log.line, table.line)]


def _read_posm(cfg, workdir, base, log_run):
    log = read_csv_log(cfg, workdir, "posm", {
        "latlon": ("csv_posm_columns", 2, True), "std": ("csv_posm_std_column", 1, False),
        "h": ("csv_posm_height_column", 1, False),
        "v": ("csv_posm_velocity_columns", 2, False),
        "vz": ("csv_posm_vertical_velocity_column", 1, False),
        "sdv": ("csv_posm_velocity_std_columns", 3, False)})
    if log is None:
        return None, None, None, False, None
    for k, key in (("vz", "csv_posm_vertical_velocity_column"),
                   ("sdv", "csv_posm_velocity_std_columns")):
        if k in log.values and "v" not in log.values:
            raise cfg.error(key, "needs the north, east velocity columns "
                            "(csv_posm_velocity_columns)")
    f = _unit(cfg, "csv_posm_unit", ANGLE_UNITS)
    ll = log.values["latlon"] * f
    std = log.values["std"][:, 0] if "std" in log.values else np.zeros(len(log))
    n = len(log)
    m = _merged("posm", "ship", log, base,
                np.column_stack([ll, np.full(n, 2.0), std, np.zeros(n)]))
    tb = m.table
    t = tb.t_after(base)
    h = _aligned(log, tb, log.values["h"][:, 0]) if "h" in log.values else np.zeros(len(t))
    if "v" in log.values:
        v2 = _aligned(log, tb, log.values["v"])
        up = (_aligned(log, tb, log.values["vz"][:, 0])
              * (1.0 if cfg.csv_posm_vertical_velocity_up == 1 else -1.0)
              if "vz" in log.values else np.zeros(len(t)))
        v = np.column_stack([v2, up])
    else:
        log_run.info("posm: no velocity columns: course and speed from position differences")
        v = IM.velocity_from_positions(t, tb.values[:, 0] * _DEG, tb.values[:, 1] * _DEG, h)
    depth = None
    if "h" in log.values:
        depth = MergedLog("depthm", RawTable(RAW_FORMATS["depthm"], tb.sec, tb.frac,
                                             -h.reshape(-1, 1), tb.src, tb.line,
                                             list(tb.text), tb.files), [log.path], [], "csv")
    sd_v = _aligned(log, tb, log.values["sdv"]) if "sdv" in log.values else None
    return m, v, depth, "std" in log.values, sd_v


def _imu_rates(cfg, log: CsvLog):
    """(omg_S, f_S (K, 3) in SI, increments?) of the IMU log."""
    gs, g_inc = _unit(cfg, "csv_IMU_gyro_unit", GYRO_UNITS)
    as_, a_inc = _unit(cfg, "csv_IMU_acc_unit", ACC_UNITS)
    if g_inc != a_inc:
        raise cfg.error("csv_IMU_acc_unit", f"gyro unit {cfg.csv_IMU_gyro_unit!r} and "
                        f"accelerometer unit {cfg.csv_IMU_acc_unit!r}: both rates or both "
                        "increments")
    return log.values["gyro"] * gs, log.values["acc"] * as_, g_inc


def _imu(cfg, log: CsvLog, base: int, zupt, t_p, v_p, lat, log_run):
    """The IMU MergedLog (increments in B, lag removed, static gyro bias removed) and
    (roll, pitch, bias)."""
    omg, f, incr = _imu_rates(cfg, log)
    m = _merged("IMU", "IMU", log, base, np.hstack([omg, f]))
    tb = m.table
    if len(tb) < 2:
        raise DataFileError(f"fewer than 2 valid IMU rows ({len(m.issues)} skipped)",
                            file=log.path)
    lag = float(cfg.IMU_time_lag_s)
    t = tb.t_after(base) - lag
    R_BS = IM.mounting_R_BS(cfg)
    omg_B, f_B = tb.values[:, :3] @ R_BS.T, tb.values[:, 3:] @ R_BS.T
    lines = tb.line
    if incr:
        dt = np.diff(t, prepend=t[0] - np.median(np.diff(t)))[:, None]
        tv, dth, dv = t, omg_B, f_B
        omg_B, f_B = dth / dt, dv / dt
    else:
        tv, dth, dv = IM.rates_to_increments(t, omg_B, f_B)
        lines = lines[1:]
        dt = np.diff(t)[:, None]
    roll = pitch = 0.0
    bias = np.zeros(3)
    if len(zupt):
        roll, pitch, _ = IM.static_level_and_gyro_bias(t, omg_B, f_B, zupt[0], 0.0, lat)
        if cfg.IMU_gyro_bias_from_static == 1:
            yaw = (IM.initial_yaw(t_p, v_p, tv, dth, tv[0], roll, pitch, lat,
                                  cfg.yaw_init_speed_mps)[0] if t_p is not None else math.nan)
            _, _, bias = IM.static_level_and_gyro_bias(t, omg_B, f_B, zupt[0],
                                                       0.0 if math.isnan(yaw) else yaw, lat)
            dth = dth - bias * dt
            log_run.info("gyro bias from the first zero-velocity interval removed: "
                         f"{np.array2string(bias / _DEG * 3600, precision=2)} deg/h (B)")
    log_run.info(f"IMU: {'increments' if incr else 'rates'} in {cfg.csv_IMU_gyro_unit} / "
                 f"{cfg.csv_IMU_acc_unit}; lag {lag:g} s removed; mounted with R_BS")
    whole = np.floor(tv)
    out = RawTable(RAW_FORMATS["IMU"], whole.astype(np.int64) + base, tv - whole,
                   np.hstack([dth, dv]), np.zeros(len(tv), np.int64), lines,
                   tb.text[len(tb.text) - len(tv):], tb.files)
    return MergedLog("IMU", out, [log.path], m.issues, "csv"), (roll, pitch, bias)


def _dvl(cfg, workdir, base, log_run, name: str = "DVL") -> MergedLog:
    """The DVL ``name``'s rows (its ``csv_<name>_*`` column map, module docstring) in the
    raw_DVL layout."""
    n = name
    log = read_csv_log(cfg, workdir, n, {
        "v": (f"csv_{n}_columns", 3, True), "status": (f"csv_{n}_status_column", 1, False),
        "fom": (f"csv_{n}_fom_column", 1, False),
        "alt": (f"csv_{n}_altitude_column", 1, False)})
    if log is None:
        return _none(n, "DVL")
    key = lambda k: getattr(cfg, f"csv_{n}_{k}")
    wt = getattr(cfg, f"{n}_water_track") == 1
    f = _unit(cfg, f"csv_{n}_unit", SPEED_UNITS)
    v = log.values["v"] * f
    reasons = {}
    valid = np.ones(len(log), bool)
    unlocked = np.zeros(len(log), bool)
    if "status" in log.values:
        unlocked = log.values["status"][:, 0] < key("status_min")
        if not wt:
            reasons[f"status below {key('status_min'):g}"] = unlocked
    if "alt" in log.values:
        high = log.values["alt"][:, 0] > key("max_altitude_m")
        unlocked = unlocked | high
        if not wt:
            reasons[f"altitude above {key('max_altitude_m'):g} m"] = high
    if "fom" in log.values:
        reasons[f"figure of merit above {key('fom_max_mps'):g} m/s"] = \
            log.values["fom"][:, 0] * f > key("fom_max_mps")
    reasons[f"a component beyond {key('max_speed_mps'):g} m/s"] = \
        np.abs(v).max(axis=1) > key("max_speed_mps")
    for why, bad in reasons.items():
        k = int((bad & valid).sum())
        if k:
            log_run.info(f"{n}: {k} row(s) with {why} dropped")
        valid &= ~bad
    # raw_DVL's valid column: 1 bottom lock, 0 none (water track with <name>_water_track = 1),
    # -1 a row dropped for another reason
    flag = np.where(valid, np.where(unlocked, 0.0, 1.0), -1.0)
    return _merged(n, "DVL", log, base, np.column_stack([v, flag]))


def _depthm(cfg, workdir, base) -> MergedLog | None:
    log = read_csv_log(cfg, workdir, "depthm", {"z": ("csv_depthm_column", 1, True)})
    if log is None:
        return None
    z = log.values["z"] * (-1.0 if cfg.csv_depthm_positive_up == 1 else 1.0)
    return _merged("depthm", "depthm", log, base, z)


def _cmps(cfg, workdir, base) -> MergedLog:
    log = read_csv_log(cfg, workdir, "cmps", {
        "yaw": ("csv_cmps_column", 1, True), "roll": ("csv_cmps_roll_column", 1, False),
        "pitch": ("csv_cmps_pitch_column", 1, False)})
    if log is None:
        return _none("cmps", "cmps")
    f = _unit(cfg, "csv_cmps_unit", ANGLE_UNITS)
    n = len(log)
    cols = [log.values[k][:, 0] * f if k in log.values else np.zeros(n)
            for k in ("yaw", "roll", "pitch")]
    return _merged("cmps", "cmps", log, base, np.column_stack(cols))


def load_csv_logs(workdir, cfg, log) -> CsvImport:
    """Read every CSV log of preproc.ini's column map (module docstring) -> :class:`CsvImport`.
    ConfigError names the key of a bad column map; DataFileError a file without good rows."""
    imu_log = read_csv_log(cfg, workdir, "IMU", {"gyro": ("csv_IMU_gyro_columns", 3, True),
                                                 "acc": ("csv_IMU_acc_columns", 3, True)})
    if imu_log is None:
        raise cfg.error("csv_IMU_file", "--import csv needs an IMU log: set csv_IMU_file (and "
                        "the csv_IMU_* column map)")
    system = out_time_system(cfg)
    base = int(imu_log.sec[0])
    posm, v_p, depth_h, quality, sd_v = _read_posm(cfg, workdir, base, log)
    t_p = posm.table.t_after(base) if posm is not None else None
    lat = float(np.median(posm.table.values[:, 0])) * _DEG if posm is not None else 0.0
    zupt = np.zeros((0, 2))
    if posm is not None and cfg.ZUPT_detect_speed_mps > 0:
        t_i = imu_log.t_after(base) - cfg.IMU_time_lag_s
        zupt = IM.zupt_from_speed(cfg, t_p, np.linalg.norm(v_p, axis=1), t_i, log)
    imu, (roll, pitch, bias) = _imu(cfg, imu_log, base, zupt, t_p, v_p, lat, log)
    depth = _depthm(cfg, workdir, base)
    if depth is None:
        depth = depth_h if depth_h is not None else _none("depthm", "depthm")
        if depth_h is not None:
            log.info("depthm: from the posm height column (z = -height)")
    logs = {"IMU": imu, "depthm": depth,
            **{n: _dvl(cfg, workdir, base, log, n) for n, _ in bottom_track_dvls()},
            "cmps": _cmps(cfg, workdir, base),
            "posm": posm if posm is not None else _none("posm", "ship")}
    return CsvImport(logs, system, base, zupt,
                     v_p if v_p is not None else np.zeros((0, 3)), bool(quality), roll, pitch,
                     lat, bias, posm is not None and cfg.csv_posm_vertical_velocity_column != "",
                     sd_v)


def course_attitude(t, v_NEU) -> tuple[np.ndarray, np.ndarray]:
    """(t, R_NB (K, 3, 3)) with the GNSS course as yaw (above 1 m/s, interpolated; roll, pitch
    0): the lever-arm attitude without a compass (as ``--import rtklib``)."""
    zero = np.zeros(len(t))
    return np.asarray(t), zyx2R(IM.course_yaw(t, v_NEU, t), zero, zero)


def csv_outputs(workdir, cfg, imp: CsvImport, s: dict, ed, start: int, log) -> dict:
    """What a CSV import writes besides preproc's files, after the interval and wild-point
    steps: ``items`` [(path, array)] (ZUPT_intervals.txt, shifted to start_time and clipped to
    the IMU interval written; velm with ``rtk_velocity = 1``), ``counts`` ({velm: rows} or {})
    and the PreprocResult extras (time system, ZUPT intervals, suggested initial yaw [deg],
    logged; NaN with a compass or without a fast enough epoch)."""
    from pathlib import Path

    from navlab.core import datafiles as D
    from navlab.core.workdir import data_dir
    t_imu = s["IMU"]["t"]
    zupt = np.asarray(imp.zupt, float).reshape(-1, 2) + float(imp.base - start)
    zupt = zupt[(zupt[:, 1] > t_imu[0]) & (zupt[:, 0] < t_imu[-1])]
    zupt[:, 0] = np.maximum(zupt[:, 0], t_imu[0])
    zupt[:, 1] = np.minimum(zupt[:, 1], t_imu[-1])
    zupt = zupt[zupt[:, 1] > zupt[:, 0]]
    items = [(Path(workdir) / D.ZUPT_FILE, zupt)] if len(zupt) else []
    if not len(zupt) and (Path(workdir) / D.ZUPT_FILE).exists():
        log.warning(f"no zero-velocity interval detected, but {D.ZUPT_FILE} exists from "
                    "earlier: delete it")
    yaw = (math.nan, math.nan, math.nan)
    t0 = 2.0 * t_imu[0] - t_imu[1]
    if "cmps" in s:
        log.info("initial yaw: from the compass (navlab-init)")
    elif "posm" in s and ed.kept.any():
        p = s["posm"]
        yaw = IM.initial_yaw(p["t"][ed.kept], p["v_NEU"][ed.kept], t_imu, s["IMU"]["dtheta"],
                             t0, imp.roll, imp.pitch, imp.lat, cfg.yaw_init_speed_mps)
        if math.isnan(yaw[0]):
            log.info("no suggested initial yaw: the GNSS speed never exceeds "
                     f"yaw_init_speed_mps = {cfg.yaw_init_speed_mps:g} m/s")
        IM.log_initial_yaw(log, yaw)
    items += IM.initial_yaw_item(data_dir(workdir), t0, yaw)
    velm = _velm_items(workdir, cfg, imp, s, ed, log)
    yaw_deg = yaw[0] / _DEG
    return {"items": items + velm, "time_system": imp.time_system, "zupt_intervals": zupt,
            "initial_yaw_deg": yaw_deg, "yaw": yaw,
            "counts": {IM.VELOCITY: len(velm[0][1])} if velm else {}}


def _log_velocity_lag(cfg, p: dict, keep, log) -> None:
    """Log the delay of the velocity columns behind the positions that fits best
    (navlab.preproc.importer.velocity_lag, as ``--import rtklib`` does), against the
    ``GNSS_vel_lag_s`` used.  The antenna heights are taken as 0: they change the metres per
    degree by h / R (2.5e-4 at 1600 m), not the lag."""
    from navlab.core.nvector import n_E2lat_long
    lat, lon = n_E2lat_long(p["n_raw"][keep])
    lag, rms = IM.velocity_lag(p["t"][keep], p["v_NEU"][keep], lat, lon,
                               np.zeros(len(lat)))
    if np.isfinite(lag):
        log.info(f"velm: the velocity columns fit the position differences best {lag:.3f} s "
                 f"later (RMS {rms:.3g} m/s horizontal, above {IM.VEL_LAG_MIN_SPEED:g} m/s); "
                 f"GNSS_vel_lag_s = {cfg.GNSS_vel_lag_s:g} s used")


def _velm_items(workdir, cfg, imp: CsvImport, s: dict, ed, log) -> list:
    """[(path, array)] of velm (and velm_est_quality.txt with std columns) from the posm
    velocity columns of the fixes kept, moved to the IMU as ``--import rtklib`` does
    (navlab.preproc.importer.velm_from_antenna); [] unless ``rtk_velocity = 1``."""
    from pathlib import Path

    from navlab.core import datafiles as D
    from navlab.core.workdir import data_dir
    from navlab.sensors import registry
    if cfg.rtk_velocity != 1 or "posm" not in s:
        return []
    if not imp.velocity_3d:
        log.warning("rtk_velocity = 1, but the CSV column map has no vertical velocity column "
                    "(csv_posm_vertical_velocity_column): no GNSS velocity (velm) written")
        return []
    from navlab.preproc.leverarms import gyro_rate_at
    p, imu = s["posm"], s["IMU"]
    keep = ed.kept
    t_w = p["t"][keep] - cfg.GNSS_vel_lag_s
    omg_B = gyro_rate_at(imu["t"], imu["dtheta"], t_w)
    sd = p["sd_v"][keep] if "sd_v" in p else None
    _log_velocity_lag(cfg, p, keep, log)
    t_v, v_N, std = IM.velm_from_antenna(cfg, p["t"][keep], p["v_NEU"][keep], sd, t_w, omg_B,
                                         log, "CSV column map")
    tv_name, ((v_name, _),) = registry.get(IM.VELOCITY).files
    ddir = data_dir(workdir)
    items = [(ddir / tv_name, t_v), (ddir / v_name, v_N)]
    if std is not None:
        items.append((Path(workdir) / D.est_quality_name(IM.VELOCITY), std))
    log.info(f"velm: {len(t_v)} GNSS velocities written (GNSS_vel_lag_s = "
             f"{cfg.GNSS_vel_lag_s:g} s)")
    return items
