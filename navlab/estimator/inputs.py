"""Read and validate the Estimator's working-directory inputs (guide 3.6, 5.2.2, 5.3, D.2).

``estimator.ini``, ``cov_matrix.ini`` (through navlab-cov), ``initial_P_KF_u.txt``, the D.2 files
in ``data/`` (IMU required; every registered aiding sensor used when its files are present,
navlab.sensors, at its ``<sensor>_rate_hz``: navlab.sensors.decimation), ``<sensor>_est_quality.txt`` and the interval files of the pseudo-measurements
(``ZUPT_intervals.txt``).  Everything is read and checked before anything is written.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.config.initial import initial_state
from navlab.core.errors import DataFileError, NavlabError
from navlab.core.workdir import Workdir, data_dir, find_file_ci
from navlab.estimator import naveq
from navlab.estimator.layout import StateLayout
from navlab.sensors import configs, files as sensor_files, registry
from navlab.sensors.decimation import decimation_mask, sensor_rate

__all__ = ["SensorSeries", "EstimatorInputs", "bias_model", "read_series", "decimate_series",
           "read_inputs",
           "exclude_init_measurements", "initial_covariance", "initial_nav_state"]


@dataclass
class SensorSeries:
    """One aiding sensor's measurement series with its per-measurement model (guide 5.2.2).

    ``tv`` (N,) [s]; ``values`` (N, k) in SI as the sensor's model reads them (an n-vector for
    posm, m for depthm, m/s for the DVL, rad yaw north for cmps); ``std_w`` (N, d) white-noise
    std; ``std_b`` (N, d) bias std; ``T_b`` (N, d) bias time constant [s]; ``quality_varies``:
    a quality file gave per-row bias values; ``bias_depth_coef``: the bias std is ``max(depth,
    0) * c + 1 mm`` with this c (None: constant).
    """
    sensor: str
    tv: np.ndarray
    values: np.ndarray
    std_w: np.ndarray
    std_b: np.ndarray
    T_b: np.ndarray
    files: tuple = ()
    quality_varies: bool = False
    bias_depth_coef: float | None = None

    @property
    def dim(self) -> int:
        return registry.get(self.sensor).dim


@dataclass
class EstimatorInputs:
    """Everything the estimator needs, in SI units (radians inside).

    ``intervals``: pseudo-measurement name -> (M, 2) intervals [s] (``ZUPT``: ZUPT_intervals.txt);
    ``continuous``: continuous pseudo-measurement switched on -> its rate [Hz] (0: every KF step).
    """
    cfg: object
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
    pd_acc_per_speed: float = 0.0  # m/s^(3/2) per m/s (estimator.ini pd_mn_acc_per_speed)
    intervals: dict = field(default_factory=dict)
    continuous: dict = field(default_factory=dict)
    interval_rates: dict = field(default_factory=dict)  # interval pseudo-measurement -> Hz (> 0)
    files: dict = field(default_factory=dict)      # sensor -> list of file names used
    messages: list = field(default_factory=list)
    used_for_init: dict = field(default_factory=dict)  # sensor -> measurements not processed

    def nav0(self) -> naveq.NavState:
        """Initial NavState from estimator.ini (valid at t_start)."""
        return initial_nav_state(self.cfg)


def initial_nav_state(cfg) -> naveq.NavState:
    """The initial navigation state of estimator.ini (or simulator.ini): ``Latitude_deg``,
    ``Longitude_deg``, ``Wander_azimuth_deg``, ``z`` [m], ``roll_deg``, ``pitch_deg``,
    ``yaw_deg``, ``v_EB_B_x/y/z`` [m/s]."""
    return naveq.init_nav_state(*initial_state(cfg))


def bias_model(cfg, layout: StateLayout, z0: float | None = None):
    """(std, T) of every bias state (state order, from the first bias state) from estimator.ini
    [SI units], the blocks' models (:meth:`navlab.sensors.base.BiasModel.std_T`).

    A bias std that grows with depth (posm with ``std_posm_bias_is_depth_dependent = 1``) is
    ``max(z, 0) c + 1 mm`` at depth ``z0`` (the initial depth when None)."""
    std, T = [], []
    for blk in layout.bias_blocks:
        s, t = blk.bias.std_T(cfg)
        defn = _definition(blk.name)
        coef = defn.bias_depth_coefficient(cfg) if defn is not None else None
        if coef is not None:
            z = cfg.z if z0 is None else z0
            s = np.full(blk.size, max(z, 0.0) * coef + 1e-3)
        std += list(s)
        T += list(t)
    return np.array(std, dtype=float), np.array(T, dtype=float)


def _definition(group: str):
    """The aiding sensor whose bias block is ``group`` (None for the IMU's)."""
    for s in registry.aiding_sensors():
        if s.name == group:
            return s
    return None


def _warn_environment_off(layout: StateLayout, cfg) -> None:
    """Warn for every present sensor whose model reads an environment block (the ocean current
    a water-track DVL sees) that estimator.ini leaves out of the state: the model then takes
    that block as zero."""
    from navlab.core.errors import warn
    groups = set(layout.bias_groups)
    for s in layout.sensors:
        for g in registry.get(s).read_blocks[1:]:
            try:
                b = registry.bias_model(g)
            except KeyError:
                continue
            if b.kind == "environment" and g not in groups:
                warn(f"{s} measurements read the {b.label} state, which estimator.ini leaves "
                     f"out ({b.switch} = 0): the {b.label} is taken as zero (set "
                     f"{b.switch} = 1 to estimate it)", key=b.switch)


def _check_finite(a, path, what):
    bad = np.argwhere(~np.isfinite(np.asarray(a, dtype=float).reshape(len(a), -1)))
    if bad.size:
        raise DataFileError(f"NaN or infinite {what} in row {bad[0, 0] + 1}", file=path,
                            line=int(bad[0, 0]) + 1)


def read_series(workdir, sensor: str, cfg, layout: StateLayout, sd=None):
    """The SensorSeries of one aiding sensor (None when its files are absent).

    sd: the sensor's D.2 data (:class:`navlab.core.datafiles.SensorData`) when already in memory;
    read from data/ when None.  Quality files are read from ``workdir`` either way."""
    defn = registry.get(sensor)
    workdir = Workdir.of(workdir)
    if sd is None:
        sd = sensor_files.read_sensor(workdir.data, sensor)
    if sd is None:
        return None
    stem = defn.value_stem
    vals = np.asarray(sd.values[stem], dtype=float).reshape(sd.tv.size, -1)
    _check_finite(sd.tv, sd.files[defn.tv_stem], "time")
    _check_finite(vals, sd.files[stem], "measurement")
    n = sd.tv.size
    std_w = np.tile(defn.white_std(cfg), (n, 1))
    sl = layout.bias_slice(sensor)
    bstd, bT = bias_model(cfg, layout)
    std_b = np.tile(bstd[sl], (n, 1))
    T_b = np.tile(bT[sl], (n, 1))
    files = [str(p) for p in sd.files.values()]
    varies = False
    depth_coef = defn.bias_depth_coefficient(cfg)
    qpath = workdir.file(datafiles.est_quality_name(sensor))
    if qpath is not None:
        q = datafiles.read_est_quality(qpath, n, defn.dim)
        f = defn.ini_scale
        std_w = q.std_w * f
        if q.std_bias is not None:
            std_b = q.std_bias * f
            varies = True
            depth_coef = None
        if q.T is not None:
            T_b = q.T.copy()
            varies = True
        files.append(str(qpath))
    vals = defn.read_values(vals, sd.files[stem])
    extra = defn.linearisation_values(cfg, workdir, np.asarray(sd.tv, dtype=float))
    if extra is not None:
        vals = np.column_stack([vals, extra])
    ser = SensorSeries(sensor, np.asarray(sd.tv, dtype=float), vals, std_w, std_b, T_b,
                       tuple(files), varies, depth_coef)
    return decimate_series(ser, sensor_rate(cfg, sensor))


def decimate_series(ser: SensorSeries, rate: float) -> SensorSeries:
    """``ser`` used at ``rate`` [Hz] (estimator.ini ``<sensor>_rate_hz``): the first
    measurement in each ``1 / rate`` interval of the time after start_time, with its quality
    rows (:func:`navlab.sensors.decimation.decimation_mask`); unchanged when rate is 0."""
    keep = decimation_mask(ser.tv, rate)
    if keep.all():
        return ser
    return dataclasses.replace(ser, tv=ser.tv[keep], values=ser.values[keep],
                               std_w=ser.std_w[keep], std_b=ser.std_b[keep], T_b=ser.T_b[keep])


def read_inputs(workdir, data: dict | None = None) -> EstimatorInputs:
    """Read estimator.ini, the data files, quality files and interval files (module docstring).

    data: optional mapping sensor name -> :class:`navlab.core.datafiles.SensorData` (D.2 arrays
    already in memory, e.g. a simulator result; sensors not in it count as absent) used instead
    of the files in data/.  The arrays are the same as the files would give (the text codec is
    bit-exact), so this is only a shortcut for Monte Carlo batches; the ini, quality and
    interval files always come from ``workdir``."""
    workdir = Workdir.of(workdir)          # a path is opened here; an opened one is kept
    cfg = configs.load_estimator_config(workdir)
    d = data_dir(workdir)
    imu_def = registry.imu()
    imu = sensor_files.read_sensor(d, imu_def.name) if data is None else data.get(imu_def.name)
    tv_file, ((th_file, _), (dv_file, _)) = imu_def.files
    th_stem, dv_stem, tv_stem = (Path(f).stem for f in (th_file, dv_file, tv_file))
    if imu is None:
        raise DataFileError("IMU measurements must be present for the estimation (guide D.2): "
                            f"{d / tv_file}, {th_file} and {dv_file}", file=d / tv_file)
    tv = np.asarray(imu.tv, dtype=float)
    dth = np.asarray(imu.values[th_stem], dtype=float).reshape(-1, 3)
    dvv = np.asarray(imu.values[dv_stem], dtype=float).reshape(-1, 3)
    _check_finite(tv, imu.files[tv_stem], "time")
    _check_finite(dth, imu.files[th_stem], "gyro increment")
    _check_finite(dvv, imu.files[dv_stem], "accelerometer increment")
    if tv.size < 2:
        raise DataFileError("at least two IMU samples are needed", file=imu.files[tv_stem])
    if cfg.use_entire_IMU_interval:
        k_start, k_stop, t_start = -1, tv.size - 1, naveq.first_interval_start(tv)
    else:
        k_start = int(np.argmin(np.abs(tv - cfg.est_starttime_desired)))
        k_stop = int(np.argmin(np.abs(tv - cfg.est_stoptime_desired)))
        t_start = float(tv[k_start])
        if k_stop <= k_start:
            raise cfg.error("est_stoptime_desired", "the estimation interval has no IMU samples "
                            f"(IMU data {tv[0]:g}..{tv[-1]:g} s)")
    have = sensor_files.present_in(workdir) if data is None else list(data)
    layout = StateLayout.for_sensors([s.name for s in registry.aiding_sensors() if s.name in have],
                                     cfg)
    _warn_environment_off(layout, cfg)
    series, files = {}, {imu_def.name: [str(p) for p in imu.files.values()]}
    for s in layout.sensors:
        ser = read_series(workdir, s, cfg, layout, None if data is None else data[s])
        series[s] = ser
        files[s] = list(ser.files)
    intervals, continuous, interval_rates = {}, {}, {}
    for m in registry.pseudo_measurements():
        if not m.enabled(cfg):
            continue
        if m.continuous:
            continuous[m.name] = m.rate_hz(cfg)
        name = m.intervals_file
        path = find_file_ci(workdir, name) if name else None
        if path is not None:
            intervals[m.name] = datafiles.read_intervals(path)
            if m.rate_hz(cfg) > 0:
                interval_rates[m.name] = m.rate_hz(cfg)
            files[m.name] = [str(path)]
    bstd, bT = bias_model(cfg, layout)
    used = {}
    if cfg.initial_P_KF_from_file:
        cov = configs.load_cov_matrix_config(workdir, required=False)
        if cov is not None:
            flags = [s for s in layout.sensors if getattr(cov, f"{s}_was_used_for_init")]
            h = float(np.median(np.diff(tv)))
            series, used = exclude_init_measurements(series, flags, t_start, h)
    return EstimatorInputs(cfg=cfg, imu_tv=tv, dtheta=dth, dv=dvv, k_start=k_start,
                           k_stop=k_stop, t_start=t_start, series=series, layout=layout,
                           pd_gyro=cfg.vec("pd_mn_gyro"), pd_acc=cfg.vec("pd_mn_acc"),
                           bias_std=bstd, bias_T=bT,
                           pd_acc_per_speed=float(cfg.pd_mn_acc_per_speed), intervals=intervals,
                           continuous=continuous, interval_rates=interval_rates, files=files,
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
        b = inp.layout.n_nav
        P0[b:, b:] = np.diag(inp.bias_std ** 2)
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

