"""Read and validate the Estimator's working-directory inputs (guide 3.6, 5.2.2, 5.3, D.2).

``estimator.ini``, ``cov_matrix.ini`` (through navlab-cov), ``initial_P_KF_u.txt``, the D.2 files
in ``data/`` (IMU required; posm, depthm, DVL, cmps used when present), ``<sensor>_est_quality.txt``
and ``ZUPT_intervals.txt``.  Everything is read and checked before anything is written.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.config import CovMatrixConfig, EstimatorConfig, load_config
from navlab.core.errors import DataFileError, NavlabError
from navlab.estimator import naveq
from navlab.estimator.measurements import SensorSeries
from navlab.estimator.states import AIDING_SENSORS, StateLayout
from navlab.core.workdir import data_dir, find_file_ci

DEG = math.pi / 180.0
#: measurement file stem of each aiding sensor
VALUE_STEMS = {"posm": "sav_n_E_posm_m", "depthm": "sav_z_depthm_m", "DVL": "sav_v_EB_B_DVL_m",
               "cmps": "sav_yaw_north_cmps_m"}


@dataclass
class EstimatorInputs:
    """Everything the estimator needs, in SI units (radians inside)."""
    cfg: EstimatorConfig
    imu_tv: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray
    k_start: int
    k_stop: int
    t_start: float
    series: dict
    layout: StateLayout
    pd_gyro: np.ndarray
    pd_acc: np.ndarray
    bias_std: np.ndarray          # (n-9,) ini model, state order
    bias_T: np.ndarray
    zupt: np.ndarray              # (M, 2)
    files: dict = field(default_factory=dict)      # sensor -> list of file names used
    messages: list = field(default_factory=list)
    used_for_init: dict = field(default_factory=dict)  # sensor -> measurements not processed

    def nav0(self) -> naveq.NavState:
        """Initial NavState from estimator.ini (valid at t_start)."""
        c = self.cfg
        return naveq.init_nav_state(c.Latitude_deg * DEG, c.Longitude_deg * DEG,
                                    c.Wander_azimuth_deg * DEG, c.z, c.roll_deg * DEG,
                                    c.pitch_deg * DEG, c.yaw_deg * DEG,
                                    np.array([c.v_EB_B_x, c.v_EB_B_y, c.v_EB_B_z]))


def bias_model(cfg: EstimatorConfig, layout: StateLayout, z0: float | None = None):
    """(std, T) of every bias state (state order, from index 9) from estimator.ini [SI units].

    posm with ``std_posm_bias_is_depth_dependent = 1``: std = z * tan(angle) + 1 mm at depth
    ``z0`` (the initial depth when None)."""
    std, T = [], []
    for g in layout.bias_groups:
        if g == "gyro":
            std += list(cfg.vec("std_Domg_gyro_bias")); T += list(cfg.vec("T_Domg_gyro_bias"))
        elif g == "acc":
            std += list(cfg.vec("std_Df_acc_bias")); T += list(cfg.vec("T_Df_acc_bias"))
        elif g == "posm":
            if cfg.std_posm_bias_is_depth_dependent:
                z = cfg.z if z0 is None else z0
                s = max(z, 0.0) * math.tan(cfg.std_Dp_posm_bias_angle_deg * DEG) + 1e-3
                std += [s, s]
            else:
                std += [cfg.std_Dp_posm_bias_x, cfg.std_Dp_posm_bias_y]
            T += [cfg.T_Dp_posm_bias_x, cfg.T_Dp_posm_bias_y]
        elif g == "depthm":
            std += [cfg.std_Dz_depthm_bias]; T += [cfg.T_Dz_depthm_bias]
        elif g == "DVL":
            std += list(cfg.vec("std_Dv_DVL_bias")); T += list(cfg.vec("T_Dv_DVL_bias"))
        elif g == "cmps":
            std += [cfg.std_Dyaw_cmps_bias_deg * DEG]; T += [cfg.T_Dyaw_cmps_bias]
    return np.array(std, dtype=float), np.array(T, dtype=float)


def white_noise(cfg: EstimatorConfig, sensor: str) -> np.ndarray:
    """White measurement-noise std of a sensor from estimator.ini [SI units]."""
    if sensor == "posm":
        return np.array([cfg.std_w_posm_dp_x, cfg.std_w_posm_dp_y])
    if sensor == "depthm":
        return np.array([cfg.std_w_depthm])
    if sensor == "DVL":
        return cfg.vec("std_w_DVL")
    return np.array([cfg.std_w_cmps_deg * DEG])


def _check_finite(a, path, what):
    bad = np.argwhere(~np.isfinite(np.asarray(a, dtype=float).reshape(len(a), -1)))
    if bad.size:
        raise DataFileError(f"NaN or infinite {what} in row {bad[0, 0] + 1}", file=path,
                            line=int(bad[0, 0]) + 1)


def read_series(workdir, sensor: str, cfg: EstimatorConfig, layout: StateLayout, sd=None):
    """The SensorSeries of one aiding sensor (None when its files are absent).

    sd: the sensor's D.2 data (:class:`navlab.core.datafiles.SensorData`) when already in memory;
    read from data/ when None.  Quality files are read from ``workdir`` either way."""
    if sd is None:
        sd = datafiles.read_sensor(data_dir(workdir), sensor)
    if sd is None:
        return None
    stem = VALUE_STEMS[sensor]
    vals = np.asarray(sd.values[stem], dtype=float).reshape(sd.tv.size, -1)
    _check_finite(sd.tv, sd.files[Path(datafiles.SENSOR_FILES[sensor][0]).stem], "time")
    _check_finite(vals, sd.files[stem], "measurement")
    ndim = datafiles.QUALITY_DIMS[sensor]
    n = sd.tv.size
    std_w = np.tile(white_noise(cfg, sensor), (n, 1))
    sl = layout.slices[sensor]
    bstd, bT = bias_model(cfg, layout)
    std_b = np.tile(bstd[sl.start - 9:sl.stop - 9], (n, 1))
    T_b = np.tile(bT[sl.start - 9:sl.stop - 9], (n, 1))
    files = [str(p) for p in sd.files.values()]
    varies = False
    depth_angle = (cfg.std_Dp_posm_bias_angle_deg * DEG
                   if sensor == "posm" and cfg.std_posm_bias_is_depth_dependent else None)
    qpath = find_file_ci(workdir, datafiles.est_quality_name(sensor))
    if qpath is not None:
        q = datafiles.read_est_quality(qpath, n, ndim)
        f = DEG if sensor == "cmps" else 1.0
        std_w = q.std_w * f
        if q.std_bias is not None:
            std_b = q.std_bias * f
            varies = True
            depth_angle = None
        if q.T is not None:
            T_b = q.T.copy()
            varies = True
        files.append(str(qpath))
    if sensor == "posm":
        nrm = np.linalg.norm(vals, axis=1)
        bad = np.flatnonzero(np.abs(nrm - 1.0) > 1e-6)
        if bad.size:
            raise DataFileError(f"n-vector of length {nrm[bad[0]]:.9g} (must be 1) in row "
                                f"{bad[0] + 1}", file=sd.files[stem], line=int(bad[0]) + 1)
        vals = vals / nrm[:, None]
    return SensorSeries(sensor, np.asarray(sd.tv, dtype=float), vals, std_w, std_b, T_b,
                        tuple(files), varies, depth_angle)


def read_inputs(workdir, data: dict | None = None) -> EstimatorInputs:
    """Read estimator.ini, the data files, quality files and ZUPT intervals (module docstring).

    data: optional mapping sensor name -> :class:`navlab.core.datafiles.SensorData` (D.2 arrays
    already in memory, e.g. a simulator result; sensors not in it count as absent) used instead
    of the files in data/.  The arrays are the same as the files would give (the text codec is
    bit-exact), so this is only a shortcut for Monte Carlo batches; the ini, quality and ZUPT
    files always come from ``workdir``."""
    workdir = Path(workdir)
    cfg = load_config(EstimatorConfig, workdir)
    d = data_dir(workdir)
    imu = datafiles.read_sensor(d, "IMU") if data is None else data.get("IMU")
    if imu is None:
        raise DataFileError("IMU measurements must be present for the estimation (guide D.2): "
                            f"{d / 'IMU_tv.txt'}, sav_delta_theta_gyro_m.txt and "
                            "sav_delta_v_acc_m.txt", file=d / "IMU_tv.txt")
    tv = np.asarray(imu.tv, dtype=float)
    dth = np.asarray(imu.values["sav_delta_theta_gyro_m"], dtype=float).reshape(-1, 3)
    dvv = np.asarray(imu.values["sav_delta_v_acc_m"], dtype=float).reshape(-1, 3)
    _check_finite(tv, imu.files["IMU_tv"], "time")
    _check_finite(dth, imu.files["sav_delta_theta_gyro_m"], "gyro increment")
    _check_finite(dvv, imu.files["sav_delta_v_acc_m"], "accelerometer increment")
    if tv.size < 2:
        raise DataFileError("at least two IMU samples are needed", file=imu.files["IMU_tv"])
    if cfg.use_entire_IMU_interval:
        k_start, k_stop, t_start = -1, tv.size - 1, naveq.first_interval_start(tv)
    else:
        k_start = int(np.argmin(np.abs(tv - cfg.est_starttime_desired)))
        k_stop = int(np.argmin(np.abs(tv - cfg.est_stoptime_desired)))
        t_start = float(tv[k_start])
        if k_stop <= k_start:
            raise cfg.error("est_stoptime_desired", "the estimation interval has no IMU samples "
                            f"(IMU data {tv[0]:g}..{tv[-1]:g} s)")
    have = datafiles.present_sensors(d) if data is None else list(data)
    present = [s for s in AIDING_SENSORS if s in have]
    layout = StateLayout.for_sensors(present)
    series, files = {}, {"IMU": [str(p) for p in imu.files.values()]}
    for s in layout.sensors:
        ser = read_series(workdir, s, cfg, layout, None if data is None else data[s])
        series[s] = ser
        files[s] = list(ser.files)
    zpath = find_file_ci(workdir, datafiles.ZUPT_FILE)
    zupt = datafiles.read_intervals(zpath) if zpath is not None else np.zeros((0, 2))
    if zpath is not None:
        files["ZUPT"] = [str(zpath)]
    bstd, bT = bias_model(cfg, layout)
    used = {}
    if cfg.initial_P_KF_from_file:
        cov = load_config(CovMatrixConfig, workdir, required=False)
        if cov is not None:
            flags = [s for s in layout.sensors if getattr(cov, f"{s}_was_used_for_init")]
            h = float(np.median(np.diff(tv)))
            series, used = exclude_init_measurements(series, flags, t_start, h)
    return EstimatorInputs(cfg, tv, dth, dvv, k_start, k_stop, t_start, series, layout,
                           cfg.vec("pd_mn_gyro"), cfg.vec("pd_mn_acc"), bstd, bT, zupt, files,
                           used_for_init=used)


def exclude_init_measurements(series: dict, sensors, t_start: float, h_IMU: float):
    """Leave out the measurements that gave the initial values (``<sensor>_was_used_for_init
    = 1`` in cov_matrix.ini): those within half an IMU step of the start time t_start [s].

    Their error (bias + white noise) is already the initial error that navlab-cov's P0
    correlates with the bias state; processing them again would count their white noise twice
    (the innovation is then zero while the filter expects S = 2 R: over-confident).  An
    initial value interpolated between two measurements leaves both in (the correlation of
    their noise with the initial error is neglected).  Returns (new series dict, {sensor:
    number left out})."""
    out, used = dict(series), {}
    for s in sensors:
        ser = series.get(s)
        if ser is None:
            continue
        keep = np.abs(ser.tv - t_start) > 0.5 * h_IMU
        if keep.all():
            continue
        used[s] = int((~keep).sum())
        out[s] = dataclasses.replace(ser, tv=ser.tv[keep], values=ser.values[keep],
                                     std_w=ser.std_w[keep], std_b=ser.std_b[keep],
                                     T_b=ser.T_b[keep])
    return out, used


def initial_covariance(workdir, inp: EstimatorInputs) -> tuple[np.ndarray, str]:
    """P0 and a note on where it came from (guide 3.6 step 3, D.2.6).

    ``initial_P_KF_from_file = 1``: ``initial_P_KF_u.txt`` (the caller makes it first with
    navlab-cov when ``auto_create_cov_matrix = 1``), checked symmetric PSD and of the size of the
    state vector for the sensors present.  Otherwise perfect initial navigation states: zero
    navigation covariance, biases at their model variance.
    """
    cfg = inp.cfg
    n = inp.layout.n
    if not cfg.initial_P_KF_from_file:
        P0 = np.zeros((n, n))
        P0[9:, 9:] = np.diag(inp.bias_std ** 2)
        return P0, "perfect initial navigation state (initial_P_KF_from_file = 0)"
    path = find_file_ci(workdir, datafiles.COVARIANCE_FILE)
    if path is None:
        raise NavlabError("initial_P_KF_u.txt not found: run navlab-cov, or set "
                          "auto_create_cov_matrix = 1 or initial_P_KF_from_file = 0 in "
                          "estimator.ini", file=Path(workdir) / datafiles.COVARIANCE_FILE)
    P0 = datafiles.read_covariance(path)
    if P0.shape != (n, n):
        raise DataFileError(f"covariance is {P0.shape[0]}x{P0.shape[1]} but the state vector has "
                            f"{n} states for the sensors present ({', '.join(inp.layout.sensors) or 'IMU only'}); "
                            "re-run navlab-cov", file=path)
    return 0.5 * (P0 + P0.T), f"{path.name}"
