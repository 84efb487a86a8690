"""``navlab-sim``: the guide's Simulator (2.2, 2.3, 3.5) run in a working directory.

Reads ``simulator.ini``, the ini file of every available sensor and the trajectory description
(``trajrate.py`` or ``Trajrate.m``), simulates the true trajectory and the sensor measurements,
and writes ``data/`` (Appendix D.2 files, truth files, ``start_time.txt``), the results store
``data/results/sim/`` (truth histories and the true sensor errors), ``data/sim_ini_used/`` (copies
of the inputs), ``<sensor>_sim_quality.txt`` for sensors with varying quality, and the run log
``simulator_log.txt``.  Variables and conventions: docs/simulator.md.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.plot.menu import open_plot_menu_after_run
from navlab.plot.progress import progress_bar
from navlab.sensors import registry
from navlab.simulator import sensors as S
from navlab.simulator.basemotion import base_motion_from_config
from navlab.simulator.checks import warn_above_surface
from navlab.simulator.size import check_run
from navlab.simulator.trajectory import Trajectory

__all__ = ["SimResult", "SensorOutput", "run_simulator", "draw_seed", "sensor_generators",
           "LOG_NAME", "INI_COPY_DIR"]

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
    the truth (:class:`~navlab.simulator.trajectory.Trajectory`), the sensor outputs and the
    simulated truth of the state blocks of their own (``blocks``: group ->
    :class:`~navlab.simulator.sensors.BlockTruth`)."""

    workdir: Path
    seed: int
    counts: dict
    paths: list
    truth: Trajectory
    sensors: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)
    blocks: dict = field(default_factory=dict)


def draw_seed() -> int:
    """A seed from the clock (``random_seed = 0``): nanoseconds modulo 2^31, never 0."""
    return int(time.time_ns() % (2 ** 31 - 1)) + 1


def sensor_generators(seed: int) -> dict:
    """One independent ``numpy.random.Generator`` per sensor (SeedSequence(seed).spawn in registry
    order: IMU, posm, depthm, DVL, cmps, then any sensor registered later), so switching a sensor
    off, or registering a new one, leaves the others unchanged.  A sensor with ``own_stream``
    (the water-track DVLs) has a child keyed by its name instead (that of
    :func:`navlab.simulator.sensors.block_generator`), so it takes no place in that order."""
    own = {s.name for s in registry.aiding_sensors() if s.own_stream}
    names = [n for n in registry.sensor_names() if n not in own]
    children = np.random.SeedSequence(int(seed)).spawn(len(names))
    out = {name: np.random.default_rng(c) for name, c in zip(names, children)}
    out.update({n: S.block_generator(seed, n) for n in own})
    return out


def _trajrate_file(workdir) -> Path | None:
    from navlab.core.workdir import find_file_ci
    return (find_file_ci(workdir, "mission.ini") or find_file_ci(workdir, "trajrate.py")
            or find_file_ci(workdir, "Trajrate.m"))


def _trajectory(workdir, sim, log):
    """(trajectory function, mission plan or None): mission.ini when present (it wins over
    trajrate.py / Trajrate.m, with a note), else trajrate.py or Trajrate.m."""
    from navlab.simulator.mission.run import find_mission, plan_mission, write_transponders
    from navlab.simulator.trajrate import load_trajrate
    if find_mission(workdir) is None:
        func = load_trajrate(workdir)
        log.info(f"trajectory: {getattr(func, 'description', str(_trajrate_file(workdir)))}")
        return func, None
    plan = plan_mission(workdir, sim)
    func = plan.trajrate()
    from navlab.core.workdir import find_file_ci
    other = [f.name for f in (find_file_ci(workdir, "trajrate.py"),
                              find_file_ci(workdir, "Trajrate.m")) if f is not None]
    note = f" ({' and '.join(other)} also present and ignored)" if other else ""
    log.info(f"trajectory: {func.description}{note}")
    t_end = plan.run.t_end_mission
    log.info("mission: " + (f"the last leg ends at t = {t_end:g} s" if t_end < float("inf")
                            else "the run ends before the last leg does")
             + f", {len(plan.run.surfacings)} surfacing(s)")
    path = write_transponders(plan, workdir)
    if path is not None:
        log.info(f"mission: wrote {path.name} ({len(plan.transponders)} transponders)")
    return func, plan


