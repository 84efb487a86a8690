"""``navlab-preproc --import rtklib``: a CSV IMU log + an RTKLIB solution to a working directory.

For a land vehicle with a consumer MEMS IMU and an RTK GNSS receiver (docs/real-data.md).  Reads
the IMU (navlab.preproc.imu_csv: SI CSV with header, or raw g / deg/s CSV + RTKLIB ``.tag``) and
the solution (navlab.preproc.rtklib), and writes the D.2 files of ``data/`` in one atomic group:

* **time**: everything counts **GPST** calendar seconds (UNIX-style seconds of the GPST calendar,
  no leap seconds); ``data/start_time.txt`` is the whole GPST second at or before the start of the
  first IMU interval (so export needs ``--time-system gpst``).  The IMU time stamps are corrected
  for the logging lag: true time = stamp - ``IMU_time_lag_s``.
* **IMU**: the rate samples (instantaneous, time stamped) become increments over each interval
  ``(t_{k-1}, t_k]`` by the trapezoid rule, ``dtheta_k = (omg_{k-1} + omg_k)/2 (t_k - t_{k-1})``
  (same for ``dv``); the first sample only opens the first interval.  The axes are rotated into
  B (x forward, y right, z down): ``f_B = R_BS f_S``, ``omg_B = R_BS omg_S`` with
  ``R_BS = zyx2R(IMU_yaw, IMU_pitch, IMU_roll) zyx2R(IMU_orientation_yaw, _pitch, _roll)`` (the
  nominal orientation first, then the residual misalignment about the *body* axes; zyx2R(z, y, x)
  = Rz Ry Rx).  Checked on the static start of rtk-drive: f_B = [0.00, 0.03, -9.93] m/s^2.
  ``IMU_gyro_bias_from_static = 1`` subtracts the mean gyro rate of the first zero-velocity
  interval minus the Earth rate in B (attitude from the accelerometers and the initial yaw below)
  from every sample; preproc.ini's ``Domg_gyro_constant_*``/``Df_acc_constant_*`` are removed too.
* **posm** (n-vectors) and **depthm** (``z = -height``) from the epochs with ``Q <= rtk_max_Q``
  (0: all), moved from the antenna to the IMU: lever arm ``l = p_Bref_Bposm_B - p_Bref_BIMU_B``
  (the antenna is the posm sensor, and also the depth sensor here), with the attitude
  ``R_NB = zyx2R(yaw_course, 0, 0)``: yaw from the GNSS course ``atan2(v_E, v_N)`` where the speed
  exceeds 1 m/s, linearly interpolated (unwrapped) between and held at the ends.  Roll, pitch and
  side-slip are neglected: for the 0.05 m arm of rtk-drive a 5 deg attitude error is 4 mm.
* **posm_est_quality.txt** per axis from RTKLIB's ``sdn``/``sde`` with the own-GPS quality keys
  of preproc.ini: ``std_w_a^2 = std_w_GPS_fxd_a^2 + (wht_part_GPS f sd_a)^2``,
  ``std_bias_a^2 = std_GPS_bias_fxd_a^2 + (col_part_GPS f sd_a)^2``, ``T = T_Dp_GPS_bias_a``
  (f = ``GPS_qlty2std_fctr``; a = x north with sdn, y east with sde).  The fixed parts are the
  floor (RTKLIB's ~1 cm for a fix leaves out multipath and the antenna phase centre); a white std
  below 1 mm is raised to 1 mm.  Errors that grow with the motion (a handheld antenna, time-tag
  errors; docs/real-data.md "The walk"): ``std_w_GNSS_pos_per_speed_s`` s times the epoch's GNSS
  speed |v_NEU| is added to the white std in quadrature, ``std_w_GNSS_vel_per_speed`` times it to
  velm's; ``std_w_GNSS_height_fxd`` and ``std_w_GNSS_height_per_speed_s`` (either > 0) write
  **depthm_est_quality.txt** with the white std ``sqrt(fxd^2 + (per_speed |v_NEU|)^2)`` of the
  height (all four 0 by default: nothing changes).
* **ZUPT_intervals.txt** where the GNSS speed |v_NEU| stays below ``ZUPT_detect_speed_mps`` for
  at least ``ZUPT_min_duration_s`` (each shortened by ``ZUPT_margin_s`` at both ends).
* ``data/posm_rtk_Q.txt``: RTKLIB's ``Q`` and ``ns`` of every written posm row (the standard
  test scores against the fixes only, see below).
* The suggested initial yaw: the GNSS course at the first epoch faster than
  ``yaw_init_speed_mps`` (default 1 m/s: a walking person, a slow boat), minus the heading change
  the (bias-corrected) gyros measured from the estimation start to that epoch (averaged over the
  epochs above that speed in the next 2 s, :func:`initial_yaw`).  The course is
  ``atan2(v_E, v_N)`` of the ``.pos`` velocity columns vn/ve, or, when the file has none, of the
  velocity from central differences of the positions (:func:`velocity_from_positions`; the
  ZUPT detection then uses that speed too).  It is logged and returned
  (``ImportResult.initial_yaw_deg``) for estimator.ini's ``yaw_deg``.

The standard test (GNSS outages scored against the withheld fixes) is navlab.preproc.outages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.earth import OMEGA_IE
from navlab.core.errors import NavlabError
from navlab.core.log import RunLog
from navlab.core.staging import drop_marker
from navlab.preproc import leverarms as LA
from navlab.preproc.gzipped import read_first_line
from navlab.preproc.imu_csv import ImuRates, read_imu_raw_csv, read_imu_si_csv
from navlab.preproc.quality import STD_FLOOR
from navlab.preproc.rtklib import Q_NAMES, read_pos
from navlab.core.rotation import zyx2R
from navlab.core.workdir import data_dir
from navlab.sensors import files as sensor_files, registry

__all__ = ["ImportResult", "IMPORT_FORMATS", "mounting_R_BS", "rates_to_increments",
           "course_yaw", "static_intervals", "posm_quality_from_sd", "read_imu",
           "run_import", "LOG_NAME", "Q_FILE", "velocity_from_positions",
           "initial_yaw", "static_level_and_gyro_bias", "level", "gnss_velocity",
           "zupt_from_speed", "initial_yaw_item", "log_initial_yaw", "remove_stale_yaw",
           "YAW_FILE", "velm_at_imu", "velm_from_antenna"]

LOG_NAME = "preproc_log.txt"
Q_FILE = "posm_rtk_Q.txt"  # data/: RTKLIB Q and ns of every written posm row
IMPORT_FORMATS = ("rtklib",)
COURSE_MIN_SPEED = 1.0     # m/s: course used for the lever-arm attitude above this speed
YAW_INIT_AVERAGE_S = 2.0   # s: the initial-yaw courses averaged after the first fast epoch
YAW_INIT_STD_FLOOR_DEG = 1.0   # deg: course vs heading (side-slip, IMU yaw misalignment)
YAW_FILE = D.INITIAL_YAW_FILE  # data/: the suggested initial yaw for navlab-init
_DEG = math.pi / 180.0


@dataclass
class ImportResult:
    """What an import wrote: start_time [GPST calendar s], counts per sensor, files written,
    ZUPT intervals (M, 2) [s after start_time], the suggested initial yaw [deg] (NaN when the
    vehicle never exceeds ``yaw_init_speed_mps``) and its time [s], the gyro bias removed (3,)
    [rad/s, B]."""
    start_time: float
    counts: dict
    paths: list
    zupt_intervals: np.ndarray
    initial_yaw_deg: float
    initial_yaw_t: float
    gyro_bias_removed: np.ndarray = field(default_factory=lambda: np.zeros(3))


# ----------------------------------------------------------------------- pure functions ----
def mounting_R_BS(cfg) -> np.ndarray:
    """R_BS (3, 3) of the IMU: ``zyx2R(IMU_yaw, IMU_pitch, IMU_roll) zyx2R(IMU_orientation_yaw,
    IMU_orientation_pitch, IMU_orientation_roll)`` [deg keys of preproc.ini]; f_B = R_BS f_S."""
    R_orient = zyx2R(cfg.IMU_orientation_yaw_deg * _DEG, cfg.IMU_orientation_pitch_deg * _DEG,
                     cfg.IMU_orientation_roll_deg * _DEG)
    R_resid = zyx2R(cfg.IMU_yaw_deg * _DEG, cfg.IMU_pitch_deg * _DEG, cfg.IMU_roll_deg * _DEG)
    return np.asarray(R_resid) @ np.asarray(R_orient)


def rates_to_increments(t, omg, f) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trapezoid increments of rate samples: t (K,) [s], omg (K, 3) [rad/s], f (K, 3) [m/s^2]
    -> (tv (K-1,) = t[1:], dtheta (K-1, 3) [rad], dv (K-1, 3) [m/s]) over (t[k-1], t[k]]."""
    t = np.asarray(t, float)
    dt = np.diff(t)[:, None]
    omg, f = np.asarray(omg, float), np.asarray(f, float)
    return t[1:], 0.5 * (omg[1:] + omg[:-1]) * dt, 0.5 * (f[1:] + f[:-1]) * dt


