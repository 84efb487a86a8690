"""navlab-est: run the Estimator on a working directory (guide 3.6, 2.5; docs/estimator.md).

Reads the inputs (navlab.estimator.inputs), runs the navigation equations alone
(``naveq_only = 1``, recorded at 10 Hz) or the error-state Kalman filter with feedback and the RTS
smoother, and saves every history under the guide's names in ``data/results/est``
(docs/results.md) plus a summary in the store's meta and in ``estimator_log.txt``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.log import RunLog
from navlab.core.results import export_store_text, write_store
from navlab.core.lineage import LINEAGE_KEY, data_lineage
from navlab.core.staging import checkpoint, recover, replace_folder
from navlab.core.workdir import data_dir, find_file_ci, results_dir
from navlab.estimator import naveq
from navlab.estimator.consistency import check_run
from navlab.estimator.covariance import make_and_save_cov_matrix
from navlab.estimator.size import check_est_run
from navlab.estimator.inputs import EstimatorInputs, initial_covariance, read_inputs
from navlab.estimator.kalman import FilterOptions, FilterResult, run_filter
from navlab.estimator.outputs import (bias_vars, cov_block_vars, innovation_vars, models_meta,
                                      nav_vars, physical_stds, rejected_vars, std_vars)
from navlab.estimator.smoother import smooth
from navlab.plot.menu import open_plot_menu_after_run
from navlab.sensors import files as sensor_files, registry
from navlab.sensors.gating import gate_key
from navlab.sensors.decimation import rate_key, sensor_rate

NAVEQ_ONLY_RATE_HZ = 10.0
INI_COPY_DIR = "ini"                # inside data/results/est: copies of the inputs used
PROGRESS_DELAY_S = 2.0              # the forward-pass bar appears only for runs longer than this
STALE_SLACK_S = 2.0                 # a sensor's files this much older than the run's are stale


@dataclass
class EstResult:
    """Result of :func:`run_estimator`: summary, the store path, and (in memory) the inputs,
    the filter record and the smoothed estimates (None when not made)."""
    workdir: Path
    summary: dict
    store: Path | None
    inputs: EstimatorInputs | None = None
    filter: FilterResult | None = None
    smoothed: dict | None = None
    warnings: list = field(default_factory=list)


# --------------------------------------------------------------------------------- running ----
def _naveq_only(inp, V, U, log):
    h = float(np.median(np.diff(inp.imu_tv)))
    every = max(1, int(round(1.0 / (NAVEQ_ONLY_RATE_HZ * h))))
    st = inp.nav0()
    rec = naveq.propagate_record(st, inp.dtheta, inp.dv, inp.imu_tv, inp.k_start + 1,
                                 inp.k_stop + 1, np.zeros(3), np.zeros(3), every=every,
                                 t_prev=inp.t_start)
    t = np.concatenate([[inp.t_start], rec["t"]])
    n0 = inp.nav0()
    cat = lambda a, b: np.concatenate([a[None] if np.ndim(a) == np.ndim(b) - 1 else a, b])
    R_EL = cat(n0.R_EL, rec["R_EL"]); z = np.concatenate([n0.z, rec["z"]])
    R_LB = cat(n0.R_LB, rec["R_LB"]); v = cat(n0.v_EB_L, rec["v_EB_L"])
    V["naveq_tv"] = t
    U["naveq_tv"] = "s"
    nav_vars("naveq_c", R_EL, z, R_LB, v, V, U)
    log.info(f"naveq only: navigation equations recorded every {every} IMU samples "
             f"({1.0 / (every * h):.3g} Hz), {t.size} epochs")
    return t.size


def run_estimator(workdir, *, quiet=False, plot=None) -> EstResult:
    """Run the Estimator on ``workdir`` (module docstring; guide 3.6).

    Parameters
    ----------
    workdir : str or Path
        (or an opened :class:`navlab.core.workdir.Workdir`)
        The working directory: estimator.ini, cov_matrix.ini / initial_P_KF_u.txt, the D.2 files
        in ``data/`` (IMU required; every registered aiding sensor whose files are present),
        ``<sensor>_est_quality.txt`` and the pseudo-measurements' interval files
        (``ZUPT_intervals.txt``).
    quiet : bool
        No progress output (warnings still go to stderr and the log).
    plot : bool or None
        None = as estimator.ini says (``skip_estimation_plot``) when a person at a terminal with a
        display can answer; False never; True whenever a display exists.

    Returns
    -------
    EstResult
        ``summary`` (times [s], counts, innovation statistics, wall times [s]), ``store`` (the
        results store ``data/results/est``, docs/results.md: every history with the guide's
        name, SI units), and in memory the inputs, the :class:`~navlab.estimator.kalman.FilterResult`
        and the smoothed estimates (None when not made).

    Raises
    ------
    navlab.core.errors.NavlabError
        A user error (bad ini value, missing or bad data file, a filter state that stops being
        finite), before anything is written.
    """
    t_wall = time.perf_counter()
    recover(data_dir(workdir))              # finish what a killed navlab-sim left (staging)
    workdir = sensor_files.open_workdir(workdir)   # opened once, handed to every reader below
    with RunLog(workdir / "estimator_log.txt", quiet=quiet, title="navlab-est") as log:
        lineage = data_lineage(workdir)     # what data/ holds as it is read (core/lineage.py)
        inp = read_inputs(workdir)
        cfg = inp.cfg
        for s, files in inp.files.items():
            log.info(f"using {s}: " + ", ".join(Path(f).name for f in files))
        for msg in stale_sensor_messages(workdir, inp.layout.sensors):
            log.warning(msg)
        for s in inp.layout.sensors:
            if sensor_rate(cfg, s) > 0:
                log.info(f"{s}: used at most at {sensor_rate(cfg, s):g} Hz ({rate_key(s)}): "
                         f"{inp.series[s].tv.size} measurements")
        for s, n in inp.used_for_init.items():
            log.info(f"{s}: {n} measurement(s) at the start time gave the initial value "
                     f"({s}_was_used_for_init = 1) and are not processed again")
        V, U = {}, {}
        summary = {"start_time": inp.t_start, "stop_time": float(inp.imu_tv[inp.k_stop]),
                   "n_IMU_samples": inp.k_stop - inp.k_start, "sensors_used": list(inp.layout.sensors),
                   "files": inp.files, "n_states": inp.layout.n,
                   "state_names": list(inp.layout.names),
                   "n_measurements_used_for_init": dict(inp.used_for_init)}
        fr = sm = None
        copies = None
        if cfg.naveq_only:
            summary["naveq_only"] = True
            summary["n_naveq_epochs"] = _naveq_only(inp, V, U, log)
            copies = _read_inputs_used(workdir, inp)
        else:
            if cfg.initial_P_KF_from_file and cfg.auto_create_cov_matrix:
                make_and_save_cov_matrix(workdir)
            P0, p0_note = initial_covariance(workdir, inp)
            copies = _read_inputs_used(workdir, inp)
            log.info(f"initial covariance: {p0_note}; {inp.layout.n} states")
            opts = FilterOptions(n_reset=int(cfg.n_of_k_KF_per_reset),
                                 max_KF_interval_s=float(cfg.max_KF_interval_s),
                                 intervals=inp.intervals, continuous=inp.continuous,
                                 interval_rates=inp.interval_rates,
                                 keep_history=bool(cfg.make_smoothed_estimates),
                                 memmap_limit_bytes=float(cfg.max_memory_MB) * 1e6)
            check_est_run(workdir, inp, opts, cfg, log)       # refused before any work
            nav0 = inp.nav0()
            if cfg.yaw_search_hypotheses > 1:
                from navlab.estimator.alignment import search_initial_yaw, search_text
                ys = search_initial_yaw(workdir, inp, opts, cfg.yaw_search_hypotheses,
                                        cfg.yaw_search_window_s)
                nav0, P0 = ys.nav0, ys.P0
                log.info(search_text(ys))
                summary["initial_yaw_search"] = {
                    "yaw_deg": ys.yaw_deg.tolist(), "log_likelihood": ys.log_L.tolist(),
                    "weights": ys.weights.tolist(), "best_yaw_deg": float(ys.yaw_deg[ys.best]),
                    "std_deg": ys.std_deg, "window_end_s": ys.t_end}
            bar = _ProgressBar("navlab-est KF", enabled=not quiet)
            try:
                fr = run_filter(inp, nav0, P0, opts, progress=bar)
            finally:
                bar.close()
            t_kf = time.perf_counter() - t_wall
            V["KF_tv"] = fr.schedule.t
            U["KF_tv"] = "s"
            o = nav_vars("KF_u", fr.R_EL_u, fr.z_u, fr.R_LB_u, fr.v_L_u, V, U)
            bias_vars("KF_u", fr.b_u, inp.layout, V, U)
            release = fr.history.release if fr.history is not None else None
            if fr.P_u is not None:
                std_vars("KF_u", physical_stds(fr.P_u, fr.R_EL_u, fr.z_u, fr.R_LB_u,
                                               fr.v_L_u, o["roll"], o["pitch"], o["yaw"],
                                               inp.layout, release), inp.layout, V, U)
                cov_block_vars("KF_u", fr.P_u, V, U, release)
            V["naveq_tv"] = fr.schedule.t
            U["naveq_tv"] = "s"
            nav_vars("naveq_c", fr.R_EL_c, fr.z_c, fr.R_LB_c, fr.v_L_c, V, U)
            V["sav_KF_n_meas"] = fr.n_meas
            V["sav_KF_no_meas"] = fr.no_meas
            innovation_vars(fr.innov, V, U)
            rejected_vars(fr.rejected, V, U)
            if cfg.make_smoothed_estimates:
                bar = _ProgressBar("navlab-est smoother", enabled=not quiet)
                try:
                    sm = smooth(fr, overwrite=True, progress=bar)
                finally:
                    bar.close()
                os_ = nav_vars("smooth", sm["R_EL"], sm["z"], sm["R_LB"], sm["v_L"], V, U)
                bias_vars("smooth", sm["b"], inp.layout, V, U)
                std_vars("smooth", physical_stds(sm["P"], sm["R_EL"], sm["z"],
                                                 sm["R_LB"], sm["v_L"], os_["roll"],
                                                 os_["pitch"], os_["yaw"], inp.layout, release),
                         inp.layout, V, U)
                cov_block_vars("smooth", sm["P"], V, U, release)
            consistency = check_run(workdir, fr.innov, V, U, cfg, log)
            summary.update({
                "n_KF_steps": int(fr.schedule.t.size),
                "n_KF_steps_without_measurements": int(fr.no_meas.sum()),
                "n_KF_steps_with_several_measurements": int((fr.n_meas > 1).sum()),
                "n_measurements_used": {s: int(a[0].size) for s, a in fr.innov.items()},
                "n_measurements_ignored_outside_interval": fr.schedule.ignored,
                "innovation_rms_standardized": {
                    s: (np.sqrt(np.mean(a[2] ** 2, axis=0)).tolist() if a[2].size else [])
                    for s, a in fr.innov.items()},
                "initial_covariance": p0_note, "smoothed": bool(cfg.make_smoothed_estimates),
                "n_of_k_KF_per_reset": int(cfg.n_of_k_KF_per_reset),
                "filter_wall_time_s": t_kf})
            if fr.rejected:
                summary["n_measurements_rejected"] = {s: int(a[0].size)
                                                      for s, a in fr.rejected.items()}
                for s, a in fr.rejected.items():
                    log.info(f"{s}: {a[0].size} measurement(s) rejected by the innovation gate "
                             f"({gate_key(s)} = {getattr(cfg, gate_key(s)):g} %)"
                             + (f", the first at t = {a[0][0]:.6g} s" if a[0].size else ""))
            for s, nig in fr.schedule.ignored.items():
                if nig:
                    log.warning(f"{s}: {nig} measurement(s) outside the estimation interval "
                                "ignored")
            for s, rms in summary["innovation_rms_standardized"].items():
                if rms and max(rms) > 2.0:
                    log.warning(f"{s}: standardized innovations have RMS {max(rms):.2f} (> 2): "
                                "the sensor is worse than modelled in estimator.ini (or a "
                                "quality file)")
        summary["wall_time_s"] = time.perf_counter() - t_wall
        summary["warnings"] = log.warnings
        meta = {"summary": summary, LINEAGE_KEY: lineage}
        if not cfg.naveq_only:
            meta["models"] = models_meta(inp, fr, V, U)
            meta["consistency"] = consistency
        meta["inputs_used"] = {name: {"source": str(src), "bytes": len(data),
                                      "sha256": hashlib.sha256(data).hexdigest()}
                               for name, (src, data) in copies.items()}
        store = _save_store(workdir, V, U, meta, copies, text=bool(cfg.save_est_data_to_files))
        if cfg.save_est_data_to_files:
            log.info("results also written as text to data/results/est/txt")
        log.info(_summary_text(summary))
        if fr is not None:
            fr.close()
        open_plot_menu_after_run(workdir, cfg.skip_estimation_plot, plot, log)
    return EstResult(workdir.path, summary, store, inp, fr, sm, summary["warnings"])


# ------------------------------------------------------------------ stale files, inputs used ----
def _sim_run_sensors(workdir) -> tuple[list | None, float | None]:
    """Sensors of the simulator's last run and the time its results were written.

    From data/results/sim/index.json (meta "sensors"), else data/sim_ini_used/simulator.ini
    (``<sensor>_available = 1``); (None, None) when the simulator has not run here."""
    idx = results_dir(workdir, "sim") / "index.json"
    if idx.is_file():
        try:
            meta = json.loads(idx.read_text(encoding="utf-8")).get("meta", {})
            if "sensors" in meta:
                return list(meta["sensors"]), idx.stat().st_mtime
        except (OSError, ValueError):
            pass
    used = data_dir(workdir) / "sim_ini_used"
    ini = find_file_ci(used, "simulator.ini") if used.is_dir() else None
    if ini is not None:
        from navlab.core.ini import read_ini
        entries = read_ini(ini).entries
        run = [s for s in registry.sensor_names()
               if float(getattr(entries.get(f"{s}_available"), "value", 1) or 0) == 1]
        return run, ini.stat().st_mtime
    return None, None


def stale_sensor_messages(workdir, used_sensors) -> list[str]:
    """Warnings for aiding-sensor files in data/ that the simulator's last run did not write
    (guide 4.1.2: the Estimator uses every sensor whose files are present).

    Only when data/ comes from the simulator (its IMU_tv.txt is not newer than the simulator's
    results): a used sensor the last run had disabled, or whose time vector is more than
    STALE_SLACK_S older than the other files of that run.  Real data (no simulator run, or
    data/ rewritten after it, e.g. by navlab-preproc) gives no warning."""
    run, t_run = _sim_run_sensors(workdir)
    if run is None:
        return []
    d = data_dir(workdir)
    mtime = {}
    for s in sensor_files.present_in(workdir):
        p = find_file_ci(d, registry.get(s).files[0])
        mtime[s] = p.stat().st_mtime
    imu = registry.imu().name
    if imu in mtime and mtime[imu] > t_run + STALE_SLACK_S:
        return []                                   # data/ rewritten after the simulation
    out = []
    for s in used_sensors:
        others = [mtime[o] for o in run if o in mtime and o != s]
        if s not in run:
            out.append(f"{s}: data/ holds {s} files but the last simulator run had "
                       f"{s}_available = 0: they are from an earlier run and are used now; "
                       "delete or rename them if you do not want them (guide 4.1.2)")
        elif others and mtime.get(s, np.inf) < min(others) - STALE_SLACK_S:
            out.append(f"{s}: the {s} files in data/ are older than the other files of the "
                       "last simulator run: from an earlier run? (guide 4.1.2)")
    return out


def _inputs_used_paths(workdir, inp) -> list[Path]:
    """estimator.ini, cov_matrix.ini, initial_P_KF_u.txt, quality and ZUPT files in use."""
    paths = [find_file_ci(workdir, n) for n in ("estimator.ini", "cov_matrix.ini",
                                                 datafiles.COVARIANCE_FILE)]
    wd = Path(workdir).resolve()
    for files in inp.files.values():
        for f in files:
            f = Path(f)
            if f.parent.resolve() == wd:            # quality and ZUPT files (not data/)
                paths.append(f)
    out, seen = [], set()
    for p in paths:
        if p is not None and p.is_file() and p.name not in seen:
            seen.add(p.name)
            out.append(p)
    return out


def _read_inputs_used(workdir, inp) -> dict:
    """{file name: (source path, bytes)} of the inputs used, read when the run uses them."""
    return {p.name: (p, p.read_bytes()) for p in _inputs_used_paths(workdir, inp)}


def _save_store(workdir, V, U, meta, copies: dict, *, text: bool) -> Path:
    """Replace data/results/est as one unit (navlab.core.staging.replace_folder): the store, the
    copies of the inputs used (``ini/``), the text export (``txt/``, when ``text``) and the marker
    ``navlab_run.json`` are written into a staged folder and swapped in together."""
    root = results_dir(workdir, "est")
    with replace_folder(root) as stage:
        write_store(stage.path, V, U, meta, store="est")
        ini = stage.own(INI_COPY_DIR)
        for name, (src, data) in copies.items():
            checkpoint(f"copy {name}")
            (ini / name).write_bytes(data)
            shutil.copystat(src, ini / name)
        if text:
            export_store_text(stage.path, "est")
        stage.commit({"command": "navlab-est", "store": "est"})
    return root


class _ProgressBar:
    """tqdm bar on stderr for the KF forward pass, used as run_filter's ``progress(s, N)``
    callback; shown only when enabled, stderr is a terminal and the pass lasts longer than
    PROGRESS_DELAY_S."""

    def __init__(self, desc: str, enabled: bool):
        self.desc = desc
        self.enabled = enabled and sys.stderr.isatty()
        self.bar = None

    def __call__(self, s: int, n: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm
            self.bar = tqdm(total=n, desc=self.desc, unit="step", delay=PROGRESS_DELAY_S,
                            file=sys.stderr, leave=False)
        self.bar.update(s - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.update(self.bar.total - self.bar.n)
            self.bar.close()
            self.bar = None


def _summary_text(s: dict) -> str:
    lines = [f"estimation {s['start_time']:.3f} .. {s['stop_time']:.3f} s, "
             f"{s['n_IMU_samples']} IMU samples, sensors: {', '.join(s['sensors_used']) or 'IMU only'}"]
    if "n_KF_steps" in s:
        lines.append(f"KF steps {s['n_KF_steps']} ({s['n_KF_steps_without_measurements']} without "
                     f"measurements, {s['n_KF_steps_with_several_measurements']} with several), "
                     f"measurements used {s['n_measurements_used']}, smoothed: {s['smoothed']}")
    if s.get("n_measurements_rejected"):
        lines.append(f"rejected by the innovation gate {s['n_measurements_rejected']}")
    lines.append(f"wall time {s['wall_time_s']:.2f} s")
    return "\n".join(lines)