def _mission_steps(plan, steps: dict, log) -> dict:
    """The sensors' steps the mission's geometry allows (docs/mission-planning.md)."""
    out = {}
    for name, k in steps.items():
        rule = registry.get(name).availability
        keep = plan.available(rule, k)[0]
        out[name] = k[keep]
        if rule != "always":
            log.info(f"mission: {name} available at {int(keep.sum())} of {len(k)} times "
                     f"({rule.replace('_', ' ')})")
    return out


# --- sensor set-up ----------------------------------------------------------------------------
def _sensor_steps(workdir, sensor: str, cfg, grid) -> np.ndarray:
    """Simulator-step indices of ``sensor``'s measurements (guide 5.1) on the RunGrid ``grid``."""
    from navlab.simulator.timevectors import (constant_rate_times, desired_tv_path,
                                              read_desired_tv, sensor_steps)
    t01, t_end = grid.epochs(0, 1), grid.epochs(grid.n, grid.n)[0]
    t0, h = float(t01[0]), float(t01[1] - t01[0])
    if getattr(cfg, f"{sensor}_tv_from_file") == 1:
        path = desired_tv_path(workdir, sensor)
        return sensor_steps(t0, h, grid.n + 1, read_desired_tv(path), sensor, file=path)
    h_s = getattr(cfg, f"h_{sensor}")
    return sensor_steps(t0, h, grid.n + 1, constant_rate_times(t0, t_end, h_s), sensor,
                        h_sensor=h_s, where=cfg.where(f"h_{sensor}"))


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


def _aiding_output(workdir, sensor, cfg, truth: Trajectory, k: np.ndarray, rng,
                   blocks=None) -> SensorOutput:
    """One aiding sensor (its definition in navlab.sensors) at its steps ``k``, given the truth
    ``truth`` at those steps (row j at step k[j]): its per-measurement quality (ini values, or a
    quality-intervals file), the drawn errors and the measurement (which may read the simulated
    truth of the state blocks of their own, ``blocks``)."""
    from navlab.simulator.quality import load_sim_quality
    plan = sensor.sim_plan(workdir, cfg, truth, rng)
    if plan is not None:                # the sensor's own epochs and noise (acoustic ranges)
        truth, k = _rows_at(truth, plan.rows), k[plan.rows]
    tv = truth.t
    std_w, std_b, T = sensor.sim_model(cfg, truth.z)
    if plan is not None and plan.std_w is not None:
        std_w = plan.std_w
    q = load_sim_quality(workdir, sensor.name, tv, sensor.dim, std_w, std_b, T,
                         scale=sensor.ini_scale)
    p = sensor.sim_errors(cfg)
    err = S.simulate_aiding_errors(tv, q, p["std_const"], rng, std_sf=p.get("std_sf"),
                                   std_misalign=p.get("std_misalign"), known_sf=p.get("known_sf"),
                                   known_misalign=p.get("known_misalign"))
    values = sensor.measure(truth, np.arange(len(tv)), err, cfg, blocks or {}) \
        if plan is None else plan.measure(truth, err, rng)
    meas = {sensor.value_stem: values}
    return SensorOutput(tv=tv, measurements=meas, errors=err, quality=q, steps=k)


def block_truths(cfgs, seed: int, t0: float, t_end: float) -> dict:
    """group -> :class:`~navlab.simulator.sensors.BlockTruth` of every registered state block of
    its own whose simulated truth simulator.ini switches on (``sim_switch``, e.g.
    ``simulate_current = 1``), drawn from its own keys, axes and generator."""
    out = {}
    for b in registry.state_blocks():
        if b.sim_file or not b.sim_switch or int(getattr(cfgs.simulator, b.sim_switch)) != 1:
            continue
        out[b.group] = S.simulate_block(b.for_config(cfgs.simulator), cfgs.simulator, t0, t_end,
                                        S.block_generator(seed, b.group))
    return out


def _block_variables(blocks: dict) -> tuple[dict, dict]:
    """Results-store variables of the simulated state blocks: ``<sim_tv>`` and
    ``sav_<state>`` (K, n) of each."""
    v, u = {}, {}
    for g, bt in blocks.items():
        b = registry.bias_model(g)
        v[b.sim_tv], u[b.sim_tv] = bt.tv, "s"
        v[f"sav_{b.state}"] = bt.values[:, 0] if bt.values.shape[1] == 1 else bt.values
        u[f"sav_{b.state}"] = b.unit
    return v, u