def course_yaw(t_gnss, v_NEU, t, min_speed: float = COURSE_MIN_SPEED) -> np.ndarray:
    """Yaw relative north [rad] at times t (M,) from the GNSS course ``atan2(v_E, v_N)`` of the
    epochs t_gnss (K,) with horizontal speed above ``min_speed`` [m/s]; unwrapped linear
    interpolation between them, held at the ends; zeros when there is none."""
    v = np.asarray(v_NEU, float)
    ok = np.hypot(v[:, 0], v[:, 1]) > min_speed
    if not ok.any():
        return np.zeros(np.size(t))
    yaw = np.unwrap(np.arctan2(v[ok, 1], v[ok, 0]))
    return np.interp(t, np.asarray(t_gnss, float)[ok], yaw)


def static_intervals(t, speed, max_speed: float, min_duration: float,
                     margin: float) -> np.ndarray:
    """Zero-velocity intervals (M, 2) [s]: runs of epochs t (K,) with speed (K,) [m/s] below
    ``max_speed`` lasting at least ``min_duration`` [s], shortened by ``margin`` at both ends."""
    t = np.asarray(t, float)
    still = np.asarray(speed, float) < max_speed
    out = []
    k = 0
    while k < t.size:
        if not still[k]:
            k += 1
            continue
        j = k
        while j + 1 < t.size and still[j + 1]:
            j += 1
        a, b = t[k] + margin, t[j] - margin
        if t[j] - t[k] >= min_duration and b > a:
            out.append((a, b))
        k = j + 1
    return np.array(out, float).reshape(-1, 2)


