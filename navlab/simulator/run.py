"""``navlab-sim``: the guide's Simulator (2.2, 2.3, 3.5) run in a working directory.

Reads ``simulator.ini``, the ini file of every available sensor and the trajectory description
(``trajrate.py`` or ``Trajrate.m``), simulates the true trajectory and the sensor measurements,
and writes ``data/`` (Appendix D.2 files, truth files, ``start_time.txt``), the results store
``data/results/sim/`` (truth histories and the true sensor errors), ``data/sim_ini_used/`` (copies
of the inputs), ``<sensor>_sim_quality.txt`` for sensors with varying quality, and the run log
``simulator_log.txt``.  Variables and conventions: docs/simulator.md.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError, NavlabError
from navlab.plot.menu import open_plot_menu_after_run
from navlab.sensors import registry
from navlab.simulator import sensors as S
from navlab.simulator.checks import warn_above_surface
from navlab.simulator.trajectory import (Trajectory, InitialState, imu_increments,
                                         simulate_trajectory, time_grid)

__all__ = ["SimResult", "SensorOutput", "run_simulator", "draw_seed", "sensor_generators",
           "evaluate_rates", "LOG_NAME", "INI_COPY_DIR"]

LOG_NAME = "simulator_log.txt"
INI_COPY_DIR = "sim_ini_used"          # under data/
MARKER_NAME = "navlab_run.json"        # data/: which run data/ holds (navlab.core.staging.MARKER)
_DEG = np.pi / 180.0


@dataclass
class SensorOutput:
    """One simulated sensor: time vector ``tv`` (K,) [s], the measurement arrays keyed by D.2 file
    stem, the true errors (:class:`~navlab.simulator.sensors.IMUErrors` or ``AidingErrors``) and
    the per-measurement quality (aiding sensors; None for the IMU), and for the IMU the true
    (error-free) increments keyed like the measurements with ``_true`` for ``_m``."""

    tv: np.ndarray
    measurements: dict
    errors: object
    quality: S.ErrorModel | None = None
    steps: np.ndarray | None = None
    true_values: dict = field(default_factory=dict)


@dataclass
class SimResult:
    """What ``run_simulator`` did: the seed used, measurement counts per sensor, the files written,
    the truth (:class:`~navlab.simulator.trajectory.Trajectory`) and the sensor outputs."""

    workdir: Path
    seed: int
    counts: dict
    paths: list
    truth: Trajectory
    sensors: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)


def draw_seed() -> int:
    """A seed from the clock (``random_seed = 0``): nanoseconds modulo 2^31, never 0."""
    return int(time.time_ns() % (2 ** 31 - 1)) + 1


def sensor_generators(seed: int) -> dict:
    """One independent ``numpy.random.Generator`` per sensor (SeedSequence(seed).spawn in registry
    order: IMU, posm, depthm, DVL, cmps, then any sensor registered later), so switching a sensor
    off, or registering a new one, leaves the others unchanged."""
    names = registry.sensor_names()
    children = np.random.SeedSequence(int(seed)).spawn(len(names))
    return {name: np.random.default_rng(c) for name, c in zip(names, children)}


def _trajrate_file(workdir) -> Path | None:
    from navlab.core.workdir import find_file_ci
    return find_file_ci(workdir, "trajrate.py") or find_file_ci(workdir, "Trajrate.m")


def evaluate_rates(workdir, t_steps: np.ndarray, h: float, *, progress: bool = False):
    """``(omg_LB_B_a, v_EB_B_d_a, description)``: the rates, each (N, 3) [rad/s, m/s^2], from the
    workdir's trajectory description evaluated at the step start times ``t_steps`` (N,) [s] with
    step ``h`` [s] (Trajrate's interval averages over ``[t, t + h]``, guide 4.1.3).

    Uses ``navlab.simulator.trajrate.load_trajrate`` / ``evaluate_trajrate`` in chunks (for the
    progress bar).  An exception in the user's code or a wrong shape is a ConfigError naming the
    file.
    """
    from navlab.simulator.trajrate import evaluate_trajrate, load_trajrate
    func = load_trajrate(workdir)
    file = _trajrate_file(workdir)
    n = len(t_steps)
    omg = np.empty((n, 3))
    vd = np.empty((n, 3))
    chunk = 20000
    bar = _progress(n, "trajectory", progress)
    try:
        for i in range(0, n, chunk):
            tt = t_steps[i:i + chunk]
            try:
                o, v = evaluate_trajrate(func, tt, h)
            except NavlabError:
                raise
            except Exception as exc:  # noqa: BLE001 - the user's code: report it as a user error
                raise ConfigError(f"the trajectory function failed: {type(exc).__name__}: {exc}",
                                  file=file) from exc
            o = np.asarray(o, float)
            v = np.asarray(v, float)
            for name, a in (("omg_LB_B_a", o), ("v_EB_B_d_a", v)):
                if a.shape != (len(tt), 3):
                    raise ConfigError(f"the trajectory function returned {name} of shape "
                                      f"{a.shape}, expected a 3-vector per step", file=file,
                                      key=name)
            omg[i:i + len(tt)] = o
            vd[i:i + len(tt)] = v
            if bar is not None:
                bar.update(len(tt))
    finally:
        if bar is not None:
            bar.close()
    return omg, vd, getattr(func, "description", str(file))


def _progress(total: int, desc: str, enabled: bool):
    """A tqdm bar on stderr (shown after 2 s) when enabled and stderr is a terminal, else None."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="step", delay=2.0, file=sys.stderr, leave=False)


# --- sensor set-up ----------------------------------------------------------------------------
def _sensor_steps(workdir, sensor: str, cfg, t: np.ndarray) -> np.ndarray:
    """Simulator-step indices of ``sensor``'s measurements (guide 5.1)."""
    from navlab.simulator.timevectors import (constant_rate_times, desired_tv_path,
                                              read_desired_tv, sensor_steps)
    if getattr(cfg, f"{sensor}_tv_from_file") == 1:
        path = desired_tv_path(workdir, sensor)
        return sensor_steps(t, read_desired_tv(path), sensor, file=path)
    h_s = getattr(cfg, f"h_{sensor}")
    return sensor_steps(t, constant_rate_times(t[0], t[-1], h_s), sensor, h_sensor=h_s,
                        where=cfg.where(f"h_{sensor}"))


def _imu_params(cfg) -> S.IMUParams:
    v = cfg.vec
    return S.IMUParams(
        pd_mn_gyro=v("pd_mn_gyro"), std_Domg_gyro_bias=v("std_Domg_gyro_bias"),
        T_Domg_gyro_bias=v("T_Domg_gyro_bias"), std_Domg_gyro_sf=v("std_Domg_gyro_sf"),
        std_gyro_misalign=v("std_gyro_misalign_deg_{}") * _DEG,
        std_Domg_gyro_const=v("std_Domg_gyro_const"),
        pd_mn_acc=v("pd_mn_acc"), std_Df_acc_bias=v("std_Df_acc_bias"),
        T_Df_acc_bias=v("T_Df_acc_bias"), std_Df_acc_sf=v("std_Df_acc_sf"),
        std_acc_misalign=v("std_acc_misalign_deg_{}") * _DEG,
        std_Df_acc_const=v("std_Df_acc_const"))


def _simulate_IMU(cfg, truth: Trajectory, rng) -> SensorOutput:
    if cfg.IMU_tv_from_file == 1:
        raise cfg.error("IMU_tv_from_file", "only constant IMU time steps are supported "
                        "(guide E.1.2): set IMU_tv_from_file = 0")
    tv, dth, dv = imu_increments(truth, cfg.h_IMU, file=cfg.where("h_IMU")[0])
    dth_m, dv_m, err = S.simulate_imu(tv, dth, dv, cfg.h_IMU, _imu_params(cfg), rng)
    return SensorOutput(tv=tv, measurements={"sav_delta_theta_gyro_m": dth_m,
                                             "sav_delta_v_acc_m": dv_m}, errors=err,
                        true_values={"sav_delta_theta_true": dth, "sav_delta_v_true": dv})


def _simulate_aiding(workdir, sensor, cfg, truth: Trajectory, rng) -> SensorOutput:
    """One aiding sensor (its definition in navlab.sensors): its times, its per-measurement
    quality (ini values, or a quality-intervals file), the drawn errors and the measurement."""
    from navlab.simulator.quality import load_sim_quality
    k = _sensor_steps(workdir, sensor.name, cfg, truth.t)
    tv = truth.t[k]
    std_w, std_b, T = sensor.sim_model(cfg, truth.z[k])
    q = load_sim_quality(workdir, sensor.name, tv, sensor.dim, std_w, std_b, T,
                         scale=sensor.ini_scale)
    p = sensor.sim_errors(cfg)
    err = S.simulate_aiding_errors(tv, q, p["std_const"], rng, std_sf=p.get("std_sf"),
                                   std_misalign=p.get("std_misalign"))
    meas = {sensor.value_stem: sensor.measure(truth, k, err)}
    return SensorOutput(tv=tv, measurements=meas, errors=err, quality=q, steps=k)


# --- output -----------------------------------------------------------------------------------
def _store_variables(truth: Trajectory, outs: dict):
    """Results-store variables (name -> array) and units (docs/simulator.md lists them)."""
    v = {"t": truth.t, "n_EB_E": truth.n_EB_E, "z": truth.z, "R_EL": truth.R_EL,
         "R_LB": truth.R_LB, "v_EB_B": truth.v_EB_B, "v_EB_L": truth.v_EB_L, "lat": truth.lat,
         "long": truth.lon, "wa": truth.wa, "roll": truth.roll, "pitch": truth.pitch,
         "yaw_north": truth.yaw_north, "trajrate_tv": truth.t[:-1],
         "omg_LB_B_a": truth.omg_LB_B_a, "v_EB_B_d_a": truth.v_EB_B_d_a}
    u = {"t": "s", "n_EB_E": "-", "z": "m", "R_EL": "-", "R_LB": "-", "v_EB_B": "m/s",
         "v_EB_L": "m/s", "lat": "rad", "long": "rad", "wa": "rad", "roll": "rad",
         "pitch": "rad", "yaw_north": "rad", "trajrate_tv": "s", "omg_LB_B_a": "rad/s",
         "v_EB_B_d_a": "m/s^2"}
    imu_name = registry.imu().name
    if imu_name in outs:
        o = outs[imu_name]
        e = o.errors
        v.update(IMU_tv=o.tv, Domg_gyro_sf=e.Domg_gyro_sf, Df_acc_sf=e.Df_acc_sf,
                 gyro_misalign=e.gyro_misalign, acc_misalign=e.acc_misalign,
                 Domg_gyro_const=e.Domg_gyro_const, Df_acc_const=e.Df_acc_const,
                 sav_Domg_gyro_bias=e.sav_Domg_gyro_bias, sav_Df_acc_bias=e.sav_Df_acc_bias,
                 **o.true_values)
        u.update(sav_delta_theta_true="rad", sav_delta_v_true="m/s")
        u.update(IMU_tv="s", Domg_gyro_sf="-", Df_acc_sf="-", gyro_misalign="rad",
                 acc_misalign="rad", Domg_gyro_const="rad/s", Df_acc_const="m/s^2",
                 sav_Domg_gyro_bias="rad/s", sav_Df_acc_bias="m/s^2")
    for defn in registry.aiding_sensors():
        if defn.name not in outs:
            continue
        o = outs[defn.name]
        e = o.errors
        bn, cn, wn, unit = defn.bias.state, defn.bias.const_name, defn.sim_white, defn.bias.unit
        sq = (lambda a: a[:, 0]) if e.bias.shape[1] == 1 else (lambda a: a)
        v.update({f"{defn.name}_tv": o.tv, f"sav_{bn}": sq(e.bias),
                  cn: e.const[0] if e.const.size == 1 else e.const, f"sav_{wn}": sq(e.white)})
        u.update({f"{defn.name}_tv": "s", f"sav_{bn}": unit, cn: unit, f"sav_{wn}": unit})
        for name, (a, au) in defn.sim_extra_variables(e).items():
            v[name] = a
            u[name] = au
    return v, u


def _truth_tables(truth: Trajectory) -> list:
    """(file name, (N, 4) table) of the three truth files in data/ (docs/simulator.md)."""
    return [("true_position.txt", np.column_stack((truth.t, truth.lat, truth.lon, truth.z))),
            ("true_attitude.txt",
             np.column_stack((truth.t, truth.roll, truth.pitch, truth.yaw_north))),
            ("true_velocity.txt", np.column_stack((truth.t, truth.v_EB_B)))]


def _start_truth_text(truth: Trajectory):
    """Format the truth files' text in a background thread (the numba formatter releases the
    GIL), overlapping the sensor simulation; returns a Future of [(name, text buffer)].  Nothing
    is written to disk before _write_outputs, so an error in the sensor set-up writes no file."""
    from concurrent.futures import ThreadPoolExecutor
    from navlab.core.textcodec import format_matrix_buffer
    ex = ThreadPoolExecutor(1)
    fut = ex.submit(lambda: [(n, format_matrix_buffer(a)) for n, a in _truth_tables(truth)])
    ex.shutdown(wait=False)
    return fut


def _write_outputs(workdir: Path, cfgs, truth: Trajectory, outs: dict, seed: int, log,
                   truth_text=None) -> list:
    """Write data/ (D.2 files, truth files, start time, the results store ``sim``,
    ``sim_ini_used/``) and the quality files of the working directory as one unit
    (navlab.core.staging.replace_folder: staged beside data/, swapped in, marker
    ``data/navlab_run.json``); files in data/ the simulator does not write this run are kept.
    ``truth_text`` a Future from _start_truth_text (None: format here).  The results store is
    written in a second thread while the text files are written (both mostly wait for the disk).
    Returns the paths written (final names)."""
    from concurrent.futures import ThreadPoolExecutor
    from navlab.core import datafiles as D
    from navlab.core.results import write_store
    from navlab.core.staging import replace_folder
    from navlab.sensors.files import write_sensor
    from navlab.simulator.quality import sim_quality_path, write_sim_quality
    from navlab.core.workdir import data_dir
    ddir = data_dir(workdir)
    variables, units = _store_variables(truth, outs)
    meta = {"random_seed": seed, "h": truth.h, "sim_starttime": float(truth.t[0]),
            "sim_stoptime": float(truth.t[-1]), "sensors": sorted(outs),
            "start_time_unix": float(cfgs.simulator.start_time_unix)}
    outside = []
    with replace_folder(ddir, carry_over=True) as stage:
        sdir = stage.path
        with ThreadPoolExecutor(1) as ex:
            store = ex.submit(write_store, stage.own("results/sim"), variables, units, meta, "sim")
            for sensor, o in outs.items():
                write_sensor(sdir, sensor, o.tv, **o.measurements)
            tables = truth_text.result() if truth_text is not None else _truth_tables(truth)
            D.write_many([(sdir / name, content) for name, content in tables])
            D.write_start_time(sdir, float(cfgs.simulator.start_time_unix))
            for sensor, o in outs.items():
                if o.quality is not None:
                    dest = sim_quality_path(workdir, sensor)
                    if write_sim_quality(workdir, sensor, o.quality, path=stage.outside(dest),
                                         scale=registry.get(sensor).ini_scale) is not None:
                        outside.append(dest)
            store.result()
        _copy_inputs(workdir, cfgs, stage.own(INI_COPY_DIR))
        stage.commit({"command": "navlab-sim", "random_seed": seed, "sensors": sorted(outs),
                      "sim_starttime": float(truth.t[0]), "sim_stoptime": float(truth.t[-1])})
    info = stage.marker
    for dest in outside:
        log.info(f"{dest.name}: varying quality written (copy it to "
                 f"{dest.name.replace('_sim_', '_est_')} to give the Estimator the same model)")
    if stage.carried:
        log.info(f"data/ kept from before (not written by this run): "
                 f"{', '.join(stage.carried[:8])}{' ...' if len(stage.carried) > 8 else ''}")
    log.info(f"data/ holds run {info['run_id']} (data/{MARKER_NAME})")
    return [ddir / f for f in info["files"] if not f.startswith(INI_COPY_DIR + "/")] + \
        [ddir / INI_COPY_DIR] + outside


def _copy_inputs(workdir: Path, cfgs, dest: Path) -> Path:
    """Copy the ini files and the trajectory file used into ``dest`` (``data/sim_ini_used/``)."""
    from navlab.core.staging import copy_file
    from navlab.core.workdir import find_file_ci
    srcs = [cfgs.simulator.source] + [c.source for c in cfgs.sensors.values() if c is not None]
    srcs.append(_trajrate_file(workdir))
    for sensor in registry.sensor_names():
        for name in (f"{sensor}_sim_quality_intervals.txt", f"{sensor}_tv_desired.txt"):
            srcs.append(find_file_ci(workdir, name))
    for src in srcs:
        if src is not None and Path(src).is_file():
            copy_file(src, dest / Path(src).name)
    return dest


def _warn_stale(workdir: Path, enabled: set, log) -> None:
    """Warn about D.2 files of disabled sensors left in data/ (guide 4.1.2); they are kept."""
    from navlab.core.workdir import data_dir
    from navlab.sensors.files import stale_sensors
    for sensor, names in stale_sensors(data_dir(workdir), enabled):
        log.warning(f"{sensor} is not simulated ({sensor}_available = 0) but data/ still holds "
                    f"{', '.join(names)} from an earlier run; the Estimator will use them "
                    "(guide 4.1.2): rename or delete them")


# --- the run ----------------------------------------------------------------------------------
def run_simulator(workdir, *, quiet: bool = False, plot=None, raw_logs=None) -> SimResult:
    """Run the Simulator in ``workdir`` (guide 3.5): truth, sensors, files (docs/simulator.md).

    Parameters
    ----------
    workdir : str or Path
        The working directory: simulator.ini, the ``<sensor>_sim.ini`` of every available sensor
        (the sensor registry, navlab.sensors), ``trajrate.py`` or ``Trajrate.m``; optional
        ``<sensor>_tv_desired.txt`` and ``<sensor>_sim_quality_intervals.txt``.
    quiet : bool
        No progress output (warnings still go to stderr).
    plot : bool or None
        True/False forces the plot menu on/off; None lets ``skip_simulation_plot`` decide (the
        menu opens only for a person at a terminal with a display).
    raw_logs : str or Path or None
        A folder to write the simulation into as raw sensor logs as well (docs/raw-logs.md), for
        testing ``navlab-preproc``.

    Returns
    -------
    SimResult
        The seed used, the measurement count per sensor, the files written, the truth
        (:class:`~navlab.simulator.trajectory.Trajectory`: times [s], ``R_EL``, ``z`` [m],
        ``R_LB``, ``v_EB_B`` [m/s], ... per simulator step) and every sensor's output (its time
        vector [s], measurements in D.2 units, true errors).

    Raises
    ------
    navlab.core.errors.NavlabError
        A user error (bad ini value, missing file, failing trajectory function), before data/ is
        changed.
    """
    from navlab.core.config.initial import initial_state
    from navlab.sensors.configs import load_simulator_configs
    from navlab.core.log import RunLog
    workdir = Path(workdir)
    timing = {}
    with RunLog(workdir / LOG_NAME, quiet=quiet, title="navlab-sim") as log:
        cfgs = load_simulator_configs(workdir)
        sim = cfgs.simulator
        seed = int(sim.random_seed)
        if seed == 0:
            seed = draw_seed()
            log.info(f"random_seed = {seed} (drawn from the clock; set random_seed = {seed} in "
                     "simulator.ini to repeat this run)")
        else:
            log.info(f"random_seed = {seed}")
        t = time_grid(sim.sim_starttime, sim.sim_stoptime, sim.h, file=sim.where("h")[0])
        log.info(f"simulating {t[0]:g} s to {t[-1]:g} s with h = {sim.h:g} s "
                 f"({len(t) - 1} steps)")
        t0 = time.perf_counter()
        omg, vd, desc = evaluate_rates(workdir, t[:-1], sim.h, progress=not quiet)
        log.info(f"trajectory: {desc}")
        timing["trajrate"] = time.perf_counter() - t0
        init = initial_state(sim)
        t0 = time.perf_counter()
        truth = simulate_trajectory(init, t, omg, vd)
        timing["trajectory"] = time.perf_counter() - t0
        warn_above_surface(truth.t, truth.z)
        truth_text = _start_truth_text(truth) if sim.save_sim_data_to_files == 1 else None
        t0 = time.perf_counter()
        rngs = sensor_generators(seed)
        outs = {}
        for sensor, cfg in cfgs.sensors.items():
            if cfg is None:
                continue
            if sensor == registry.imu().name:
                out = _simulate_IMU(cfg, truth, rngs[sensor])
            else:
                out = _simulate_aiding(workdir, registry.get(sensor), cfg, truth, rngs[sensor])
            if len(out.tv) == 0:
                log.warning(f"{sensor}: no measurement falls inside the run; nothing written")
                continue
            outs[sensor] = out
        if cfgs.IMU is None:
            log.info("IMU not simulated (IMU_available = 0): the Estimator needs IMU data")
        timing["sensors"] = time.perf_counter() - t0
        counts = {s: len(o.tv) for s, o in outs.items()}
        log.info("measurements: " + ", ".join(f"{s} {n}" for s, n in counts.items()))
        paths = []
        t0 = time.perf_counter()
        if sim.save_sim_data_to_files == 1:
            paths = _write_outputs(workdir, cfgs, truth, outs, seed, log, truth_text)
            log.info(f"wrote {len(paths)} files/folders to {workdir / 'data'}")
        else:
            log.info("save_sim_data_to_files = 0: nothing written to data/")
        timing["write"] = time.perf_counter() - t0
        _warn_stale(workdir, set(outs), log)
        result = SimResult(workdir=workdir, seed=seed, counts=counts, paths=paths, truth=truth,
                           sensors=outs, timing=timing)
        if raw_logs:
            from navlab.simulator.rawlogs import write_raw_logs
            t0 = time.perf_counter()
            raw_paths = write_raw_logs(workdir, Path(raw_logs), result, log=log)
            timing["raw_logs"] = time.perf_counter() - t0
            log.info(f"raw logs: {len(raw_paths)} files written to {raw_logs}")
        log.info("timing [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in timing.items()))
        open_plot_menu_after_run(workdir, sim.skip_simulation_plot, plot, log)
    return result