def _rows_at(traj: Trajectory, idx: np.ndarray) -> Trajectory:
    """The epoch rows ``idx`` of ``traj`` (step fields None)."""
    kw = {f: (None if getattr(traj, f) is None or f in _STEP_FIELDS else getattr(traj, f)[idx])
          for f in Trajectory.__dataclass_fields__}
    return Trajectory(**kw)


_STEP_FIELDS = ("omg_LB_B_a", "v_EB_B_d_a", "delta_theta", "delta_v")


# --- output -----------------------------------------------------------------------------------
def _imu_constants(stream) -> tuple[dict, dict]:
    """The IMU's drawn constants as store variables and units (docs/simulator.md)."""
    v = dict(Domg_gyro_sf=stream.sf_g, Df_acc_sf=stream.sf_a, gyro_misalign=stream.mis_g,
             acc_misalign=stream.mis_a, Domg_gyro_const=stream.c_g, Df_acc_const=stream.c_a)
    u = dict(Domg_gyro_sf="-", Df_acc_sf="-", gyro_misalign="rad", acc_misalign="rad",
             Domg_gyro_const="rad/s", Df_acc_const="m/s^2")
    return v, u


def _aiding_variables(outs: dict) -> tuple[dict, dict]:
    """Results-store variables of the aiding sensors (name -> array) and units."""
    v, u = {}, {}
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


def _finish_outputs(workdir: Path, cfgs, stage, group, store, imu_stream, outs: dict,
                    meta: dict, log, blocks=None) -> list:
    """Add the aiding sensors' D.2 files, start_time.txt, the quality files, the small store
    variables (the simulated state blocks' ``blocks`` included) and ``sim_ini_used/`` to the
    staged data/ (``stage``, the IMU and truth files are
    already streamed into it), then swap it in as one unit (navlab.core.staging.replace_folder:
    marker ``data/navlab_run.json``; files in data/ this run does not write are kept).  Returns
    the paths written (final names)."""
    from navlab.core import datafiles as D
    from navlab.core.workdir import data_dir
    from navlab.sensors.files import check_sensor
    from navlab.simulator.quality import sim_quality_path, write_sim_quality
    ddir, sdir = data_dir(workdir), stage.path
    imu_name = registry.imu().name
    for sensor, o in outs.items():
        if sensor == imu_name:
            continue
        for path, a in check_sensor(ddir, sensor, o.tv, **o.measurements):
            group.add(sdir / path.name, a)          # checked under its final name
    group.add(sdir / D.START_TIME_FILE, np.array([float(cfgs.simulator.start_time_unix)]))
    if imu_stream is not None:
        v, u = _imu_constants(imu_stream)
        for name, a in v.items():
            store.add(name, a, u[name])
    v, u = _aiding_variables(outs)
    bv, bu = _block_variables(blocks or {})
    v.update(bv)
    u.update(bu)
    for name, a in v.items():
        store.add(name, a, u[name])
    group.commit()
    outside = []
    for sensor, o in outs.items():
        if o is not None and o.quality is not None:
            dest = sim_quality_path(workdir, sensor)
            if write_sim_quality(workdir, sensor, o.quality, path=stage.outside(dest),
                                 scale=registry.get(sensor).ini_scale) is not None:
                outside.append(dest)
    store.commit(meta)
    _copy_inputs(workdir, cfgs, stage.own(INI_COPY_DIR))
    stage.commit({"command": "navlab-sim", "random_seed": meta["random_seed"],
                  "sensors": sorted(outs), "sim_starttime": meta["sim_starttime"],
                  "sim_stoptime": meta["sim_stoptime"]})
    info = stage.marker
    for dest in outside:
        log.info(f"{dest.name}: varying quality written (copy it to "
                 f"{dest.name.replace('_sim_', '_est_')} to give the Estimator the same model)")
    if stage.carried:
        log.info(f"data/ kept from before (not written by this run): "
                 f"{', '.join(stage.carried[:8])}{' ...' if len(stage.carried) > 8 else ''}")
    log.info(f"data/ holds run {info['run_id']} (data/{MARKER_NAME})")
    _note_stale_results(workdir, log)
    return [ddir / f for f in info["files"] if not f.startswith(INI_COPY_DIR + "/")] + \
        [ddir / INI_COPY_DIR] + outside