def posm_quality_from_sd(cfg, sdn, sde, speed=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(std_w (K, 2), std_bias (K, 2), T (K, 2)) [m, m, s] in L (x north, y east) from RTKLIB's
    sdn, sde (K,) [m] and the own-GPS quality keys (module docstring); with ``speed`` (K,) [m/s]
    (the GNSS speed of each epoch) and ``std_w_GNSS_pos_per_speed_s`` > 0 the white std has
    ``std_w_GNSS_pos_per_speed_s * speed`` added in quadrature."""
    sd = np.column_stack([sdn, sde]) * cfg.GPS_qlty2std_fctr
    fw = np.array([cfg.std_w_GPS_fxd_x, cfg.std_w_GPS_fxd_y])
    fb = np.array([cfg.std_GPS_bias_fxd_x, cfg.std_GPS_bias_fxd_y])
    std_w = np.sqrt(fw ** 2 + (cfg.wht_part_GPS * sd) ** 2)
    if speed is not None and cfg.std_w_GNSS_pos_per_speed_s > 0:
        std_w = np.sqrt(std_w ** 2 + (cfg.std_w_GNSS_pos_per_speed_s
                                      * np.asarray(speed, float))[:, None] ** 2)
    std_b = np.sqrt(fb ** 2 + (cfg.col_part_GPS * sd) ** 2)
    T = np.broadcast_to([cfg.T_Dp_GPS_bias_x, cfg.T_Dp_GPS_bias_y], std_w.shape).copy()
    return np.maximum(std_w, STD_FLOOR), std_b, T


def read_imu(path, tag=None) -> ImuRates:
    """The IMU log: the SI CSV when its first line is a header, else raw CSV + ``.tag``."""
    path = Path(path)
    first = read_first_line(path)                        # plain or gzip
    if any(c.isalpha() for c in first.split(",")[0]):
        return read_imu_si_csv(path)
    return read_imu_raw_csv(path, tag)


# -------------------------------------------------------------------------- the import ----
def _report(log, name, issues) -> None:
    if not issues:
        return
    log.warning(f"{name}: {len(issues)} line(s) skipped or dropped")
    for iss in issues[:20]:
        log.info(f"  {iss}")
    if len(issues) > 20:
        log.info(f"  ... and {len(issues) - 20} more")


def _heading_change(t, dtheta, t0, t1, roll, pitch, lat) -> float:
    """Heading change [rad] relative to north from t0 to t1 from the body increments: fixed
    roll/pitch, the zyx yaw rate ``(sin(roll) w_y + cos(roll) w_z) / cos(pitch)`` of the rate
    relative to N (the Earth rate's down part ``-OMEGA_IE sin(lat)`` removed; transport rate
    neglected)."""
    sel = (t > t0) & (t <= t1)
    d = dtheta[sel]
    earth = OMEGA_IE * math.sin(lat) * (min(t1, t[-1]) - t0)
    return float(np.sum(math.sin(roll) * d[:, 1] + math.cos(roll) * d[:, 2]) / math.cos(pitch)
                 + earth)


def initial_yaw(t_g, v_NEU, t_imu, dtheta, t_start, roll, pitch, lat,
                min_speed: float) -> tuple[float, float, float]:
    """(yaw [rad] at ``t_start``, time [s] of the first epoch used, std [rad]) from the GNSS
    course ``atan2(v_E, v_N)`` of v_NEU (K, 3) [m/s] at the epochs t_g (K,): from the first epoch
    at or after t_start with horizontal speed above ``min_speed`` [m/s], every epoch above it
    within :data:`YAW_INIT_AVERAGE_S` gives ``course - (heading change of the IMU increments from
    t_start to the epoch)`` (tv t_imu, dtheta (N, 3) [rad] in B, fixed roll, pitch [rad], Earth
    rate at latitude ``lat`` [rad] removed); their circular mean weighted by speed^2 (the
    course's error variance is ~ (velocity noise / speed)^2).  std: the weighted spread over
    sqrt(n), with :data:`YAW_INIT_STD_FLOOR_DEG` added in quadrature (side-slip, the IMU's yaw
    misalignment).  (NaN, NaN, NaN) when the speed never exceeds min_speed."""
    t_g = np.asarray(t_g, float)
    sp = np.hypot(v_NEU[:, 0], v_NEU[:, 1])
    fast = np.flatnonzero((sp > min_speed) & (t_g >= t_start))
    if fast.size == 0:
        return math.nan, math.nan, math.nan
    k0 = int(fast[0])
    use = fast[t_g[fast] <= t_g[k0] + YAW_INIT_AVERAGE_S]
    yaw = np.array([math.atan2(v_NEU[k, 1], v_NEU[k, 0])
                    - _heading_change(t_imu, dtheta, t_start, t_g[k], roll, pitch, lat)
                    for k in use])
    w = sp[use] ** 2
    mean = math.atan2(float(np.sum(w * np.sin(yaw))), float(np.sum(w * np.cos(yaw))))
    dev = np.remainder(yaw - mean + math.pi, 2 * math.pi) - math.pi
    spread = math.sqrt(float(np.sum(w * dev ** 2) / np.sum(w)) / use.size)
    std = math.hypot(spread, YAW_INIT_STD_FLOOR_DEG * _DEG)
    return math.remainder(mean, 2 * math.pi), float(t_g[k0]), std


def log_initial_yaw(log, yaw: tuple) -> None:
    """Log an :func:`initial_yaw` result (nothing when it is NaN)."""
    if not math.isnan(yaw[0]):
        log.info(f"suggested initial yaw (estimator.ini yaw_deg) = {yaw[0] / _DEG:.2f} deg "
                 f"(std {yaw[2] / _DEG:.2g} deg): GNSS course from t = {yaw[1]:.2f} s minus the "
                 f"gyro heading change since the start; in data/{YAW_FILE} for navlab-init")


def remove_stale_yaw(ddir, yaw: tuple, log) -> None:
    """Without a suggestion now, an earlier ``data/initial_yaw.txt`` would mislead navlab-init:
    it is removed (after the run's files were written)."""
    old = Path(ddir) / YAW_FILE
    if math.isnan(yaw[0]) and old.exists():
        old.unlink()
        log.info(f"data/{YAW_FILE} of an earlier run removed (no suggestion now)")


def initial_yaw_item(ddir, t_start: float, yaw: tuple) -> list:
    """The ``data/initial_yaw.txt`` item (one row ``t yaw std`` [s rad rad], the yaw at the
    estimation start for navlab-init) of an :func:`initial_yaw` result; none when it is NaN."""
    if math.isnan(yaw[0]):
        return []
    return [(Path(ddir) / YAW_FILE, np.array([[t_start, yaw[0], yaw[2]]]))]


def velocity_from_positions(t, lat, lon, height) -> np.ndarray:
    """v_NEU (K, 3) [m/s] north, east, up from positions at times t (K,) [s], latitude and
    longitude (K,) [rad], ellipsoidal height (K,) [m]: central differences
    ``(p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1})`` (one-sided at the ends), each difference the
    exact vector between the two points in the north-east-down frame of the first (nvector).
    A symmetric difference has no delay: the course at t_k is the course of the chord."""
    t = np.asarray(t, float)
    if t.size < 2:
        return np.full((t.size, 3), np.nan)
    n = nvector.lat_long2n_E(np.asarray(lat, float), np.asarray(lon, float))
    z = -np.asarray(height, float)
    a = np.r_[0, np.arange(t.size - 2), t.size - 2]
    b = np.r_[1, np.arange(2, t.size), t.size - 1]
    p = np.asarray(nvector.n_EA_E_and_n_EB_E2p_AB_N(n[a], n[b], z[a], z[b]), float)
    v = p / (t[b] - t[a])[:, None]
    return np.column_stack([v[:, 0], v[:, 1], -v[:, 2]])


def level(f_mean) -> tuple[float, float]:
    """Roll, pitch [rad] from a mean specific force in B (z down; -g when level)."""
    return (math.atan2(-f_mean[1], -f_mean[2]),
            math.atan2(f_mean[0], math.hypot(f_mean[1], f_mean[2])))


def static_level_and_gyro_bias(t, omg_B, f_B, interval, yaw: float,
                               lat: float) -> tuple[float, float, np.ndarray]:
    """(roll, pitch [rad], gyro bias (3,) [rad/s]) from the samples t (K,) [s], omg_B, f_B
    (K, 3) inside ``interval`` (t0, t1) [s] of zero velocity: level from the mean specific
    force, bias = mean rate minus the Earth rate in B (attitude roll, pitch, ``yaw`` [rad] at
    latitude ``lat`` [rad])."""
    sel = (t >= interval[0]) & (t <= interval[1])
    roll, pitch = level(f_B[sel].mean(axis=0))
    R_NB = zyx2R(yaw, pitch, roll)
    w_ie_B = np.asarray(R_NB).T @ (OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)]))
    return roll, pitch, omg_B[sel].mean(axis=0) - w_ie_B


def zupt_from_speed(cfg, t_g, speed, t_imu, log) -> np.ndarray:
    """ZUPT intervals (M, 2) [s] from the GNSS speed, clipped to the IMU span (module doc)."""
    if not cfg.ZUPT_detect_speed_mps > 0:
        return np.zeros((0, 2))
    zupt = static_intervals(t_g, speed, cfg.ZUPT_detect_speed_mps, cfg.ZUPT_min_duration_s,
                            cfg.ZUPT_margin_s)
    zupt = zupt[(zupt[:, 1] > t_imu[1]) & (zupt[:, 0] < t_imu[-1])]
    zupt[:, 0] = np.maximum(zupt[:, 0], t_imu[1])
    zupt[:, 1] = np.minimum(zupt[:, 1], t_imu[-1])
    for a, b in zupt:
        log.info(f"ZUPT interval {a:.2f} .. {b:.2f} s (GNSS speed < "
                 f"{cfg.ZUPT_detect_speed_mps:g} m/s)")
    return zupt


def height_quality(cfg, speed) -> np.ndarray | None:
    """depthm's white std (K, 1) [m] of the GNSS height, ``sqrt(std_w_GNSS_height_fxd^2 +
    (std_w_GNSS_height_per_speed_s speed)^2)`` with the GNSS speed (K,) [m/s] of each epoch
    (at least STD_FLOOR); None when both keys are 0 (estimator.ini's std_w_depthm is used)."""
    a, b = cfg.std_w_GNSS_height_fxd, cfg.std_w_GNSS_height_per_speed_s
    if not (a > 0 or b > 0):
        return None
    return np.maximum(np.hypot(a, b * np.asarray(speed, float)), STD_FLOOR)[:, None]