def _note_stale_results(workdir, log) -> None:
    """Say that the estimator's results kept in data/ belong to an earlier run: they stay (marked
    stale by their lineage, navlab.core.lineage), and navlab-plot and navlab-export refuse them
    until navlab-est runs again (or with --stale)."""
    from navlab.core.lineage import compare, data_lineage, store_lineage
    from navlab.core.results import results_exist
    if not results_exist(workdir, "est"):
        return
    rec = store_lineage(workdir, "est")
    why = "data/results/est records no lineage (older navlab)" if rec is None else \
        compare(rec, data_lineage(workdir), "data/results/est")
    if why:
        log.info(f"{why}: stale now; navlab-plot and navlab-export refuse it until navlab-est "
                 "runs again (or with --stale)")


def _truth_from_store(workdir) -> Trajectory:
    """The run's truth memory-mapped from the results store ``sim`` (step increments None)."""
    from navlab.core.results import load_results
    from navlab.simulator.sinks import STEP_UNITS, TRUTH_UNITS
    r = load_results(workdir, store="sim")
    kw = {f: r[name] for name, (f, _, _) in TRUTH_UNITS.items()}
    kw.update({f: r[name] for name, (f, _, _) in STEP_UNITS.items() if name != "trajrate_tv"})
    kw.update(delta_theta=None, delta_v=None)
    return Trajectory(**kw)