def _gnss_at_imu(cfg, sol, t_g, v_NEU, log):
    """(n_E (K, 3), z (K,) [m], std_w, std_bias, T (K, 2)) of the IMU from the antenna's fixes:
    lever arm with the course as heading (module docstring), quality from sdn/sde and the
    speed |v_NEU|."""
    l = LA.lever_arm(cfg, "posm")
    zero = np.zeros(len(t_g))
    R_NB = zyx2R(course_yaw(t_g, v_NEU, t_g), zero, zero)
    n_ant = nvector.lat_long2n_E(sol.lat_deg * _DEG, sol.lon_deg * _DEG)
    z_imu = LA.compensate_depthm(-sol.height, R_NB, l)
    n_imu = LA.compensate_posm(n_ant, R_NB, l, z_imu)
    std_w, std_b, T = posm_quality_from_sd(cfg, sol.sd[:, 0], sol.sd[:, 1],
                                           np.linalg.norm(v_NEU, axis=1))
    log.info(f"posm lever arm (IMU to antenna, B) {np.array2string(l, precision=3)} m; "
             f"white std {np.median(std_w):.3g} m, bias std {np.median(std_b):.3g} m (medians)")
    return n_imu, z_imu, std_w, std_b, T


#: the sensors an import writes (IMU; the GNSS position as posm and its height as depthm; with
#: ``rtk_velocity = 1`` its velocity as velm)
WRITES = (registry.imu().name, "posm", "depthm")
VELOCITY = "velm"


def velm_at_imu(cfg, sol, t_g, v_NEU, t_imu, omg_B, log):
    """(t (K,) [s], v_N (K, 3) north-east-down [m/s] of the IMU, std_w (K, 3) [m/s] or None)
    from the antenna's ``.pos`` velocity ``v_NEU`` (K, 3) north-east-up of the epochs t_g (K,)
    [s] (:func:`velm_from_antenna`; the lag that fits the position differences best logged);
    std None when the file has no sdvn sdve sdvu columns."""
    lag, rms = velocity_lag(t_g, v_NEU, sol.lat_deg * _DEG, sol.lon_deg * _DEG, sol.height)
    log.info(f"velm: the .pos velocity fits the position differences best {lag:.3f} s later "
             f"(RMS {rms:.3g} m/s horizontal, above {VEL_LAG_MIN_SPEED:g} m/s); "
             f"GNSS_vel_lag_s = {cfg.GNSS_vel_lag_s:g} s used")
    return velm_from_antenna(cfg, t_g, v_NEU, sol.sd_v, t_imu, omg_B, log, ".pos file")


def velm_from_antenna(cfg, t_g, v_NEU, sd_v, t_imu, omg_B, log, what: str = "log"):
    """GNSS velocity of the antenna -> velm of the IMU (``--import rtklib`` and ``csv``).

    Parameters
    ----------
    cfg : PreprocConfig
        ``GNSS_vel_lag_s``, ``GNSS_vel_qlty2std_fctr``, ``std_w_GNSS_vel_fxd``, the posm lever
        arm (IMU to antenna, B).
    t_g : (K,) float
        Epochs [s after start_time].
    v_NEU : (K, 3) float
        Antenna velocity over ground, north-east-up [m/s].
    sd_v : (K, 3) float or None
        Its stds north, east, up [m/s]; None or NaN: none given.
    t_imu, omg_B : (N,) float, (N, 3) float
        The IMU's times [s] and bias-corrected angular rates in B [rad/s].
    log : RunLog
    what : str
        The source named in the log.

    Returns
    -------
    t : (K,) float
        ``t_g - GNSS_vel_lag_s`` [s].
    v_N : (K, 3) float
        ``v_IMU = v_ant - R_NB (omg_B x l)`` north-east-down [m/s], omg_B interpolated to t (the
        Earth rate in it is 4e-6 m/s on a 5 cm arm), R_NB with the course as heading (as posm).
    std_w : (K, 3) float or None
        ``sqrt(std_w_GNSS_vel_fxd^2 + (GNSS_vel_qlty2std_fctr sd_v)^2 + (std_w_GNSS_vel_per_speed
        |v_NEU|)^2)`` per axis, at least 1 mm/s; None without stds.
    """
    l = LA.lever_arm(cfg, "posm")
    t = np.asarray(t_g, float) - cfg.GNSS_vel_lag_s
    zero = np.zeros(len(t))
    R_NB = np.asarray(zyx2R(course_yaw(t_g, v_NEU, t), zero, zero))
    w = np.column_stack([np.interp(t, t_imu, omg_B[:, j]) for j in range(3)])
    v_N = np.asarray(v_NEU, float) * np.array([1.0, 1.0, -1.0])
    v_N = v_N - np.einsum("kij,kj->ki", R_NB, np.cross(w, l))
    std = None
    if sd_v is not None and not np.isnan(np.asarray(sd_v, float)).any():
        sd = np.asarray(sd_v, float)
        var = cfg.std_w_GNSS_vel_fxd ** 2 + (cfg.GNSS_vel_qlty2std_fctr * sd) ** 2
        if cfg.std_w_GNSS_vel_per_speed > 0:
            var = var + (cfg.std_w_GNSS_vel_per_speed
                         * np.linalg.norm(np.asarray(v_NEU, float), axis=1))[:, None] ** 2
        std = np.maximum(np.sqrt(var), STD_FLOOR)
        log.info(f"velm: GNSS velocity at the IMU (lever arm {np.array2string(l, precision=3)} "
                 f"m), white std {np.median(std[:, 0]):.3g} / {np.median(std[:, 2]):.3g} m/s "
                 "horizontal / down (medians)")
    else:
        log.info(f"velm: the {what} has no velocity stds: estimator.ini's velm model is used")
    return t, v_N, std


VEL_LAG_SCAN_S = np.arange(-0.3, 0.3001, 0.005)   # s: lags tried by velocity_lag
#: m/s: the epochs velocity_lag uses are faster than this (a walk reaches it: the walk
#: example's 1.1-1.4 m/s give 0.132 s; rtk-drive 0.128 s, as with 2 m/s)
VEL_LAG_MIN_SPEED = 1.0


def velocity_lag(t, v_NEU, lat, lon, height) -> tuple[float, float]:
    """(lag [s], RMS [m/s]): the delay of the GNSS velocity ``v_NEU`` (K, 3) behind the
    positions (latitude, longitude [rad], height [m] at the epochs t (K,) [s]): the shift
    ``tau`` of :data:`VEL_LAG_SCAN_S` that brings ``v(t + tau)`` closest to the central
    differences of the positions (:func:`velocity_from_positions`, which have no delay), over
    the epochs faster than :data:`VEL_LAG_MIN_SPEED`, horizontal components; the vertex of a
    parabola through the RMS^2 near the best point.  (NaN, NaN) with fewer than 10 such
    epochs."""
    t = np.asarray(t, float)
    v = np.asarray(v_NEU, float)
    vp = velocity_from_positions(t, lat, lon, height)
    m = np.hypot(v[:, 0], v[:, 1]) > VEL_LAG_MIN_SPEED
    if m.sum() < 10:
        return math.nan, math.nan
    r2 = np.array([np.mean((np.column_stack([np.interp(t[m] + tau, t, v[:, j])
                                             for j in range(2)]) - vp[m, :2]) ** 2)
                   for tau in VEL_LAG_SCAN_S])
    k = int(np.clip(np.argmin(r2), 3, r2.size - 4))
    sl = slice(k - 3, k + 4)
    c = np.polyfit(VEL_LAG_SCAN_S[sl], r2[sl], 2)
    lag = -c[1] / (2 * c[0]) if c[0] > 0 else float(VEL_LAG_SCAN_S[k])
    return float(lag), float(math.sqrt(max(np.polyval(c, lag), 0.0)))