def _copy_inputs(workdir: Path, cfgs, dest: Path) -> Path:
    """Copy the ini files and the trajectory file used into ``dest`` (``data/sim_ini_used/``)."""
    from navlab.core.staging import copy_file
    from navlab.core.workdir import find_file_ci
    srcs = [cfgs.simulator.source] + [c.source for c in cfgs.sensors.values() if c is not None]
    srcs.append(_trajrate_file(workdir))
    for sensor in registry.sensor_names():
        for name in (f"{sensor}_sim_quality_intervals.txt", f"{sensor}_tv_desired.txt"):
            srcs.append(find_file_ci(workdir, name))
    for defn in registry.aiding_sensors():
        srcs += [find_file_ci(workdir, name) for name in defn.input_files]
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
def run_simulator(workdir, *, quiet: bool = False, plot=None, raw_logs=None,
                  keep: bool | None = None) -> SimResult:
    """Run the Simulator in ``workdir`` (guide 3.5): truth, sensors, files (docs/simulator.md).

    The run is simulated in pieces (:mod:`navlab.simulator.stream`), its files written while the
    next piece is computed into a staged copy of ``data/`` that replaces the old one as one unit
    when the whole run succeeded (:func:`navlab.core.staging.replace_folder`).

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
    keep : bool or None
        Keep the whole run in memory for the returned SimResult (True), or not (False: its
        ``truth`` is then memory-mapped from the results store, without the step increments,
        and the IMU's measurements are only in data/); None keeps runs whose histories take
        less than a quarter of ``max_memory_MB`` (always kept without files, or with
        ``raw_logs``).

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
        A user error (bad ini value, missing file, failing trajectory function); data/ is then
        as it was.
    """
    from navlab.core.config.initial import initial_state
    from navlab.sensors.configs import load_simulator_configs
    from navlab.core.log import RunLog
    from navlab.simulator import stream as ST
    from navlab.simulator.trajectory import grid_steps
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
        n = grid_steps(sim.sim_starttime, sim.sim_stoptime, sim.h, file=sim.where("h")[0])
        grid = ST.RunGrid(float(sim.sim_starttime), float(sim.h), n)
        t_end = float(grid.epochs(n, n)[0])
        log.info(f"simulating {grid.t0:g} s to {t_end:g} s with h = {sim.h:g} s ({n} steps)")
        t0 = time.perf_counter()
        func, plan = _trajectory(workdir, sim, log)
        init = initial_state(sim)
        motion = base_motion_from_config(sim, seed)
        if motion is not None:
            log.info(f"base motion: {len(motion.ang_amp)} angular and {len(motion.lin_amp)} "
                     f"linear sinusoids, {motion.substeps(grid.step)} quadrature sub-steps per "
                     "simulator step")
        rngs = sensor_generators(seed)
        imu_name = registry.imu().name
        imu_cfg = cfgs.sensors.get(imu_name)
        imu = None
        if imu_cfg is not None:
            if imu_cfg.IMU_tv_from_file == 1:
                raise imu_cfg.error("IMU_tv_from_file", "only constant IMU time steps are "
                                    "supported (guide E.1.2): set IMU_tv_from_file = 0")
            m, M = ST.imu_multiple(float(sim.h), float(imu_cfg.h_IMU), n,
                                   file=imu_cfg.where("h_IMU")[0])
            imu = (m, S.IMUStream(M, float(imu_cfg.h_IMU), _imu_params(imu_cfg), rngs[imu_name]))
        else:
            log.info("IMU not simulated (IMU_available = 0): the Estimator needs IMU data")
        check_run(workdir, cfgs, n, imu[0] if imu else None, log,
                  keep=bool(keep) or bool(raw_logs))          # refused before any work
        steps = {s: _sensor_steps(workdir, s, cfg, grid) for s, cfg in cfgs.sensors.items()
                 if cfg is not None and s != imu_name}
        if plan is not None:
            steps = _mission_steps(plan, steps, log)
        gathered = ST.Gathered(np.unique(np.concatenate([np.zeros(0, np.int64)]
                                                        + list(steps.values()))))
        budget = ST.default_budget(sim)
        write = sim.save_sim_data_to_files == 1
        if not write or raw_logs:
            keep = True
        elif keep is None:
            keep = (n + 1) * ST.BYTES_PER_STEP / 2 <= budget * 1e6 / 4
        piece = ST.piece_steps(budget, imu[0] if imu else 1)
        timing["setup"] = time.perf_counter() - t0
        with contextlib.ExitStack() as stack:
            group = store = stage = None
            if write:
                from navlab.core.results import StoreWriter
                from navlab.core.staging import replace_folder
                from navlab.core.streams import OutputGroup
                from navlab.core.workdir import data_dir
                stage = stack.enter_context(replace_folder(data_dir(workdir), carry_over=True))
                group, store = OutputGroup(), StoreWriter(stage.own("results/sim"), "sim")
            paths, counts, outs = _simulate(workdir, cfgs, func, init, grid, imu, steps,
                                            gathered, piece, keep, rngs, stage, group, store,
                                            timing, quiet, log,
                                            {"random_seed": seed, "h": float(sim.h),
                                             "sim_starttime": grid.t0, "sim_stoptime": t_end,
                                             "max_memory_MB": budget,
                                             "start_time_unix": float(sim.start_time_unix)},
                                            motion)
        blocks = outs.pop("_blocks")
        truth = outs.pop("_truth") if keep else _truth_from_store(workdir)
        warn_above_surface(truth.t, _mean_depth(truth, motion))
        if imu is not None and not keep:
            outs[imu_name] = _imu_from_store(workdir, imu[1])
        _warn_stale(workdir, set(outs), log)
        result = SimResult(workdir=workdir, seed=seed, counts=counts, paths=paths, truth=truth,
                           sensors=outs, timing=timing, blocks=blocks)
        if raw_logs:
            from navlab.simulator.rawlogs import write_raw_logs
            t0 = time.perf_counter()
            raw_paths = write_raw_logs(workdir, Path(raw_logs), result, log=log)
            timing["raw_logs"] = time.perf_counter() - t0
            log.info(f"raw logs: {len(raw_paths)} files written to {raw_logs}")
        log.info("timing [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in timing.items()))
        open_plot_menu_after_run(workdir, sim.skip_simulation_plot, plot, log)
    return result


def _simulate(workdir, cfgs, func, init, grid, imu, steps, gathered, piece, keep, rngs, stage,
              group, store, timing, quiet, log, meta, motion=None) -> tuple[list, dict, dict]:
    """The pieces, the aiding sensors and the outputs of :func:`run_simulator` (``stage`` None:
    nothing written).  Returns (paths, counts, outs); ``outs["_truth"]`` the kept truth."""
    from navlab.simulator import stream as ST
    from navlab.simulator.sinks import RunSink
    imu_name = registry.imu().name
    t0 = time.perf_counter()
    sink = RunSink(grid.n, imu[1].M if imu else 0, ddir=stage.path if stage else None,
                   group=group, store=store, keep=keep)
    bar = progress_bar(grid.n, "navlab-sim", not quiet)
    try:
        ST.simulate_pieces(func, _trajrate_file(workdir), init, grid, imu, sink, gathered,
                           piece, bar, motion)
        timing["trajectory+IMU"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        outs = {}
        blocks = block_truths(cfgs, meta["random_seed"], grid.t0, meta["sim_stoptime"])
        if imu is not None:
            if keep:
                tv, meas, err, true_values = sink.imu(imu[1])
                outs[imu_name] = SensorOutput(tv=tv, measurements=meas, errors=err,
                                              true_values=true_values)
            else:
                outs[imu_name] = None           # filled from the store after the run
        for sensor, k in steps.items():
            rows = None
            if len(k):
                rows = _rows_at(gathered.trajectory(), np.searchsorted(gathered.k, k))
                keep_k = registry.get(sensor).sim_select(rows, cfgs)   # e.g. bottom lock
                if keep_k is not None and not np.all(keep_k):
                    k = k[np.asarray(keep_k, bool)]
                    rows = _rows_at(gathered.trajectory(), np.searchsorted(gathered.k, k))
            if len(k) == 0:
                log.warning(f"{sensor}: no measurement falls inside the run; nothing written")
                continue
            outs[sensor] = _aiding_output(workdir, registry.get(sensor), cfgs.sensors[sensor],
                                          rows, k, rngs[sensor], blocks)
        counts = {s: (imu[1].M if s == imu_name else len(o.tv)) for s, o in outs.items()}
        log.info("measurements: " + ", ".join(f"{s} {c}" for s, c in counts.items()))
        timing["aiding"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        paths = []
        if stage is not None:
            meta = dict(meta, sensors=sorted(outs))
            paths = _finish_outputs(workdir, cfgs, stage, group, store,
                                    imu[1] if imu else None, outs, meta, log, blocks)
            log.info(f"wrote {len(paths)} files/folders to {workdir / 'data'}")
        else:
            log.info("save_sim_data_to_files = 0: nothing written to data/")
        timing["write"] = time.perf_counter() - t0
    except BaseException:
        sink.abort()
        if group is not None:
            group.discard()
            store.discard()
        raise
    finally:
        if bar is not None:
            bar.close()
    if keep:
        outs["_truth"] = sink.trajectory()
    outs["_blocks"] = blocks
    return paths, counts, outs


def _mean_depth(truth: Trajectory, motion) -> np.ndarray:
    """The depth without the base motion's vertical displacement (heave, vertical vibration):
    a vessel at the surface heaving is not leaving the water."""
    if motion is None or not np.any(motion.lin_axis == 2):
        return truth.z
    out = np.empty(len(truth.t))
    for a in range(0, len(out), 100000):
        t = np.asarray(truth.t[a:a + 100000])
        out[a:a + len(t)] = np.asarray(truth.z[a:a + len(t)]) - motion.displacement(t)[0][:, 2]
    return out


def _imu_from_store(workdir, stream) -> SensorOutput:
    """The IMU's SensorOutput of a run not kept in memory: times, biases and true increments
    memory-mapped from the store ``sim`` (the measurements are in data/, white noise not kept)."""
    from navlab.core.results import load_results
    r = load_results(workdir, store="sim")
    err = S.IMUErrors(Domg_gyro_sf=stream.sf_g, Df_acc_sf=stream.sf_a,
                      gyro_misalign=stream.mis_g, acc_misalign=stream.mis_a,
                      Domg_gyro_const=stream.c_g, Df_acc_const=stream.c_a,
                      sav_Domg_gyro_bias=r["sav_Domg_gyro_bias"],
                      sav_Df_acc_bias=r["sav_Df_acc_bias"], sav_w_gyro=None, sav_w_acc=None)
    return SensorOutput(tv=r["IMU_tv"], measurements={}, errors=err,
                        true_values={"sav_delta_theta_true": r["sav_delta_theta_true"],
                                     "sav_delta_v_true": r["sav_delta_v_true"]})