def _warn_stale(workdir, zupt, log, written=WRITES) -> None:
    for sensor, _ in sensor_files.stale_sensors(data_dir(workdir), written):
        log.warning(f"{sensor}: data/ still holds its files from an earlier run; the "
                    "Estimator will use them (guide 4.1.2): delete them")
    if not len(zupt) and (Path(workdir) / D.ZUPT_FILE).exists():
        log.warning(f"no zero-velocity interval detected, but {D.ZUPT_FILE} exists from "
                    "earlier: delete it")


def gnss_velocity(sol, t_g, log) -> np.ndarray:
    """v_NEU (K, 3) [m/s] of an RTKLIB solution: its vn/ve/vu columns, or (none in the file)
    :func:`velocity_from_positions`."""
    v = sol.v_NEU
    if not np.isnan(v).any():
        return v
    log.info("GNSS: no velocity columns (vn ve vu): course and speed from position differences")
    return velocity_from_positions(t_g, sol.lat_deg * _DEG, sol.lon_deg * _DEG, sol.height)


def _imu_increments(cfg, t_imu, omg_B, f_B, zupt, t_g, v_NEU, lat, log):
    """(tv, dtheta, dv, gyro bias removed (3,), (initial yaw [rad], its epoch time [s])) of
    rate samples in B: level and (``IMU_gyro_bias_from_static = 1``) gyro bias from the first
    zero-velocity interval, trapezoid increments, the suggested initial yaw (module docstring)."""
    bias = np.zeros(3)
    roll = pitch = 0.0
    if len(zupt):
        roll, pitch, _ = static_level_and_gyro_bias(t_imu, omg_B, f_B, zupt[0], 0.0, lat)
        sel = (t_imu >= zupt[0, 0]) & (t_imu <= zupt[0, 1])
        log.info(f"first zero-velocity interval: f_B mean "
                 f"{np.array2string(f_B[sel].mean(axis=0), precision=3)} m/s^2, roll "
                 f"{roll / _DEG:.2f} deg, pitch {pitch / _DEG:.2f} deg")
    tv, dtheta, dv = rates_to_increments(t_imu, omg_B, f_B)
    t0 = 2.0 * tv[0] - tv[1]           # the estimation start (the first interval's start)
    yaw = initial_yaw(t_g, v_NEU, tv, dtheta, t0, roll, pitch, lat, cfg.yaw_init_speed_mps)
    if len(zupt) and cfg.IMU_gyro_bias_from_static == 1:
        yaw_guess = 0.0 if math.isnan(yaw[0]) else yaw[0]
        _, _, bias = static_level_and_gyro_bias(t_imu, omg_B, f_B, zupt[0], yaw_guess, lat)
        tv, dtheta, dv = rates_to_increments(t_imu, omg_B - bias, f_B)
        yaw = initial_yaw(t_g, v_NEU, tv, dtheta, t0, roll, pitch, lat, cfg.yaw_init_speed_mps)
        log.info("gyro bias from the static start removed: "
                 f"{np.array2string(bias / _DEG * 3600, precision=1)} deg/h (B)")
    if math.isnan(yaw[0]):
        log.info(f"no suggested initial yaw: the GNSS speed never exceeds yaw_init_speed_mps "
                 f"= {cfg.yaw_init_speed_mps:g} m/s")
    return tv, dtheta, dv, bias, yaw


def run_import(workdir, imu_file, pos_file, *, fmt: str = "rtklib", tag_file=None,
               quiet: bool = False) -> ImportResult:
    """Import ``imu_file`` and ``pos_file`` into ``workdir`` (module docstring).  preproc.ini
    must exist (its extension keys set the mounting, lag, lever arms, quality, ZUPT detection).
    User errors raise navlab.core.errors.NavlabError naming file, line and key."""
    if fmt not in IMPORT_FORMATS:
        raise NavlabError(f"unknown import format {fmt!r}; known: {', '.join(IMPORT_FORMATS)}")
    workdir = Path(workdir)
    with RunLog(workdir / LOG_NAME, quiet=quiet, title="navlab-preproc --import rtklib") as log:
        from navlab.sensors.configs import load_preproc_config
        cfg = load_preproc_config(workdir)
        imu = read_imu(imu_file, tag_file)
        sol = read_pos(pos_file)
        _report(log, f"IMU {Path(imu_file).name}", imu.issues)
        _report(log, f"GNSS {Path(pos_file).name}", sol.issues)
        qs = ", ".join(f"{Q_NAMES.get(q, q)} {int((sol.Q == q).sum())}" for q in np.unique(sol.Q))
        log.info(f"IMU: {len(imu)} samples; GNSS: {len(sol)} epochs ({qs})")
        if cfg.rtk_max_Q > 0:
            n0 = len(sol)
            sol = sol.select(sol.Q <= cfg.rtk_max_Q)
            log.info(f"GNSS: {n0 - len(sol)} epochs with Q > {cfg.rtk_max_Q} dropped")
            if not len(sol):
                raise NavlabError(f"no GNSS epoch with Q <= {cfg.rtk_max_Q}", file=pos_file,
                                  key="rtk_max_Q")
        # time: GPST, IMU lag removed (t_true = stamp - lag)
        lag = float(cfg.IMU_time_lag_s)
        t_raw = imu.t_after(int(imu.sec[0])) - lag
        dt0 = float(np.median(np.diff(t_raw)))
        start = int(imu.sec[0]) + int(math.floor(t_raw[1] - dt0 + 1e-9))
        t_imu = imu.t_after(start) - lag
        log.info(f"start_time = {start} (GPST calendar seconds, not UTC: export with "
                 f"--time-system gpst); IMU time lag {lag:g} s removed")
        R_BS = mounting_R_BS(cfg)
        omg_B = imu.omg_S @ R_BS.T
        f_B = imu.f_S @ R_BS.T
        t_g = sol.t_after(start)
        v = gnss_velocity(sol, t_g, log)
        speed = np.linalg.norm(v, axis=1)
        zupt = zupt_from_speed(cfg, t_g, speed, t_imu, log)
        lat = float(np.median(sol.lat_deg)) * _DEG
        tv, dtheta, dv, bias, yaw = _imu_increments(cfg, t_imu, omg_B, f_B, zupt, t_g, v, lat,
                                                    log)
        yaw0, t_yaw0 = yaw[0], yaw[1]
        Domg, Df = LA.imu_constant_errors(cfg)
        dtheta, dv = LA.compensate_IMU(tv, dtheta, dv, Domg, Df)
        log_initial_yaw(log, yaw)
        n_imu, z_imu, std_w, std_b, T = _gnss_at_imu(cfg, sol, t_g, v, log)
        inside = (t_g >= tv[0] - 0.5 * dt0) & (t_g <= tv[-1] + 0.5 * dt0)
        ddir = data_dir(workdir)
        items = [(ddir / D.START_TIME_FILE, np.array([float(start)]))]
        for sensor, tvs, arrays in (("IMU", tv, (dtheta, dv)), ("posm", t_g[inside],
                                    (n_imu[inside],)), ("depthm", t_g[inside],
                                                        (z_imu[inside],))):
            tv_name, meas = registry.get(sensor).files
            items.append((ddir / tv_name, tvs))
            items.extend((ddir / name, a) for (name, _), a in zip(meas, arrays))
        items.append((workdir / D.est_quality_name("posm"),
                      np.hstack([std_w, std_b, T])[inside]))
        items.append((ddir / Q_FILE, np.column_stack([sol.Q, sol.ns])[inside].astype(float)))
        q_h = height_quality(cfg, speed)
        if q_h is not None:
            items.append((workdir / D.est_quality_name("depthm"), q_h[inside]))
            log.info(f"depthm: GNSS height white std {float(np.median(q_h)):.3g} m (median; "
                     f"{D.est_quality_name('depthm')})")
        elif (workdir / D.est_quality_name("depthm")).exists():
            log.warning(f"{D.est_quality_name('depthm')} exists from earlier and overrides "
                        "estimator.ini's std_w_depthm (std_w_GNSS_height_fxd and "
                        "std_w_GNSS_height_per_speed_s are 0): delete it")
        wrote = WRITES
        if cfg.rtk_velocity == 1:
            if np.isnan(sol.v_NEU).any():
                log.warning("rtk_velocity = 1, but the .pos file has no velocity columns (vn ve "
                            "vu): no GNSS velocity (velm) written")
            else:
                t_v, v_N, std_v = velm_at_imu(cfg, sol, t_g, v, t_imu, omg_B - bias, log)
                iv = (t_v >= tv[0] - 0.5 * dt0) & (t_v <= tv[-1] + 0.5 * dt0)
                tv_name, ((v_name, _),) = registry.get(VELOCITY).files
                items += [(ddir / tv_name, t_v[iv]), (ddir / v_name, v_N[iv])]
                if std_v is not None:
                    items.append((workdir / D.est_quality_name(VELOCITY), std_v[iv]))
                wrote = WRITES + (VELOCITY,)
        if len(zupt):
            items.append((workdir / D.ZUPT_FILE, zupt))
        items += initial_yaw_item(ddir, 2.0 * tv[0] - tv[1], yaw)
        written = D.write_many(items)
        remove_stale_yaw(ddir, yaw, log)
        if drop_marker(data_dir(workdir)):
            log.info("data/navlab_run.json (the simulation data/ held) removed: data/ now "
                     "holds this preproc output")
        _warn_stale(workdir, zupt, log, wrote)
        counts = {"IMU": int(tv.size), "posm": int(inside.sum()), "depthm": int(inside.sum())}
        if VELOCITY in wrote:
            counts[VELOCITY] = int(iv.sum())
        log.info("written: " + ", ".join(f"{k} {n}" for k, n in counts.items())
                 + f"; {len(zupt)} ZUPT interval(s)")
    return ImportResult(float(start), counts, written, zupt,
                        yaw0 / _DEG if not math.isnan(yaw0) else math.nan, t_yaw0, bias)
